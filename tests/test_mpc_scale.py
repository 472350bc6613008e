"""Every MMPC path is right at every scale of the state, relative to that scale.

The truths hold at the scale they are compared at:

* **joint homogeneity.** Scaling the state, the previous input, every bound, the Δu limit
  and the linear slack weight by :math:`s` scales the problem (26), (28), (29a)–(29f)
  exactly: the plan at scale :math:`s` is :math:`s` times the plan at scale 1 and the
  cost :math:`s^2` times. The truth is the scale-1 copy (states of size 1), the sparse
  problem solved by Clarabel at tolerance 1e-10.
* **homogeneity where no bound binds.** With the paper's fixed bounds and a small state,
  the plan at :math:`s x_0` is :math:`s` times the unbounded plan at :math:`x_0`, when
  that plan keeps every bound inactive.

Each path (the readable default, sparse with Clarabel's defaults; the certified solve,
sparse with Clarabel at :data:`~workbench.mpc.CERTIFIER_OPTS`; the condensed problem
through CVXPY; the fast path, condensed to DAQP) must agree with the truth: a plan it
calls optimal meets every constraint to 1e-6 relative to the scale (each step of the
model's own recursion, checked here), costs what the truth costs to 1e-6 relative, and reports
the cost this test recomputes from the plan to 1e-9 relative. An infeasible truth must
not be called optimal. There is no tolerance for a wrong ``"optimal"``.

The truth, and the certified solve, run without the cross-check against the fast path
(:data:`~workbench.mpc.problem.CROSS_CHECK_BYTES` set to 0): the truth must not lean on
the code it tests, and the certified solve acts alone where the fast path fails.
"""

from __future__ import annotations

import math
from functools import cache

import numpy as np
import pytest
from hypothesis import HealthCheck, Phase, assume, event, given, settings
from hypothesis import strategies as st

import workbench as wb
from workbench.mpc import problem as mmpc_problem
from workbench.mpc.problem import CERTIFIER_OPTS

TRUTH_OPTS = {"tol_gap_abs": 1e-10, "tol_gap_rel": 1e-10, "tol_feas": 1e-10}
ZETA_C = 0.41
PATHS = ("default", "certifier", "condensed", "fast")
#: The condensed problem through CVXPY compiles dense N x N parameters: short horizons only.
CONDENSED_CVXPY_HORIZON = 60


@cache
def model_of(n_modes: int):
    return wb.modal_model(wb.ReactionDiffusion(kappa=0.15, eta=1.6631), n_modes=n_modes, dt=0.016)


@cache
def problem(n_modes, horizon, structure, path):
    """One problem per structure (which bounds exist); values are set by ``update``."""
    has_u, x_kind, has_du = structure
    kw = {
        "u_bounds": (-1.0, 1.0) if has_u else None,
        "x_bounds": None if x_kind == "none" else (-1.0, 1.0),
        "constraint_point": None if x_kind == "none" else ZETA_C,
        "du_weight": 0.5,
        "du_max": 1.0 if has_du else None,
    }
    if x_kind == "hard":
        kw["slack_weight"] = math.inf
    if path in ("condensed", "fast"):
        kw["formulation"] = "condensed"
        kw["solver"] = "DAQP" if path == "fast" else "CLARABEL"
    elif path == "certifier":
        kw["solver_opts"] = CERTIFIER_OPTS
    elif path == "truth":
        kw["solver_opts"] = TRUTH_OPTS
    return wb.build_mmpc(model_of(n_modes), horizon, 1.0, 1.0, **kw)


def configured(case, path, s):
    """The problem of ``case`` at scale ``s`` (bounds, Δu limit and ρ times s)."""
    mpc = problem(case["n_modes"], case["horizon"], case["structure"], path)
    kw = {"Q": case["Q"], "R": case["R"], "du_weight": case["du_weight"]}
    if mpc.u_bounds is not None:
        kw["u_bounds"] = tuple(s * b for b in case["u_bounds"])
    if mpc.x_bounds is not None:
        kw["x_bounds"] = tuple(s * b for b in case["x_bounds"])
        if mpc.soft:
            kw["slack_weight"] = s * case["slack_weight"]
    if mpc.du_max is not None:
        kw["du_max"] = s * case["du_max"]
    return mpc.update(**kw)


