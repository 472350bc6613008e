"""Bad input and infeasible bounds for the DMOC part: clear errors, never NaNs."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import workbench as wb
from workbench.dmoc import integrate

ARM = wb.Arm.scaled()
GOOD = dict(arm=ARM, start=0.1, end=0.3, steps=25, dt=0.016)


def build(**changes):
    return wb.build_dmoc(**(GOOD | changes))


# --------------------------------------------------------------------------------------
# The arm
# --------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("mass", 0.0),
        ("mass", -1.0),
        ("mass", math.inf),
        ("mass", math.nan),
        ("damping", -0.1),
        ("damping", math.nan),
        ("stiffness", -1.0),
        ("stiffness", math.inf),
        ("mass", "heavy"),
    ],
)
def test_arm_rejects_bad_fields_by_name(field, value):
    kwargs = dict(mass=1000.0, damping=0.01, stiffness=20.0) | {field: value}
    with pytest.raises(ValueError, match=field):
        wb.Arm(**kwargs)


def test_arm_is_frozen_and_scaled_arm_matches_fig2():
    arm = wb.Arm.scaled(10.0)
    assert (arm.mass, arm.damping, arm.stiffness) == (1000.0, 0.01, 20.0)
    with pytest.raises(AttributeError):
        arm.mass = 1.0  # type: ignore[misc]


@settings(max_examples=50, deadline=None)
@given(
    mass=st.floats(allow_nan=True, allow_infinity=True),
    damping=st.floats(allow_nan=True, allow_infinity=True),
    stiffness=st.floats(allow_nan=True, allow_infinity=True),
)
def test_arm_validation_property(mass, damping, stiffness):
    valid = {
        "mass": math.isfinite(mass) and mass > 0,
        "damping": math.isfinite(damping) and damping >= 0,
        "stiffness": math.isfinite(stiffness) and stiffness >= 0,
    }
    if all(valid.values()):
        wb.Arm(mass, damping, stiffness)
    else:
        first_bad = next(name for name, ok in valid.items() if not ok)
        with pytest.raises(ValueError, match=first_bad):
            wb.Arm(mass, damping, stiffness)


# --------------------------------------------------------------------------------------
# build_dmoc arguments
# --------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("argument", "value"),
    [
        ("alpha", -0.01),
        ("alpha", 1.5),
        ("alpha", math.nan),
        ("steps", 1),
        ("steps", 0),
        ("steps", 2.5),
        ("steps", True),
        ("dt", 0.0),
        ("dt", -0.016),
        ("dt", math.inf),
        ("start", math.nan),
        ("end", math.inf),
        ("v_start", math.nan),
        ("v_end", -math.inf),
        ("force_bounds", (10.0, -10.0)),
        ("force_bounds", (math.nan, 1.0)),
        ("force_bounds", (1.0, 2.0, 3.0)),
        ("force_bounds", -5.0),
        ("velocity_bounds", (0.5, -0.5)),
        ("velocity_bounds", "fast"),
    ],
)
def test_build_dmoc_rejects_bad_arguments_by_name(argument, value):
    with pytest.raises(ValueError, match=argument):
        build(**{argument: value})


def test_build_dmoc_rejects_a_non_arm():
    with pytest.raises(ValueError, match="arm"):
        build(arm=(1000.0, 0.01, 20.0))


@pytest.mark.parametrize("argument", ["start", "end", "v_start", "v_end"])
def test_solve_rejects_non_finite_overrides_by_name(argument):
    tr = build()
    with pytest.raises(ValueError, match=argument):
        tr.solve(**{argument: math.nan})


@settings(max_examples=40, deadline=None)
@given(alpha=st.floats(allow_nan=True, allow_infinity=True))
def test_alpha_outside_unit_interval_raises(alpha):
    if 0.0 <= alpha <= 1.0:
        return
    with pytest.raises(ValueError, match="alpha"):
        build(alpha=alpha, steps=3)


@settings(max_examples=15, deadline=None)
@given(alpha=st.floats(0.0, 1.0), steps=st.integers(2, 6))
def test_any_alpha_in_unit_interval_builds_a_dpp_problem(alpha, steps):
    tr = build(alpha=alpha, steps=steps)
    assert tr.problem.is_dcp(dpp=True)
    assert tr.q.shape == (steps + 1,) and tr.u.shape == (steps,)


@settings(max_examples=40, deadline=None)
@given(
    low=st.floats(allow_nan=False, allow_infinity=True),
    high=st.floats(allow_nan=False, allow_infinity=True),
)
def test_bounds_order_property(low, high):
    if low == math.inf or high == -math.inf:
        with pytest.raises(ValueError, match="force_bounds"):
            build(force_bounds=(low, high))
    elif low <= high:
        tr = build(force_bounds=(low, high), velocity_bounds=(low, high), steps=3)
        assert tr.force_bounds == (low, high)
    else:
        with pytest.raises(ValueError, match="force_bounds"):
            build(force_bounds=(low, high))
        with pytest.raises(ValueError, match="velocity_bounds"):
            build(velocity_bounds=(low, high))


def test_scalar_bound_means_symmetric_interval():
    tr = build(force_bounds=8000.0, velocity_bounds=0.9)
    assert tr.force_bounds == (-8000.0, 8000.0)
    assert tr.velocity_bounds == (-0.9, 0.9)


def test_integrate_rejects_bad_arguments_by_name():
    arm = wb.Arm(1.0, 0.0, 1.0)
    for kwargs, name in [
        (dict(alpha=2.0), "alpha"),
        (dict(dt=0.0), "dt"),
        (dict(steps=0), "steps"),
        (dict(q0=math.nan), "q0"),
        (dict(u=np.ones(3)), "u"),
    ]:
        args = dict(arm=arm, q0=1.0, v0=0.0, dt=0.1, steps=10) | kwargs
        with pytest.raises(ValueError, match=name):
            integrate(**args)


# --------------------------------------------------------------------------------------
# Infeasible bounds: an error that names the bound, never NaNs
# --------------------------------------------------------------------------------------
def test_too_small_force_bound_raises_naming_force_bounds():
    # Moving 0.2 in 0.4 s from rest to rest needs |u| >= 4 M d / T² = 5000 N even
    # bang-bang; 1000 N cannot do it.
    tr = build(force_bounds=(-1000.0, 1000.0))
    with pytest.raises(wb.InfeasibleError, match="force_bounds") as info:
        tr.solve()
    assert "velocity_bounds" not in str(info.value)
    assert info.value.status.startswith("infeasible")
    assert info.value.hint
    assert isinstance(info.value, ValueError) and isinstance(info.value, wb.SolveError)


def test_too_small_velocity_bound_raises_naming_velocity_bounds():
    # The mean velocity of the transfer is 0.2 / 0.4 = 0.5 > 0.3.
    tr = build(velocity_bounds=0.3)
    with pytest.raises(wb.InfeasibleError, match="velocity_bounds") as info:
        tr.solve()
    assert "force_bounds" not in str(info.value)


def test_infeasible_resolve_recovers_on_a_feasible_one():
    # The same compiled problem: a long move is infeasible, a short one is fine.
    tr = build(force_bounds=6000.0)
    with pytest.raises(wb.InfeasibleError, match="force_bounds"):
        tr.solve(start=0.1, end=0.9)
    sol = tr.solve(start=0.1, end=0.2)
    assert np.all(np.isfinite(sol.q)) and np.all(np.isfinite(sol.u))
    assert np.max(np.abs(sol.u)) <= 6000.0 * (1 + 1e-7)
