"""The assignments' tests cannot be fooled by shape, and their messages can be acted on.

Issue 21 found an array of shape ``(0, n)`` passing a hidden test (``np.allclose``
broadcasts it against anything), and issue 24 a wrong ``printed_rate`` passing A's
public check. Here, for every answer that a test of the three assignments takes as an
argument (a value or a function), the answer is replaced by

* ``empty``: an array with a zero-length leading axis, ``(0,) + shape``, which
  broadcasts against the right answer;
* ``shape``: the right values with a leading axis of length 1, ``(1,) + shape``, which
  also broadcasts;
* ``nan``: NaNs of the right shape;

(a function answer returns its right value so spoiled). The answer must then earn
nothing: every test that takes it fails, so its question loses exactly the points of
those tests. The other tests of the question, which check its other answers, keep
theirs (a blank or broken part does not zero the parts next to it), and so do the
other questions.

The tests are the ones ``otter assign`` writes into the autograder zip, run by otter's
own test runner (``ExceptionTestFile.run``: what grading runs in the kernel, and
otter's scoring), against the namespace of the solutions notebook, executed once in
this process; all of them pass on it. Each question's tests take only that question's
answers (asserted below), and otter passes a test nothing but its arguments: replacing
one answer leaves every test that does not take it, in its question and in the
others, exactly as it was, so only the tests that take it are run again. Grading a
notebook per answer and kind with ``grade.py`` instead would cost about 90 notebooks of
10-18 CPU seconds each; the grader's own path is covered by ``test_assignments.py``
(the solutions and the blank student version, through ``grade.py`` and its re-check).
"""

from __future__ import annotations

import math
import os
import sys
import warnings
import zipfile
from collections.abc import Callable
from pathlib import Path

import nbformat
import numpy as np
import pytest

with warnings.catch_warnings():
    # otter-grader 7.0 passes traitlets types where instances are expected, on import
    warnings.simplefilter("ignore", DeprecationWarning)
    from otter.test_files.exception_test import ExceptionTestFile

sys.path.insert(0, str(Path(__file__).resolve().parent))

import built_assignments as ba  # noqa: E402  (tests/built_assignments.py)

FOLDERS = ("a_dmoc", "b_modal", "c_mpc")
KINDS = ("empty", "shape", "nan")
_SOLVED: dict[str, tuple[dict, dict[str, ExceptionTestFile], Path]] = {}


def spoil(value: object, kind: str) -> object:
    """``value`` as an empty array, with an extra leading axis, or NaN-filled."""
    if callable(value):
        return lambda *args, **kwargs: spoil(value(*args, **kwargs), kind)
    if isinstance(value, dict):
        return {} if kind == "empty" else {k: spoil(v, kind) for k, v in value.items()}
    x = np.asarray(value, dtype=float)
    if kind == "empty":
        return np.empty((0, *x.shape))
    if kind == "shape":
        return x[None]
    return np.full(x.shape, np.nan)


def solved(folder: str, tmp_path_factory: pytest.TempPathFactory):
    """``(namespace of the solutions, question -> test file, work folder)``, once per run."""
    if folder not in _SOLVED:
        _, solutions, zip_path = ba.built(folder, tmp_path_factory)
        work = tmp_path_factory.mktemp(f"checks-{folder}")
        with zipfile.ZipFile(zip_path) as zf:
            zf.extractall(work / "zip")
        (work / "scenario.toml").write_bytes(
            (work / "zip" / "files" / "scenario.toml").read_bytes()
        )
        tests = {
            p.stem: ExceptionTestFile.from_file(str(p))
            for p in sorted((work / "zip" / "tests").glob("q*.py"))
        }
        namespace: dict = {"__name__": "__main__"}
        cwd = Path.cwd()
        os.chdir(work)  # the notebook reads "scenario.toml"
        try:
            for cell in nbformat.read(solutions, as_version=4).cells:
                if cell.cell_type == "code" and "otter" not in cell.source:
                    if "grader." not in cell.source:
                        exec(compile(cell.source, "<solutions>", "exec"), namespace)
        finally:
            os.chdir(cwd)
        _SOLVED[folder] = (namespace, tests, work)
    return _SOLVED[folder]


def arguments(test_file: ExceptionTestFile) -> set[str]:
    return {a for tc in test_file.test_cases for a in tc.body._get_func_params()}


def grade(test_file: ExceptionTestFile, env: dict, work: Path) -> float:
    cwd = Path.cwd()
    os.chdir(work)
    try:
        test_file.run(env)
    finally:
        os.chdir(cwd)
    return test_file.score


