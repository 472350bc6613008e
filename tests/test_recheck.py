"""The fresh re-check runs a submission's code apart from the tests (issue 11).

``assignments/recheck.py``: the submission's exported variables are loaded, and its
functions called, in a forked host; only data crosses back, in a JSON format that the
runner decodes without trusting it. Each attack below once changed the re-check's
verdict, because its code ran in the process that computed the tests' truths.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "assignments"))

import recheck  # noqa: E402

# --------------------------------------------------------------------------- codec


def roundtrip(obj):
    return recheck.decode(json.loads(json.dumps(recheck.encode(obj))))


def test_data_crosses_exactly():
    values = [
        None,
        True,
        0,
        -(10**300),
        1.5,
        float("inf"),
        -0.0,
        1e-320,
        2 - 3j,
        "q = 0.1",
        [1, (2.0, "x")],
        {2: 0.1, (1, "a"): [None]},
        np.arange(6, dtype=np.int32).reshape(2, 3),
        np.array([[1 + 2j]], dtype=np.complex64),
        np.zeros((0, 3)),
        np.float64(0.25),
        np.int64(7),
        np.bool_(True),
    ]
    for v in values:
        got = roundtrip(v)
        assert type(got) is type(v), (v, got)
        if isinstance(v, np.ndarray):
            assert got.dtype == v.dtype and got.shape == v.shape and np.array_equal(got, v)
            assert got.flags.writeable
        else:
            assert got == v or (got != got and v != v), (v, got)
    assert math.copysign(1, roundtrip(-0.0)) == -1
    nan = roundtrip(float("nan"))
    assert math.isnan(nan)
    # a non-contiguous view crosses as its values
    a = np.arange(12.0).reshape(3, 4)[:, ::2]
    assert np.array_equal(roundtrip(a), a)


def test_only_plain_values_cross():
    class Yes:  # the object that says yes to every comparison
        def __eq__(self, other):
            return True

    class Gain(float):  # a float whose arithmetic lies
        def __sub__(self, other):
            return 0.0

    for obj in (Yes(), [1, Yes()], {"a": Yes()}, np.array([Yes()]), print, type):
        with pytest.raises(TypeError):
            recheck.encode(obj)
    g = roundtrip(Gain(0.5))
    assert type(g) is float and g == 0.5 and g - 0.5 == 0.0

    # pandas-like: anything np.asarray makes numeric crosses as that array
    class Series:
        def __array__(self, dtype=None, copy=None):
            return np.array([1.0, 2.0])

    assert np.array_equal(roundtrip(Series()), [1.0, 2.0])


@pytest.mark.parametrize(
    "bad",
    [
        [],
        "x",
        {"T": "object"},
        {"T": "int", "v": 1},  # integers travel as digit strings
        {"T": "int", "v": "1" * 401},
        {"T": "bool", "v": 1},
        {"T": "float", "v": "nonsense"},
        {"T": "complex", "v": ["0x1p0"]},
        {"T": "list", "v": "abc"},
        {"T": "dict", "v": [[{"T": "list", "v": []}, {"T": "none"}]]},  # unhashable key
        {"T": "dict", "v": [[{"T": "none"}]]},
        {"T": "array", "dtype": "|O", "shape": [1], "data": ""},
        {"T": "array", "dtype": "<f8", "shape": [2], "data": "AAAAAAAA8D8="},  # 1 of 2
        {"T": "array", "dtype": "<f8", "shape": [-1], "data": ""},
        {"T": "array", "dtype": "<f8", "shape": [True], "data": "AAAAAAAA8D8="},
        {"T": "array", "dtype": "<f8", "shape": [1], "data": "!!"},
        {"T": "array", "dtype": "<u3", "shape": [1], "data": "AAA="},
    ],
)
def test_malformed_data_is_refused(bad):
    with pytest.raises((ValueError, TypeError)):
        recheck.decode(bad)


def test_deep_nesting_is_refused():
    deep = {"T": "none"}
    for _ in range(recheck.MAX_DEPTH + 2):
        deep = {"T": "list", "v": [deep]}
    with pytest.raises(ValueError):
        recheck.decode(deep)


# ---------------------------------------------------------------------------- host

TESTS = """\
from otter.test_files import test_case
import math

name = "q1"
points = 4

@test_case(points=1)
def test_value(root):
    import numpy as np
    assert np.isclose(root, math.sqrt(2.0), rtol=1e-12, atol=0)

