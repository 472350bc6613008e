"""The course assignments (issue 7): generation, solutions and placeholders.

For each master notebook under ``assignments/`` this runs the grader's own generation
step, ``otter assign``, which writes the student and autograder versions and grades the
solutions against every public and hidden test (it fails unless they score full marks).
Then it grades the *unmodified student version* (placeholders left in) with the
instructors' local, Docker-free command ``assignments/grade.py`` and asserts that every
question scores 0: each test can fail. For assignment A it also grades the solutions
notebook through the same command, so the instructors' command is checked on a passing
and a failing submission.
"""

from __future__ import annotations

import ast
import csv
import json
import os
import subprocess
import sys
import warnings
from pathlib import Path

import nbformat
import pytest

import workbench as wb

with warnings.catch_warnings():
    # otter-grader 7.0 passes traitlets types where instances are expected, on import
    warnings.simplefilter("ignore", DeprecationWarning)
    import otter  # noqa: F401  (otter-grader, the assignments' grader: in the test extra)

ROOT = Path(__file__).resolve().parents[1]
ASSIGNMENTS = ROOT / "assignments"
GRADE = ASSIGNMENTS / "grade.py"

#: assignment folder -> (master notebook, points possible)
MASTERS = {
    "a_dmoc": ("dmoc.ipynb", 14),
    "b_modal": ("modal.ipynb", 12),
    "c_mpc": ("mpc.ipynb", 12),
}


def _run(cmd: list[str], cwd: Path) -> subprocess.CompletedProcess:
    env = dict(os.environ, MPLBACKEND="Agg")
    return subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=900)


def _assign(folder: str, dist: Path) -> tuple[Path, Path, Path]:
    """Run ``otter assign`` on a master; return (student nb, autograder nb, autograder zip)."""
    master, _ = MASTERS[folder]
    proc = _run(
        [sys.executable, "-m", "otter", "assign", str(ASSIGNMENTS / folder / master), str(dist)],
        cwd=ROOT,
    )
    log = proc.stdout + proc.stderr
    assert proc.returncode == 0, f"otter assign failed on {folder}/{master}:\n{log[-6000:]}"
    zips = sorted((dist / "autograder").glob("*.zip"))
    assert len(zips) == 1, f"expected one autograder zip, got {zips}"
    return dist / "student" / master, dist / "autograder" / master, zips[0]


def _grade(zip_path: Path, submissions: Path, out: Path) -> dict[str, dict[str, str]]:
    """Grade a folder with the instructors' command; rows of the grade table by file name."""
    proc = _run(
        [sys.executable, str(GRADE), str(zip_path), str(submissions), "-o", str(out)], cwd=ROOT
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
def test_solutions_pass_and_placeholders_fail(folder, tmp_path):
    _, possible = MASTERS[folder]
    student, solved, zip_path = _assign(folder, tmp_path / "dist")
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
    assert "error" not in row or not row["error"], f"grading crashed: {row.get('error')}"
    assert float(row["possible"]) == possible
    scores = _questions(row)
    assert scores and all(s == 0 for s in scores.values()), (
        f"{folder}: the unmodified student version scored {scores}; every question must fail"
    )
    if folder == "a_dmoc":
        row = rows["solutions.ipynb"]
        assert float(row["total"]) == float(row["possible"]) == possible, row
