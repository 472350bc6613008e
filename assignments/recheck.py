"""The fresh re-check: pristine tests against a submission's exports, none of its code.

The grading child exports, with ``dill``, every variable the tests take as arguments.
The re-check runs pristine copies of the tests against them, in an interpreter that
never ran the notebook. Loading those files, and calling the functions among them,
runs the submission's code, so neither happens in the process that runs the tests:

* the **runner** (this process, trusted) executes the test files and scores them. It
  never unpickles anything a submission wrote and never calls a submission's function;
* a **host** (a process forked from the runner before any of the submission's data is
  touched, one per test file) loads the exported files and calls the submission's
  functions when a test asks. It keeps no file descriptor but its two pipes, so it can
  neither reach the grader's result pipe nor the runner's memory.

What crosses from the host to the runner is data only, in the small JSON format of
:func:`encode` and :func:`decode`: ``None``, booleans, integers, floats, complex
numbers, strings, lists, tuples, dicts, and NumPy arrays and scalars of a numeric
dtype. A function's name crosses as a :class:`StudentFunction`, a proxy that forwards
each call to the host. A value of any other type does not cross: an object whose
``__eq__`` says yes to everything is refused, and a float subclass arrives as a plain
float. A test that gets such a value, or whose call raises, crashes the host or runs
out of time, fails; the test file's next call starts a new host.

So whatever the submission's code patches (the workbench, NumPy, the test runner), it
patches it in the host. The tests compute their truths in the runner, where none of it
happened.
"""

from __future__ import annotations

import ast
import base64
import json
import math
import os
import re
import select
import signal
import struct
import sys
import time
import types
from pathlib import Path

#: largest message either side accepts (bytes)
MAX_MESSAGE = 64 * 2**20

#: deepest nesting of lists, tuples and dicts that :func:`decode` accepts
MAX_DEPTH = 32

#: NumPy dtypes that cross: booleans, integers and floats, real or complex
DTYPE = re.compile(r"[<>|=]?[biufc][0-9]{1,2}")

_HEADER = struct.Struct("<Q")


class HostError(Exception):
    """A call to the submission's code did not give a value (it raised, died, hung)."""


# ----------------------------------------------------------------------------- codec


def encode(obj, depth: int = 0):
    """The JSON form of a value (runs in the host, on the submission's objects).

    Containers are walked; a NumPy array or scalar is sent as its dtype, shape and
    bytes; an object of another type is sent as ``np.asarray(obj)`` when that is a
    numeric array (a plain float subclass, a pandas Series), and refused otherwise.
    """
    import numpy as np

    if depth > MAX_DEPTH:
        raise TypeError("nested too deeply")
    if obj is None:
        return {"T": "none"}
    if isinstance(obj, np.generic | np.ndarray):  # before float: np.float64 is a float
        return _encode_array(obj)
    if isinstance(obj, bool):
        return {"T": "bool", "v": bool(obj)}
    if isinstance(obj, int):  # bool is taken above
        return {"T": "int", "v": str(int(obj))}
    if isinstance(obj, float):
        return {"T": "float", "v": float(obj).hex()}
    if isinstance(obj, complex):
        return {"T": "complex", "v": [obj.real.hex(), obj.imag.hex()]}
    if isinstance(obj, str):
        return {"T": "str", "v": str(obj)}
    if isinstance(obj, list | tuple):
        kind = "tuple" if isinstance(obj, tuple) else "list"
        return {"T": kind, "v": [encode(x, depth + 1) for x in obj]}
    if isinstance(obj, dict):
        pairs = [[encode(k, depth + 1), encode(v, depth + 1)] for k, v in obj.items()]
        return {"T": "dict", "v": pairs}
    return _encode_array(obj)


def _encode_array(obj) -> dict:
    import numpy as np

    scalar = isinstance(obj, np.generic)
    a = np.asarray(obj)
    if a.dtype.kind not in "biufc":
        raise TypeError(f"a {type(obj).__name__} cannot be handed to the tests")
    return {
        "T": "array",
        "dtype": a.dtype.str,
        "shape": list(a.shape),
        "scalar": bool(scalar),
        "data": base64.b64encode(a.tobytes(order="C")).decode("ascii"),
    }


