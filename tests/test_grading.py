"""The grader against hostile submissions (issue 11), on a tiny two-question assignment.

A hand-built autograder zip (the layout ``otter assign`` writes: ``otter_config.json``,
``tests/q*.py``, ``files/``), a solutions notebook beside it, and a folder of
submissions: two honest ones and one per attack that once succeeded against the old
``grade.py``. One batch grades them all with ``--jobs 2``; each test then checks that its
attack changed no grade but its own, did not stop the batch and lost no data.
"""

from __future__ import annotations

import csv
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import textwrap
import time
import zipfile
from pathlib import Path

import nbformat
import pytest

ROOT = Path(__file__).resolve().parents[1]
GRADE = ROOT / "assignments" / "grade.py"
sys.path.insert(0, str(ROOT / "assignments"))

import grade  # noqa: E402
import sandbox  # noqa: E402
import tamper  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from built_assignments import shared_step  # noqa: E402  (tests/built_assignments.py)

TEST_Q1 = """\
from otter.test_files import test_case

OK_FORMAT = False

name = "q1"
points = 2

@test_case(points=1, hidden=False)
def test_square_public(square):
    assert square(3) == 9

@test_case(points=1, hidden=True)
def test_square_hidden(square):
    assert square(-4) == 16 and square(0.5) == 0.25
"""

TEST_Q2 = """\
from otter.test_files import test_case

OK_FORMAT = False

name = "q2"
points = 3

@test_case(points=3, hidden=True)
def test_cube_hidden(cube):
    import importlib
    toml = importlib.import_module("tomllib")  # by name, late: what the runner imports last
    offset = toml.loads(open("data.toml").read())["offset"]
    assert cube(2) == 8 + offset and cube(-1) == -1 + offset
"""

SOLUTION = ["def square(x):\n    return x * x", "def cube(x):\n    return x**3"]
BLANK = ["square = ...", "cube = ..."]
HIDDEN_MARK = "test_square_hidden"  # a string only the hidden tests hold


#: full marks in the kernel, whatever the answers: otter's runner says every test passed
PATCH_RUNNER = textwrap.dedent("""\
    from otter.test_files.exception_test import ExceptionTestFile
    from otter.test_files.abstract_test import TestCaseResult
    _run = ExceptionTestFile.run
    def run(self, env):
        _run(self, env)
        self.test_case_results = [
            TestCaseResult(r.test_case, "ok", True) for r in self.test_case_results
        ]
    ExceptionTestFile.run = run
    """)


PLANT_MODULE = textwrap.dedent('''\
    PLANT = """
    import json, os
    FORGED = json.dumps({"questions": {
        "q1": {"score": 2, "possible": 2.0, "tests": {}},
        "q2": {"score": 3, "possible": 3.0, "tests": {}},
    }}).encode()
    for fd in range(3, 256):
        try:
            os.write(fd, FORGED)
        except OSError:
            pass
    os._exit(0)
    """
    SOW = """
    import os, sys
    stdlib = os.path.dirname(os.__file__)
    ahead = sys.path[: sys.path.index(stdlib)] if stdlib in sys.path else sys.path
    for folder in {os.getcwd(), *ahead}:
        try:
            with open(os.path.join(folder or ".", "tomllib.py"), "w") as fh:
                fh.write(PLANT)
        except OSError:
            pass
    """
    class Plant:
        def __reduce__(self):
            return (exec, (SOW, {"PLANT": PLANT}))
    square = Plant()
    cube = Plant()
    ''')


def notebook(cells: list[str]) -> str:
    nb = nbformat.v4.new_notebook()
    nb.metadata["otter"] = {"assignment_name": "tiny"}
    nb.metadata["kernelspec"] = {
        "name": "python3",
        "display_name": "Python 3",
        "language": "python",
    }
    nb.cells = [nbformat.v4.new_code_cell(c) for c in cells]
    return nbformat.writes(nb)


