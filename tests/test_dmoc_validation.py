"""Bad input and infeasible bounds for the DMOC part: clear errors, never NaNs."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import workbench as wb
from workbench.dmoc.integrator import integrate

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
    # Both sides infinite bounds nothing and is refused: "no bound" is None.
    if low == math.inf or high == -math.inf or (math.isinf(low) and math.isinf(high)):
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


@pytest.mark.parametrize(
    ("argument", "value"),
    [
        ("force_bounds", (-math.inf, math.inf)),
        ("force_bounds", (math.inf, math.inf)),
        ("force_bounds", True),
        ("force_bounds", "9"),
        ("force_bounds", ("-9", "9")),
        ("velocity_bounds", (-math.inf, math.inf)),
        ("dt", "0.016"),
        ("start", True),
        ("steps", 25.0),
        ("alpha", "0.5"),
    ],
)
def test_open_both_sides_bools_and_strings_are_refused_by_name(argument, value):
    with pytest.raises(ValueError, match=argument):
        build(**{argument: value})


@pytest.mark.parametrize(("field", "value"), [("mass", True), ("mass", "1000"), ("damping", "0")])
def test_arm_refuses_bools_and_numeric_strings_as_type_errors(field, value):
    kwargs = dict(mass=1000.0, damping=0.01, stiffness=20.0) | {field: value}
    with pytest.raises(TypeError, match=field):
        wb.Arm(**kwargs)


# --------------------------------------------------------------------------------------
# Scaling: extreme masses and steps solve, checked against exact optima
# --------------------------------------------------------------------------------------
def inertia_optimum(mass, distance, dt, steps):
    r"""The exact discrete optimum of the midpoint DMOC rest-to-rest transfer of a pure
    inertia (C = K = 0), derived by hand, with the continuous Gramian optimum J_c.

    With node momenta :math:`p_{k+1} = p_k + h u_k` (:math:`p_0 = p_N = 0`) the midpoint
    equations make :math:`q_N - q_0` the trapezoid integral of the piecewise-linear
    :math:`p/M`, which is exact. The discrete problem is the continuous one restricted
    to piecewise-constant controls: :math:`\min \tfrac12 h\|u\|^2` s.t.
    :math:`\sum u_k = 0`, :math:`h^2 \sum_k (N/2 - k - \tfrac12) u_k = M D`. Its solution
    is :math:`u_k = \lambda (N/2 - k - \tfrac12)` with
    :math:`\lambda = 12 M D / (h^2 N (N^2 - 1))`, so the cost is
    :math:`J_c\, N^2/(N^2 - 1)` and the peak :math:`6 M D / (h^2 N (N + 1))`.
    """
    from workbench.reference.arm import min_energy_cost

    J_c = min_energy_cost(wb.Arm(mass), 0.0, 0.0, distance, 0.0, steps * dt)
    return J_c * steps**2 / (steps**2 - 1), 6 * mass * distance / (dt**2 * steps * (steps + 1))


def test_inertia_optimum_formula_matches_the_closed_form_continuous_cost():
    # J_c = 6 M^2 D^2 / T^3 for the rest-to-rest double integrator: checks the reference.
    J, _ = inertia_optimum(2.0, 0.5, 0.1, 10)
    assert math.isclose(J * (100 - 1) / 100, 6 * 4.0 * 0.25 / 1.0**3, rel_tol=1e-10)


@settings(max_examples=40, deadline=None)
@given(
    log_mass=st.floats(-3.0, 12.0),
    log_dt=st.floats(-7.0, 0.0),
    steps=st.integers(2, 40),
    distance=st.floats(0.01, 1.0),
    factor=st.sampled_from([1.01, 2.0, 10.0, 100.0, None]),
)
def test_scaled_dmoc_solves_extreme_arms_to_the_exact_optimum(
    log_mass, log_dt, steps, distance, factor
):
    mass, dt = 10.0**log_mass, 10.0**log_dt
    J, peak = inertia_optimum(mass, distance, dt, steps)
    bound = None if factor is None else factor * peak
    tr = wb.build_dmoc(wb.Arm(mass), 0.2, 0.2 + distance, steps, dt, force_bounds=bound)
    sol = tr.solve()
    # The bound lies above the unconstrained peak, so the optimum is the unbounded one.
    assert math.isclose(sol.cost, J, rel_tol=1e-6), (sol.cost, J)
    assert math.isclose(np.max(np.abs(sol.u)), peak, rel_tol=1e-5)
    if bound is not None:
        assert np.max(np.abs(sol.u)) <= bound * (1 + 1e-7)
    assert sol.q[0] == pytest.approx(0.2, abs=1e-9) and sol.q[-1] == pytest.approx(
        0.2 + distance, abs=1e-9
    )


def _tight(tr):
    """Solve the readable, unscaled problem directly at tight tolerances."""
    tr.problem.solve(
        solver="CLARABEL", tol_gap_abs=1e-12, tol_gap_rel=1e-12, tol_feas=1e-12, tol_ktratio=1e-10
    )
    assert tr.problem.status == "optimal"
    return float(tr.problem.value), np.array(tr.u.value)


@settings(max_examples=25, deadline=None)
@given(
    log_mass=st.floats(-3.0, 12.0),
    log_dt=st.floats(-7.0, 0.0),
    omega_T=st.floats(0.0, 4.0),
    damping_T=st.floats(0.0, 1.0),
    alpha=st.sampled_from([0.0, 0.5, 1.0]),
)
def test_scaled_dmoc_of_a_stiff_damped_arm_matches_its_unit_twin(
    log_mass, log_dt, omega_T, damping_T, alpha
):
    """A transfer of an extreme arm equals, in units of D, T, F, the transfer of an O(1)
    arm, which is well-conditioned and is solved unscaled at tight tolerance."""
    steps, D = 20, 0.3
    mass, dt = 10.0**log_mass, 10.0**log_dt
    T = steps * dt
    arm = wb.Arm(mass, damping=mass * damping_T / T, stiffness=mass * (omega_T / T) ** 2)
    F = D * (arm.mass / T**2 + arm.damping / T + arm.stiffness)
    sol = wb.build_dmoc(arm, 0.0, D, steps, dt, alpha=alpha).solve()
    # The twin: D = T = 1 and M + C + K = 1, so its own scales are all 1.
    twin = wb.Arm(mass * D / (T**2 * F), arm.damping * D / (T * F), arm.stiffness * D / F)
    J1, u1 = _tight(wb.build_dmoc(twin, 0.0, 1.0, steps, 1.0 / steps, alpha=alpha))
    np.testing.assert_allclose(sol.u / F, u1, rtol=1e-5, atol=1e-6 * np.max(np.abs(u1)))
    assert math.isclose(sol.cost / (T * F**2), J1, rel_tol=1e-5)


def test_infeasible_hint_reports_the_unbounded_peak_force():
    tr = build(force_bounds=1000.0)
    with pytest.raises(wb.InfeasibleError, match="peaks at") as info:
        tr.solve()
    assert "force_bounds" in info.value.hint


@pytest.mark.parametrize(
    ("mass", "dt", "factor"),
    [(1e9, 0.016, None), (1e12, 0.016, None), (1000.0, 1e-6, None), (1000.0, 0.016, 10.0)],
)
def test_the_issue_s_false_infeasibilities_now_solve(mass, dt, factor):
    """Reported infeasible before the QP was scaled: a heavy arm, a tiny step, and a force
    bound 10x the one needed (while 2x and 100x solved)."""
    steps, distance = 25, 0.2
    J, peak = inertia_optimum(mass, distance, dt, steps)
    arm = wb.Arm(mass)
    bound = None if factor is None else factor * peak
    sol = wb.build_dmoc(arm, 0.1, 0.3, steps, dt, force_bounds=bound).solve()
    assert math.isclose(sol.cost, J, rel_tol=1e-6)