def solve_alone(mpc, *args):
    """``mpc.solve(*args)`` without the cross-check against the fast path."""
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(mmpc_problem, "CROSS_CHECK_BYTES", -1)
        return mpc.solve(*args)


def recomputed_cost(mpc, sol, u_prev):
    """The cost (26) of the plan (u, x, ε) as reported, from its definition."""
    model, N = mpc.model, mpc.horizon
    u, x, eps = sol.u, sol.x, sol.slack
    a = model.A
    tail = np.zeros(model.n_modes)
    tail[model.fast] = 1.0 / (1.0 - a[model.fast] ** 2)  # Σ_k a^{2k} of a stable mode
    du = np.diff(u, prepend=u_prev, append=0.0)
    cost = mpc.Q * (np.sum(x[:, :N] ** 2) + tail @ x[:, N] ** 2)
    cost += mpc.R * u @ u + mpc.du_weight * du @ du
    if mpc.x_bounds is not None and mpc.soft:
        cost += mpc.slack_weight * eps.sum() + mpc.slack_quadratic_weight * eps @ eps
    return float(cost)


def violation(mpc, sol, x0, positions, u_prev, s):
    """Largest constraint violation of the plan (u, x, ε), relative to s: the equalities
    (x_0, each step of the model's own recursion, (29f)) against max(s, |x|), the
    bounds against s + |bound|."""
    model = mpc.model
    u, eps, x = sol.u, sol.slack, sol.x
    Bd = model.B(positions)
    steps = [x[:, i + 1] - model.A * x[:, i] - Bd[:, i] * u[i] for i in range(u.size)]
    worst = max(float(np.abs(x[:, 0] - x0).max()), float(np.abs(steps).max()))
    worst = max(worst, float(np.abs(x[model.slow, -1]).max()))  # (29f)
    worst /= max(s, float(np.abs(x).max()))

    def over(v, bound):
        return 0.0 if not math.isfinite(bound) else float(np.max(v - bound)) / (s + abs(bound))

    if mpc.u_bounds is not None:
        worst = max(worst, over(u, mpc.u_bounds[1]), over(-u, -mpc.u_bounds[0]))
    if mpc.du_max is not None:
        worst = max(worst, over(np.abs(np.diff(u, prepend=u_prev, append=0.0)), mpc.du_max))
    if mpc.x_bounds is not None:
        point = model.point_functional(ZETA_C) @ x[:, 1:]
        e = eps if mpc.soft else 0.0
        worst = max(worst, over(point - e, mpc.x_bounds[1]), over(-point - e, -mpc.x_bounds[0]))
        worst = max(worst, float(np.max(-eps)) / s)
    return worst


def assert_right(path, mpc, sol, truth_cost, x0, positions, u_prev, s):
    """``sol`` (at scale s) against the truth's cost ``truth_cost`` (at scale s)."""
    where = f"{path} at scale {s:.1e}: {sol.status}"
    if truth_cost is None:  # the truth is infeasible
        assert not sol.ok, f"{where}, but the truth is infeasible"
        return
    assert sol.ok, f"{where}, but the truth is optimal ({sol.hint})"
    assert violation(mpc, sol, x0, positions, u_prev, s) <= 1e-6, where
    assert abs(sol.cost - recomputed_cost(mpc, sol, u_prev)) <= 1e-9 * sol.cost, where
    assert abs(sol.cost - truth_cost) <= 1e-6 * truth_cost, (where, sol.cost, truth_cost)


