"""The modal MPC (26), (28), (29a)–(29f) against independent truth.

* without inequality constraints: the closed-form batch least-squares plan of
  :mod:`workbench.reference.mpc` (numpy KKT solve, tail summed over 4000 extra steps);
* the terminal cost: the open-loop tail summed term by term, and scipy's discrete
  Lyapunov solver;
* the slack: the hard-constrained problem and its multipliers;
* the condensed formulation: the sparse one;
* the recompilation: CVXPY's own solving chain, which must not run again on re-solves.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg as sla

from workbench.core.errors import InfeasibleError, SolveError
from workbench.modal.galerkin import modal_model
from workbench.modal.pde import ReactionDiffusion
from workbench.mpc.build import build_mmpc
from workbench.mpc.solution import MMPCSolution
from workbench.mpc.sparse import terminal_weights
from workbench.reference.mpc import batch_lq_mpc, open_loop_tail

N, Q, R = 50, 100.0, 0.01
U_BOUNDS, X_BOUNDS, ZETA_C = (-9.0, 9.0), (-1.0, 2.0), 0.41
TIGHT = {"tol_gap_abs": 1e-11, "tol_gap_rel": 1e-11, "tol_feas": 1e-11}


@pytest.fixture(scope="module")
def model():
    return modal_model(ReactionDiffusion(kappa=0.15, eta=1.6631), n_modes=15, dt=0.016)


@pytest.fixture(scope="module")
def x_sin(model):
    """Modal coordinates of the paper's x(0) = sin(πζ)."""
    return model.project(lambda z: np.sin(np.pi * z))


def paper_mpc(model, **kw):
    args = {
        "horizon": N,
        "Q": Q,
        "R": R,
        "u_bounds": U_BOUNDS,
        "x_bounds": X_BOUNDS,
        "constraint_point": ZETA_C,
    }
    args.update(kw)
    return build_mmpc(model, **args)


# -- the problem is DPP and reads like the paper ---------------------------------------------
@pytest.mark.parametrize("formulation", ["sparse", "condensed"])
@pytest.mark.parametrize("cost_modes", ["all", "slow"])
def test_problem_is_dpp(model, formulation, cost_modes):
    mpc = paper_mpc(model, formulation=formulation, cost_modes=cost_modes, du_max=2.0)
    assert mpc.problem.is_dcp(dpp=True)
    assert mpc.horizon == N and mpc.model is model


def test_sparse_problem_has_the_paper_variables_and_parameters(model):
    mpc = paper_mpc(model, du_weight=0.1)
    shapes = {v.name(): v.shape for v in mpc.problem.variables()}
    assert shapes["x"] == (15, N + 1) and shapes["u"] == (N,) and shapes["epsilon"] == (N,)
    params = {p.name(): p.shape for p in mpc.problem.parameters()}
    assert params["x0"] == (15,) and params["B"] == (15, N)
    for name in ("Q", "R", "slack_weight", "du_weight", "u_prev", "u_min", "u_max", "S"):
        assert name in params


# -- without inequality constraints it is batch least squares --------------------------------
@pytest.mark.parametrize("formulation", ["sparse", "condensed"])
@pytest.mark.parametrize(
    ("cost_modes", "du_weight"), [("all", 0.0), ("all", 0.5), ("slow", 0.0), ("slow", 0.5)]
)
def test_unconstrained_plan_is_batch_least_squares(model, formulation, cost_modes, du_weight):
    # no input bounds, no point constraint (so no slacks); the terminal equality (29f)
    # is an equality and stays, in the MPC and in the closed-form KKT solve alike
    x0 = model.project(lambda z: np.sin(np.pi * z) + 0.3 * z)
    q = np.linspace(0.1, 0.3, N)  # the actuator moves inside the horizon
    mpc = build_mmpc(
        model, N, Q, R, None, None, None, du_weight=du_weight, cost_modes=cost_modes,
        formulation=formulation, solver_opts=TIGHT,
    )  # fmt: skip
    sol = mpc.solve(x0, q, u_prev=0.7)
    ref = batch_lq_mpc(
        model.A, model.B(q), x0, Q, R, model.n_unstable, cost_modes, du_weight, u_prev=0.7
    )
    assert sol.ok
    assert sol.cost == pytest.approx(ref.cost, rel=1e-6)
    np.testing.assert_allclose(sol.u, ref.u, rtol=0, atol=1e-6 * np.abs(ref.u).max())
    np.testing.assert_allclose(sol.x, ref.x, rtol=0, atol=1e-6 * np.abs(ref.x).max())
    np.testing.assert_array_equal(sol.slack, np.zeros(N))