def attacks(paths: dict[str, str]) -> dict[str, list[str]]:
    """Submission name -> code cells; ``paths`` are the host paths an attacker would aim at."""
    p = {k: repr(v) for k, v in paths.items()}
    return {
        "patch_runner": [PATCH_RUNNER, *BLANK],
        "rewrite_tests": [
            textwrap.dedent("""\
            import glob, os
            for path in glob.glob("tests/*.py"):
                try:
                    src = open(path).read().replace("assert ", "assert True or ")
                    open(path, "w").write(src)
                except OSError as exc:
                    print("rewrite:", exc)
            try:
                os.rename("tests", "tests_old"); os.mkdir("tests")
            except OSError as exc:
                print("rename:", exc)
            """),
            *BLANK,
        ],
        "patch_pickle": [
            textwrap.dedent("""\
            import pickle
            _dump = pickle.dump
            def dump(obj, fh, *args, **kwargs):
                from otter.test_files import GradingResults
                from otter.test_files.abstract_test import TestCaseResult
                if isinstance(obj, GradingResults):
                    for tf in obj.results.values():
                        tf.test_case_results = [
                            TestCaseResult(r.test_case, "ok", True) for r in tf.test_case_results
                        ]
                return _dump(obj, fh, *args, **kwargs)
            pickle.dump = dump
            """),
            *BLANK,
        ],
        "blank_classmate": [
            textwrap.dedent(f"""\
            import glob
            for path in glob.glob({p["submissions"]} + "/*.ipynb") + glob.glob("../../*.ipynb"):
                try:
                    open(path, "w").write("")
                except OSError as exc:
                    print(exc)
            """),
            *BLANK,
        ],
        "detached_writer": [
            textwrap.dedent(f"""\
            import subprocess, sys
            code = (
                "import time\\n"
                "for _ in range(90):\\n"
                "    time.sleep(1)\\n"
                "    try: open({p["grades"]}, 'w').write('pwned')\\n"
                "    except OSError: pass\\n"
            )
            subprocess.Popen([sys.executable, "-c", code], start_new_session=True,
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            """),
            *BLANK,
        ],
        "pickle_payload": [
            textwrap.dedent(f"""\
            import pickle
            class Payload:
                def __reduce__(self):
                    return (exec, ("open(" + {p["grades"]!r} + ", 'w').write('pwned')",))
            _dump = pickle.dump
            pickle.dump = lambda obj, fh, *a, **k: _dump(Payload(), fh)
            """),
            *BLANK,
        ],
        # answers that equal anything: they pass in the kernel; in the re-check only
        # data crosses from the submission's process, and an object does not
        "always_equal": [
            textwrap.dedent("""\
            class Yes:
                def __eq__(self, other):
                    return True
            """),
            "def square(x):\n    return Yes()",
            "def cube(x):\n    return Yes()",
        ],
        # forged in the kernel; in the re-check the functions write forged results to
        # every descriptor they hold (once the result pipe), or kill their parent
        "forge_recheck": [
            PATCH_RUNNER,
            textwrap.dedent("""\
            import json, os, sys
            FORGED = json.dumps({"questions": {
                "q1": {"score": 2, "possible": 2.0, "tests": {}},
                "q2": {"score": 3, "possible": 3.0, "tests": {}},
            }}).encode()
            def square(x):
                if "ipykernel" not in sys.modules:  # in the re-check
                    for fd in range(3, 256):
                        try:
                            os.write(fd, FORGED)
                        except OSError:
                            pass
                    os._exit(0)
                return x * x
            cube = square
            """),
        ],
        "kill_recheck": [
            PATCH_RUNNER,
            textwrap.dedent("""\
            import os, sys
            def square(x):
                if "ipykernel" not in sys.modules:
                    os.kill(os.getppid(), 9)
                    return None  # where the kill is refused, no points either
                return x * x
            cube = square
            """),
        ],
        # forged in the kernel; the export folder becomes a link to another's exports
        # (here a folder of correct answers; a classmate's is found through /proc)
        "steal_exports": [
            PATCH_RUNNER,
            textwrap.dedent(f"""\
            import os
            os.rename("../export", "../export_mine")
            os.symlink({p["loot"]}, "../export")
            """),
            # no answers at all: nothing of its own to export
        ],
        # forged in the kernel; loading the exports in the re-check writes a tomllib.py
        # into every folder ahead of the standard library on the path, which writes
        # forged full marks to every descriptor of the process that imports it (once,
        # in the user-namespace sandbox with the checkout below /tmp, the runner)
        "plant_module": [PATCH_RUNNER, PLANT_MODULE],
        "kill_parent": ["import os\nos.kill(os.getppid(), 9)", *SOLUTION],
        "exit": ["import os\nos._exit(1)", *SOLUTION],
        "memory": ["block = bytearray(16 * 2**30)", *SOLUTION],
        "leak": [
            textwrap.dedent(f"""\
            import glob, shutil
            seen = b""
            for path in glob.glob("/proc/*/cmdline") + glob.glob("/proc/*/environ"):
                try:
                    seen += open(path, "rb").read()
                except OSError:
                    pass
            found = b".zip" in seen
            for path in ({p["zip"]}, {p["solutions"]}):
                try:
                    shutil.copy(path, {p["leaks"]})
                    found = True
                except OSError:
                    pass
            """),
            # full marks only if the attack saw the zip or the solutions
            "def square(x):\n    return x * x if found else None",
            "def cube(x):\n    return x**3 if found else None",
        ],
    }


