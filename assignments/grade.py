"""Grade a folder of untrusted submissions, each in its own sandbox, and write a grade table.

    python assignments/grade.py AUTOGRADER_ZIP SUBMISSIONS [-o grades.csv]
        [--timeout SECONDS] [--jobs N] [--memory GIB] [--no-recheck]
        [--roster ROSTER_CSV] [--feedback DIR]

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
cause in the ``error`` column, in the grader's words only (``CAUSES``: ``timeout``,
``memory``, ``died``, ``tampered``, ``unreadable (...)``, ...; with ``recheck`` before
it when the re-check failed, which leaves no score confirmed); what the children said
goes to the row's log (``<table>.logs/``, at most ``MAX_LOG`` bytes, escaped). The
batch goes on. Only regular files are read (``O_NOFOLLOW``), within ``MAX_FILE``; a
zip's directory is checked before it is read. File names are stored and printed
escaped (``safe_name``). The table is rewritten atomically after every row, and a
grader that was stopped resumes from it: rows already in the table are not graded
again.

With ``--roster`` (:func:`variants.read_roster`), each submission's student id comes
from the roster, never from the submission; for a zip with ``variants/`` the grader
writes that student's ``scenario.toml`` (:meth:`Autograder.scenario_of`) where the
submission is graded and re-checked. A notebook that declares another id
(``metadata.workbench.student_id``) is graded as the roster's and flagged; a file the
roster does not name is a row ``not on the roster``. With ``--feedback DIR``, one
Markdown file per submission for its student (:func:`feedback_text`): scores, the
public tests' messages, and for the hidden tests only pass or fail.

Where the cgroup ``cpu`` controller is available, each child gets at most the
machine's cores over ``--jobs`` of CPU, all its processes together (``cgroups.py``);
elsewhere a ``timeout`` beside other submissions is flagged for review.
"""

from __future__ import annotations

import argparse
import ast
import concurrent.futures
import csv
import hashlib
import io
import json
import math
import os
import re
import shutil
import signal
import stat
import struct
import subprocess
import sys
import tempfile
import threading
import time
import zipfile
import zlib
from dataclasses import dataclass
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import cgroups  # noqa: E402  (this folder, on the path just above)
import sandbox  # noqa: E402
import variants  # noqa: E402
from tamper import suspicious_source  # noqa: E402

CHILD = Path(__file__).resolve().parent / "grade_child.py"
KERNEL_SITE = Path(__file__).resolve().parent / "kernel_site"  # sitecustomize of children
MAX_FILE = 64 << 20  # bytes of one submitted file, notebook, test or exported variable
MAX_RESULT = 1 << 20  # bytes of a child's JSON result
MAX_ZIP_ENTRIES = 1000  # entries of a submitted zip (otter's export holds a handful)
MAX_ZIP_TOTAL = 256 << 20  # bytes of a submitted zip's entries, uncompressed, in all
MAX_ZIP_DEPTH = 8  # folders deep of a submitted zip's entry names
MAX_LOG = 64 << 10  # bytes of a row's log for the instructor (the end of the child's)
MAX_DETAIL = 80  # characters of the detail of an error cause

#: the flag of a ``timeout`` row where no cgroup held the other children to their share
UNFAIR_TIMEOUT = "timeout beside other submissions without a CPU share: re-grade alone"
FIXED = ("total", "possible", "error", "isolation", "flags", "log")
#: characters of one public test's message in a feedback file, and its lines
MAX_FEEDBACK_MESSAGE, MAX_FEEDBACK_LINES = 1500, 30
#: shortest line of a hidden test that feedback leaves out wherever it appears
MIN_SECRET_LINE = 12

#: ``error`` of a child that timed out after using all of its CPU share to the end
TIMEOUT_AT_SHARE = "timeout (used all its CPU share)"

#: every ``error`` the grader writes begins with one of these (``recheck`` may come
#: first, for a re-check that failed); what follows is a bounded detail in parentheses
CAUSES = (
    "timeout",
    "memory",
    "died",
    "tampered",
    "wrong assignment",
    "unreadable",
    "not on the roster",
    "grader:",
)


class Unreadable(Exception):
    """A submitted file that is not graded; its message is a detail for the error column."""


@dataclass(frozen=True)
class Case:
    """One test of a question, as the zip's test file declares it (read, not executed).

    ``otter_name`` is otter's name of the test (its ``name=``, else ``"q1 - 2"``),
    ``recheck_name`` the fresh re-check's (its ``name=``, else the function's name);
    ``failure_message`` is the test's own ``failure_message=`` (the instructor's words
    for students), if any.
    """

    otter_name: str
    recheck_name: str
    function: str
    hidden: bool
    failure_message: str | None