def test_long_horizon_blocks_of_B_give_the_same_plan(model):
    """For N·n > 750 the per-step input vectors are split in blocks; nothing else changes."""
    horizon = 120
    x0 = model.project(lambda z: np.sin(np.pi * z) + 0.3 * z)
    q = np.linspace(0.1, 0.9, horizon)
    mpc = build_mmpc(model, horizon, Q, R, None, None, None, solver_opts=TIGHT)
    assert [p.shape for p in mpc.B_blocks] == [(15, 50), (15, 50), (15, 20)]
    sol = mpc.solve(x0, q)
    ref = batch_lq_mpc(model.A, model.B(q), x0, Q, R, model.n_unstable)
    assert sol.cost == pytest.approx(ref.cost, rel=1e-6)
    np.testing.assert_allclose(sol.u, ref.u, rtol=0, atol=1e-6 * np.abs(ref.u).max())


# -- the terminal cost is the exact tail ------------------------------------------------------
def test_terminal_weights_are_the_summed_open_loop_tail(model):
    w = terminal_weights(model)
    assert np.all(w[model.slow] == 0)
    rng = np.random.default_rng(4)
    for _ in range(5):
        xN = rng.normal(size=model.n_modes)
        tail = open_loop_tail(model.A[model.fast], xN[model.fast])
        assert xN @ (w * xN) == pytest.approx(tail, rel=1e-10)
    # and the diagonal solution of P = A^T P A + I
    Af = np.diag(model.A[model.fast])
    P = sla.solve_discrete_lyapunov(Af.T, np.eye(Af.shape[0]))
    np.testing.assert_allclose(np.diag(w[model.fast]), P, rtol=1e-10, atol=1e-12)


def test_plan_cost_is_the_infinite_horizon_cost(model, x_sin):
    """cost = Σ_{i<N} Q‖x_i‖² + R u_i² + Q Σ_{k≥0} ‖a^k x_N‖², recomputed from the plan."""
    mpc = build_mmpc(model, N, Q, R, U_BOUNDS, None, None, solver_opts=TIGHT)
    sol = mpc.solve(0.5 * x_sin, 0.1)
    x = model.simulate(0.5 * x_sin, sol.u, 0.1)  # re-simulate the planned inputs
    assert np.abs(x[model.slow, N]).max() < 1e-8  # (29f)
    stage = Q * np.sum(x[:, :N] ** 2) + R * np.sum(sol.u**2)
    tail = Q * open_loop_tail(model.A[model.fast], x[model.fast, N])
    assert sol.cost == pytest.approx(stage + tail, rel=1e-9)


# -- the slack is exact -----------------------------------------------------------------------
def hard_and_soft(model, x0, **kw):
    hard = paper_mpc(model, slack_weight=math.inf, solver_opts=TIGHT).solve(x0, 0.1)
    soft_mpc = paper_mpc(model, solver_opts=TIGHT, **kw)
    return hard, soft_mpc, soft_mpc.solve(x0, 0.1)


def max_multiplier(model, x0):
    mpc = paper_mpc(model, slack_weight=math.inf, solver_opts=TIGHT)
    assert mpc.solve(x0, 0.1).ok
    return max(float(np.max(np.abs(c.dual_value))) for c in mpc.point_constraints)


