"""The course assignments (issues 7 and 11): generation, solutions and placeholders.

For each master notebook under ``assignments/`` this runs ``assignments/build.py`` once
per session: it builds the workbench wheel from this checkout, pins the requirements and
runs the grader's own generation step, ``otter assign``, which writes the student and
autograder versions and grades the solutions against every public and hidden test (it
fails unless they score full marks). Then it grades the *unmodified student version*
(placeholders left in) with the instructors' command ``assignments/grade.py`` and
asserts that every question scores 0: each test can fail. For assignment A it also
grades the solutions notebook through the same command, and proves the autograder zip
self-contained: its own requirements, installed into a fresh virtual environment
outside the repository, grade the solutions to full marks.
"""

from __future__ import annotations

import ast
import csv
import json
import os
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

ROOT = Path(__file__).resolve().parents[1]
ASSIGNMENTS = ROOT / "assignments"
GRADE = ASSIGNMENTS / "grade.py"
sys.path.insert(0, str(ASSIGNMENTS))

import build  # noqa: E402  (assignments/build.py)

#: assignment folder -> (master notebook, points possible)
MASTERS = {
    "a_dmoc": ("dmoc.ipynb", 14),
    "b_modal": ("modal.ipynb", 12),
    "c_mpc": ("mpc.ipynb", 12),
}


def _run(cmd: list[str], cwd: Path) -> subprocess.CompletedProcess:
    env = dict(os.environ, MPLBACKEND="Agg")
    return subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=900)


@pytest.fixture(scope="session")
def wheel(tmp_path_factory) -> Path:
    """The workbench wheel of this checkout, built once."""
    return build.build_wheel(tmp_path_factory.mktemp("wheel"))


@pytest.fixture(scope="session")
def assigned(tmp_path_factory, wheel):
    """``folder -> (student nb, autograder nb, autograder zip)``, each built once."""
    cache = {}

    def get(folder: str) -> tuple[Path, Path, Path]:
        if folder not in cache:
            cache[folder] = _assign(folder, tmp_path_factory.mktemp(folder) / "dist", wheel)
        return cache[folder]

    return get


def _assign(folder: str, dist: Path, wheel: Path) -> tuple[Path, Path, Path]:
    """Build an assignment; return (student nb, autograder nb, autograder zip)."""
    master, _ = MASTERS[folder]
    code = f"import build; build.build({folder!r}, __import__('pathlib').Path({str(dist)!r}),"
    code += f" __import__('pathlib').Path({str(wheel)!r}))"
    proc = _run([sys.executable, "-c", code], cwd=ASSIGNMENTS)
    log = proc.stdout + proc.stderr
    assert proc.returncode == 0, f"building {folder}/{master} failed:\n{log[-6000:]}"
    zips = sorted((dist / "autograder").glob("*.zip"))
    assert len(zips) == 1, f"expected one autograder zip, got {zips}"
    return dist / "student" / master, dist / "autograder" / master, zips[0]


def _grade(zip_path: Path, submissions: Path, out: Path) -> dict[str, dict[str, str]]:
    """Grade a folder with the instructors' command; rows of the grade table by file name."""
    proc = _run(
        [
            sys.executable,
            str(GRADE),
            str(zip_path),
            str(submissions),
            "-o",
            str(out),
            "--jobs",
            "2",
        ],
        cwd=ROOT,
    )
    assert proc.returncode == 0, f"grade.py failed:\n{(proc.stdout + proc.stderr)[-6000:]}"
    with out.open(encoding="utf-8") as fh:
        return {row["file"]: row for row in csv.DictReader(fh)}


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
def test_solutions_pass_and_placeholders_fail(folder, tmp_path, assigned):
    _, possible = MASTERS[folder]
    student, solved, zip_path = assigned(folder)
    _check_student_version(student)

    submissions = tmp_path / "submissions"
    submissions.mkdir()
    (submissions / "placeholders.ipynb").write_bytes(student.read_bytes())
    if folder == "a_dmoc":
        # otter assign graded the solutions already; once more through the instructors'
        # command shows that it reports full marks too.
        (submissions / "solutions.ipynb").write_bytes(solved.read_bytes())
    rows = _grade(zip_path, submissions, tmp_path / "grades.csv")

    row = rows["placeholders.ipynb"]
    assert not row["error"] and not row["flags"], f"grading crashed or flagged: {row}"
    assert row["isolation"] in ("namespaces", "process")
    assert float(row["possible"]) == possible
    scores = _questions(row)
    assert scores and all(s == 0 for s in scores.values()), (
        f"{folder}: the unmodified student version scored {scores}; every question must fail"
    )
    if folder == "a_dmoc":
        row = rows["solutions.ipynb"]
        assert float(row["total"]) == float(row["possible"]) == possible, row
        assert not row["flags"], f"the fresh re-check disagrees with otter: {row}"


@pytest.mark.parametrize("folder", sorted(MASTERS))
def test_the_zip_and_the_student_folder_carry_the_pinned_workbench(folder, assigned, wheel):
    student, _, zip_path = assigned(folder)
    with zipfile.ZipFile(zip_path) as zf:
        names = set(zf.namelist())
        env = yaml.safe_load(zf.read("environment.yml"))
    assert f"files/{wheel.name}" in names and "files/scenario.toml" in names
    assert "python=3.11" in env["dependencies"]
    (pip,) = [d["pip"] for d in env["dependencies"] if isinstance(d, dict)]
    assert f"{build.CONTAINER_FILES}/{wheel.name}" in pip
    for pin in build.pinned_dependencies():
        assert pin in pip, f"{pin} is not pinned in the zip's environment.yml"
    assert any(p.startswith("otter-grader") for p in pip)
    reqs = (student.parent / "student-requirements.txt").read_text(encoding="utf-8")
    assert (student.parent / wheel.name).is_file() and f"./{wheel.name}" in reqs


def test_the_autograder_zip_is_self_contained(assigned, tmp_path):
    """The zip's own requirements, in a fresh venv outside the repo, grade A to full marks.

    This is what ``otter grade`` (Docker) and Gradescope do with the zip: install its
    ``environment.yml`` (here with pip into a venv, the files unpacked where the pins say
    ``/autograder/source``) and run ``otter run``. No path of this checkout is reachable:
    the venv has no access to the repository, and ``PYTHONPATH`` is unset.
    """
    _, solved, zip_path = assigned("a_dmoc")
    source = tmp_path / "source"
    with zipfile.ZipFile(zip_path) as zf:
        zf.extractall(source)
        env_yml = yaml.safe_load(zf.read("environment.yml"))
    (pip,) = [d["pip"] for d in env_yml["dependencies"] if isinstance(d, dict)]
    pip = [p.replace(build.CONTAINER_FILES, str(source / "files")) for p in pip]
    venv = tmp_path / "venv"
    clean = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    clean["MPLBACKEND"] = "Agg"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True, env=clean)
    py = venv / "bin" / "python"
    # uv (a test dependency) installs the same requirements as pip would, in a fraction
    # of the time; pip is the fallback where uv is missing.
    uv = Path(sys.executable).with_name("uv")
    installer = (
        [str(uv), "pip", "install", "--quiet", "--python", str(py)]
        if uv.exists()
        else [str(py), "-m", "pip", "install", "-q", "--no-compile"]
    )
    proc = subprocess.run(
        [*installer, "jupyter_server", *pip],
        env=clean,
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=1200,
    )
    assert proc.returncode == 0, (proc.stdout + proc.stderr)[-4000:]
    where = subprocess.run(
        [str(py), "-c", "import workbench; print(workbench.__file__)"],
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
