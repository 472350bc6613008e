"""The course assignments (issues 7 and 11): generation, solutions and placeholders.

For each master notebook under ``assignments/`` this runs ``assignments/build.py`` once
per test run (``built_assignments.py``, shared by the pytest-xdist workers): it builds
the workbench wheel from this checkout, pins the requirements and runs the grader's own
generation step, ``otter assign``, which writes the student and autograder versions.
Then it grades, in one batch with the instructors' command ``assignments/grade.py``,
the solutions notebook and the *unmodified student version* (placeholders left in),
and asserts that the solutions score full marks, with the fresh re-check agreeing, and
that every question of the student version scores 0: each test can fail. It also
proves the autograder zip of A self-contained: its own requirements, installed into a
fresh virtual environment outside the repository from the files that otter's Docker
image holds when it creates its environment, grade the solutions to full marks.
"""

from __future__ import annotations

import ast
import glob
import importlib.resources
import json
import os
import shlex
import shutil
import subprocess
import sys
import warnings
import zipfile
from pathlib import Path

import nbformat
import pytest
import yaml

import workbench as wb

with warnings.catch_warnings():
    # otter-grader 7.0 passes traitlets types where instances are expected, on import
    warnings.simplefilter("ignore", DeprecationWarning)
    import otter  # noqa: F401  (otter-grader, the assignments' grader: in the test extra)

sys.path.insert(0, str(Path(__file__).resolve().parent))

import built_assignments as ba  # noqa: E402  (tests/built_assignments.py)
from built_assignments import ASSIGNMENTS, ROOT, build  # noqa: E402

#: assignment folder -> (master notebook, points possible)
MASTERS = {
    "a_dmoc": ("dmoc.ipynb", 14),
    "b_modal": ("modal.ipynb", 12),
    "c_mpc": ("mpc.ipynb", 12),
}


@pytest.fixture(scope="session")
def wheel(tmp_path_factory) -> Path:
    """The workbench wheel of this checkout, built once per run."""
    return ba.wheel(tmp_path_factory)


@pytest.fixture(scope="session")
def assigned(tmp_path_factory):
    """``folder -> (student nb, autograder nb, autograder zip)``, each built once per run."""
    return lambda folder: ba.built(folder, tmp_path_factory)


def _questions(row: dict[str, str]) -> dict[str, float]:
    return {k: float(v) for k, v in row.items() if k.startswith("q") and v != ""}


def _check_student_version(student: Path) -> None:
    """No solution and no hidden test may reach the students."""
    nb = nbformat.read(student, as_version=4)
    sources = "\n".join(c.source for c in nb.cells)
    for cell in nb.cells:
        if cell.cell_type == "code":
            # a "# SOLUTION" marker on a wrapped line would leave broken code behind
            ast.parse(cell.source)
    for marker in ("BEGIN SOLUTION", "END SOLUTION", "# SOLUTION", "BEGIN TESTS", "hidden: true"):
        assert marker not in sources, f"{student.name}: {marker!r} left in the student version"
    tests = nb.metadata["otter"]["tests"]
    assert tests, "the student version carries no public tests"
    assert "hidden=True" not in json.dumps(tests), "hidden tests leaked into the student version"


@pytest.mark.parametrize("folder", sorted(MASTERS))
def test_masters_are_committed_without_outputs(folder):
    master, _ = MASTERS[folder]
    nb = nbformat.read(ASSIGNMENTS / folder / master, as_version=4)
    for cell in nb.cells:
        if cell.cell_type == "code":
            assert not cell.outputs and cell.execution_count is None, f"{master} has outputs"


@pytest.mark.parametrize("folder", sorted(MASTERS))
def test_scenario_file_loads(folder):
    sc = wb.load_scenario(ASSIGNMENTS / folder / "scenario.toml")
    assert isinstance(sc, wb.Scenario)


@pytest.mark.parametrize("folder", sorted(MASTERS))
def test_solutions_pass_and_placeholders_fail(folder, assigned, tmp_path_factory):
    _, possible = MASTERS[folder]
    student, _, _ = assigned(folder)
    _check_student_version(student)
    rows = ba.graded(folder, tmp_path_factory)  # both notebooks, one grade.py batch

    row = rows["placeholders.ipynb"]
    assert not row["error"] and not row["flags"], f"grading crashed or flagged: {row}"
    assert row["isolation"] in ("namespaces", "process")
    assert float(row["possible"]) == possible
    scores = _questions(row)
    assert scores and all(s == 0 for s in scores.values()), (
        f"{folder}: the unmodified student version scored {scores}; every question must fail"
    )
    row = rows["solutions.ipynb"]
    assert not row["error"], f"grading the solutions crashed: {row}"
    assert float(row["total"]) == float(row["possible"]) == possible, row
    assert not row["flags"], f"the fresh re-check disagrees with otter: {row}"


def container_source(zip_path: Path, root: Path, container: str) -> Path:
    """What ``/autograder/source`` holds, under ``root``, when a container runs ``setup.sh``.

    ``"gradescope"``: the whole zip, unpacked. ``"docker"``: what otter's own Dockerfile
    (``otter/grade/Dockerfile``, read here from the installed otter) adds before its
    ``RUN`` of ``setup.sh``, copied as Docker copies: a file into the destination folder,
    a folder by its contents.
    """
    context = root / "context"
    with zipfile.ZipFile(zip_path) as zf:
        zf.extractall(context)
    source = root / "autograder" / "source"
    if container == "gradescope":
        shutil.copytree(context, source)
        return source
    dockerfile = (importlib.resources.files("otter.grade") / "Dockerfile").read_text()
    for line in dockerfile.replace("\\\n", " ").splitlines():
        words = shlex.split(line, comments=True)
        if words[:1] == ["RUN"] and "setup.sh" in line:
            break
        if words[:1] == ["ADD"]:
            *sources, dest = words[1:]
            target = root / dest.lstrip("/")
            matches = [m for p in sources for m in sorted(glob.glob(str(context / p)))]
            if not dest.endswith("/"):  # one file, to that name
                (match,) = matches
                target.parent.mkdir(parents=True, exist_ok=True)
                shutil.copy(match, target)
                continue
            target.mkdir(parents=True, exist_ok=True)
            for match in matches:
                if os.path.isdir(match):
                    shutil.copytree(match, target, dirs_exist_ok=True)
                else:
                    shutil.copy(match, target)
    else:
        raise AssertionError("otter's Dockerfile no longer runs setup.sh")
    return source