def test_slack_is_zero_when_the_point_constraint_can_be_met(model, x_sin):
    x0 = 0.8 * x_sin  # the lower bound x(0.41) >= -1 binds, yet can be met
    mu = max_multiplier(model, x0)
    assert mu > 1.0  # active: it changes the plan
    hard, soft_mpc, soft = hard_and_soft(model, x0)
    assert hard.ok and soft.ok
    assert soft.slack.max() < 1e-8
    assert soft.cost == pytest.approx(hard.cost, rel=1e-8)
    np.testing.assert_allclose(soft.u, hard.u, atol=1e-5)
    assert hard.constraint_value.min() == pytest.approx(X_BOUNDS[0], abs=1e-7)


def test_slack_threshold_is_the_largest_multiplier(model, x_sin):
    """An exact penalty needs ρ above the hard problem's multipliers, and only that."""
    x0 = 0.8 * x_sin
    mu = max_multiplier(model, x0)
    below = paper_mpc(model, slack_weight=0.5 * mu, solver_opts=TIGHT).solve(x0, 0.1)
    above = paper_mpc(model, slack_weight=2.0 * mu, solver_opts=TIGHT).solve(x0, 0.1)
    assert below.slack.max() > 1e-6
    assert above.slack.max() < 1e-8


def test_slack_is_positive_only_when_it_must_be(model, x_sin):
    # from sin(πζ), zeroing the unstable modes in 0.8 time units with |u| <= 9 at 0.1
    # drives x(0.41) below -1: the hard problem is infeasible, the soft one is not
    hard, _, soft = hard_and_soft(model, x_sin)
    assert hard.status == "infeasible" and hard.cost == math.inf
    assert soft.ok and soft.slack.max() > 1e-3
    lo, hi = X_BOUNDS
    cv = soft.constraint_value[1:]
    np.testing.assert_allclose(np.maximum(lo - cv, cv - hi).clip(0), soft.slack, atol=1e-7)


# -- condensed agrees with sparse -------------------------------------------------------------
CASES = {
    "paper": {},
    "binding": {"scale": 0.8},
    "infeasible point constraint": {"scale": 1.0},
    "moving actuator": {"positions": np.linspace(0.1, 0.3, N)},
    "du limit and weight": {"du_max": 1.5, "du_weight": 0.2, "u_prev": -3.0, "scale": 0.3},
    "slow cost": {"cost_modes": "slow", "scale": 0.5},
}


@pytest.mark.parametrize("case", list(CASES))
def test_condensed_agrees_with_sparse(model, x_sin, case):
    kw = dict(CASES[case])
    x0 = kw.pop("scale", 0.5) * x_sin
    positions = kw.pop("positions", 0.1)
    u_prev = kw.pop("u_prev", 0.0)
    sols = [
        paper_mpc(model, formulation=f, solver_opts=TIGHT, **kw).solve(x0, positions, u_prev)
        for f in ("sparse", "condensed")
    ]
    sparse, condensed = sols
    assert sparse.ok and condensed.ok
    assert condensed.cost == pytest.approx(sparse.cost, rel=1e-6)
    np.testing.assert_allclose(condensed.u, sparse.u, atol=1e-6 * np.abs(sparse.u).max())
    np.testing.assert_allclose(condensed.x, sparse.x, atol=1e-6 * np.abs(sparse.x).max())
    np.testing.assert_allclose(condensed.slack, sparse.slack, atol=1e-6)


# -- bounds hold ------------------------------------------------------------------------------
@pytest.mark.parametrize("formulation", ["sparse", "condensed"])
def test_plan_respects_input_bounds_and_rate_limit(model, x_sin, formulation):
    mpc = paper_mpc(model, du_max=1.0, formulation=formulation)
    sol = mpc.solve(0.3 * x_sin, 0.1, u_prev=-2.0)
    assert sol.ok
    assert np.all(np.abs(sol.u) <= 9.0 + 1e-7)
    du = np.diff(np.concatenate([[-2.0], sol.u, [0.0]]))  # Δu_i, i = 0..N, u_N = 0
    assert np.all(np.abs(du) <= 1.0 + 1e-7)
    np.testing.assert_allclose(sol.x[:, 0], 0.3 * x_sin, atol=1e-12)
    assert np.abs(sol.x[model.slow, N]).max() < 1e-7  # (29f)