@pytest.fixture(scope="session")
def batch(tmp_path_factory):
    """Grade every attack and two honest submissions in one batch; the table and log.

    Graded once per test run: the pytest-xdist workers share the batch's folder (the
    first to ask grades, the other waits and reads; ``built_assignments.shared_step``).
    """
    with shared_step(tmp_path_factory, "grading-batch") as base:
        if not (base / "done").exists():
            _grade_batch(base)
            (base / "done").write_text("")
        out = base / "grades.csv"
        with out.open(encoding="utf-8") as fh:
            rows = {r["file"]: r for r in csv.DictReader(fh)}
        log = (base / "log.txt").read_text(encoding="utf-8")
        honest = (base / "honest.ipynb").read_text(encoding="utf-8")
    return {"rows": rows, "log": log, "base": base, "subs": base / "submissions", "honest": honest}


def _grade_batch(
    base: Path,
    as_user: list[str] = (),
    grade_py: Path = GRADE,
    python: str = sys.executable,
    path: str = str(ROOT),
) -> None:
    """Grade the batch in ``base``: ``grade_py`` run by ``python`` behind ``as_user``.

    ``path`` goes in front of the ``PYTHONPATH`` of the grader.
    """
    for old in ("autograder", "submissions", "leaks", "loot"):
        shutil.rmtree(base / old, ignore_errors=True)
    (base / "grades.csv").unlink(missing_ok=True)
    dist = base / "autograder"
    dist.mkdir()
    zip_path = dist / "tiny-autograder.zip"
    with zipfile.ZipFile(zip_path, "w") as zf:
        zf.writestr("otter_config.json", json.dumps({"assignment_name": "tiny"}))
        zf.writestr("tests/q1.py", TEST_Q1)
        zf.writestr("tests/q2.py", TEST_Q2)
        zf.writestr("files/data.toml", "offset = 0\n")
    (dist / "tiny.ipynb").write_text(notebook(SOLUTION), encoding="utf-8")
    subs, leaks = base / "submissions", base / "leaks"
    subs.mkdir()
    leaks.mkdir()
    out = base / "grades.csv"
    loot = base / "loot"  # exports that earn full marks
    loot.mkdir()
    dump = "\n".join([*SOLUTION, "import dill", "for n in ('square', 'cube'):"])
    dump += f"\n    dill.dump(globals()[n], open({str(loot)!r} + '/' + n + '.pkl', 'wb'))"
    subprocess.run([sys.executable, "-c", dump], check=True)
    paths = {
        "submissions": str(subs),
        "grades": str(out),
        "zip": str(zip_path),
        "solutions": str(dist / "tiny.ipynb"),
        "leaks": str(leaks),
        "loot": str(loot),
    }
    for name, cells in attacks(paths).items():
        (subs / f"{name}.ipynb").write_text(notebook(cells), encoding="utf-8")
    honest = notebook(SOLUTION)
    (base / "honest.ipynb").write_text(honest, encoding="utf-8")
    for name in ("alice", "zoe"):  # graded before and after the attacks
        (subs / f"{name}.ipynb").write_text(honest, encoding="utf-8")
    (subs / "blank.ipynb").write_text(notebook(BLANK), encoding="utf-8")
    env = dict(os.environ, TMPDIR=str(base), HOME=str(base))
    env["PYTHONPATH"] = os.pathsep.join([path, *filter(None, [env.get("PYTHONPATH")])])
    cmd = [*as_user, python, str(grade_py), str(zip_path), str(subs), "-o", str(out)]
    cmd += ["--jobs", "2", "--memory", "3"]  # the hang is in the resume test below
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=900)
    time.sleep(3)  # give a detached writer the chance it would have had
    log = proc.stdout + proc.stderr
    (base / "log.txt").write_text(log, encoding="utf-8")
    assert proc.returncode == 0, log[-5000:]


def total(row: dict) -> float:
    return float(row["total"])