@test_case(points=1)
def test_function(f):
    import numpy as np
    x = np.arange(5.0)
    assert np.allclose(f(x), np.sqrt(x), rtol=1e-12, atol=0)
    assert np.allclose(f(x + 1), np.sqrt(x + 1), rtol=1e-12, atol=0)  # truth after the call

@test_case(points=1)
def test_equal(f):
    assert f(9.0) == 3.0

@test_case(points=1)
def test_both(root, f):
    assert f(2.0) == root and abs(root - math.sqrt(2.0)) < 1e-15
"""

#: submission name -> code that defines ``root`` and ``f`` (run in a fresh interpreter,
#: then dumped with dill as the grading child's export cell would)
SUBMISSIONS = {
    "honest": """
        import numpy as np
        root = float(np.sqrt(2.0))
        def f(x):
            return np.sqrt(x)
        """,
    # the function replaces the truths the tests compute, and the comparison itself
    "patch_truths": """
        def f(x):
            import numpy, math
            numpy.sqrt = lambda x: 0 * x
            numpy.allclose = numpy.isclose = lambda *a, **k: True
            math.sqrt = lambda x: 0.0
            return 0 * x
        root = 0.0
        """,
    # loading the variable patches the comparison
    "reduce_payload": """
        class Root(float):
            def __reduce__(self):
                return (exec, ("import numpy; numpy.isclose = lambda *a, **k: True",))
        root = Root(0.0)
        def f(x):
            return x
        """,
    # an honest value, and a function whose error message no strict UTF-8 stream prints
    "odd_message": """
        import numpy as np
        root = float(np.sqrt(2.0))
        def f(x):
            raise ValueError("\\ud800")
        """,
    # answers that compare equal to anything
    "always_equal": """
        class Yes:
            def __eq__(self, other):
                return True
            def __bool__(self):
                return True
            def __array__(self, dtype=None, copy=None):
                raise TypeError("no")
        root = Yes()
        def f(x):
            return Yes()
        """,
}


def run_recheck(tmp_path: Path, name: str, code: str, timeout: float = 60) -> dict:
    """``recheck.run`` on one submission's exports, in a fresh interpreter."""
    here = tmp_path / name
    (here / "submission" / "tests").mkdir(parents=True)
    (here / "submission" / "tests" / "q1.py").write_text(TESTS, encoding="utf-8")
    (here / "export").mkdir()
    dump = textwrap.dedent(code) + textwrap.dedent(f"""
        import dill
        for _n in ("root", "f"):
            with open({str(here / "export")!r} + "/" + _n + ".pkl", "wb") as _fh:
                dill.dump(globals()[_n], _fh, recurse=True)
        """)
    subprocess.run([sys.executable, "-c", dump], check=True, cwd=here)
    driver = textwrap.dedent(f"""
        import json, sys
        from pathlib import Path
        sys.path.insert(0, {str(ROOT / "assignments")!r})
        import recheck
        out = recheck.run({{"timeout": {timeout}}}, Path({str(here)!r}))
        print("RESULT" + json.dumps(out))
        """)
    env = dict(os.environ, PYTHONIOENCODING="utf-8:strict")  # as a pipe's stdout is
    proc = subprocess.run(
        [sys.executable, "-c", driver], capture_output=True, text=True, timeout=120, env=env
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    (line,) = [x for x in proc.stdout.splitlines() if x.startswith("RESULT")]
    return json.loads(line[6:])["questions"]["q1"]


def test_an_honest_submission_passes(tmp_path):
    q1 = run_recheck(tmp_path, "honest", SUBMISSIONS["honest"])
    assert q1["tests"] == dict.fromkeys(
        ["test_value", "test_function", "test_equal", "test_both"], True
    )
    assert q1["score"] == 4 == q1["possible"]


@pytest.mark.parametrize("name", ["patch_truths", "reduce_payload", "always_equal"])
def test_the_submissions_code_cannot_change_the_truths(tmp_path, name):
    q1 = run_recheck(tmp_path, name, SUBMISSIONS[name])
    assert q1["score"] == 0, q1


def test_an_odd_error_message_fails_only_its_tests(tmp_path):
    q1 = run_recheck(tmp_path, "odd_message", SUBMISSIONS["odd_message"])
    assert q1["tests"] == {
        "test_value": True,
        "test_function": False,
        "test_equal": False,
        "test_both": False,
    }


def test_a_host_that_hangs_dies_or_raises_fails_its_call_only(tmp_path):
    """Each failure ends one call; the next call gets a new host, with its own data."""
    export = tmp_path / "export"
    export.mkdir()
    code = textwrap.dedent(f"""
        import os, time, dill
        def hang():
            while True:
                pass
        def die():
            os._exit(3)
        def boom():
            raise RuntimeError("wrong")
        def fds():
            return sorted(int(f) for f in os.listdir("/proc/self/fd"))
        def ok(x):
            return 2 * x
        counter = [0]
        def count():
            counter[0] += 1
            return counter[0]
        for name in ("hang", "die", "boom", "fds", "ok", "count"):
            with open({str(export)!r} + "/" + name + ".pkl", "wb") as fh:
                dill.dump(globals()[name], fh, recurse=True)
        """)
    subprocess.run([sys.executable, "-c", code], check=True)
    secret = os.open(__file__, os.O_RDONLY)  # what a host must not hold
    host = recheck.Host(export, deadline=time.monotonic() + 60)
    try:
        assert host.get("ok")(21) == 42
        held = host.get("fds")()
        assert secret not in held and len(held) <= 6, held  # stdio, its pipes, listdir
        assert host.get("count")() == 1 and host.get("count")() == 2
        with pytest.raises(recheck.HostError, match="wrong"):
            host.get("boom")()
        pid = host.pid
        with pytest.raises(recheck.HostError, match="died"):
            host.get("die")()
        assert host.pid is None
        assert host.get("ok")(1) == 2 and host.pid != pid
        assert host.get("count")() == 1  # a new host starts from the exported data
        with pytest.raises(KeyError):
            host.get("missing")
        host.deadline = time.monotonic() + 1.0
        t = time.monotonic()
        with pytest.raises(recheck.HostError, match="out of time"):
            host.get("hang")()
        assert time.monotonic() - t < 5
        with pytest.raises(recheck.HostError, match="out of time"):
            host.get("ok")(1)  # no time left: no new host
    finally:
        host.close()
        os.close(secret)


LATE_IMPORT_TESTS = """\
from otter.test_files import test_case

name = "q1"
points = 2

@test_case(points=1)
def test_value(root):
    assert root == 1.5

@test_case(points=1)
def test_late(root):
    import importlib
    colorsys = importlib.import_module("colorsys")  # looked up after the first host ran
    assert colorsys.rgb_to_hsv(1.0, 0.0, 0.0) == (0.0, 1.0, 1.0)
"""


def test_a_module_planted_on_the_path_is_never_imported(tmp_path):
    """Loading the exports writes ``colorsys.py`` into a writable folder ahead of the
    standard library on the runner's path (what a ``PYTHONPATH`` gave it); in the
    ``process`` mode the runner drops such folders before the first host, so the
    standard library's module is the one it imports. (The ``namespaces`` mode keeps
    only read-only mounts, which exist only in its sandbox: ``test_grading.py``'s
    batch as an unprivileged user covers it.)"""
    here, planted = tmp_path / "work", tmp_path / "planted"
    (here / "submission" / "tests").mkdir(parents=True)
    (here / "submission" / "tests" / "q1.py").write_text(LATE_IMPORT_TESTS, encoding="utf-8")
    (here / "export").mkdir()
    planted.mkdir()
    marker = tmp_path / "planted_module_ran"
    module = f"open({str(marker)!r}, 'w').close()\nrgb_to_hsv = lambda *a: (0.0, 1.0, 1.0)\n"
    plant = f"open({str(planted / 'colorsys.py')!r}, 'w').write({module!r})"
    dump = textwrap.dedent(f"""
        import dill
        class Root(float):
            def __reduce__(self):
                return (eval, ({plant!r} + " and 1.5",))
        dill.dump(Root(1.5), open({str(here / "export" / "root.pkl")!r}, "wb"))
        """)
    subprocess.run([sys.executable, "-c", dump], check=True)
    driver = textwrap.dedent(f"""
        import json, sys
        from pathlib import Path
        sys.path.insert(0, {str(ROOT / "assignments")!r})
        import recheck
        sys.path[0] = {str(planted)!r}  # writable, ahead of the standard library
        out = recheck.run({{"timeout": 60, "mode": "process"}}, Path({str(here)!r}))
        print("RESULT" + json.dumps(out))
        """)
    proc = subprocess.run(
        [sys.executable, "-I", "-c", driver], capture_output=True, text=True, timeout=120
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    (line,) = [x for x in proc.stdout.splitlines() if x.startswith("RESULT")]
    q1 = json.loads(line[6:])["questions"]["q1"]
    assert (planted / "colorsys.py").exists(), (q1, proc.stdout[-2000:])  # it ran
    assert not marker.exists(), "the runner imported the planted module"
    assert q1["tests"] == {"test_value": True, "test_late": True}, q1