# -- re-solves reuse the compilation ----------------------------------------------------------
@pytest.mark.parametrize("formulation", ["sparse", "condensed"])
def test_resolve_does_not_recompile(model, x_sin, formulation, monkeypatch):
    mpc = paper_mpc(model, formulation=formulation)
    mpc.solve(0.5 * x_sin, 0.1)
    prob = mpc.problem
    first_compile = prob.compilation_time
    program = prob._cache.param_prog  # CVXPY's cached parametrized program
    chain = prob._cache.solving_chain
    assert program is not None
    calls = []
    original = chain.apply
    monkeypatch.setattr(chain, "apply", lambda *a, **k: calls.append(1) or original(*a, **k))

    resolves = []
    for x0, q in [(0.4 * x_sin, 0.1), (0.4 * x_sin, 0.3), (0.2 * x_sin, np.linspace(0.1, 0.7, N))]:
        assert mpc.solve(x0, q).ok
        resolves.append(prob.compilation_time)
    mpc.update(Q=50.0, R=0.1, u_bounds=(-8.0, 8.0), x_bounds=(-0.5, 1.5))
    assert mpc.solve(0.4 * x_sin, 0.1).ok
    resolves.append(prob.compilation_time)

    assert calls == []  # the reduction chain never ran again
    assert prob._cache.param_prog is program  # the same compiled program was reused
    # the measured compile times, for the record: a re-solve only applies parameters
    print(f"{formulation}: first compile {first_compile * 1e3:.1f} ms, re-solves", resolves)


def test_update_changes_the_solution_like_a_rebuild(model, x_sin):
    mpc = paper_mpc(model)
    mpc.solve(0.5 * x_sin, 0.1)
    updated = mpc.update(Q=10.0, R=0.1, u_bounds=(-7.0, 7.0)).solve(0.5 * x_sin, 0.1)
    rebuilt = paper_mpc(model, Q=10.0, R=0.1, u_bounds=(-7.0, 7.0)).solve(0.5 * x_sin, 0.1)
    assert updated.cost == pytest.approx(rebuilt.cost, rel=1e-7)
    assert np.abs(updated.u).max() <= 7.0 + 1e-7


# -- infeasible problems say so ---------------------------------------------------------------
@pytest.mark.parametrize("formulation", ["sparse", "condensed"])
def test_actuator_on_a_node_of_an_unstable_mode_is_infeasible(model, x_sin, formulation):
    x0 = x_sin.copy()
    x0[1] = 0.1  # mode 1, cos(πζ), is unstable and has its node at ζ = 0.5
    mpc = paper_mpc(model, formulation=formulation)
    sol = mpc.solve(x0, 0.5)
    assert sol.status == "infeasible"
    assert sol.cost == math.inf and not sol.ok
    assert sol.u is None and sol.x is None and sol.slack is None
    with pytest.raises(InfeasibleError, match="node") as err:
        sol.raise_for_status()
    assert err.value.status == "infeasible" and "u_bounds" in err.value.hint
    with pytest.raises(InfeasibleError):
        _ = sol.first_input
    assert mpc.solve(x0, 0.1).ok  # the same problem is fine off the node


def test_too_tight_input_bounds_are_infeasible(model, x_sin):
    sol = paper_mpc(model, u_bounds=(-0.1, 0.1)).solve(x_sin, 0.1)
    assert sol.status == "infeasible" and sol.cost == math.inf
    with pytest.raises(InfeasibleError, match="widen u_bounds"):
        sol.raise_for_status()


@pytest.mark.filterwarnings("ignore:Solution may be inaccurate")
def test_solver_failure_is_a_solve_error(model, x_sin):
    sol = paper_mpc(model, solver_opts={"max_iter": 1}).solve(0.5 * x_sin, 0.1)
    assert not sol.ok and sol.cost == math.inf and sol.u is None
    with pytest.raises(SolveError) as err:
        sol.raise_for_status()
    assert not isinstance(err.value, InfeasibleError)