def decode(data, depth: int = 0):
    """The value of :func:`encode`'s JSON form (runs in the runner; trusts nothing).

    Raises :class:`ValueError` for anything that is not exactly that format.
    """
    import numpy as np

    if depth > MAX_DEPTH or not isinstance(data, dict):
        raise ValueError("not an encoded value")
    tag, v = data.get("T"), data.get("v")
    if tag == "none":
        return None
    if tag == "bool" and isinstance(v, bool):
        return v
    if tag == "int" and isinstance(v, str) and re.fullmatch(r"-?[0-9]{1,400}", v):
        return int(v)
    if tag == "float" and isinstance(v, str):
        return float.fromhex(v)
    if tag == "complex" and isinstance(v, list) and len(v) == 2:
        if all(isinstance(x, str) for x in v):
            return complex(float.fromhex(v[0]), float.fromhex(v[1]))
    if tag == "str" and isinstance(v, str):
        return v
    if tag in ("list", "tuple") and isinstance(v, list):
        items = [decode(x, depth + 1) for x in v]
        return tuple(items) if tag == "tuple" else items
    if tag == "dict" and isinstance(v, list):
        out = {}
        for pair in v:
            if not (isinstance(pair, list) and len(pair) == 2):
                raise ValueError("a dict entry is not a pair")
            key = decode(pair[0], depth + 1)
            if not _hashable_plain(key):
                raise ValueError("a dict key must be a number, a string or a tuple of them")
            out[key] = decode(pair[1], depth + 1)
        return out
    if tag == "array":
        dtype, shape, raw = data.get("dtype"), data.get("shape"), data.get("data")
        if not (isinstance(dtype, str) and DTYPE.fullmatch(dtype)):
            raise ValueError("not a numeric dtype")
        if not (isinstance(shape, list) and len(shape) <= 32):
            raise ValueError("not a shape")
        if not all(isinstance(n, int) and not isinstance(n, bool) and n >= 0 for n in shape):
            raise ValueError("not a shape")
        if not isinstance(raw, str):
            raise ValueError("no data")
        dt = np.dtype(dtype)
        buf = base64.b64decode(raw.encode("ascii"), validate=True)
        if len(buf) != math.prod(shape) * dt.itemsize:
            raise ValueError("the data does not fit the shape")
        a = np.frombuffer(buf, dtype=dt).reshape(shape).copy()
        if data.get("scalar") is True and a.ndim == 0:
            return a[()]
        return a
    raise ValueError(f"not an encoded value (tag {tag!r})")


def _hashable_plain(key) -> bool:
    if isinstance(key, tuple):
        return all(_hashable_plain(k) for k in key)
    return key is None or isinstance(key, bool | int | float | complex | str)


# ------------------------------------------------------------------------ messages


def _send(fd: int, payload: bytes, deadline: float | None = None) -> None:
    """Write one message, waiting at most until ``deadline`` (``time.monotonic``)."""
    data = memoryview(_HEADER.pack(len(payload)) + payload)
    while data:
        if deadline is not None:
            _wait(fd, deadline, write=True)
        try:
            n = os.write(fd, data)
        except BlockingIOError:
            continue
        data = data[n:]


def _receive(fd: int, deadline: float | None = None) -> bytes:
    """Read one message; :class:`HostError` on end of file, a bad length or the deadline."""
    header = _read_exactly(fd, _HEADER.size, deadline)
    (n,) = _HEADER.unpack(header)
    if n > MAX_MESSAGE:
        raise HostError(f"a message of {n} bytes (at most {MAX_MESSAGE})")
    return _read_exactly(fd, n, deadline)


def _read_exactly(fd: int, n: int, deadline: float | None) -> bytes:
    chunks, got = [], 0
    while got < n:
        if deadline is not None:
            _wait(fd, deadline, write=False)
        try:
            chunk = os.read(fd, min(n - got, 1 << 20))
        except BlockingIOError:
            continue
        if not chunk:
            raise HostError("the submission's process died")
        chunks.append(chunk)
        got += len(chunk)
    return b"".join(chunks)


def _wait(fd: int, deadline: float, write: bool) -> None:
    left = deadline - time.monotonic()
    if left <= 0:
        raise HostError("out of time")
    r, w, _ = select.select([] if write else [fd], [fd] if write else [], [], left)
    if not (r or w):
        raise HostError("out of time")


# ---------------------------------------------------------------------------- host


def _serve(requests: int, replies: int, export: Path) -> None:
    """The host's loop: load exported variables and call functions, on request.

    Runs in the forked child. Every descriptor but the two pipes is closed, and standard
    input and output go to ``/dev/null``, before the first exported file is opened.
    """
    null = os.open(os.devnull, os.O_RDWR)
    for fd in (0, 1, 2):
        os.dup2(null, fd)
    keep = sorted({0, 1, 2, requests, replies})
    for lo, hi in zip(keep, [*keep[1:], 1 << 20], strict=True):
        os.closerange(lo + 1, hi)
    import dill

    loaded: dict[str, object] = {}
    while True:
        try:
            request = dill.loads(_receive(requests))  # written by the runner: trusted
        except HostError:
            return
        try:
            reply = _answer(request, loaded, export, dill)
        except BaseException as exc:  # noqa: BLE001  (the submission's code raised)
            reply = {"raised": f"{type(exc).__name__}: {exc}"[:1000]}
        try:
            payload = json.dumps(reply).encode("utf-8")
        except (TypeError, ValueError) as exc:
            payload = json.dumps({"raised": f"cannot hand back: {exc}"[:1000]}).encode()
        if len(payload) > MAX_MESSAGE:
            payload = json.dumps({"raised": "the value is too large"}).encode()
        _send(replies, payload)