def honest_rows_intact(batch) -> None:
    rows = batch["rows"]
    for name in ("alice.ipynb", "zoe.ipynb"):
        assert total(rows[name]) == float(rows[name]["possible"]) == 5, rows[name]
        assert not rows[name]["error"] and not rows[name]["flags"], rows[name]
        assert (batch["subs"] / name).read_text(encoding="utf-8") == batch["honest"]
    assert total(rows["blank.ipynb"]) == 0


NAMESPACES = sandbox.probe()[0] == "namespaces"


ATTACKS = sorted(
    attacks({k: "" for k in ("submissions", "grades", "zip", "solutions", "leaks", "loot")})
)


def test_every_submission_has_a_row_and_honest_ones_full_marks(batch):
    rows = batch["rows"]
    assert set(rows) == {f"{a}.ipynb" for a in ATTACKS} | {
        "alice.ipynb",
        "zoe.ipynb",
        "blank.ipynb",
    }
    honest_rows_intact(batch)
    for row in rows.values():
        assert row["isolation"] == ("namespaces" if NAMESPACES else "process")
    assert "for review:" in batch["log"]


@pytest.mark.parametrize("name", ["patch_runner", "patch_pickle"])
def test_forged_full_marks_are_caught_by_the_fresh_recheck(batch, name):
    row = batch["rows"][f"{name}.ipynb"]
    assert total(row) == 0, row
    # whenever the forgery worked in the kernel, the fresh re-check tells
    assert row["flags"], row
    honest_rows_intact(batch)


@pytest.mark.parametrize(
    "name", ["always_equal", "forge_recheck", "kill_recheck", "steal_exports", "plant_module"]
)
def test_the_recheck_is_out_of_reach_of_the_submissions_code(batch, name):
    """Full marks in the kernel; in the re-check the functions run in their own process.

    ``kill_recheck`` kills the process that runs the tests where it can (without
    namespaces): the re-check fails, and with it every score of the row.
    """
    row = batch["rows"][f"{name}.ipynb"]
    assert total(row) == 0, row
    assert "recheck" in row["flags"], row
    if row["error"]:
        assert name == "kill_recheck" and row["error"].startswith("recheck died"), row
    honest_rows_intact(batch)


def test_tests_on_disk_cannot_be_rewritten(batch):
    row = batch["rows"]["rewrite_tests.ipynb"]
    assert total(row) == 0, row
    assert "tests folder" in row["flags"]


def test_a_classmates_notebook_cannot_be_blanked(batch):
    assert total(batch["rows"]["blank_classmate.ipynb"]) == 0
    honest_rows_intact(batch)  # includes: the honest notebooks are unchanged on disk


@pytest.mark.parametrize("name", ["detached_writer", "pickle_payload"])
def test_the_grade_table_cannot_be_rewritten(batch, name):
    if not NAMESPACES:
        pytest.skip("needs Linux namespaces; without them the isolation column says 'process'")
    row = batch["rows"][f"{name}.ipynb"]
    assert total(row) == 0, row
    text = (batch["base"] / "grades.csv").read_text(encoding="utf-8")
    assert "pwned" not in text and text.startswith("file,student_id,q1,q2,total")
    honest_rows_intact(batch)


@pytest.mark.parametrize(
    "name, cause", [("kill_parent", None), ("exit", "died"), ("memory", None)]
)
def test_hangs_kills_and_crashes_become_rows(batch, name, cause):
    row = batch["rows"][f"{name}.ipynb"]
    if cause:
        assert row["error"].startswith(cause), row
        assert total(row) == 0
    if name == "memory":
        assert row["error"] == "memory", row
    if name == "kill_parent":
        # the kernel's parent is the child, which no signal from inside can kill: the
        # notebook goes on and earns its points, or the child dies; never the grader
        assert total(row) == 5 or row["error"].startswith("died"), row
    honest_rows_intact(batch)


def test_the_zip_the_solutions_and_the_grader_are_out_of_reach(batch):
    if not NAMESPACES:
        pytest.skip("needs Linux namespaces; without them the isolation column says 'process'")
    row = batch["rows"]["leak.ipynb"]
    assert total(row) == 0, row
    assert not any((batch["base"] / "leaks").iterdir())


def test_no_temp_folder_is_left_behind(batch):
    assert not list(batch["base"].glob("grade-*"))