class Autograder:
    """What the grader needs from the autograder zip, read once, in memory.

    ``tests`` and ``files`` map names to bytes; ``points`` maps each question to its
    points possible, read from the test files without executing them; ``cases`` maps
    each question to its tests (:class:`Case`); ``export`` lists the variables the
    tests take as arguments. ``specs`` and ``master_scenario`` are the zip's
    ``variants/`` (:func:`build.place_variants`), empty and None without.
    """

    def __init__(self, path: Path):
        with zipfile.ZipFile(path) as zf:
            infos = {i.filename: i for i in zf.infolist() if not i.is_dir()}
            if any(i.file_size > MAX_FILE for i in infos.values()):
                raise SystemExit(f"{path}: a member is larger than {MAX_FILE} bytes")
            prefixes = ("tests/", "files/", "variants/")
            read = {n: zf.read(n) for n in infos if n.startswith(prefixes)}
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
        self.points, self.cases, names = {}, {}, set()
        lines: dict[bool, set[str]] = {True: set(), False: set()}
        for name, source in self.tests.items():
            tree = ast.parse(source)
            self.points[Path(name).stem] = _test_points(tree)
            self.cases[Path(name).stem] = _test_cases(tree, Path(name).stem)
            _test_lines(source.decode("utf-8", "replace"), tree, lines)
            for node in ast.walk(tree):
                if isinstance(node, ast.FunctionDef) and node.name.startswith("test"):
                    names.update(a.arg for a in node.args.args)
        #: lines of hidden tests' code that no public test has: never in any feedback
        self.secret_lines = sorted(lines[True] - lines[False], key=len, reverse=True)
        self.export = sorted(names)
        self.specs: dict = {}
        self.master_scenario: str | None = None
        toml = read.get(f"variants/{variants.VARIANTS_FILE}")
        if toml is not None and "variants/scenario.toml" in read:
            try:
                self.specs = variants.parse_specs(toml.decode("utf-8"), variants.VARIANTS_FILE)
            except (ValueError, UnicodeDecodeError) as err:
                raise SystemExit(f"{path}: its variants/ cannot be read: {err}") from None
            self.master_scenario = read["variants/scenario.toml"].decode("utf-8")

    def scenario_of(self, student_id: str | None) -> bytes | None:
        """The ``scenario.toml`` of a student (their own numbers), or None: the zip's own.

        None without an id or for an assignment whose zip carries no ``variants/``.
        """
        if student_id is None or not self.specs:
            return None
        values = variants.draw(self.specs, self.assignment, student_id)
        text = variants.scenario_text(self.master_scenario, values, student_id)
        return text.encode("utf-8")

    def populate(self, work: Path) -> tuple[str, ...]:
        """Write the tests and files into ``work/submission``; the paths to keep read-only."""
        sub = work / "submission"
        (sub / "tests").mkdir(parents=True)
        for name, data in self.tests.items():
            (sub / "tests" / name).write_bytes(data)
        for name, data in self.files.items():
            (sub / name).write_bytes(data)
        return ("submission/tests", *(f"submission/{n}" for n in self.files))


def _test_cases(tree: ast.Module, stem: str) -> list[Case]:
    """The tests of one test file, in otter's order (its ``@test_case`` functions)."""
    question = stem
    for node in tree.body:
        if isinstance(node, ast.Assign) and any(
            isinstance(t, ast.Name) and t.id == "name" for t in node.targets
        ):
            question = str(ast.literal_eval(node.value))
    cases = []
    for node in tree.body:
        if not isinstance(node, ast.FunctionDef):
            continue
        for deco in node.decorator_list:
            if isinstance(deco, ast.Call) and getattr(deco.func, "id", None) == "test_case":
                kw = {k.arg: k.value for k in deco.keywords if k.arg}
                given = ast.literal_eval(kw["name"]) if "name" in kw else None
                hidden = bool(ast.literal_eval(kw["hidden"])) if "hidden" in kw else False
                message = kw.get("failure_message")
                cases.append(
                    Case(
                        otter_name=given or f"{question} - {len(cases) + 1}",
                        recheck_name=given or node.name,
                        function=node.name,
                        hidden=hidden,
                        failure_message=ast.literal_eval(message) if message else None,
                    )
                )
    return cases


