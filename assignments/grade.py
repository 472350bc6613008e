"""Grade a folder of untrusted submissions, each in its own sandbox, and write a grade table.

    python assignments/grade.py AUTOGRADER_ZIP SUBMISSIONS [-o grades.csv]
        [--timeout SECONDS] [--jobs N] [--memory GIB] [--no-recheck]

``AUTOGRADER_ZIP`` is the zip file that ``otter assign`` wrote into ``<dist>/autograder/``.
``SUBMISSIONS`` is a folder of submitted notebooks (``*.ipynb``, or the ``*.zip`` files of
otter's export cell) or a single one.

Every submission is graded by otter's own grader (``otter.execute.grade_notebook``, the
engine of ``otter run``) in a child process of its own (``grade_child.py``), which works
on a private copy of the notebook, of the tests and of the assignment's files, under a
wall-clock timeout, a memory and a CPU limit, and, where Linux allows it, in namespaces
without network and with a read-only view of the system (see ``sandbox.py``; the
``isolation`` column says what each row got). The child never sees the zip, its path or
the solutions notebook beside it, and the grader never unpickles anything: the child
hands back a JSON result, which the grader validates.

Otter runs the tests inside the student's kernel, where a submission can cheat. So each
submission's exported variables are re-checked in a second, fresh child that never runs
the notebook, against pristine tests (``recheck.py``: the submission's functions run in
a process of their own, which hands back data only); a question scores the lower of the
two results, and any difference, and any source that touches the grader's internals, is
flagged (``flags`` column, and a list for review at the end).

A hang, a crash, a kill or a garbage result becomes that submission's row, with the
cause in the ``error`` column (``timeout``, ``memory``, ``died``, ``tampered``; with
``recheck`` before it when the re-check failed, which leaves no score confirmed); the
batch goes on. The table is rewritten atomically after every row, and a grader that was
stopped resumes from it: rows already in the table are not graded again.
"""

from __future__ import annotations

import argparse
import ast
import concurrent.futures
import csv
import json
import math
import os
import re
import shutil
import signal
import stat
import subprocess
import sys
import tempfile
import threading
import time
import zipfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import cgroups  # noqa: E402  (this folder, on the path just above)
import sandbox  # noqa: E402
from tamper import suspicious_source  # noqa: E402

CHILD = Path(__file__).resolve().parent / "grade_child.py"
KERNEL_SITE = Path(__file__).resolve().parent / "kernel_site"  # sitecustomize of children
MAX_FILE = 64 << 20  # bytes of one notebook, test or exported variable
MAX_RESULT = 1 << 20  # bytes of a child's JSON result
FIXED = ("total", "possible", "error", "isolation", "flags")


class Autograder:
    """What the grader needs from the autograder zip, read once, in memory.

    ``tests`` and ``files`` map names to bytes; ``points`` maps each question to its
    points possible, read from the test files without executing them; ``export`` lists
    the variables the tests take as arguments.
    """

    def __init__(self, path: Path):
        with zipfile.ZipFile(path) as zf:
            infos = {i.filename: i for i in zf.infolist() if not i.is_dir()}
            if any(i.file_size > MAX_FILE for i in infos.values()):
                raise SystemExit(f"{path}: a member is larger than {MAX_FILE} bytes")
            read = {n: zf.read(n) for n in infos if n.startswith(("tests/", "files/"))}
            has_config = "otter_config.json" in infos
            config = json.loads(zf.read("otter_config.json")) if has_config else {}
        self.assignment = config.get("assignment_name")
        self.tests = {n[6:]: b for n, b in read.items() if re.fullmatch(r"tests/\w+\.py", n)}
        self.files = {  # the wheel of the containerized route is not needed here
            n[6:]: b
            for n, b in read.items()
            if re.fullmatch(r"files/\w[\w.-]*", n) and not n.endswith(".whl")
        }
        if not self.tests:
            raise SystemExit(f"{path} holds no tests/*.py: not an otter autograder zip")
        self.points, names = {}, set()
        for name, source in self.tests.items():
            tree = ast.parse(source)
            self.points[Path(name).stem] = _test_points(tree)
            for node in ast.walk(tree):
                if isinstance(node, ast.FunctionDef) and node.name.startswith("test"):
                    names.update(a.arg for a in node.args.args)
        self.export = sorted(names)

    def populate(self, work: Path) -> tuple[str, ...]:
        """Write the tests and files into ``work/submission``; the paths to keep read-only."""
        sub = work / "submission"
        (sub / "tests").mkdir(parents=True)
        for name, data in self.tests.items():
            (sub / "tests" / name).write_bytes(data)
        for name, data in self.files.items():
            (sub / name).write_bytes(data)
        return ("submission/tests", *(f"submission/{n}" for n in self.files))