@pytest.mark.parametrize("folder", sorted(MASTERS))
def test_the_zip_and_the_student_folder_carry_the_pinned_workbench(
    folder, assigned, wheel, tmp_path
):
    student, _, zip_path = assigned(folder)
    with zipfile.ZipFile(zip_path) as zf:
        names = set(zf.namelist())
        env = yaml.safe_load(zf.read("environment.yml"))
    assert "files/scenario.toml" in names
    assert "python=3.11" in env["dependencies"]
    (pip,) = [d["pip"] for d in env["dependencies"] if isinstance(d, dict)]
    wheel_path = f"{build.CONTAINER_WHEELS}/{wheel.name}"
    assert wheel_path in pip
    # both containers hold the wheel there when setup.sh creates the environment
    for container in ("gradescope", "docker"):
        source = container_source(zip_path, tmp_path / container, container)
        found = source.parent.parent / wheel_path.lstrip("/")
        assert found.read_bytes() == wheel.read_bytes(), container
    for pin in build.pinned_dependencies():
        assert pin in pip, f"{pin} is not pinned in the zip's environment.yml"
    assert any(p.startswith("otter-grader") for p in pip)
    reqs = (student.parent / "student-requirements.txt").read_text(encoding="utf-8")
    assert (student.parent / wheel.name).is_file() and f"./{wheel.name}" in reqs


def test_the_autograder_zip_is_self_contained(assigned, tmp_path):
    """The zip's own requirements, in a fresh venv outside the repo, grade A to full marks.

    This is what ``otter grade`` (Docker) and Gradescope do with the zip: install its
    ``environment.yml`` (here with pip into a venv, from the files that otter's Docker
    image holds at that step, :func:`container_source`) and run ``otter run``. No path of
    this checkout is reachable: the venv has no access to the repository, and
    ``PYTHONPATH`` is unset.
    """
    _, solved, zip_path = assigned("a_dmoc")
    # the files otter's Docker image holds when it creates the environment, the fewest
    source = container_source(zip_path, tmp_path / "image", "docker")
    env_yml = yaml.safe_load((source / "environment.yml").read_text(encoding="utf-8"))
    (pip,) = [d["pip"] for d in env_yml["dependencies"] if isinstance(d, dict)]
    pip = [p.replace("/autograder/source", str(source)) for p in pip]
    venv = tmp_path / "venv"
    # PYTHONDONTWRITEBYTECODE would make every process of the fresh venv (otter run, its
    # kernel) compile each module it imports again: pyc files are written on first import.
    drop = ("PYTHONPATH", "VIRTUAL_ENV", "PYTHONDONTWRITEBYTECODE")
    clean = {k: v for k, v in os.environ.items() if k not in drop}
    clean["MPLBACKEND"] = "Agg"
    py = venv / "bin" / "python"
    # uv (a test dependency) installs the same requirements as pip would, in a fraction
    # of the time, into a venv without pip of its own (ensurepip alone took 12 CPU
    # seconds); pip is the fallback where uv is missing. Neither compiles the installed
    # files: the first imports compile only the modules grading uses (compiling all of
    # them up front took 77 CPU seconds).
    uv = Path(sys.executable).with_name("uv")
    if uv.exists():
        venv_cmd = [sys.executable, "-m", "venv", "--without-pip", str(venv)]
        installer = [str(uv), "pip", "install", "--quiet", "--python", str(py)]
    else:
        venv_cmd = [sys.executable, "-m", "venv", str(venv)]
        installer = [str(py), "-m", "pip", "install", "-q", "--no-compile"]
    subprocess.run(venv_cmd, check=True, env=clean)
    proc = subprocess.run(
        [*installer, "jupyter_server", *pip],
        env=clean,
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=1200,
    )
    assert proc.returncode == 0, (proc.stdout + proc.stderr)[-4000:]
    # where the venv finds the workbench (found, not imported: otter run imports it)
    where = subprocess.run(
        [str(py), "-c", "import importlib.util as u; print(u.find_spec('workbench').origin)"],
        env=clean,
        cwd=tmp_path,
        capture_output=True,
        text=True,
    ).stdout
    assert str(venv) in where and str(ROOT) not in where, where
    (tmp_path / "out").mkdir()
    nb = tmp_path / "submission.ipynb"
    nb.write_bytes(solved.read_bytes())
    proc = subprocess.run(
        [str(py), "-m", "otter", "run", "-a", str(zip_path), "-o", "out", str(nb)],
        env=clean,
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert proc.returncode == 0, (proc.stdout + proc.stderr)[-4000:]
    results = json.loads((tmp_path / "out" / "results.json").read_text(encoding="utf-8"))
    graded = [t for t in results["tests"] if "max_score" in t]  # one entry per question
    assert {t["name"] for t in graded} == {"q1", "q2", "q3", "q4"}, results
    assert sum(t["max_score"] for t in graded) == MASTERS["a_dmoc"][1], results
    assert sum(t["score"] for t in graded) == MASTERS["a_dmoc"][1], results
