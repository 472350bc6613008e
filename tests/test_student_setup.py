"""The student set-up opens: the documented install, alone, runs JupyterLab and the notebook.

The student instructions (``assignments/README.md``) are: in the student folder,

    python -m venv .venv && .venv/bin/pip install -r student-requirements.txt
    .venv/bin/jupyter lab dmoc.ipynb

This test does exactly that with a copy of the built student folder of assignment A,
outside the repository and with nothing of it reachable (no ``PYTHONPATH``, a fresh
``HOME``, so no kernel or Jupyter setting of this machine is found), then:

* ``jupyter lab --version`` must work (it failed with "Jupyter command `jupyter-lab`
  not found" when the file held no JupyterLab);
* the student notebook, executed headless up to and including its first
  ``grader.check``, must start its kernel (it failed with ``NoSuchKernel: python3``),
  run its set-up cells without error, and show the check's report.

The install uses uv where it is installed (the test extra has it), which installs the
same requirements as pip, in a fraction of the time.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import nbformat
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))

import built_assignments as ba  # noqa: E402  (tests/built_assignments.py)
from built_assignments import ROOT  # noqa: E402


@pytest.fixture(scope="module")
def student_venv(tmp_path_factory) -> tuple[Path, Path, dict]:
    """A copy of A's student folder with a fresh ``.venv`` from its requirements alone."""
    student_nb, _, _ = ba.built("a_dmoc", tmp_path_factory)
    folder = tmp_path_factory.mktemp("student") / "a_dmoc"
    shutil.copytree(student_nb.parent, folder)
    home = folder.parent / "home"
    home.mkdir()
    drop = ("PYTHONPATH", "VIRTUAL_ENV", "PYTHONDONTWRITEBYTECODE", "JUPYTER_PATH")
    env = {k: v for k, v in os.environ.items() if k not in drop and not k.startswith("JUPYTER")}
    env.update(HOME=str(home), MPLBACKEND="Agg")
    venv = folder / ".venv"
    py = venv / "bin" / "python"
    uv = Path(sys.executable).with_name("uv")
    if uv.exists():
        create = [sys.executable, "-m", "venv", "--without-pip", str(venv)]
        install = [str(uv), "pip", "install", "--quiet", "--python", str(py)]
    else:
        create = [sys.executable, "-m", "venv", str(venv)]
        install = [str(py), "-m", "pip", "install", "-q", "--no-compile"]
    subprocess.run(create, check=True, env=env, cwd=folder)
    proc = subprocess.run(
        [*install, "-r", "student-requirements.txt"],
        env=env,
        cwd=folder,
        capture_output=True,
        text=True,
        timeout=1200,
    )
    assert proc.returncode == 0, (proc.stdout + proc.stderr)[-4000:]
    return folder, venv, env


def test_the_student_requirements_hold_jupyterlab_a_kernel_and_otter(student_venv):
    folder, _, _ = student_venv
    reqs = (folder / "student-requirements.txt").read_text(encoding="utf-8").splitlines()
    names = {line.split("==")[0] for line in reqs if "==" in line}
    assert {"jupyterlab", "ipykernel", "otter-grader"} <= names, reqs


def test_jupyter_lab_runs_in_the_student_venv(student_venv):
    folder, venv, env = student_venv
    proc = subprocess.run(
        [str(venv / "bin" / "jupyter"), "lab", "--version"],
        env=env,
        cwd=folder,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert proc.stdout.strip()[0].isdigit(), proc.stdout


def test_the_student_notebook_runs_headless_up_to_its_first_check(student_venv):
    folder, venv, env = student_venv
    nb = nbformat.read(folder / "dmoc.ipynb", as_version=4)
    first_check = next(
        i
        for i, c in enumerate(nb.cells)
        if c.cell_type == "code" and c.source.startswith("grader.check(")
    )
    nb.cells = nb.cells[: first_check + 1]
    nbformat.write(nb, folder / "dmoc.ipynb")  # otter.Notebook("dmoc.ipynb") reads it
    proc = subprocess.run(
        [str(venv / "bin" / "jupyter"), "nbconvert", "--to", "notebook", "--execute"]
        + ["--allow-errors", "--output", "executed.ipynb", "dmoc.ipynb"],
        env=env,
        cwd=folder,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, (proc.stdout + proc.stderr)[-4000:]
    done = json.loads((folder / "executed.ipynb").read_text(encoding="utf-8"))
    code = [c for c in done["cells"] if c["cell_type"] == "code"]
    assert all(c["execution_count"] for c in code), "a cell did not run"
    setup = code[:2]  # otter's own cell and the notebook's imports and scenario
    for cell in setup:
        errors = [o for o in cell["outputs"] if o["output_type"] == "error"]
        assert not errors, (cell["source"], errors)
    report = json.dumps(code[-1]["outputs"])
    # the unanswered question fails its public check, and the report says so
    assert "error" not in [o["output_type"] for o in code[-1]["outputs"]], report
    assert "q1 results" in report and "Test case failed" in report, report
    assert str(ROOT) not in report