def case_of(seed: int) -> dict:
    """One drawn case. Everything is drawn from ``seed`` by numpy, so that hypothesis's
    preference for simple values (scale 1, the shortest horizon) does not thin out the
    extremes: scales 1e-8 to 1e3 uniformly in the exponent, weights over five decades
    (Q) and five (R), horizons up to 400 (one draw in five above 100)."""
    rng = np.random.default_rng(seed)

    def pair(low, high):
        return (-rng.uniform(low, high), rng.uniform(low, high))

    return {
        "n_modes": int(rng.choice([3, 4, 4, 6])),
        "horizon": int(
            rng.choice([5, 12, 30, 50]) if rng.random() < 0.8 else rng.choice([120, 400])
        ),
        "structure": (
            bool(rng.random() < 0.7),
            str(rng.choice(["none", "soft", "hard"])),
            bool(rng.random() < 0.4),
        ),
        "Q": 10.0 ** rng.uniform(-2.0, 3.0),
        "R": 10.0 ** rng.uniform(-4.0, 1.0),
        "du_weight": float(rng.choice([0.0, 0.0, 1e-2, 1.0])),
        "u_bounds": pair(0.5, 20.0),
        "x_bounds": pair(0.2, 3.0),
        "du_max": rng.uniform(0.5, 5.0),
        "slack_weight": float(rng.choice([1e2, 1e5])),
        "exponent": rng.uniform(-8.0, 3.0),
        "seed": int(rng.integers(2**32)),
        "moving": bool(rng.random() < 0.5),
        "u_prev": rng.uniform(-1.0, 1.0),
    }


cases = st.integers(0, 2**32 - 1).map(case_of)


def state_and_positions(case):
    rng = np.random.default_rng(case["seed"])
    x0 = rng.standard_normal(case["n_modes"])
    x0 /= np.abs(x0).max()  # size 1
    N = case["horizon"]
    if case["moving"]:
        q = np.linspace(*rng.uniform(0.05, 0.95, 2), N)
    else:
        q = np.full(N, rng.uniform(0.05, 0.95))
    return x0, q


#: No shrinking: a failure is reported as drawn (shrinking re-solves for minutes).
PHASES = (Phase.explicit, Phase.reuse, Phase.generate)


@settings(
    max_examples=20,
    deadline=None,
    derandomize=True,
    phases=PHASES,
    suppress_health_check=[HealthCheck.too_slow],
)
@given(case=cases)
def test_every_path_is_right_at_every_scale(case):
    truth = check_every_path(case)
    assume(truth is not None)  # a truth that is itself unsure: skip
    event(f"truth {truth}, horizon {case['horizon']}, scale 1e{round(case['exponent'])}")


def check_every_path(case) -> str | None:
    """Check every path on ``case`` against the truth; the truth's status, or None (and
    nothing checked) where the truth itself is unsure."""
    s = 10.0 ** case["exponent"]
    x0, q = state_and_positions(case)
    u_prev = case["u_prev"]
    ref = solve_alone(configured(case, "truth", 1.0), x0, q, u_prev)
    if not (ref.ok or ref.status == "infeasible"):
        return None
    truth_cost = s * s * ref.cost if ref.ok else None
    for path in PATHS:
        if path == "condensed" and case["horizon"] > CONDENSED_CVXPY_HORIZON:
            continue
        mpc = configured(case, path, s)
        if path == "certifier":
            sol = solve_alone(mpc, s * x0, q, s * u_prev)
        else:
            sol = mpc.solve(s * x0, q, s * u_prev, fast=path == "fast")
        assert_right(path, mpc, sol, truth_cost, s * x0, q, s * u_prev, s)
    return ref.status