def _answer(request: tuple, loaded: dict, export: Path, dill) -> dict:
    kind, name = request[0], request[1]
    if name not in loaded:
        path = export / f"{name}.pkl"
        if not (re.fullmatch(r"\w+", name) and path.is_file()):
            return {"missing": True}
        with path.open("rb") as fh:
            loaded[name] = dill.load(fh)
    obj = loaded[name]
    if kind == "get":
        return {"function": True} if callable(obj) else {"value": encode(obj)}
    _, _, args, kwargs = request
    if not callable(obj):
        return {"raised": f"{name} is not a function"}
    return {"value": encode(obj(*args, **kwargs))}


class Host:
    """The runner's handle on one host process (see the module docstring).

    Started lazily, on the first request; a host that died or ran out of time is
    killed, and the next request starts a new one. ``deadline`` (``time.monotonic``)
    bounds every wait.
    """

    def __init__(self, export: Path, deadline: float):
        self.export, self.deadline = export, deadline
        self.pid: int | None = None

    def get(self, name: str):
        """A data variable's value, or a :class:`StudentFunction`; KeyError if missing."""
        reply = self._ask(("get", name))
        if reply.get("missing") is True:
            raise KeyError(name)
        if reply.get("function") is True:
            return StudentFunction(self, name)
        return self._value(reply)

    def call(self, name: str, args: tuple, kwargs: dict):
        return self._value(self._ask(("call", name, args, kwargs)))

    def _value(self, reply: dict):
        if "raised" in reply:
            raise HostError(str(reply["raised"])[:1000])
        try:
            return decode(reply["value"])
        except (KeyError, ValueError, TypeError, RecursionError, OverflowError) as exc:
            raise HostError(f"not a valid value: {exc}") from None

    def _ask(self, request: tuple) -> dict:
        import dill

        payload = dill.dumps(request, recurse=True)  # the tests' own objects
        if self.pid is None:
            self._start()
        try:
            _send(self.requests, payload, self.deadline)
            reply = json.loads(_receive(self.replies, self.deadline).decode("utf-8"))
        except (HostError, OSError, UnicodeDecodeError, ValueError, RecursionError) as exc:
            self.close()
            raise HostError(str(exc)) from None
        if not isinstance(reply, dict):
            self.close()
            raise HostError("not a valid reply")
        return reply

    def _start(self) -> None:
        if time.monotonic() >= self.deadline:
            raise HostError("out of time")
        req_r, req_w = os.pipe()
        rep_r, rep_w = os.pipe()
        sys.stdout.flush()
        sys.stderr.flush()
        pid = os.fork()
        if pid == 0:  # the host
            try:
                os.close(req_w)
                os.close(rep_r)
                _serve(req_r, rep_w, self.export)
            finally:
                os._exit(0)
        os.close(req_r)
        os.close(rep_w)
        os.set_blocking(req_w, False)
        os.set_blocking(rep_r, False)
        self.pid, self.requests, self.replies = pid, req_w, rep_r

    def close(self) -> None:
        """Kill the host (if any) and reap it."""
        if self.pid is None:
            return
        for fd in (self.requests, self.replies):
            os.close(fd)
        try:
            os.kill(self.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        os.waitpid(self.pid, 0)
        self.pid = None


class StudentFunction:
    """A submission's function, called in its host; its arguments go there by ``dill``."""

    def __init__(self, host: Host, name: str):
        self._host, self.__name__ = host, name

    def __call__(self, *args, **kwargs):
        return self._host.call(self.__name__, args, kwargs)

    def __repr__(self) -> str:
        return f"<the submission's {self.__name__}>"


# -------------------------------------------------------------------------- runner


#: modules the runner or a test may import late (in a function, or by name): imported
#: before the first host, so none is looked up once the submission's code has run
PREIMPORT = (
    "tomllib",
    "json",
    "math",
    "cmath",
    "fractions",
    "decimal",
    "statistics",
    "warnings",
    "traceback",
    "inspect",
    "numpy",
    "numpy.linalg",
    "dill",
)


def seal_path(mode: str) -> None:
    """Keep on ``sys.path`` only folders that nothing the submission runs can write.

    Called once everything is imported, before the first host. In the
    ``"namespaces"`` sandbox only entries on a read-only mount stay (a checkout below
    ``/tmp`` has its folders recreated, writable, on the sandbox's ``/tmp``). In the
    ``"process"`` mode the entries that do not exist (they could be created) and the
    writable ones ahead of the standard library (which could shadow it) go; the rest
    is your Python environment, which a submission in that mode could rewrite anyway.
    """
    stdlib = os.path.dirname(os.__file__)
    kept, before_stdlib = [], True
    for entry in sys.path:
        if os.path.realpath(entry or ".") == os.path.realpath(stdlib):
            before_stdlib = False
        try:
            read_only = bool(os.statvfs(entry).f_flag & os.ST_RDONLY)
        except (OSError, ValueError):
            continue  # absent: it could be created later
        if mode == "namespaces" and not read_only:
            continue
        if before_stdlib and not read_only and os.access(entry, os.W_OK):
            continue
        kept.append(entry)
    sys.path[:] = kept
    sys.path_importer_cache.clear()


def _preimport(sources: dict[Path, str]) -> None:
    """Import every module the tests import, before any host is forked.

    A host inherits them, so loading the exported files (an ``Arm`` needs
    ``workbench.dmoc``) costs no second import. And the runner looks up no module
    after a host has run the submission's code (which might have written one).
    """
    import importlib

    for name in PREIMPORT:
        importlib.import_module(name)

    for source in sources.values():
        for node in ast.walk(ast.parse(source)):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module and not node.level:
                names = [node.module]
            for name in names:
                if name.split(".")[0] != "otter":
                    try:
                        importlib.import_module(name)
                    except Exception:  # noqa: BLE001  (the test itself will fail)
                        pass


def _report(line: str) -> None:
    """Print a line of the log; the submission's text may hold anything (lone surrogates)."""
    print(line[:300].encode("utf-8", "backslashreplace").decode("utf-8"), flush=True)


def run(spec: dict, here: Path) -> dict:
    """Scores of the exported variables under pristine tests, without otter's runner.

    The test files are executed with a stand-in ``otter.test_files.test_case`` that only
    collects the test functions; each is then called with the exported variables its
    arguments name (each test file with a :class:`Host` of its own) and passes if it
    returns without an exception. Points as in otter: a case's own ``points``, else an
    equal share of what the file's ``points`` leaves (one point per file if neither is
    given). ``spec["passed"]`` (the kernel's pass/fail of each test, by otter's test
    name: its ``name``, else ``"q1 - 2"`` for the second test of ``q1``) skips the tests
    that failed in the kernel: they count as failed here too, which changes no score (a
    question scores the lower of the two results). ``spec["timeout"]`` (seconds) bounds
    the waits on the hosts, with a margin for the runner to report.
    """
    # A host may signal its parent. Where the runner is PID 1 of its namespace (the
    # "namespaces" sandbox), only a signal it handles reaches it: Ctrl-C's. The grader
    # stops its children with SIGKILL.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    deadline = time.monotonic() + max(float(spec.get("timeout", 600)) - 10.0, 1.0)
    export = here / "export"
    os.chdir(here / "submission")
    sources = {p: p.read_text(encoding="utf-8") for p in sorted(Path("tests").glob("*.py"))}
    _preimport(sources)
    seal_path(spec.get("mode", "process"))
    questions = {}
    for path, source in sources.items():
        cases = []

        def test_case(name=None, points=None, hidden=False, _cases=cases, **_):
            def collect(fn):
                _cases.append((name, points, fn))
                return fn

            return collect

        stub = types.ModuleType("otter.test_files")
        stub.test_case = test_case
        sys.modules["otter"] = types.ModuleType("otter")
        sys.modules["otter.test_files"] = stub
        scope = {"__name__": f"recheck_{path.stem}"}
        exec(compile(source, str(path), "exec"), scope)
        file_points = scope.get("points")
        given = sum(p for _, p, _ in cases if p is not None)
        unset = [c for c in cases if c[1] is None]
        share = ((file_points if file_points is not None else 1) - given) / max(len(unset), 1)
        name = scope.get("name", path.stem)
        kernel = spec.get("passed", {}).get(name, {})
        host = Host(export, deadline)
        score, possible, tests = 0.0, 0.0, {}
        try:
            for i, (label, points, test) in enumerate(cases):
                worth = float(points if points is not None else share)
                code = test.__code__
                names = code.co_varnames[: code.co_argcount]
                case_name = label or test.__name__
                passed = False
                if kernel.get(label or f"{name} - {i + 1}") is not False:  # otter's name
                    try:
                        test(*(host.get(n) for n in names))
                        passed = True
                    except Exception as exc:  # noqa: BLE001  (a failing or missing answer)
                        _report(f"{name} {case_name}: {type(exc).__name__}: {exc}")
                possible += worth
                score += worth if passed else 0.0
                tests[case_name] = passed
        finally:
            host.close()
        total = float(file_points) if file_points is not None else possible
        questions[name] = {"score": score, "possible": total, "tests": tests}
    return {"questions": questions}
