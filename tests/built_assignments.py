"""The assignments' built versions and their grading, each done once per test run.

Building an assignment (``assignments/build.py``: the workbench wheel, the pins,
``otter assign``) and grading its solutions and its unmodified student version with
``assignments/grade.py`` take a minute of CPU per assignment. Several tests need the
results, in one or both pytest-xdist workers, so :func:`built` and :func:`graded` do
the work the first time they are asked and hand out the paths after that:

* in one process, from memory;
* across pytest-xdist workers, from a folder under the run's shared temporary folder,
  behind a per-assignment file lock: the first worker to ask builds (or grades), the
  other waits for it and reads the result. A marker file written last says the step
  finished; a step that failed leaves no marker and is redone (and reports its own
  error) by the next test that asks.

The versions are built with ``otter assign --no-run-tests``: instead of otter's own
run, :func:`graded` grades the solutions through the instructors' command, which also
re-checks them in a fresh interpreter, in one batch with the student version.
"""

from __future__ import annotations

import csv
import os
import shutil
import subprocess
import sys
from contextlib import contextmanager
from pathlib import Path

import pytest

try:
    import fcntl
except ImportError:  # not POSIX: no sharing between workers, each builds its own
    fcntl = None

ROOT = Path(__file__).resolve().parents[1]
ASSIGNMENTS = ROOT / "assignments"
GRADE = ASSIGNMENTS / "grade.py"
sys.path.insert(0, str(ASSIGNMENTS))

import build  # noqa: E402  (assignments/build.py)

_MEMORY: dict[str, object] = {}


def run(cmd: list[str], cwd: Path, env: dict | None = None) -> subprocess.CompletedProcess:
    env = dict(os.environ if env is None else env, MPLBACKEND="Agg")
    return subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=900)


@contextmanager
def shared_step(tmp_path_factory: pytest.TempPathFactory, name: str):
    """Hold the run-wide lock ``name``; yield its folder (shared across workers, if any)."""
    if fcntl is None or not os.environ.get("PYTEST_XDIST_WORKER"):
        folder = tmp_path_factory.getbasetemp() / "built-assignments" / name
        folder.mkdir(parents=True, exist_ok=True)
        yield folder
        return
    shared = tmp_path_factory.getbasetemp().parent / "built-assignments"
    shared.mkdir(exist_ok=True)
    with open(shared / f"{name}.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)  # released when the file closes
        folder = shared / name
        folder.mkdir(exist_ok=True)
        yield folder


def wheel(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The workbench wheel of this checkout, built once per run."""
    if "wheel" not in _MEMORY:
        with shared_step(tmp_path_factory, "wheel") as folder:
            done = folder / "done"
            if not done.exists():
                for old in folder.glob("*.whl"):
                    old.unlink()
                built = build.build_wheel(folder)
                done.write_text(built.name)
            _MEMORY["wheel"] = folder / done.read_text()
    return _MEMORY["wheel"]


def built(folder: str, tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path, Path]:
    """``(student notebook, solutions notebook, autograder zip)`` of one assignment."""
    key = f"built-{folder}"
    if key not in _MEMORY:
        whl = wheel(tmp_path_factory)
        with shared_step(tmp_path_factory, key) as base:
            dist, done = base / "dist", base / "done"
            if not done.exists():
                shutil.rmtree(dist, ignore_errors=True)
                code = (
                    "import build, pathlib; build.build("
                    f"{folder!r}, pathlib.Path({str(dist)!r}), pathlib.Path({str(whl)!r}),"
                    " run_tests=False)"
                )
                proc = run([sys.executable, "-c", code], cwd=ASSIGNMENTS)
                log = proc.stdout + proc.stderr
                assert proc.returncode == 0, f"building {folder} failed:\n{log[-6000:]}"
                done.write_text("")
            master = build.MASTERS[folder]
            zips = sorted((dist / "autograder").glob("*.zip"))
            assert len(zips) == 1, f"expected one autograder zip, got {zips}"
            _MEMORY[key] = (dist / "student" / master, dist / "autograder" / master, zips[0])
    return _MEMORY[key]


def graded(folder: str, tmp_path_factory: pytest.TempPathFactory) -> dict[str, dict[str, str]]:
    """Grade table rows of the student version and the solutions, graded in one batch.

    The files are ``placeholders.ipynb`` (the unmodified student version) and
    ``solutions.ipynb``, graded with ``grade.py --jobs 2`` as an instructor runs it.
    """
    key = f"graded-{folder}"
    if key not in _MEMORY:
        student, solved, zip_path = built(folder, tmp_path_factory)
        with shared_step(tmp_path_factory, key) as base:
            out = base / "grades.csv"
            if not out.exists():
                subs = base / "submissions"
                shutil.rmtree(subs, ignore_errors=True)
                subs.mkdir()
                shutil.copyfile(student, subs / "placeholders.ipynb")
                shutil.copyfile(solved, subs / "solutions.ipynb")
                tmp = base / "grades.tmp.csv"
                tmp.unlink(missing_ok=True)
                cmd = [sys.executable, str(GRADE), str(zip_path), str(subs), "-o", str(tmp)]
                proc = run([*cmd, "--jobs", "2"], cwd=ROOT)
                log = proc.stdout + proc.stderr
                assert proc.returncode == 0, f"grade.py failed:\n{log[-6000:]}"
                tmp.rename(out)  # whole or absent
            with out.open(encoding="utf-8") as fh:
                _MEMORY[key] = {row["file"]: row for row in csv.DictReader(fh)}
    return _MEMORY[key]