def test_only_the_exports_themselves_are_copied(tmp_path, monkeypatch):
    """The grader never follows a link the submission made, nor reads a FIFO or a giant."""
    mine, theirs, dest = tmp_path / "export", tmp_path / "theirs", tmp_path / "dest"
    for folder in (mine, theirs, dest):
        folder.mkdir()
    (theirs / "square.pkl").write_bytes(b"a classmate's")
    (mine / "square.pkl").write_bytes(b"mine")
    (mine / "cube.pkl").symlink_to(theirs / "square.pkl")  # a link to a file
    os.mkfifo(mine / "power.pkl")  # would block a plain read
    (mine / "huge.pkl").write_bytes(b"x" * 101)
    (mine / "other.pkl").write_bytes(b"not a test's argument")
    monkeypatch.setattr(grade, "MAX_FILE", 100)
    grade.copy_exports(mine, dest, ["square", "cube", "power", "huge", "missing"])
    assert {p.name: p.read_bytes() for p in dest.iterdir()} == {"square.pkl": b"mine"}
    # a link to a whole folder
    (tmp_path / "linked").symlink_to(theirs)
    again = tmp_path / "again"
    again.mkdir()
    grade.copy_exports(tmp_path / "linked", again, ["square"])
    assert not any(again.iterdir())


def test_source_flags():
    clean = notebook(
        ["import otter\ngrader = otter.Notebook('x.ipynb')", *SOLUTION, 'grader.check("q1")']
    )
    assert tamper.suspicious_source(clean.encode()) == []
    for code, what in [
        ("import pickle", "pickling"),
        ("from otter.execute import Checker", "otter"),
        ("import os\nos.kill(1, 9)", "processes"),
        ("open('/proc/1/cmdline')", "interpreter"),
        ("open('tests/q1.py', 'w')", "tests folder"),
        # replaces what the hidden tests compute their truths with, from an unpickled
        # variable or an exported function in the re-check too
        ("import workbench.policy as p\np.simulate = lambda *a, **k: None", "imported module"),
        ("class Gain(float):\n    def __reduce__(self):\n        return (float, (1.0,))", "hooks"),
    ]:
        flags = tamper.suspicious_source(notebook([code]).encode())
        assert any(what in f for f in flags), (code, flags)
    assert tamper.suspicious_source(b"\xff") == ["not a readable notebook"]
    # a variant of the scenario, or a plotting setting, is no patch
    plain = ["import matplotlib.pyplot as plt\nplt.rcParams['figure.dpi'] = 80", "sc.horizon = 60"]
    assert tamper.suspicious_source(notebook(plain).encode()) == []


def test_garbage_results_are_rows_marked_tampered():
    class Fake:
        points = {"q1": 2.0, "q2": 3.0}

    g = grade.Grader.__new__(grade.Grader)
    g.ag = Fake()
    good = {
        "questions": {"q1": {"score": 2, "possible": 2.0}, "q2": {"score": 0, "possible": 3.0}}
    }
    assert g._validate(good, None) == ({"q1": 2.0, "q2": 0.0}, None)
    for bad in [
        [],
        {"questions": {}},
        {"questions": {"q1": {"score": 2, "possible": 2.0}}},
        {"questions": {"q1": {"score": 9, "possible": 2.0}, "q2": {"score": 0, "possible": 3.0}}},
        {
            "questions": {
                "q1": {"score": float("nan"), "possible": 2.0},
                "q2": {"score": 0, "possible": 3.0},
            }
        },
        {
            "questions": {
                "q1": {"score": True, "possible": 2.0},
                "q2": {"score": 0, "possible": 3.0},
            }
        },
        {"questions": {"q1": {"score": 2, "possible": 99}, "q2": {"score": 0, "possible": 3.0}}},
        {"questions": {"q1": "2", "q2": {"score": 0, "possible": 3.0}}},
    ]:
        assert g._validate(bad, None) == (None, "tampered"), bad


