"""Several actuators, each its own input (issue 26): ``build_mmpc(..., n_inputs=m)``."""

import numpy as np
import pytest
from hypothesis import HealthCheck, Phase, assume, given, settings
from hypothesis import strategies as st

import workbench as wb

TIGHT = {"tol_gap_abs": 1e-11, "tol_gap_rel": 1e-11, "tol_feas": 1e-11}
Q, R, ZETA_C = 100.0, 0.01, 0.41
pytestmark = pytest.mark.filterwarnings("ignore::UserWarning")


@pytest.fixture(scope="module")
def model():
    return wb.modal_model(wb.ReactionDiffusion(kappa=0.15, eta=1.6631), n_modes=6, dt=0.016)


def x0_of(model, scale=0.5):
    return scale * model.project(lambda z: np.sin(np.pi * z))


@pytest.mark.parametrize("kw", [{}, {"du_weight": 0.1, "du_max": 2.0}, {"du_weight": 0.3}])
def test_one_input_equals_the_scalar_path(model, kw):
    """n_inputs=1 (the multi-input code) equals n_inputs=None (today's) to 1e-12."""
    args = (model, 50, Q, R, (-9, 9), (-1, 2), ZETA_C)
    x0 = x0_of(model)
    old = wb.build_mmpc(*args, formulation="condensed", **kw)
    new = wb.build_mmpc(*args, formulation="condensed", n_inputs=1, **kw)
    path = np.linspace(0.1, 0.3, 50)
    for q, up in ((0.1, 0.3), (path, -1.0)):
        a = old.solve(x0, q, up, fast=True)
        b = new.solve(x0, np.reshape(q, (-1, 1)) if np.ndim(q) else [q], [up], fast=True)
        assert a.ok and b.ok and not a.fallback and not b.fallback
        assert b.cost == pytest.approx(a.cost, rel=1e-12)
        np.testing.assert_allclose(b.u[:, 0], a.u, rtol=0, atol=1e-9 * np.abs(a.u).max())


def test_one_input_equals_the_reference(model):
    """Without inequalities the plan is the closed-form batch LQ of workbench.reference."""
    from workbench.reference.mpc import batch_lq_mpc

    x0 = x0_of(model, 1e-3)
    mpc = wb.build_mmpc(model, 40, Q, R, None, None, None, formulation="condensed", n_inputs=1)
    sol = mpc.solve(x0, [0.1], fast=True)
    Bd = np.tile(model.B(0.1)[:, None], (1, 40))
    ref = batch_lq_mpc(model.A, Bd, x0, Q, R, model.n_unstable)
    assert sol.ok
    assert sol.cost == pytest.approx(ref.cost, rel=1e-9)
    np.testing.assert_allclose(sol.u[:, 0], ref.u, atol=1e-8 * np.abs(ref.u).max())


@settings(
    max_examples=8, deadline=None, derandomize=True,
    suppress_health_check=[HealthCheck.too_slow], phases=[Phase.explicit, Phase.generate],
)  # fmt: skip
@given(
    m=st.integers(1, 3),
    horizon=st.sampled_from([5, 20, 60, 200]),
    u_max=st.floats(2.0, 20.0),
    start=st.lists(st.floats(0.05, 0.95), min_size=3, max_size=3),
    speed=st.floats(-0.003, 0.003),
    du_weight=st.sampled_from([0.0, 0.05]),
)
def test_hypothesis_fast_path_agrees_with_clarabel(
    model, m, horizon, u_max, start, speed, du_weight
):
    q = np.clip(np.array(start[:m])[None, :] + speed * np.arange(horizon)[:, None], 0, 1)
    x0 = x0_of(model, 0.3)
    args = (model, horizon, Q, np.diag(R * np.arange(1, m + 1)), (-u_max, u_max), (-1, 2), ZETA_C)
    kw = {"du_weight": du_weight, "n_inputs": m}
    truth = wb.build_mmpc(*args, solver_opts=TIGHT, **kw).solve(x0, q)
    assume(truth.ok or truth.status == "infeasible")
    fast = wb.build_mmpc(*args, formulation="condensed", **kw).solve(x0, q, fast=True)
    if truth.ok:
        assert fast.ok
        assert fast.cost == pytest.approx(truth.cost, rel=1e-6)
        assert np.all(np.abs(fast.u) <= u_max * (1 + 1e-9))
    else:
        assert fast.status == "infeasible"


def test_two_at_one_place_are_one_with_the_summed_input(model):
    """Two actuators at 0.1 with R = r I, P = p I, bounds b each = one with r/2, p/2, 2b;
    the optimum splits equally."""
    x0 = x0_of(model)
    one = wb.build_mmpc(model, 50, Q, R / 2, (-9, 9), (-1, 2), ZETA_C, du_weight=0.05,
                        du_max=3.0, formulation="condensed")  # fmt: skip
    two = wb.build_mmpc(model, 50, Q, R, (-4.5, 4.5), (-1, 2), ZETA_C, du_weight=0.1,
                        du_max=1.5, formulation="condensed", n_inputs=2)  # fmt: skip
    a = one.solve(x0, 0.1, 0.4, fast=True)
    for fast in (True, False):
        b = two.solve(x0, [0.1, 0.1], [0.2, 0.2], fast=fast)
        assert a.ok and b.ok
        assert b.cost == pytest.approx(a.cost, rel=1e-8)
        np.testing.assert_allclose(b.u.sum(axis=1), a.u, atol=1e-6 * np.abs(a.u).max())
        np.testing.assert_allclose(b.u[:, 0], b.u[:, 1], atol=1e-6 * np.abs(a.u).max())