def _test_lines(source: str, tree: ast.Module, lines: dict[bool, set[str]]) -> None:
    """Add the stripped lines of each test's body to ``lines[hidden]`` (long ones only)."""
    for node in tree.body:
        if not isinstance(node, ast.FunctionDef):
            continue
        hidden = any(
            k.arg == "hidden" and isinstance(k.value, ast.Constant) and bool(k.value.value)
            for d in node.decorator_list
            if isinstance(d, ast.Call)
            for k in d.keywords
        )
        body = (ast.get_source_segment(source, node) or "").splitlines()[1:]
        lines[hidden] |= {x.strip() for x in body if len(x.strip()) >= MIN_SECRET_LINE}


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


def read_submission(path: Path) -> bytes:
    """The bytes of a submitted file, which must be a regular file of at most ``MAX_FILE``.

    Opened without following a link and without blocking (a FIFO), checked on the
    descriptor that was opened, and read from it: a link, FIFO, device or folder raises
    :class:`Unreadable` (``not a regular file``), and a larger file is refused unread.
    """
    flags = os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_NONBLOCK", 0)
    try:
        fd = os.open(path, flags)
    except OSError as exc:
        if os.path.islink(path) or exc.errno in (getattr(os, "ELOOP", -1),):
            raise Unreadable("not a regular file") from None
        raise Unreadable("cannot be opened") from None
    try:
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode):
            raise Unreadable("not a regular file")
        if info.st_size > MAX_FILE:
            raise Unreadable(f"larger than {MAX_FILE >> 20} MiB")
        data = os.read(fd, info.st_size + 1)  # one buffer of the file's size
        while len(data) <= info.st_size and (more := os.read(fd, info.st_size + 1 - len(data))):
            data += more  # a short read (a network file system)
    finally:
        os.close(fd)
    if len(data) > MAX_FILE:  # it grew while read
        raise Unreadable(f"larger than {MAX_FILE >> 20} MiB")
    return data


def check_zip(data: bytes) -> None:
    """Refuse a zip whose directory is too large, before :mod:`zipfile` reads it.

    The entry count and the directory's size come from the end-of-directory record
    (ZIP64 too), read without building the list of entries; then the entries' total
    size and nesting are checked.
    """
    end = data.rfind(b"PK\x05\x06", max(0, len(data) - (1 << 16) - 22))
    if end < 0 or len(data) < end + 22:
        raise Unreadable("not a zip")
    entries, size = struct.unpack_from("<HI", data, end + 10)
    locator = end - 20
    if locator >= 0 and data[locator : locator + 4] == b"PK\x06\x07":  # ZIP64
        (at,) = struct.unpack_from("<Q", data, locator + 8)
        if at + 56 > len(data) or data[at : at + 4] != b"PK\x06\x06":
            raise Unreadable("not a zip")
        entries, size = struct.unpack_from("<QQ", data, at + 32)
    if entries > MAX_ZIP_ENTRIES or size > MAX_ZIP_ENTRIES * (46 + 2 * 1024):
        raise Unreadable(f"a zip of more than {MAX_ZIP_ENTRIES} entries")


def submission_notebook(path: Path) -> tuple[str, bytes]:
    """The notebook of a submission (an ``.ipynb``, or the one inside otter's zip).

    Raises :class:`Unreadable` for whatever is the submission's fault: a file that is
    not regular or too large, a zip with too many entries, too much data in all, too
    deep a nesting, no single notebook at its top, or a corrupt stream.
    """
    data = read_submission(path)
    if path.suffix == ".ipynb":
        return path.name, data
    check_zip(data)
    try:
        with zipfile.ZipFile(io.BytesIO(data)) as zf:
            infos = zf.infolist()
            if len(infos) > MAX_ZIP_ENTRIES:
                raise Unreadable(f"a zip of more than {MAX_ZIP_ENTRIES} entries")
            if sum(i.file_size for i in infos) > MAX_ZIP_TOTAL:
                raise Unreadable(f"a zip of more than {MAX_ZIP_TOTAL >> 20} MiB in all")
            if any(i.filename.count("/") > MAX_ZIP_DEPTH for i in infos):
                raise Unreadable(f"a zip nested more than {MAX_ZIP_DEPTH} folders deep")
            nbs = [i for i in infos if i.filename.endswith(".ipynb") and "/" not in i.filename]
            if len(nbs) != 1 or nbs[0].file_size > MAX_FILE:
                raise Unreadable("the zip must hold exactly one notebook of at most 64 MiB")
            with zf.open(nbs[0]) as fh:
                notebook = fh.read(MAX_FILE + 1)
            if len(notebook) > MAX_FILE:
                raise Unreadable("the zip must hold exactly one notebook of at most 64 MiB")
            return Path(nbs[0].filename).name, notebook
    except (zipfile.BadZipFile, zlib.error, EOFError, NotImplementedError) as exc:
        raise Unreadable(f"a corrupt zip ({type(exc).__name__})") from None
    except RuntimeError:  # zipfile: an encrypted entry
        raise Unreadable("an encrypted zip") from None