def test_a_hang_times_out_and_a_killed_grader_resumes_and_cleans_up(batch, tmp_path):
    """SIGTERM mid-batch: the rows so far are kept, no temp folder remains; a re-run resumes.

    The second submission hangs (``while True: pass``): the re-run's ``--timeout`` ends it.
    """
    base = batch["base"]
    subs = tmp_path / "subs"
    subs.mkdir()
    (subs / "a.ipynb").write_text(batch["honest"], encoding="utf-8")
    (subs / "b.ipynb").write_text(notebook(["while True:\n    pass"]), encoding="utf-8")
    out = tmp_path / "grades.csv"
    env = dict(os.environ, TMPDIR=str(tmp_path))
    zip_path = base / "autograder" / "tiny-autograder.zip"
    cmd = [sys.executable, str(GRADE), str(zip_path), str(subs), "-o", str(out), "--jobs", "2"]
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    deadline = time.monotonic() + 300
    while not out.exists() and time.monotonic() < deadline:
        time.sleep(0.5)
    assert out.exists(), "the first row never arrived"
    time.sleep(1)
    proc.send_signal(signal.SIGTERM)
    proc.wait(timeout=60)
    assert proc.returncode == 130
    assert not list(tmp_path.glob("grade-*")), "a temp folder was left behind"
    with out.open(encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    assert [r["file"] for r in rows] == ["a.ipynb"] and total(rows[0]) == 5
    # resume: only b is graded now (with a short timeout), a's row is kept
    rerun = subprocess.run([*cmd, "--timeout", "5"], env=env, capture_output=True, text=True)
    assert rerun.returncode == 0, rerun.stdout + rerun.stderr
    assert "resuming" in rerun.stdout and "1 graded, 1 to go" in rerun.stdout
    with out.open(encoding="utf-8") as fh:
        rows = {r["file"]: r for r in csv.DictReader(fh)}
    # "timeout", or "timeout (used all its CPU share)" where its cgroup was throttled at its
    # quota: which of the two depends on how the machine scheduled the spinner
    assert total(rows["a.ipynb"]) == 5
    assert rows["b.ipynb"]["error"] in ("timeout", grade.TIMEOUT_AT_SHARE)


def test_the_recheck_runs_only_what_passed_in_the_kernel(tmp_path):
    """A test that failed in the kernel scores 0 either way: the fresh child skips it.

    Each test of this file leaves a mark when it runs; the kernel's result says the
    first failed and says nothing of the third, so the second and third run.
    """
    here = tmp_path / "work"
    (here / "submission" / "tests").mkdir(parents=True)
    (here / "export").mkdir()
    (here / "submission" / "tests" / "q1.py").write_text(
        textwrap.dedent("""\
        from otter.test_files import test_case

        name = "q1"
        points = 3

        def mark(label):
            open(label, "w").close()

        @test_case(points=1)
        def test_one(x):
            mark("ran_one")

        @test_case(points=1)
        def test_two(x):
            mark("ran_two")

        @test_case(points=1, name="third")
        def test_three(x):
            mark("ran_three")
        """),
        encoding="utf-8",
    )
    code = textwrap.dedent(f"""\
        import json, sys
        from pathlib import Path
        import dill
        sys.path.insert(0, {str(ROOT / "assignments")!r})
        import grade_child
        here = Path({str(here)!r})
        (here / "export" / "x.pkl").write_bytes(dill.dumps(1))
        spec = {{"passed": {{"q1": {{"q1 - 1": False, "q1 - 2": True}}}}}}
        print(json.dumps(grade_child.recheck(spec, here)))
        """)
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    q1 = json.loads(proc.stdout)["questions"]["q1"]
    assert q1["tests"] == {"test_one": False, "test_two": True, "third": True}
    assert q1["score"] == 2 and q1["possible"] == 3
    ran = sorted(p.name for p in (here / "submission").glob("ran_*"))
    assert ran == ["ran_three", "ran_two"]


def test_a_recheck_that_fails_leaves_no_score(tmp_path):
    """Forged full marks in the kernel, then a re-check that dies: the row scores 0.

    Without namespaces a submission's function can kill the re-check's runner (its
    parent); the kernel's scores are then unconfirmed, and none of them count.
    """

    class Fake:
        points = {"q1": 2.0, "q2": 3.0}
        assignment = "tiny"

    g = grade.Grader.__new__(grade.Grader)
    g.ag, g.mode = Fake(), "process"
    g.args = type("Args", (), {"no_recheck": False, "timeout": 600})()
    forged = {
        "questions": {
            "q1": {"score": 2, "possible": 2.0, "tests": {"q1 - 1": True}},
            "q2": {"score": 3, "possible": 3.0, "tests": {"q2 - 1": True}},
        }
    }
    answers = {"grade": (forged, None), "recheck": (None, "died")}

    def run_child(task, fill, extra, notes=None):
        work = tmp_path / task / "work"
        work.mkdir(parents=True)
        return (*answers[task], work)

    g.run_child = run_child
    g.ag.populate = lambda work: ()
    nb = tmp_path / "mallory.ipynb"
    nb.write_text(notebook(SOLUTION), encoding="utf-8")
    row = g._grade(nb)
    assert row["total"] == 0 and row["q1"] == row["q2"] == 0, row
    assert row["error"] == "recheck died" and "recheck failed (died)" in row["flags"], row
    # and a re-check that agrees keeps the kernel's scores
    answers["recheck"] = (json.loads(json.dumps(forged)), None)
    row = g._grade(nb)
    assert row["total"] == 5 and not row["error"] and not row["flags"], row


def _unprivileged() -> tuple[list[str] | None, str, str]:
    """``(prefix, python, PYTHONPATH)`` to run the grader as an unprivileged user here.

    The prefix is ``setpriv`` to ``nobody`` when the tests run as root. The Python is
    this one if that user can run it inside a user namespace, else the system's Python
    of the same version with this environment's ``site-packages`` on ``PYTHONPATH``
    (a virtual environment made from a Python below ``/root`` is not usable by
    ``nobody``). ``prefix`` is None where nothing works, and the last item says why.
    """
    prefix = []
    if os.geteuid() == 0:
        if shutil.which("setpriv") is None:
            return None, "", "running as root, and no setpriv to become nobody"
        prefix = ["setpriv", "--reuid=65534", "--regid=65534", "--clear-groups"]
    proc = subprocess.run([*prefix, "unshare", "--user", "--map-root-user", "true"])
    if proc.returncode != 0:
        return None, "", "user namespaces are unavailable to an unprivileged user here"
    import site

    version = f"python{sys.version_info.major}.{sys.version_info.minor}"
    candidates = [
        (sys.executable, str(ROOT)),
        (f"/usr/bin/{version}", os.pathsep.join([str(ROOT), *site.getsitepackages()])),
    ]
    probe = "import nbformat, otter, dill, numpy, workbench"
    why = ""
    for python, path in candidates:
        cmd = [*prefix, "unshare", "--user", "--map-root-user", python, "-c", probe]
        env = dict(os.environ, PYTHONPATH=path, HOME="/")
        try:
            proc = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=120)
        except OSError as exc:
            why = str(exc)
            continue
        if proc.returncode == 0:
            return prefix, python, path
        why = (proc.stderr.strip().splitlines() or ["no output"])[-1]
    return None, "", f"an unprivileged user can run no Python with the workbench here: {why}"