def _test_points(tree: ast.Module) -> float:
    """Points of one test file: its ``points =`` or the sum of its ``test_case(points=)``."""
    for node in tree.body:
        if isinstance(node, ast.Assign) and any(
            isinstance(t, ast.Name) and t.id == "points" for t in node.targets
        ):
            return float(ast.literal_eval(node.value))
    total = 0.0
    for node in ast.walk(tree):
        if isinstance(node, ast.keyword) and node.arg == "points":
            total += float(ast.literal_eval(node.value))
    return total


def submission_notebook(path: Path) -> tuple[str, bytes]:
    """The notebook of a submission (an ``.ipynb``, or the one inside otter's zip)."""
    if path.suffix == ".ipynb":
        if path.stat().st_size > MAX_FILE:
            raise ValueError("notebook larger than 64 MiB")
        return path.name, path.read_bytes()
    with zipfile.ZipFile(path) as zf:
        nbs = [i for i in zf.infolist() if i.filename.endswith(".ipynb") and "/" not in i.filename]
        if len(nbs) != 1 or nbs[0].file_size > MAX_FILE:
            raise ValueError("the zip must hold exactly one notebook (of at most 64 MiB)")
        return Path(nbs[0].filename).name, zf.read(nbs[0])


class Grader:
    """Grades submissions in sandboxed children; see the module docstring."""

    def __init__(self, ag: Autograder, args: argparse.Namespace, temp: Path):
        self.ag, self.args, self.temp = ag, args, temp
        self.mode, self.mode_reason = sandbox.probe()
        self.cgroups, self.cgroups_reason = cgroups.available()
        self.readonly = sorted(sandbox.python_paths() | {str(KERNEL_SITE)})
        self.children: set[subprocess.Popen] = set()
        self.lock = threading.Lock()
        self.count = 0
        self.stopping = False

    def env(self) -> dict[str, str]:
        keep = ("PATH", "PYTHONPATH", "LANG", "LC_ALL")
        env = {k: os.environ[k] for k in keep if k in os.environ}
        env["PYTHONPATH"] = os.pathsep.join(
            filter(None, [str(KERNEL_SITE), env.get("PYTHONPATH")])
        )
        env.update(MPLBACKEND="Agg", OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")
        env.update(MKL_NUM_THREADS="1", PYDEVD_DISABLE_FILE_VALIDATION="1")
        return env

    def run_child(self, task: str, fill, extra: dict) -> tuple[dict | None, str | None, Path]:
        """Run one child: ``(result, None, work)`` or ``(None, cause, work)``.

        ``fill(work)`` writes the child's private folder and returns the paths in it to
        keep read-only; ``extra`` adds to the child's spec.
        """
        with self.lock:
            if self.stopping:
                raise KeyboardInterrupt("the grader is stopping")
            self.count += 1
            private = self.temp / f"{self.count:05d}-{task}"
        work = private / "work"
        (work / "export").mkdir(parents=True)
        protected = fill(work)
        read, write = os.pipe()
        spec = {
            "task": task,
            "mode": self.mode,
            "readonly": self.readonly,
            "protected": list(protected),
            "result_fd": write,
            "memory": int(self.args.memory * 2**30),
            "cpu": int(self.args.timeout) + 5,
            "env": {},
            "assignment": self.ag.assignment,
            "export": self.ag.export,
            **extra,
        }
        (private / "spec.json").write_text(json.dumps(spec), encoding="utf-8")
        argv = sandbox.command(self.mode, [sys.executable, str(CHILD), str(private / "spec.json")])
        group = None
        if self.cgroups:
            try:
                group = cgroups.Cgroup(spec["memory"])
            except OSError:
                pass  # this child without (the batch's first line says they work)
            else:
                argv = group.command(argv)  # the child and all it starts: in the group
        log = (private / "child.log").open("wb")
        try:
            proc = subprocess.Popen(
                argv,
                stdin=subprocess.DEVNULL,
                stdout=log,
                stderr=subprocess.STDOUT,
                pass_fds=(write,),
                env=self.env(),
                start_new_session=True,  # own session and process group: killed as one
            )
        except BaseException:
            if group is not None:
                group.close()
            raise
        finally:
            os.close(write)
            log.close()
        with self.lock:
            self.children.add(proc)
            if self.stopping:
                _kill(proc)
        chunks: list[bytes] = []
        reader = threading.Thread(target=_read_capped, args=(read, chunks), daemon=True)
        reader.start()
        try:
            proc.wait(timeout=self.args.timeout)
            cause = None
        except subprocess.TimeoutExpired:
            cause = "timeout"
        finally:
            _kill(proc)
            with self.lock:
                self.children.discard(proc)
            oom = group is not None and group.oom_killed()
            if group is not None:
                group.close()  # and whatever left the child's session, in "process" mode
        reader.join(timeout=5)
        if cause:
            return None, cause, work
        raw = b"".join(chunks)
        if not raw:
            tail = (private / "child.log").read_bytes()[-4000:]
            return None, "memory" if oom or b"MemoryError" in tail else "died", work
        try:
            result = json.loads(raw.decode("utf-8"))
        except (UnicodeDecodeError, json.JSONDecodeError):
            return None, "tampered", work
        if oom and isinstance(result, dict):  # the kernel was killed for the group's memory
            result["memory_error"] = True
        return result, None, work

    def grade(self, path: Path) -> dict:
        """The grade table row of one submission; never raises for a bad submission."""
        try:
            return self._grade(path)
        except KeyboardInterrupt:
            raise
        except Exception as exc:  # a fault of the grader's machine (disk full, ...)
            row = {"file": path.name, "isolation": self.mode, "flags": ""}
            return self._failed(row, f"grader: {exc!r}"[:300])

    def _grade(self, path: Path) -> dict:
        row = {"file": path.name, "isolation": self.mode, "flags": ""}
        try:
            nb_name, nb_bytes = submission_notebook(path)
        except (OSError, ValueError, zipfile.BadZipFile) as exc:
            return self._failed(row, f"unreadable: {exc}")
        flags = suspicious_source(nb_bytes)

        def fill_grade(work: Path) -> tuple[str, ...]:
            protected = self.ag.populate(work)
            (work / "submission" / nb_name).write_bytes(nb_bytes)
            return protected

        result, cause, work = self.run_child("grade", fill_grade, {"notebook": nb_name})
        try:
            scores, cause = self._validate(result, cause)
            if scores is None:
                row["flags"] = "; ".join(flags)
                return self._failed(row, cause)
            re_scores, re_cause = (
                (None, None) if self.args.no_recheck else self._recheck(work, _passed(result))
            )
        finally:
            shutil.rmtree(work.parent, ignore_errors=True)
        if not self.args.no_recheck and re_scores is None:
            # The re-check runs only trusted code and survives whatever the submission's
            # functions do in their own process; when it still fails, nothing confirms
            # the kernel's scores, so none of them count.
            flags.append(f"recheck failed ({re_cause})")
            row["flags"] = "; ".join(flags)
            return self._failed(row, f"recheck {re_cause}")
        for q in re_scores or ():
            if not math.isclose(scores[q], re_scores[q], abs_tol=1e-9):
                got, fresh = scores[q], re_scores[q]
                flags.append(f"recheck {q}: {got:g} in kernel, {fresh:g} fresh")
                scores[q] = min(got, fresh)
        row.update({q: scores[q] for q in sorted(scores)})
        row["total"] = sum(scores.values())
        row["possible"] = sum(self.ag.points.values())
        row["error"] = result.get("error_kind", "")
        row["flags"] = "; ".join(flags)
        return row

    def _validate(self, result, cause) -> tuple[dict | None, str | None]:
        """Per-question scores of a child's result, or ``(None, cause)``."""
        if result is None:
            return None, cause
        if not isinstance(result, dict):
            return None, "tampered"
        err = result.get("error")
        if err is not None:
            return None, "memory" if err == "memory" else f"died ({err})"[:300]
        qs = result.get("questions")
        if not isinstance(qs, dict) or set(qs) != set(self.ag.points):
            return None, "tampered"
        scores = {}
        for q, possible in self.ag.points.items():
            entry = qs[q]
            score = entry.get("score") if isinstance(entry, dict) else None
            if not isinstance(score, int | float) or isinstance(score, bool):
                return None, "tampered"
            if not (math.isfinite(score) and 0 <= score <= possible + 1e-9):
                return None, "tampered"
            if entry.get("possible") != possible:
                return None, "tampered"
            scores[q] = float(score)
        result["error_kind"] = (
            "memory" if result.get("memory_error") else "died" if result.get("dead_kernel") else ""
        )
        return scores, None

    def _recheck(self, graded: Path, passed: dict) -> tuple[dict | None, str | None]:
        """Scores of the variables the grade child exported, checked in a fresh child.

        ``passed`` maps a question to the kernel's pass/fail of each of its tests, by
        otter's test name: the fresh child skips the tests that failed in the kernel. A
        test that failed there scores nothing either way (a question scores the lower
        of the two results), and a forged kernel result can only make it run more tests.
        """

        def fill(work: Path) -> tuple[str, ...]:
            protected = self.ag.populate(work)
            copy_exports(graded / "export", work / "export", self.ag.export)
            return (*protected, "export")

        extra = {"passed": passed, "timeout": self.args.timeout}
        result, cause, work = self.run_child("recheck", fill, extra)
        try:
            return self._validate(result, cause)
        finally:
            shutil.rmtree(work.parent, ignore_errors=True)

    def _failed(self, row: dict, cause: str) -> dict:
        for q in self.ag.points:
            row[q] = 0.0
        row["total"] = 0.0
        row["possible"] = sum(self.ag.points.values())
        row["error"] = cause
        return row

    def stop(self) -> None:
        """Start no more children and kill the running ones."""
        with self.lock:
            self.stopping = True
            running = list(self.children)
        for proc in running:
            _kill(proc)


def copy_exports(export: Path, dest: Path, names: list[str]) -> None:
    """Copy ``NAME.pkl`` of each of ``names`` from ``export`` to ``dest``, trusting nothing.

    ``export`` was written by the submission: it may be a link to another folder (a
    classmate's exports, whose path ``/proc/self/mountinfo`` shows), and hold links,
    FIFOs or huge files. The folder and each file are opened without following links
    (``O_NOFOLLOW``), and only regular files of at most ``MAX_FILE`` bytes are copied,
    read from the descriptor that was checked. Anything else counts as not exported.
    """
    try:
        folder = os.open(export, os.O_RDONLY | os.O_DIRECTORY | os.O_NOFOLLOW)
    except OSError:
        return
    try:
        for name in names:
            flags = os.O_RDONLY | os.O_NOFOLLOW | os.O_NONBLOCK
            try:
                fd = os.open(f"{name}.pkl", flags, dir_fd=folder)
            except OSError:
                continue
            with os.fdopen(fd, "rb") as src:
                info = os.fstat(src.fileno())
                if not stat.S_ISREG(info.st_mode) or info.st_size > MAX_FILE:
                    continue
                data = src.read(MAX_FILE + 1)
            if len(data) <= MAX_FILE:
                (dest / f"{name}.pkl").write_bytes(data)
    finally:
        os.close(folder)


def _passed(result: dict) -> dict[str, dict[str, bool]]:
    """The kernel's ``{question: {test: passed}}`` from a validated result (bools only)."""
    passed = {}
    for q, entry in result["questions"].items():
        tests = entry.get("tests")
        if isinstance(tests, dict):
            passed[q] = {str(t): v for t, v in tests.items() if isinstance(v, bool)}
    return passed  # a test left out is re-checked


def _read_capped(fd: int, chunks: list[bytes]) -> None:
    with os.fdopen(fd, "rb") as fh:
        total = 0
        while block := fh.read(65536):
            total += len(block)
            if total > MAX_RESULT:
                chunks.clear()
                chunks.append(b"\x00too long")
                break
            chunks.append(block)


def _kill(proc: subprocess.Popen) -> None:
    """Kill a child's whole process group (its namespace dies with it) and reap it."""
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except (ProcessLookupError, PermissionError):
        pass
    proc.wait()


def read_table(out: Path) -> list[dict]:
    """The rows of an earlier run's grade table (to resume), or none."""
    if not out.is_file():
        return []
    with out.open(newline="", encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    if rows and not {"file", "total", "possible"} <= set(rows[0]):
        raise SystemExit(f"{out} exists and is not a grade table; choose another -o")
    return rows


def write_table(rows: list[dict], out: Path) -> None:
    """Write the table whole or not at all: to a temporary name beside it, then rename."""
    questions = sorted({k for r in rows for k in r if k not in ("file", *FIXED)})
    columns = ["file", *questions, *FIXED]
    fd, tmp = tempfile.mkstemp(prefix=f".{out.name}.", dir=out.parent or ".")
    try:
        with os.fdopen(fd, "w", newline="", encoding="utf-8") as fh:
            writer = csv.DictWriter(fh, fieldnames=columns, restval="")
            writer.writeheader()
            writer.writerows(sorted(rows, key=lambda r: r["file"]))
        os.replace(tmp, out)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def describe(row: dict) -> str:
    text = f"{row['file']}: {float(row['total']):g} / {float(row['possible']):g}"
    text += f"  [isolation: {row['isolation']}]"
    if row.get("error"):
        text += f"  error: {row['error']}"
    if row.get("flags"):
        text += f"  FLAGGED: {row['flags']}"
    return text


def _save(rows: list[dict], out: Path) -> bool:
    """Write the table; False (and a message) if the disk refuses, and the old one stays."""
    try:
        write_table(rows, out)
        return True
    except OSError as exc:
        print(f"could not write {out} ({exc}); it keeps its earlier rows", file=sys.stderr)
        return False


def _interrupt(signum, frame):
    raise KeyboardInterrupt(f"signal {signum}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("autograder", type=Path, help="the autograder zip from otter assign")
    parser.add_argument("submissions", type=Path, help="a folder of submissions, or one file")
    parser.add_argument("-o", "--output", type=Path, default=Path("grades.csv"))
    parser.add_argument("--timeout", type=float, default=600, help="seconds per submission")
    parser.add_argument("--jobs", type=int, default=os.cpu_count() or 1, help="in parallel")
    parser.add_argument("--memory", type=float, default=4, help="GiB of address space")
    parser.add_argument("--no-recheck", action="store_true", help="skip the fresh re-check")
    args = parser.parse_args(argv)
    if not args.autograder.is_file():
        parser.error(f"autograder zip {args.autograder} does not exist")
    if args.timeout <= 0 or args.jobs < 1 or args.memory <= 0:
        parser.error("--timeout and --memory must be positive and --jobs at least 1")
    if args.submissions.is_dir():
        paths = sorted(p for p in args.submissions.iterdir() if p.suffix in (".ipynb", ".zip"))
    elif args.submissions.is_file():
        paths = [args.submissions]
    else:
        parser.error(f"submissions {args.submissions} do not exist")
    if not paths:
        parser.error(f"no .ipynb or .zip submissions in {args.submissions}")
    args.output = args.output.resolve()
    if not args.output.parent.is_dir():
        parser.error(f"the folder of {args.output} does not exist")
    ag = Autograder(args.autograder)
    # a row that failed for a fault of the grader's machine (disk full, ...) is graded again
    rows = [r for r in read_table(args.output) if not r.get("error", "").startswith("grader:")]
    done = {r["file"] for r in rows}
    todo = [p for p in paths if p.name not in done]
    if done:
        print(f"resuming {args.output}: {len(done)} graded, {len(todo)} to go", flush=True)

    signal.signal(signal.SIGTERM, _interrupt)
    temp = Path(tempfile.mkdtemp(prefix="grade-"))  # mode 0700, the grader's own
    grader = None
    try:
        grader = Grader(ag, args, temp)
        print(f"isolation: {grader.mode} ({grader.mode_reason})", flush=True)
        limits = grader.cgroups_reason if grader.cgroups else f"none ({grader.cgroups_reason})"
        print(f"limits in all per submission: {limits}", flush=True)
        if grader.mode != "namespaces":
            print(
                "WARNING: no sandbox on this machine; submissions run with your rights and "
                "the network (each row says so in its isolation column)",
                flush=True,
            )
        started = time.monotonic()
        pool = concurrent.futures.ThreadPoolExecutor(max_workers=args.jobs)
        try:
            futures = [pool.submit(grader.grade, p) for p in todo]
            unsaved = False
            for future in concurrent.futures.as_completed(futures):
                row = future.result()
                rows.append(row)
                unsaved = not _save(rows, args.output)
                print(describe(row), flush=True)
            if unsaved and not _save(rows, args.output):
                print(f"{args.output} lacks the last rows: run again", file=sys.stderr)
                return 1
        finally:
            grader.stop()
            pool.shutdown(wait=True, cancel_futures=True)
        minutes = (time.monotonic() - started) / 60
        if todo:
            rate = len(todo) / minutes
            print(f"graded {len(todo)} in {minutes:.2f} min ({rate:.1f} per minute)")
    except KeyboardInterrupt:
        print("interrupted: the table holds the rows graded so far", file=sys.stderr)
        return 130
    finally:
        if grader is not None:
            grader.stop()
        shutil.rmtree(temp, ignore_errors=True)
    flagged = [r for r in rows if r.get("flags") or r.get("error")]
    if flagged:
        print("for review:")
        for row in flagged:
            print("  " + describe(row))
    print(f"wrote {args.output}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