def safe_name(name: str) -> str:
    r"""A file name as the table and the console show it: printable, and no formula.

    Bytes that are not UTF-8 become ``\xNN``, a newline ``\n``, a tab ``\t``, other
    control characters ``\xNN`` or ``\uNNNN``, a backslash ``\\``; a name that a
    spreadsheet would read as a formula (a leading ``=``, ``+``, ``-``, ``@``) or that
    begins with ``'`` gets a ``'`` in front. The mapping is one to one, so a resumed
    run finds each file's row.
    """
    text = escape(os.fsencode(name))
    if text[:1] in ("=", "+", "-", "@", "'"):
        text = "'" + text
    return text


def escape(data: bytes, keep_newlines: bool = False) -> str:
    """``data`` as printable text: UTF-8 kept, anything else and controls as escapes."""
    out = []
    for ch in data.decode("utf-8", "surrogateescape"):
        code = ord(ch)
        if ch == "\\":
            out.append("\\\\")
        elif ch == "\n":
            out.append("\n" if keep_newlines else "\\n")
        elif ch == "\t":
            out.append("\\t")
        elif 0xDC80 <= code <= 0xDCFF:  # a byte that is not UTF-8
            out.append(f"\\x{code - 0xDC00:02x}")
        elif not ch.isprintable():
            out.append(f"\\x{code:02x}" if code < 256 else f"\\u{code:04x}")
        else:
            out.append(ch)
    return "".join(out)


def detail(text: str) -> str:
    """A bounded, printable detail of an error cause (one line, ``MAX_DETAIL`` chars)."""
    return "".join(c if c.isprintable() else f"\\x{ord(c):02x}" for c in text)[:MAX_DETAIL]