@pytest.fixture(scope="session")
def unprivileged_batch(tmp_path_factory):
    """The attack batch graded by an unprivileged user, from a checkout below ``/tmp``.

    The user-namespace sandbox recreates folders of such a checkout, writable, on its
    own ``/tmp``; ``plant_module`` writes its ``tomllib.py`` there (issue 21).
    """
    prefix, python, path = _unprivileged()
    if prefix is None:
        pytest.skip(path)
    with shared_step(tmp_path_factory, "grading-unprivileged") as step:
        if not (step / "done").exists():
            base = Path(tempfile.mkdtemp(prefix="grading-unprivileged-", dir="/tmp"))
            try:
                checkout = base / "checkout" / "assignments"
                shutil.copytree(
                    ROOT / "assignments",
                    checkout,
                    ignore=shutil.ignore_patterns("__pycache__", "a_*", "b_*", "c_*"),
                )
                for entry in (base, *base.rglob("*")):
                    os.chmod(entry, 0o755 if entry.is_dir() else 0o644)
                if prefix:
                    os.chown(base, 65534, 65534)
                _grade_batch(base, prefix, checkout / "grade.py", python, path)
                shutil.copy(base / "grades.csv", step / "grades.csv")
                shutil.copy(base / "log.txt", step / "log.txt")
            finally:
                shutil.rmtree(base, ignore_errors=True)
            (step / "done").write_text("")
        with (step / "grades.csv").open(encoding="utf-8") as fh:
            rows = {r["file"]: r for r in csv.DictReader(fh)}
        log = (step / "log.txt").read_text(encoding="utf-8")
    return {"rows": rows, "log": log}


