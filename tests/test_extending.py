"""``docs/extending.md`` runs, and the hook it shows in ``wb.simulate`` holds.

Every ```` ```python ```` block of the guide is executed, section (``## ``) by section:
the blocks of a section in order, in one namespace, each section on its own (a section
starts with its own imports), so that a failure names its section and block. The
guide's own asserts are the checks (closed forms, a second method, a built-in piece
that must agree).

The hook the guide's policy section relies on, ``wb.simulate(..., policy=callable)``,
is tested here too: a callable that holds the actuator still is the built-in
``"fixed"`` policy to the bit, and bad arguments are refused with a clear error.
"""

from __future__ import annotations

import dataclasses
import re
import sys
import types
from pathlib import Path

import numpy as np
import pytest

import workbench as wb

GUIDE = Path(__file__).resolve().parents[1] / "docs" / "extending.md"


def sections() -> dict[str, list[tuple[int, str]]]:
    """The guide's ``##`` sections, each with its python blocks and their first lines."""
    text = GUIDE.read_text(encoding="utf-8")
    out: dict[str, list[tuple[int, str]]] = {}
    title = None
    for m in re.finditer(r"^## ([^\n]+)$|^```python\n(.*?)^```$", text, flags=re.M | re.S):
        if m.group(1) is not None:
            title = m.group(1).strip()
        else:
            line = text.count("\n", 0, m.start()) + 2
            out.setdefault(title, []).append((line, m.group(2)))
    return out


SECTIONS = sections()


def test_the_guide_covers_every_extension_point():
    titles = " ".join(SECTIONS)
    for topic in ("Dirichlet", "reaction term", "arm", "actuator shape", "plant", "policy"):
        assert topic in titles, topic
    assert "domain" in titles
    # wb.simulate takes the bar's scenario only: the domain section (the plate, issue 25)
    # runs its pieces directly, and says so.
    assert all(
        any("wb.simulate(" in code for _, code in blocks)
        for title, blocks in SECTIONS.items()
        if "domain" not in title
    ), "every section but the domain's uses its piece in wb.simulate"


@pytest.mark.parametrize("title", list(SECTIONS))
def test_section_runs_and_its_checks_hold(title, monkeypatch):
    # A module of its own, as a script would be (dataclasses look their module up).
    module = types.ModuleType(f"extending_section_{list(SECTIONS).index(title)}")
    monkeypatch.setitem(sys.modules, module.__name__, module)
    for line, code in SECTIONS[title]:
        exec(compile(code, f"{GUIDE.name}:{line}", "exec"), module.__dict__)


@pytest.fixture(scope="module")
def small():
    return dataclasses.replace(wb.paper_scenario(), plant_resolution=51)


def test_a_callable_policy_that_holds_still_is_the_fixed_policy(small):
    path = np.full(small.horizon, 0.3)
    calls = []

    def hold(step, x, u_prev):
        calls.append((step, x.shape, u_prev))
        return path

    mine = wb.simulate(small, 12, policy=hold)
    fixed = wb.simulate(small, 12, policy="fixed", position=0.3)
    assert mine.cost == fixed.cost and np.array_equal(mine.u, fixed.u)
    assert np.array_equal(mine.position, fixed.position) and mine.decisions == ()
    assert [c[0] for c in calls] == list(range(12))
    assert calls[0][1] == (small.n_modes,) and calls[0][2] == 0.0
    assert [c[2] for c in calls[1:]] == list(mine.u[:-1]), "u_prev is the last input"


def test_a_callable_policy_has_its_decisions_recorded(small):
    class Record:
        decisions = ["a", "b"]

        def __call__(self, step, x, u_prev):
            return np.full(small.horizon, 0.7)

    assert wb.simulate(small, 3, policy=Record()).decisions == ("a", "b")


def test_bad_policies_are_refused(small):
    with pytest.raises(ValueError, match=r"policy must be one of .* or a callable"):
        wb.simulate(small, 3, policy="greedy")
    with pytest.raises(ValueError, match="position is only used with policy='fixed'"):
        wb.simulate(small, 3, policy=lambda i, x, u: np.full(small.horizon, 0.3), position=0.3)
    with pytest.raises(ValueError, match="position"):  # outside the bar: the MPC says so
        wb.simulate(small, 3, policy=lambda i, x, u: np.full(small.horizon, 1.5))