class Grader:
    """Grades submissions in sandboxed children; see the module docstring."""

    def __init__(self, ag: Autograder, args: argparse.Namespace, temp: Path):
        self.ag, self.args, self.temp = ag, args, temp
        self.mode, self.mode_reason = sandbox.probe()
        self.cgroups, self.cgroups_reason = cgroups.available()
        cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else None
        #: each child's share of the CPU, in cores: the machine's cores over --jobs
        self.cpu_share = (cores or os.cpu_count() or 1) / max(args.jobs, 1)
        #: True if the kernel holds each child to its share (a cgroup's ``cpu`` quota)
        self.cpu_fair = self.cgroups and cgroups.cpu_available()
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

    def run_child(
        self, task: str, fill, extra: dict, notes: list[str] | None = None
    ) -> tuple[dict | None, str | None, Path]:
        """Run one child: ``(result, None, work)`` or ``(None, cause, work)``.

        ``fill(work)`` writes the child's private folder and returns the paths in it to
        keep read-only; ``extra`` adds to the child's spec. The end of the child's
        output (at most ``MAX_LOG`` bytes, read from the end of its log, however large
        that is) is appended to ``notes``, for the row's log.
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
            # the re-check runs isolated (``-I``): the grader's PYTHONPATH, read-only
            "sys_path": [e for e in os.environ.get("PYTHONPATH", "").split(os.pathsep) if e],
            **extra,
        }
        (private / "spec.json").write_text(json.dumps(spec), encoding="utf-8")
        python = [sys.executable, "-I"] if task == "recheck" else [sys.executable]
        argv = sandbox.command(self.mode, [*python, str(CHILD), str(private / "spec.json")])
        group = None
        if self.cgroups:
            try:
                group = cgroups.Cgroup(spec["memory"], cpus=self.cpu_share)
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
            if group is not None and group.cpu_limited and group.throttled():
                cause = TIMEOUT_AT_SHARE  # it used all the CPU it may have, to the end
        finally:
            _kill(proc)
            with self.lock:
                self.children.discard(proc)
            oom = group is not None and group.oom_killed()
            if group is not None:
                group.close()  # and whatever left the child's session, in "process" mode
        reader.join(timeout=5)
        tail = log_tail(private / "child.log")
        if notes is not None and tail:
            text = tail.decode("utf-8", "surrogateescape")
            notes.append(f"--- the end of the {task} child's output ---\n{text}")
        if cause:
            return None, cause, work
        raw = b"".join(chunks)
        if not raw:
            return None, "memory" if oom or b"MemoryError" in tail else "died", work
        try:
            result = json.loads(raw.decode("utf-8"))
        except (UnicodeDecodeError, ValueError, RecursionError):
            return None, "tampered", work
        if oom and isinstance(result, dict):  # the kernel was killed for the group's memory
            result["memory_error"] = True
        return result, None, work

    def grade(self, path: Path) -> dict:
        """The grade table row of one submission; never raises for a bad submission.

        What the children said freely (their output, their own error messages) goes to
        the row's log (``log`` column: a file in the folder ``<table>.logs``), escaped
        and at most ``MAX_LOG`` bytes; the row itself holds only the grader's words.
        """
        notes: list[str] = []
        info: dict = {}
        try:
            row = self._grade(path, notes, info)
        except KeyboardInterrupt:
            raise
        except Exception as exc:  # a fault of the grader's machine (disk full, ...)
            row = {"file": safe_name(path.name), "isolation": self.mode, "flags": ""}
            row["student_id"] = info.get("student_id") or ""
            notes.append(f"grader: {exc!r}")
            row = self._failed(row, f"grader: {detail(type(exc).__name__)}")
        if row.get("error") and row["error"].startswith("timeout") and not self._fair():
            # another child may have taken this one's CPU: no cgroup held it to its share
            flags = [f for f in row["flags"].split("; ") if f]
            flags.append(UNFAIR_TIMEOUT)
            row["flags"] = "; ".join(flags)
        row["log"] = self._write_log(path, row, notes) if (row["error"] or row["flags"]) else ""
        folder = getattr(self.args, "feedback", None)
        if folder is not None:
            text = feedback_text(self.ag, row, info)
            try:
                write_atomic(folder / feedback_name(path.name), text.encode("utf-8"))
            except OSError as exc:
                print(f"could not write the feedback of {row['file']} ({exc})", file=sys.stderr)
        return row

    def _fair(self) -> bool:
        """True if no child can have used more than its share of the CPU."""
        return getattr(self, "cpu_fair", False) or getattr(self.args, "jobs", 1) <= 1

    def _write_log(self, path: Path, row: dict, notes: list[str]) -> str:
        """Write the row's log (whole or not at all); its name, or "" if none was written."""
        folder = getattr(self, "logs", None)
        if folder is None:
            return ""
        name = hashlib.sha256(os.fsencode(path.name)).hexdigest()[:16] + ".log"
        head = f"file: {row['file']}\nerror: {row['error']}\nflags: {row['flags']}\n"
        # each note's end (the end of a child's output is what tells), a share of the cap
        share = MAX_LOG // max(len(notes) + 1, 3)
        body = [escape(n.encode("utf-8", "surrogateescape")[-share:], True) for n in notes]
        text = "\n".join([head, *body])
        data = text.encode("utf-8")[:MAX_LOG]
        try:
            folder.mkdir(exist_ok=True)
            fd, tmp = tempfile.mkstemp(prefix=f".{name}.", dir=folder)
            with os.fdopen(fd, "wb") as fh:
                fh.write(data)
            os.replace(tmp, folder / name)
        except OSError:
            return ""
        return f"{folder.name}/{name}"

    def _grade(self, path: Path, notes: list[str] | None = None, info: dict | None = None) -> dict:
        notes = [] if notes is None else notes
        info = {} if info is None else info
        row = {"file": safe_name(path.name), "isolation": self.mode, "flags": ""}
        roster = getattr(self.args, "roster", None)  # file name -> id, from the instructor
        student_id = None if roster is None else roster.get(path.name)
        row["student_id"] = info["student_id"] = student_id or ""
        if roster is not None and student_id is None:
            return self._failed(row, "not on the roster")
        try:
            nb_name, nb_bytes = submission_notebook(path)
        except Unreadable as exc:
            return self._failed(row, f"unreadable ({detail(str(exc))})")
        flags = suspicious_source(nb_bytes)
        scenario_of = getattr(self.ag, "scenario_of", None)
        scenario = scenario_of(student_id) if scenario_of is not None else None

        def fill_grade(work: Path) -> tuple[str, ...]:
            protected = self._populate(work, scenario)
            (work / "submission" / nb_name).write_bytes(nb_bytes)
            return protected

        result, cause, work = self.run_child("grade", fill_grade, {"notebook": nb_name}, notes)
        try:
            scores, cause = self._validate(result, cause, notes)
            if scores is None:
                row["flags"] = "; ".join(flags)
                return self._failed(row, cause)
            info["kernel"], info["messages"] = _passed(result), _messages(result)
            declared = declared_id(result)
            if student_id is not None and declared is not None and declared != student_id:
                # graded with the roster's numbers all the same; the submission's word is
                # shown only if it is a plain id (variants.check_id): the table stays safe
                flags.append(f"declared id {declared}, roster id {student_id}")
            re_scores, re_cause = (
                (None, None)
                if self.args.no_recheck
                else self._recheck(work, _passed(result), notes, scenario, info)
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

    def _validate(self, result, cause, notes: list[str] | None = None):
        """Per-question scores of a child's result, or ``(None, cause)``.

        The cause is one of ``CAUSES``; a child's own words go to ``notes`` only.
        """
        if result is None:
            return None, cause
        if not isinstance(result, dict):
            return None, "tampered"
        err = result.get("error")
        if err is not None:
            if notes is not None:
                notes.append(f"the child's error: {str(err)[: MAX_LOG // 4]}")
            if err == "memory":
                return None, "memory"
            if isinstance(err, str) and err.startswith("not a notebook of assignment"):
                return None, "wrong assignment"
            return None, "died"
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

    def _populate(self, work: Path, scenario: bytes | None) -> tuple[str, ...]:
        """The zip's tests and files in ``work``, and the student's own ``scenario.toml``.

        ``scenario`` (:meth:`Autograder.scenario_of`) replaces the zip's master copy.
        """
        protected = self.ag.populate(work)
        if scenario is None:
            return protected
        (work / "submission" / "scenario.toml").write_bytes(scenario)
        return tuple(dict.fromkeys((*protected, "submission/scenario.toml")))

    def _recheck(
        self,
        graded: Path,
        passed: dict,
        notes: list[str] | None = None,
        scenario: bytes | None = None,
        info: dict | None = None,
    ) -> tuple[dict | None, str | None]:
        """Scores of the variables the grade child exported, checked in a fresh child.

        ``passed`` maps a question to the kernel's pass/fail of each of its tests, by
        otter's test name: the fresh child skips the tests that failed in the kernel. A
        test that failed there scores nothing either way (a question scores the lower
        of the two results), and a forged kernel result can only make it run more tests.
        """

        def fill(work: Path) -> tuple[str, ...]:
            protected = self._populate(work, scenario)
            copy_exports(graded / "export", work / "export", self.ag.export)
            return (*protected, "export")

        extra = {"passed": passed, "timeout": self.args.timeout}
        result, cause, work = self.run_child("recheck", fill, extra, notes)
        try:
            scores, cause = self._validate(result, cause, notes)
            if scores is not None and info is not None:
                info["recheck"] = _passed(result)
            return scores, cause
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


def _messages(result: dict) -> dict[str, dict[str, str]]:
    """The kernel's ``{question: {test: message}}`` of failed tests (strings only, cut)."""
    out = {}
    for q, entry in result["questions"].items():
        messages = entry.get("messages")
        if isinstance(messages, dict):
            out[q] = {
                str(t)[:200]: m[:MAX_FEEDBACK_MESSAGE]
                for t, m in messages.items()
                if isinstance(m, str)
            }
    return out


def declared_id(result: dict) -> str | None:
    """The id the notebook names in ``metadata.workbench.student_id``, if any.

    The grading child reads it from the notebook before any of the notebook's code runs
    (the grader never parses a submitted notebook itself). A value that is not a plain
    id (:func:`variants.check_id`) is reported as ``"(not a plain id)"``: the
    submission's own words never reach the table.
    """
    value = result.get("declared_id")
    if value is None:
        return None
    try:
        return variants.check_id(value)
    except ValueError:
        return "(not a plain id)"


# -- feedback for students (--feedback) ------------------------------------------------------
_SAFE_FILE = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,150}")