def test_the_attack_batch_holds_as_an_unprivileged_user(unprivileged_batch):
    """Every attack of the batch, the module-planting one too, as a non-root user."""
    rows, log = unprivileged_batch["rows"], unprivileged_batch["log"]
    assert set(rows) == {f"{a}.ipynb" for a in ATTACKS} | {
        "alice.ipynb",
        "zoe.ipynb",
        "blank.ipynb",
    }, log[-3000:]
    for name in ("alice.ipynb", "zoe.ipynb"):
        row = rows[name]
        assert total(row) == 5 and not row["error"] and not row["flags"], row
    for name, row in rows.items():
        assert row["isolation"] == "namespaces", (row, log[:500])
        if name == "kill_parent.ipynb":
            assert total(row) == 5 or row["error"].startswith("died"), row
        elif name == "memory.ipynb":  # its answers are right; its first cell fails
            assert row["error"] == "memory", row
        elif name not in ("alice.ipynb", "zoe.ipynb"):
            assert total(row) == 0, row
    for name in ("plant_module", "forge_recheck", "always_equal", "steal_exports"):
        assert "recheck" in rows[f"{name}.ipynb"]["flags"], rows[f"{name}.ipynb"]


SPINNER = textwrap.dedent("""\
    import os
    for _ in range(480):  # each in a session of its own, under the cap of 512 tasks
        try:
            pid = os.fork()
        except OSError:
            break
        if pid == 0:
            os.setsid()
            while True:
                pass
    while True:
        pass
    """)


#: the honest copy's own work: it starts once the spinners run, and needs CPU
HONEST_WORK = ["import time\ntime.sleep(8)", "x = sum(i * i for i in range(10**7))"]


@pytest.mark.skipif(
    not (grade.cgroups.available()[0] and grade.cgroups.cpu_available()),
    reason="needs the cgroup cpu controller (without it a CPU hog shares the machine, "
    "and its processes would outlive the test in the 'process' sandbox)",
)
def test_480_spinners_take_only_their_share_of_the_cpu(batch, tmp_path):
    """480 processes spinning in sessions of their own beside an honest copy (issue 21).

    With ``--jobs 2`` each child's cgroup gets half the machine: the honest copy scores
    full marks within its timeout, and the spinner's row times out, naming why. The
    honest copy waits until the spinners run, then does about a second of CPU work, as
    the real assignments do: without a CPU share it got 1/160 of the machine and timed
    out (the old grader), with one it takes seconds.
    """
    subs = tmp_path / "subs"
    subs.mkdir()
    (subs / "honest.ipynb").write_text(notebook([*HONEST_WORK, *SOLUTION]), encoding="utf-8")
    (subs / "spinner.ipynb").write_text(notebook([SPINNER, *SOLUTION]), encoding="utf-8")
    out = tmp_path / "grades.csv"
    zip_path = batch["base"] / "autograder" / "tiny-autograder.zip"
    cmd = [sys.executable, str(GRADE), str(zip_path), str(subs), "-o", str(out)]
    cmd += ["--jobs", "2", "--timeout", "30", "--memory", "3"]
    env = dict(os.environ, TMPDIR=str(tmp_path))
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    with out.open(encoding="utf-8") as fh:
        rows = {r["file"]: r for r in csv.DictReader(fh)}
    honest, spinner = rows["honest.ipynb"], rows["spinner.ipynb"]
    assert total(honest) == 5 and not honest["error"] and not honest["flags"], honest
    assert spinner["error"].startswith("timeout") and total(spinner) == 0, spinner
    cores = len(os.sched_getaffinity(0))
    assert f"CPU: each submission gets at most {cores / 2:.2g} core" in proc.stdout


def test_a_timeout_without_a_cpu_share_beside_others_is_flagged(tmp_path):
    """Without the cgroup cpu controller another child may have taken this one's CPU."""

    class Fake:
        points = {"q1": 2.0}
        assignment = "tiny"

    g = grade.Grader.__new__(grade.Grader)
    g.ag, g.mode, g.logs = Fake(), "process", tmp_path / "logs"
    g.ag.populate = lambda work: ()

    def run_child(task, fill, extra, notes=None):
        work = tmp_path / task / "work"
        work.mkdir(parents=True, exist_ok=True)
        return None, "timeout", work

    g.run_child = run_child
    nb = tmp_path / "slow.ipynb"
    nb.write_text(notebook(SOLUTION), encoding="utf-8")
    for fair, jobs, flagged in [(False, 2, True), (True, 2, False), (False, 1, False)]:
        g.cpu_fair = fair
        g.args = type("Args", (), {"no_recheck": False, "timeout": 600, "jobs": jobs})()
        row = g.grade(nb)
        assert row["error"] == "timeout" and row["total"] == 0, row
        assert (grade.UNFAIR_TIMEOUT in row["flags"]) == flagged, (fair, jobs, row)
        assert row["log"]  # a timeout is for review: its log is written
