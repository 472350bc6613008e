"""Every MMPC path is right at every horizon, or says it cannot (issue 10).

The truth is the sparse problem (26)-(29) solved by Clarabel at tight tolerances. A path
"says it cannot" when its status is not optimal; then it must not report a plan.

* the paths: the default (sparse, Clarabel defaults), condensed + DAQP through CVXPY,
  and condensed + DAQP fast (``fast=True``), at horizons 1 to 600 and η up to 6.5;
* a hypothesis search over horizon, η and bounds;
* long horizons on the paper's problem, where the old condensed form returned
  "optimal" with costs 5× too high (the truth is 11 511.589 at N = 500 to 1000).
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, Phase, assume, example, given, settings
from hypothesis import strategies as st

import workbench as wb

TIGHT = {"tol_gap_abs": 1e-11, "tol_gap_rel": 1e-11, "tol_feas": 1e-11}
Q, R, ZETA_C = 100.0, 0.01, 0.41


def model_for(eta: float, n_modes: int = 6):
    return wb.modal_model(wb.ReactionDiffusion(kappa=0.15, eta=eta), n_modes=n_modes, dt=0.016)


def mpcs(model, horizon, u_bounds, x_bounds=(-1.0, 2.0), cvxpy_condensed=True, **kw):
    args = (model, horizon, Q, R, u_bounds, x_bounds, ZETA_C)
    out = {
        "truth": wb.build_mmpc(*args, solver_opts=TIGHT, **kw),
        "default": wb.build_mmpc(*args, **kw),
        "fast": wb.build_mmpc(*args, formulation="condensed", solver="DAQP", **kw),
    }
    if cvxpy_condensed:
        out["condensed DAQP"] = out["fast"]
    return out


def assert_right_or_says_so(truth, sol, name):
    """The 1e-6 rule of the issue: the true optimum, or a non-optimal status."""
    if sol.ok:
        assert truth.ok, f"{name}: optimal where the truth is {truth.status}"
        # 1e-6 relative; the absolute floor is the truth's own accuracy at a zero cost
        assert sol.cost == pytest.approx(truth.cost, rel=1e-6, abs=1e-8), name
        assert np.all(np.isfinite(sol.u)) and np.isfinite(sol.cost)
        lo, hi = truth.u_bounds
        assert np.all(sol.u >= lo - 1e-7 * (1 + abs(lo))) and np.all(
            sol.u <= hi + 1e-7 * (1 + abs(hi))
        )
    else:
        assert sol.status != "optimal" and sol.u is None and sol.cost == np.inf, name
        if truth.status == "infeasible":
            assert sol.status == "infeasible", f"{name} says {sol.status!r} for infeasible"


def solve_all(problems, x0, positions):
    truth = problems["truth"].solve(x0, positions)
    sols = {}
    for name, mpc in problems.items():
        if name == "truth":
            continue
        sols[name] = mpc.solve(x0, positions, fast=name == "fast")
    return truth, sols


@pytest.mark.parametrize(
    ("eta", "horizon", "u_max", "scale"),
    [
        (1.6631, 1, 9.0, 0.5),  # N = 1: (29f) has 2 rows for 1 input: infeasible
        (1.6631, 2, 9.0, 0.5),
        (1.6631, 20, 9.0, 1.0),
        (1.6631, 120, 9.0, 1.0),
        (6.5, 1, 50.0, 0.2),
        (6.5, 20, 50.0, 0.2),
        (6.5, 120, 9.0, 0.5),  # infeasible: three unstable modes, |u| <= 9
        (6.5, 200, 50.0, 0.2),
    ],
)
def test_every_path_is_right_or_says_so(eta, horizon, u_max, scale):
    model = model_for(eta)
    x0 = scale * model.project(lambda z: np.sin(np.pi * z))
    q = np.linspace(0.1, 0.3, horizon)  # the actuator moves inside the horizon
    truth, sols = solve_all(mpcs(model, horizon, (-u_max, u_max)), x0, q)
    for name, sol in sols.items():
        assert_right_or_says_so(truth, sol, name)
    if truth.ok:
        assert all(s.ok for s in sols.values())  # and here they all can


@pytest.mark.parametrize("horizon", [500, 600])
def test_paper_problem_at_long_horizons(horizon):
    """The issue's failing case: N = 500-600, 15 modes, the paper's start, fast DAQP."""
    model = model_for(1.6631, n_modes=15)
    x0 = model.project(lambda z: np.sin(np.pi * z))
    args = (model, horizon, Q, R, (-9.0, 9.0), (-1.0, 2.0), ZETA_C)
    truth = wb.build_mmpc(*args, solver_opts=TIGHT).solve(x0, 0.1)
    assert truth.ok and truth.cost == pytest.approx(11511.589, abs=1e-3)
    fast = wb.build_mmpc(*args, formulation="condensed", solver="DAQP").solve(x0, 0.1, fast=True)
    assert fast.ok and not fast.fallback  # certified by its own KKT check
    assert fast.cost == pytest.approx(truth.cost, rel=1e-8)
    np.testing.assert_allclose(fast.u, truth.u, atol=1e-5)
    assert fast.first_input == pytest.approx(-9.0, abs=1e-6)  # the old path applied -2.6


@settings(
    max_examples=12, deadline=None, derandomize=True,
    suppress_health_check=[HealthCheck.too_slow],
    phases=[Phase.explicit, Phase.generate],  # no shrinking: each example builds 3 MPCs
)  # fmt: skip
@given(
    horizon=st.integers(1, 60),
    eta=st.floats(0.0, 6.5),
    u_low=st.floats(-60.0, 0.0),
    u_width=st.floats(1e-3, 80.0),
    x_max=st.floats(0.2, 3.0),
    scale=st.floats(0.0, 1.0),
    position=st.floats(0.05, 0.95),
)
@example(  # CVXPY's DAQP answered 7.81e-8 where the optimum is 6.67e-8: now checked
    horizon=24, eta=1.1, u_low=-25.8169941317095, u_width=45.03176864911285,
    x_max=1.676049386223287, scale=1e-05, position=0.3233620990732315,
)  # fmt: skip
@example(  # a subnormal state: its cost s² underflowed, and the fast path divided by it
    horizon=33, eta=0.12181314168708204, u_low=-3.0, u_width=59.711352425022646,
    x_max=2.773557380169788, scale=2.225073858507e-311, position=0.08639956994720628,
)  # fmt: skip
@pytest.mark.filterwarnings("ignore::UserWarning")
def test_hypothesis_every_path_right_or_says_so(
    horizon, eta, u_low, u_width, x_max, scale, position
):
    model = model_for(eta, n_modes=5)
    x0 = scale * model.project(lambda z: np.cos(np.pi * z) + np.sin(np.pi * z))
    problems = mpcs(model, horizon, (u_low, u_low + u_width), (-x_max, x_max))
    truth, sols = solve_all(problems, x0, position)
    # Below about 1e-12 Clarabel's tight solve of the unscaled problem may itself fail
    # (solver_error) where the certified fast path answers: this truth cannot judge there,
    # and such a draw is skipped. Tiny states are the subject of tests/test_mpc_scale.py,
    # whose truth is the problem scaled to size 1.
    assume(truth.ok or truth.status == "infeasible")
    for name, sol in sols.items():
        assert_right_or_says_so(truth, sol, name)
    fast = sols["fast"]
    if truth.ok:
        assert fast.ok  # the certified fallback makes the fast path always answer


# -- non-finite numbers and statuses ---------------------------------------------------------
@pytest.fixture(scope="module")
def paper():
    model = model_for(1.6631, n_modes=15)
    x0 = model.project(lambda z: np.sin(np.pi * z))
    return model, x0


@pytest.mark.parametrize("path", ["sparse", "condensed", "fast"])
def test_huge_state_is_never_ok(paper, path):
    model, x0 = paper
    mpc = wb.build_mmpc(
        model, 50, Q, R, (-9, 9), (-1, 2), ZETA_C,
        formulation="sparse" if path == "sparse" else "condensed",
    )  # fmt: skip
    sol = mpc.solve(x0 * 1e300, 0.1, fast=path == "fast")
    assert not sol.ok and sol.u is None and sol.cost == np.inf
    with pytest.raises(wb.SolveError):
        _ = sol.first_input


def test_huge_previous_input_is_never_ok_with_nan(paper):
    model, x0 = paper
    mpc = wb.build_mmpc(
        model, 50, Q, R, (-9, 9), (-1, 2), ZETA_C, du_weight=0.1, formulation="condensed"
    )
    sol = mpc.solve(0.5 * x0, 0.1, u_prev=1e160, fast=True)
    assert not sol.ok
    if sol.u is not None:  # pragma: no cover - a plan would have to be finite
        assert np.isfinite(sol.cost) and np.isfinite(sol.first_input)


def test_huge_previous_input_without_du_terms_is_irrelevant(paper):
    """Without Δu weight or limit u_prev does not enter (26): the plan is the normal one."""
    model, x0 = paper
    mpc = wb.build_mmpc(model, 50, Q, R, (-9, 9), (-1, 2), ZETA_C, formulation="condensed")
    big, zero = mpc.solve(0.5 * x0, 0.1, 1e160, fast=True), mpc.solve(0.5 * x0, 0.1, fast=True)
    assert big.ok and big.cost == pytest.approx(zero.cost, rel=1e-12)


@pytest.mark.parametrize("path", ["sparse", "condensed", "fast"])
def test_lower_bound_just_above_zero_holds(paper, path):
    """u_bounds = (1e-6, 9) from x0 = 0: u = 0 violates the bound by 1e-6 and must not be
    returned (DAQP's default primal tolerance is 1e-6, the old fast path said "optimal"
    with u = 0). With only positive inputs at 0.1, where both unstable modes have
    φ_n(0.1) > 0, (29f) cannot hold: the truth is infeasible."""
    model, _ = paper
    kw = {} if path == "sparse" else {"formulation": "condensed", "solver": "DAQP"}
    mpc = wb.build_mmpc(model, 50, Q, R, (1e-6, 9.0), (-1, 2), ZETA_C, **kw)
    sol = mpc.solve(np.zeros(15), 0.1, fast=path == "fast")
    truth = wb.build_mmpc(model, 50, Q, R, (1e-6, 9.0), (-1, 2), ZETA_C, solver_opts=TIGHT)
    ref = truth.solve(np.zeros(15), 0.1)
    assert_right_or_says_so(ref, sol, path)
    assert ref.status == "infeasible" and sol.status == "infeasible"


def test_daqp_errors_go_to_the_certified_solve(paper, monkeypatch):
    """A DAQP exit other than optimal/infeasible (here cycling, -2) is not a status to
    report: the certified solve decides, and is counted."""
    from workbench.mpc import fast as mmpc_fast

    model, x0 = paper
    mpc = wb.build_mmpc(model, 50, Q, R, (-9, 9), (-1, 2), ZETA_C, formulation="condensed")
    original = mmpc_fast.DaqpPath.solve

    def cycling(self, f, bl, bu):
        z, lam, _, t, lo, hi = original(self, f, bl, bu)
        return z, lam, -2, t, lo, hi

    monkeypatch.setattr(mmpc_fast.DaqpPath, "solve", cycling)
    truth = wb.build_mmpc(model, 50, Q, R, (-9, 9), (-1, 2), ZETA_C, solver_opts=TIGHT)
    sol = mpc.solve(0.5 * x0, 0.1, fast=True)
    assert sol.fallback and mpc.fallbacks == 1
    assert sol.ok and sol.cost == pytest.approx(truth.solve(0.5 * x0, 0.1).cost, rel=1e-8)
    bad = x0.copy()
    bad[1] = 0.1  # actuator on the node of mode 1: infeasible
    sol = mpc.solve(bad, 0.5, fast=True)
    assert sol.fallback and sol.status == "infeasible" and mpc.fallbacks == 2


def test_an_uncertified_answer_is_replaced_and_counted_in_the_history(paper, monkeypatch):
    from workbench.loop import run as closed_loop
    from workbench.mpc import problem as mmpc_problem
    from workbench.mpc.fast import Certificate

    model, _ = paper
    mpc = wb.build_mmpc(model, 50, Q, R, (-9, 9), (-1, 2), ZETA_C, formulation="condensed")
    monkeypatch.setattr(mmpc_problem, "certify", lambda *a: Certificate(1.0, 0.0, 0.0))
    plant = wb.ModalPlant(model.pde, dt=0.016, n_modes=30)
    hist = closed_loop.simulate_fixed(
        mpc, plant, lambda z: np.sin(np.pi * z), 0.1, steps=4, fast=True
    )
    assert hist.fallbacks == 4 and all(s == "optimal" for s in hist.status)


def test_inaccurate_or_limited_plans_are_not_applied(paper):
    """OSQP with 5 iterations: either it says so (not ok), or the certified solve
    replaced its inaccurate answer; a plan past |u| <= 9 is never ok."""
    model, x0 = paper
    mpc = wb.build_mmpc(
        model, 50, Q, R, (-9, 9), (-1, 2), ZETA_C, solver="OSQP", solver_opts={"max_iter": 5}
    )
    for scale in (0.3, 0.8, 1.0):
        sol = mpc.solve(scale * x0, 0.1)
        if sol.ok:
            assert sol.fallback and np.abs(sol.u).max() <= 9.0 + 1e-7
        else:
            assert sol.status in ("user_limit", "optimal_inaccurate", "solver_error")