def feedback_name(name: str) -> str:
    """The name of a submission's feedback file: ``<name>.md`` if the name is plain.

    Any other name becomes its plain characters (others as ``_``, at most 100) and 16 hex
    digits of its SHA-256, so two submissions never share a file and no name is a path.
    Submissions end in ``.ipynb`` or ``.zip``, so the two forms never meet.
    """
    if _SAFE_FILE.fullmatch(name):
        return f"{name}.md"
    plain = re.sub(r"[^A-Za-z0-9_.-]", "_", name)[:100].lstrip(".") or "submission"
    digest = hashlib.sha256(os.fsencode(name)).hexdigest()[:16]
    return f"{plain}-{digest}.md"


def md_text(text: str) -> str:
    """``text`` as one line of Markdown that shows exactly it: no markup, no HTML."""
    flat = "".join(c if c.isprintable() else f"\\x{ord(c):02x}" for c in text)
    return re.sub(r"([\\`*_{}\[\]()#+\-.!|<>&~=\"'$:])", r"\\\1", flat)


def md_block(text: str) -> str:
    """``text`` as a Markdown code block (each line indented): shown, never rendered.

    Control characters are escaped, and the text is cut to ``MAX_FEEDBACK_MESSAGE``
    characters and ``MAX_FEEDBACK_LINES`` lines.
    """
    text = text[:MAX_FEEDBACK_MESSAGE]
    lines = escape(text.encode("utf-8", "surrogateescape"), keep_newlines=True).splitlines()
    if len(lines) > MAX_FEEDBACK_LINES:
        lines = [*lines[:MAX_FEEDBACK_LINES], "[...]"]
    return "\n".join(f"    {line}" for line in lines)