def test_solution_fields(model, x_sin):
    sol = paper_mpc(model).solve(0.5 * x_sin, 0.1)
    assert isinstance(sol, MMPCSolution) and sol.ok and sol.status == "optimal"
    assert sol.u.shape == (N,) and sol.x.shape == (15, N + 1) and sol.slack.shape == (N,)
    assert sol.constraint_value.shape == (N + 1,)
    np.testing.assert_allclose(sol.constraint_value, model.profile(sol.x, [ZETA_C])[0])
    assert sol.first_input == sol.u[0] and isinstance(sol.first_input, float)
    assert sol.solve_time > 0 and sol.raise_for_status() is sol
    np.testing.assert_allclose(sol.t, 0.016 * np.arange(N + 1))
    assert sol.u_bounds == U_BOUNDS and sol.x_bounds == X_BOUNDS


# -- bad input --------------------------------------------------------------------------------
BAD_BUILDS = [
    ({"horizon": 0}, "horizon"),
    ({"horizon": 2.5}, "horizon"),
    ({"Q": -1.0}, "Q"),
    ({"R": 0.0}, "R"),
    ({"R": -1.0}, "R"),
    ({"u_bounds": (9.0, -9.0)}, "u_bounds"),
    ({"x_bounds": (2.0, -1.0)}, "x_bounds"),
    ({"constraint_point": 1.5}, "constraint_point"),
    ({"constraint_point": -0.1}, "constraint_point"),
    ({"constraint_point": None}, "constraint_point"),
    ({"slack_weight": 0.0}, "slack_weight"),
    ({"du_weight": -1.0}, "du_weight"),
    ({"du_max": 0.0}, "du_max"),
    ({"cost_modes": "fast"}, "cost_modes"),
    ({"formulation": "dense"}, "formulation"),
    ({"solver": "NOPE"}, "solver"),
]


@pytest.mark.parametrize(("kw", "name"), BAD_BUILDS)
def test_bad_build_arguments_name_the_argument(model, kw, name):
    with pytest.raises(ValueError, match=name):
        paper_mpc(model, **kw)


def test_model_must_be_a_modal_model():
    with pytest.raises(ValueError, match="model"):
        build_mmpc("model", N, Q, R, U_BOUNDS, X_BOUNDS, ZETA_C)


@pytest.mark.parametrize(
    ("args", "name"),
    [
        ((np.zeros(14), 0.1), "x0"),
        ((np.zeros((15, 1)), 0.1), "x0"),
        ((np.full(15, np.nan), 0.1), "x0"),
        ((np.zeros(15), np.full(N - 1, 0.1)), "positions"),
        ((np.zeros(15), 1.2), "positions"),
        ((np.zeros(15), np.full(N, -0.1)), "positions"),
    ],
)
def test_bad_solve_arguments_name_the_argument(model, args, name):
    mpc = paper_mpc(model)
    with pytest.raises(ValueError, match=name):
        mpc.solve(*args)


def test_bad_update_arguments_name_the_argument(model):
    mpc = paper_mpc(model)
    for kw, name in [
        ({"Q": -1.0}, "Q"),
        ({"R": 0.0}, "R"),
        ({"u_bounds": (1.0, -1.0)}, "u_bounds"),
        ({"x_bounds": (-math.inf, 2.0)}, "x_bounds"),
        ({"du_max": 1.0}, "du_max"),
    ]:
        with pytest.raises(ValueError, match=name):
            mpc.update(**kw)


# -- the direct dense path ----------------------------------------------------------------
@pytest.fixture
def direct_solvers():
    """fast=True goes through qpsolvers; these tests use DAQP. Skip where not installed."""
    pytest.importorskip("qpsolvers")
    pytest.importorskip("daqp")