@settings(max_examples=8, deadline=None, derandomize=True, phases=PHASES)
@given(
    n_modes=st.sampled_from([4, 6, 15]),
    horizon=st.sampled_from([20, 50, 82, 120]),
    exponent=st.floats(-8.0, -3.0),
    seed=st.integers(0, 2**32 - 1),
)
def test_homogeneous_where_no_bound_binds(n_modes, horizon, exponent, seed):
    """The paper's weights and bounds: from a small state no bound binds, so every path
    gives s times the unbounded plan of the state of size 1, at s² times its cost."""
    model = model_of(n_modes)
    rng = np.random.default_rng(seed)
    x0 = rng.standard_normal(n_modes)
    x0 /= np.abs(x0).max()
    s = 10.0**exponent
    free = wb.build_mmpc(model, horizon, 100.0, 0.01, None, None, None, solver_opts=TRUTH_OPTS)
    ref = solve_alone(free, x0, 0.1)
    assert ref.ok
    point = model.point_functional(ZETA_C) @ ref.x
    assume(s * np.abs(ref.u).max() < 8.0 and -0.9 < s * point.min() and s * point.max() < 1.9)
    for path in PATHS:
        kw = {}
        if path in ("condensed", "fast"):
            if path == "condensed" and horizon > CONDENSED_CVXPY_HORIZON:
                continue
            kw = {"formulation": "condensed", "solver": "DAQP" if path == "fast" else "CLARABEL"}
        elif path == "certifier":
            kw = {"solver_opts": CERTIFIER_OPTS}
        mpc = wb.build_mmpc(model, horizon, 100.0, 0.01, (-9.0, 9.0), (-1.0, 2.0), ZETA_C, **kw)
        if path == "certifier":
            sol = solve_alone(mpc, s * x0, 0.1)
        else:
            sol = mpc.solve(s * x0, 0.1, fast=path == "fast")
        assert_right(path, mpc, sol, s * s * ref.cost, s * x0, np.full(horizon, 0.1), 0.0, s)
        # R‖u‖² makes the cost strongly convex: J(u) - J* >= R ‖u - u*‖² for a feasible u
        bound = math.sqrt(2e-6 * s * s * ref.cost / mpc.R)
        assert np.linalg.norm(sol.u - s * ref.u) <= bound, path


@pytest.mark.parametrize("exponent", [-9, -11, -13, -15])
def test_states_far_below_the_bounds_keep_the_homogeneous_optimum(exponent):
    """Where a closed loop ends (a one-mode model's state falls to 1e-14 in 30 samples):
    the slack's weight rho / s and the bounds / s of the fast path's units reach 1e19, and
    DAQP called the QP infeasible from 2.8e-11 on, the fallback returned a plan that cost
    6e10 times the optimum, and the readable default accepted Clarabel's 4.9e-9 for a
    cost of 1e-19. The truth: homogeneity, J(s x0) = s² J(x0), with J(x0) at x0 = 1e-3
    (every bound inactive there, so it holds at every smaller scale)."""
    model = model_of(1)
    paths = {
        "fast": wb.build_mmpc(
            model, 50, 100.0, 0.01, (-9.0, 9.0), (-1.0, 2.0), ZETA_C,
            formulation="condensed", solver="DAQP",
        ),
        "sparse": wb.build_mmpc(model, 50, 100.0, 0.01, (-9.0, 9.0), (-1.0, 2.0), ZETA_C),
    }  # fmt: skip
    ref = paths["fast"].solve(np.array([1e-3]), 0.5, fast=True)
    assert ref.ok and np.all(np.abs(ref.u) < 8.0)
    s = 10.0**exponent / 1e-3
    for name, mpc in paths.items():
        sol = mpc.solve(np.array([10.0**exponent]), 0.5, fast=name == "fast")
        assert sol.ok, (name, sol.status)
        assert abs(sol.cost - s * s * ref.cost) <= 1e-9 * s * s * ref.cost, name
        assert np.allclose(sol.u, s * ref.u, rtol=1e-6, atol=1e-6 * s * np.abs(ref.u).max())


@pytest.mark.parametrize(
    ("seed", "exponent"), [(11, -20.0), (12, -45.0), (13, -80.0), (14, -120.0), (15, -149.0)]
)
def test_every_path_is_right_far_below_the_drawn_scales(seed, exponent):
    """The drawn scales stop at 1e-8; the closed loop's states go on falling. Down to the
    fast path's smallest scale (2^-500, 3e-151) every path is right or says so, against
    the same truth: the problem scaled to size 1."""
    case = case_of(seed)
    case["exponent"] = exponent
    assert check_every_path(case) is not None  # these seeds' truths are sure