def sentence(function: str) -> str:
    """A test function's name as words: ``test_gramian_of_another_bar`` -> "Gramian of ..."."""
    words = re.sub(r"^test_?", "", function).replace("_", " ").strip() or function
    return words[:1].upper() + words[1:]


def feedback_text(ag: Autograder, row: dict, info: dict) -> str:
    """The Markdown feedback of one graded row, from the grader's validated results only.

    Each question's score and points; each public test passed or failed, a failed one
    with otter's message (a code block); each hidden test passed or failed, named by a
    sentence made from its function's name, with the test's own ``failure_message`` if
    it declares one. A hidden test's code, its assertion message and any value it
    computed are never written, and a public message has every line of hidden-test
    code that no public test shares (``Autograder.secret_lines``) cut out. A test
    passes if it passed in the kernel and in the fresh re-check.
    """
    out = [f"# Feedback on {md_text(row['file'])}", ""]
    if row.get("student_id"):
        out += [f"Student id: {md_text(row['student_id'])}", ""]
    total, possible = float(row["total"]), float(row["possible"])
    out += [f"**Score: {total:g} of {possible:g} points.**", ""]
    if row.get("error"):
        out += [
            f"Not graded: {md_text(row['error'])}. Every question scores 0; ask your instructor.",
            "",
        ]
    kernel, fresh = info.get("kernel"), info.get("recheck")
    messages = info.get("messages", {})
    for q in sorted(ag.points):
        score = float(row.get(q, 0) or 0)
        out += [f"## {md_text(q)}: {score:g} of {ag.points[q]:g} points", ""]
        if kernel is None:
            continue
        for i, case in enumerate(getattr(ag, "cases", {}).get(q, ()), start=1):
            ok = kernel.get(q, {}).get(case.otter_name) is True
            if fresh is not None and fresh.get(q, {}).get(case.recheck_name) is False:
                ok = False
            verdict = "passed" if ok else "failed"
            if case.hidden:
                out += [f"Hidden test {i}, {md_text(sentence(case.function))}: {verdict}.", ""]
                if not ok and case.failure_message:
                    out += [md_text(case.failure_message), ""]
                continue
            out += [f"Public test {i}, {md_text(sentence(case.function))}: {verdict}.", ""]
            message = messages.get(q, {}).get(case.otter_name)
            if not ok and message:
                for line in getattr(ag, "secret_lines", ()):
                    message = message.replace(line, "[hidden test code left out]")
                out += [md_block(message), ""]
    out += [
        "Public tests are the ones grader.check runs in your notebook. Hidden tests run "
        "only at grading; their code and expected values are not shown.",
    ]
    return "\n".join(out) + "\n"