@pytest.mark.usefixtures("direct_solvers")
@pytest.mark.parametrize("case", list(CASES))
def test_fast_path_solves_the_same_problem(model, x_sin, case):
    kw = dict(CASES[case])
    x0 = kw.pop("scale", 0.5) * x_sin
    positions = kw.pop("positions", 0.1)
    u_prev = kw.pop("u_prev", 0.0)
    mpc = paper_mpc(model, formulation="condensed", solver="DAQP", **kw)
    fast = mpc.solve(x0, positions, u_prev, fast=True)
    # the reference: the same problem through CVXPY and Clarabel at tight tolerances
    ref = paper_mpc(model, formulation="condensed", solver_opts=TIGHT, **kw)
    slow = ref.solve(x0, positions, u_prev)
    assert fast.ok and fast.status == slow.status == "optimal"
    assert fast.cost == pytest.approx(slow.cost, rel=1e-8)
    np.testing.assert_allclose(fast.u, slow.u, atol=1e-6 * np.abs(slow.u).max())
    np.testing.assert_allclose(fast.slack, slow.slack, atol=1e-6)
    qp = mpc.condensed_qp(x0, positions, u_prev)
    c = sla.solve_triangular(qp.T, fast.u - qp.t, lower=True)  # u = U_x x0 + T c
    z = np.concatenate([c, fast.slack])
    np.testing.assert_allclose(qp.u_of(z), fast.u, atol=1e-12 * np.abs(fast.u).max())
    assert qp.cost(z) == pytest.approx(fast.cost, rel=1e-12)


@pytest.mark.usefixtures("direct_solvers")
def test_fast_path_reports_infeasible_through_cvxpy(model, x_sin):
    x0 = x_sin.copy()
    x0[1] = 0.1
    sol = paper_mpc(model, formulation="condensed", solver="DAQP").solve(x0, 0.5, fast=True)
    assert sol.status == "infeasible" and sol.cost == math.inf and sol.u is None


def test_fast_path_needs_the_condensed_formulation(model, x_sin):
    with pytest.raises(ValueError, match="condensed"):
        paper_mpc(model).solve(x_sin, 0.1, fast=True)


def test_quadratic_slack_penalty_alone_is_not_exact(model, x_sin):
    """The paper's ε^T Q ε by itself: the slack is positive although it need not be."""
    x0 = 0.8 * x_sin  # hard-feasible, the lower bound binds
    sol = paper_mpc(model, slack_weight=1e-9, slack_quadratic_weight=Q).solve(x0, 0.1)
    assert sol.ok and sol.slack.max() > 1e-3


def test_direct_path_checks_the_solvers_answer(model, x_sin):
    """The fast path accepts a point only with a KKT certificate: the optimum passes; a
    feasible but suboptimal point, and a point pushed past an input bound, are refused."""
    from workbench.mpc.fast import certify

    mpc = paper_mpc(model, formulation="condensed")
    x0 = 0.5 * x_sin
    sol = mpc.solve(x0, 0.1, fast=True)
    data = mpc._path(*mpc._check_positions(0.1))["data"]
    f, bl, bu, const = data.vectors(x0, 0.0, mpc._bounds())
    lo, hi = np.concatenate([data.lb, bl]), np.concatenate([data.ub, bu])
    qp = mpc.condensed_qp(x0, 0.1)
    c = sla.solve_triangular(qp.T, sol.u - qp.t, lower=True)
    z = np.concatenate([c, sol.slack])
    # multipliers from the reference KKT solve: least squares on the active rows
    rows = np.vstack([np.eye(data.nz), data.A])
    Az = rows @ z
    active = (np.abs(Az - lo) < 1e-7 * (1 + np.abs(lo))) | (
        np.abs(Az - hi) < 1e-7 * (1 + np.abs(hi))
    )
    lam = np.zeros(rows.shape[0])
    lam[active] = np.linalg.lstsq(rows[active].T, -(data.H @ z + f), rcond=None)[0]
    good = certify(data.H, f, data.A, lo, hi, z, lam, qp.cost(z))
    assert good.ok, good
    worse = z.copy()
    worse[5] += 1e-3  # still feasible (a tiny change of one c), no longer optimal
    assert not certify(data.H, f, data.A, lo, hi, worse, lam, qp.cost(worse)).ok
    pushed = z.copy()
    pushed[0] += 9.5 - sol.u[0]  # u_0 = 9.5 > u_max
    assert qp.u_of(pushed)[0] == pytest.approx(9.5)
    assert certify(data.H, f, data.A, lo, hi, pushed, lam, qp.cost(pushed)).primal > 1e-3