def failures(test_file: ExceptionTestFile) -> dict[str, str]:
    return {r.test_case.name: r.message for r in test_file.test_case_results if not r.passed}


@pytest.mark.parametrize("folder", FOLDERS)
def test_spoiled_answers_score_zero_on_their_question(folder, tmp_path_factory):
    env, tests, work = solved(folder, tmp_path_factory)
    owner: dict[str, str] = {}
    for q, tf in tests.items():
        for name in arguments(tf):
            assert name not in owner, f"{name} is an argument of {owner[name]} and {q}"
            owner[name] = q
        assert grade(tf, env, work) == tf.possible, f"{folder} {q}: {failures(tf)}"
    wrong = []
    for name, q in sorted(owner.items()):
        assert name in env, f"{folder}: the solutions define no {name}"
        # The tests that do not take `name` get the very arguments they passed with
        # above, so only the tests that take it run again: each must fail.
        tf = tests[q]
        takes = [tc for tc in tf.test_cases if name in tc.body._get_func_params()]
        sub = ExceptionTestFile(tf.name, tf.path, takes, all_or_nothing=tf.all_or_nothing)
        sub.source = tf.source  # for otter's messages, which quote the failing line
        for kind in KINDS:
            score = grade(sub, {**env, name: spoil(env[name], kind)}, work)
            if score != 0 or len(failures(sub)) != len(takes):
                kept = sorted(set(tc.name for tc in takes) - set(failures(sub)))
                wrong.append(f"{q} {name} {kind}: {score} points kept, by {kept}")
            for test, message in failures(sub).items():
                # the test's own message, not a stray exception
                said = message.partition("\nAssertionError: ")[2]
                if len(said) < 20:
                    wrong.append(f"{q} {name} {kind}: {test} says only {message[-200:]!r}")
    assert not wrong, "spoiled answers kept points:\n" + "\n".join(wrong)


def test_a_sign_slip_gets_a_message_with_the_value_and_the_tolerance(tmp_path_factory):
    env, tests, work = solved("a_dmoc", tmp_path_factory)
    right: Callable = env["dmoc_residual"]

    def printed_sign(arm, q, u, h, alpha, v_start=0.0, v_end=0.0):
        """The residual with the printed (29g)-(29i) spring sign: the K terms flipped."""
        flipped = type(arm)(mass=arm.mass, damping=arm.damping, stiffness=0.0)
        r = right(flipped, q, u, h, alpha, v_start, v_end)
        K, q = arm.stiffness, np.asarray(q, dtype=float)
        q_a = (1 - alpha) * q[:-1] + alpha * q[1:]
        spring = np.zeros_like(r)  # the derived K terms are +K q; the printed ones -K q
        spring[:-1] += (1 - alpha) * K * q_a
        spring[1:] += alpha * K * q_a
        return r - spring

    tf = tests["q1"]
    assert grade(tf, {**env, "dmoc_residual": printed_sign}, work) == 0
    public = [r for r in tf.test_case_results if not r.test_case.hidden]
    assert len(public) == 1 and not public[0].passed
    message = public[0].message.splitlines()[-1]
    # e.g. "Fig. 2 optimum: max |r| = 3.85 at k = 1 (10b); it must be below 0.0462 ..."
    assert "max |r| = " in message and "at k = " in message and "must be below" in message
    found = float(message.split("max |r| = ")[1].split()[0])
    bound = float(message.split("must be below ")[1].split()[0])
    assert found > bound > 0, message


def test_a_wrong_printed_rate_fails_the_public_check_and_loses_q3(tmp_path_factory):
    env, tests, work = solved("a_dmoc", tmp_path_factory)
    tf = tests["q3"]
    # the average rate ln(q_300 / q_0) / T of the printed-sign flow: about 6.044, not 2 pi
    average = math.log(env["q_printed"][-1] / env["q_printed"][0]) / 3.0
    assert 6.0 < average < 6.1
    score = grade(tf, {**env, "printed_rate": average}, work)
    assert not tf.passed_all_public, "the public check passes a wrong printed_rate"
    (msg,) = [r.message for r in tf.test_case_results if not r.passed and not r.test_case.hidden]
    assert f"printed_rate = {average:.4g}" in msg and "within 1 %" in msg, msg
    # what is left is derived_peak's share, a third of the question
    assert score == tf.possible / 3 == 1.0, (score, failures(tf))