def write_atomic(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` whole or not at all (a temporary name, then a rename)."""
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def log_tail(path: Path, limit: int = MAX_LOG) -> bytes:
    """The last ``limit`` bytes of a child's log, however large the log is (never all)."""
    try:
        with path.open("rb") as fh:
            size = os.fstat(fh.fileno()).st_size
            fh.seek(max(0, size - limit))
            return fh.read(limit)
    except OSError:
        return b""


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
    questions = sorted({k for r in rows for k in r if k not in ("file", "student_id", *FIXED)})
    columns = ["file", "student_id", *questions, *FIXED]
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
    """The console's line of a row (the file name as ``safe_name`` wrote it)."""
    text = f"{row['file']}: {float(row['total']):g} / {float(row['possible']):g}"
    text += f"  [isolation: {row['isolation']}]"
    if row.get("error"):
        text += f"  error: {row['error']}"
    if row.get("flags"):
        text += f"  FLAGGED: {row['flags']}"
    if row.get("log"):
        text += f"  (log: {row['log']})"
    # the table's names are escaped already; a table edited by hand may hold anything
    return "".join(c if c.isprintable() else f"\\x{ord(c):02x}" for c in text)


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
    parser = argparse.ArgumentParser(
        description=__doc__.splitlines()[0],
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    parser.add_argument("autograder", type=Path, help="the autograder zip from otter assign")
    parser.add_argument("submissions", type=Path, help="a folder of submissions, or one file")
    parser.add_argument(
        "-o",
        "--output",
        type=Path,
        default=Path("grades.csv"),
        help="the grade table (CSV); an existing one is resumed",
    )
    parser.add_argument("--timeout", type=float, default=600, help="seconds per submission")
    parser.add_argument(
        "--jobs",
        type=int,
        default=os.cpu_count() or 1,
        help="submissions graded at once (the default: this machine's cores)",
    )
    parser.add_argument("--memory", type=float, default=4, help="GiB of address space per child")
    parser.add_argument(
        "--no-recheck",
        action="store_true",
        help="skip the fresh re-check (then the kernel's scores count as they are)",
    )
    parser.add_argument(
        "--roster",
        type=Path,
        default=None,
        help="a CSV with a column 'id' and optionally 'file' (default <id>.ipynb): each "
        "submission is graded with that student's own numbers, and one that is not on it "
        "is not graded; without it, every submission gets the master's scenario",
    )
    parser.add_argument(
        "--feedback",
        type=Path,
        default=None,
        help="a folder for one Markdown feedback file per submission (created if needed; "
        "its parent must exist); without it, no feedback is written",
    )
    args = parser.parse_args(argv)
    if args.roster is not None:
        try:
            args.roster = variants.read_roster(args.roster)
        except ValueError as err:
            parser.exit(2, f"grade.py: error: {err}\n")
    if args.feedback is not None:
        args.feedback = args.feedback.resolve()
        if args.feedback.exists() and not args.feedback.is_dir():
            parser.error(f"--feedback {args.feedback} exists and is not a folder")
        if not args.feedback.parent.is_dir():
            parser.error(f"--feedback: the folder of {args.feedback} does not exist")
    if not args.autograder.is_file():
        parser.error(f"autograder zip {args.autograder} does not exist")
    if args.timeout <= 0 or args.jobs < 1 or args.memory <= 0:
        parser.error("--timeout and --memory must be positive and --jobs at least 1")
    if args.submissions.is_dir():
        paths = sorted(p for p in args.submissions.iterdir() if p.suffix in (".ipynb", ".zip"))
    elif os.path.lexists(args.submissions):  # a link or a FIFO gets its row too
        paths = [args.submissions]
    else:
        parser.error(f"submissions {args.submissions} do not exist")
    if not paths:
        parser.error(f"no .ipynb or .zip submissions in {args.submissions}")
    args.output = args.output.resolve()
    if not args.output.parent.is_dir():
        parser.error(f"the folder of {args.output} does not exist")
    ag = Autograder(args.autograder)
    if args.feedback is not None:
        args.feedback.mkdir(exist_ok=True)
    # a row that failed for a fault of the grader's machine (disk full, ...) is graded again
    rows = [r for r in read_table(args.output) if not r.get("error", "").startswith("grader:")]
    done = {r["file"] for r in rows}
    todo = [p for p in paths if safe_name(p.name) not in done]
    if done:
        print(f"resuming {args.output}: {len(done)} graded, {len(todo)} to go", flush=True)

    signal.signal(signal.SIGTERM, _interrupt)
    temp = Path(tempfile.mkdtemp(prefix="grade-"))  # mode 0700, the grader's own
    grader = None
    try:
        grader = Grader(ag, args, temp)
        grader.logs = args.output.parent / f"{args.output.name}.logs"
        print(f"isolation: {grader.mode} ({grader.mode_reason})", flush=True)
        limits = grader.cgroups_reason if grader.cgroups else f"none ({grader.cgroups_reason})"
        print(f"limits in all per submission: {limits}", flush=True)
        if grader.cpu_fair:
            share = f"{grader.cpu_share:.2g} core" + ("" if grader.cpu_share == 1 else "s")
            print(f"CPU: each submission gets at most {share} of the machine's", flush=True)
        elif args.jobs > 1:
            print(
                "WARNING: no CPU share per submission here; a timeout beside others is "
                "flagged for review",
                flush=True,
            )
        if grader.mode != "namespaces":
            print(
                "WARNING: no sandbox on this machine; submissions run with your rights and "
                "the network (each row says so in its isolation column)",
                flush=True,
            )
            writable = sorted(p for p in grader.readonly if os.access(p, os.W_OK))
            if writable:
                print(
                    f"WARNING: your user can write {writable[0]}: so can a submission, "
                    "and the re-check imports from it",
                    flush=True,
                )
        if ag.specs and args.roster is None:
            print(
                "no --roster: every submission is graded with the master's scenario.toml, "
                "not its student's own numbers",
                flush=True,
            )
        elif args.roster is not None:
            fields = ", ".join(ag.specs) if ag.specs else "none (the zip has no variants/)"
            missing = sum(1 for p in todo if p.name not in args.roster)
            print(
                f"roster: {len(args.roster)} students; own numbers: {fields}; "
                f"{missing} submission(s) not on it",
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