def test_second_bounded_to_zero_is_one_actuator(model):
    x0 = x0_of(model)
    one = wb.build_mmpc(model, 50, Q, R, (-9, 9), (-1, 2), ZETA_C, formulation="condensed")
    two = wb.build_mmpc(model, 50, Q, R, [(-9, 9), (0, 0)], (-1, 2), ZETA_C,
                        formulation="condensed", n_inputs=2)  # fmt: skip
    a = one.solve(x0, 0.1, fast=True)
    b = two.solve(x0, [0.1, 0.7], fast=True)
    assert a.ok and b.ok
    assert b.cost == pytest.approx(a.cost, rel=1e-9)
    np.testing.assert_allclose(b.u[:, 0], a.u, atol=1e-7 * np.abs(a.u).max())
    assert np.abs(b.u[:, 1]).max() <= 1e-9


def textbook(model, N, Rm, x0, q, u_bounds):
    """Dense prediction matrices by plain loops; the QP by cvxpy + Clarabel."""
    import cvxpy as cp

    n, m = model.n_modes, q.shape[1]
    a = model.A
    Bs = [model.B(q[i]) for i in range(N)]  # (n, m) each
    Phi = [np.eye(n)]
    Gam = [np.zeros((n, N * m))]
    for i in range(N):
        Phi.append(np.diag(a) @ Phi[-1])
        G = np.diag(a) @ Gam[-1]
        G[:, i * m : (i + 1) * m] += Bs[i]
        Gam.append(G)
    tail = np.zeros(n)
    tail[model.fast] = 1.0 / (1.0 - a[model.fast] ** 2)
    u = cp.Variable(N * m)
    cost = sum(cp.sum_squares(Phi[k] @ x0 + Gam[k] @ u) for k in range(N))
    xN = Phi[N] @ x0 + Gam[N] @ u
    cost = Q * (cost + cp.sum_squares(cp.multiply(np.sqrt(tail), xN)))
    cost += cp.quad_form(u, np.kron(np.eye(N), Rm))
    lo, hi = np.tile([b[0] for b in u_bounds], N), np.tile([b[1] for b in u_bounds], N)
    cons = [u >= lo, u <= hi, xN[model.slow] == 0]
    pr = cp.Problem(cp.Minimize(cost), cons)
    pr.solve(solver="CLARABEL", **TIGHT)
    return pr.value, u.value.reshape(N, m)


@pytest.mark.parametrize("m", [2, 3])
def test_condensed_qp_against_textbook(model, m):
    N = 25
    Rm = np.eye(m) * R + 0.002 * (np.ones((m, m)) - np.eye(m))
    q = np.linspace(0.1, 0.8, m)[None, :] + 0.002 * np.arange(N)[:, None]
    bounds = [(-6.0, 5.0 + j) for j in range(m)]
    x0 = x0_of(model)
    mpc = wb.build_mmpc(model, N, Q, Rm, bounds, None, None, formulation="condensed", n_inputs=m)
    sol = mpc.solve(x0, q, fast=True)
    value, u = textbook(model, N, Rm, x0, q, bounds)
    assert sol.ok and not sol.fallback
    assert sol.cost == pytest.approx(value, rel=1e-7)
    np.testing.assert_allclose(sol.u, u, atol=1e-4 * np.abs(u).max())
    qp = mpc.condensed_qp(x0, q)
    assert qp.P.shape[0] == N * m


@pytest.mark.parametrize(
    ("kw", "name"),
    [
        ({"R": np.array([[1.0, 2.0], [2.0, 1.0]])}, "R"),
        ({"R": np.eye(3)}, "R"),
        ({"du_weight": -np.eye(2)}, "du_weight"),
        ({"u_bounds": [(-1, 1)] * 3}, "u_bounds"),
        ({"du_max": [1.0, 2.0, 3.0]}, "du_max"),
    ],
)
def test_bad_input_names_the_argument(model, kw, name):
    args = {"R": R, "u_bounds": (-9, 9)} | kw
    with pytest.raises(ValueError, match=name):
        wb.build_mmpc(model, 10, Q, args.pop("R"), args.pop("u_bounds"), None, None,
                      n_inputs=2, **args)  # fmt: skip


def test_bad_positions_name_the_argument(model):
    mpc = wb.build_mmpc(model, 10, Q, R, (-9, 9), None, None, n_inputs=2, formulation="condensed")
    with pytest.raises(ValueError, match="positions"):
        mpc.solve(np.zeros(6), [0.1, 0.2, 0.3], fast=True)
    with pytest.raises(ValueError, match="u_prev"):
        mpc.solve(np.zeros(6), [0.1, 0.2], [1.0, 2.0, 3.0], fast=True)
