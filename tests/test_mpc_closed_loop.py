"""The MMPC in closed loop with the finite-element plant, actuator fixed (§III numbers).

Paper: actuator at 0.1, x(0) = sin(πζ), 15-mode controller, N = 50, h = 0.016, Q = 100,
R = 0.01, |u| <= 9, -1 <= x(0.41) <= 2, run for 4 time units (250 steps).

The bound on ‖x(4)‖ is derived, not read off a run. Once the unconstrained plan of the
controller is feasible, it is the constrained optimum, so the MPC applies the linear law
u = K x of the closed-form batch least-squares plan (workbench.reference.mpc, numpy only).
The loop on the modal state is then x_{i+1} = (Ã + B̃ K) x_i, and from the step t_a at
which that happens for good,

    ‖x(T)‖ <= ‖(Ã + B̃ K)^(T - t_a)‖_2 ‖x(t_a)‖,

with a 10 % allowance for what the 15-mode model does not see (the plant's neglected
modes and its finite-element error). The spectral radius of Ã + B̃ K gives the rate
(about 1.88 per time unit, the slowest closed-loop pole).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from workbench import plant as plant_module
from workbench.loop import run as closed_loop
from workbench.modal.galerkin import modal_model
from workbench.modal.pde import ReactionDiffusion
from workbench.mpc.build import build_mmpc
from workbench.reference.mpc import batch_lq_gain, prediction_matrices

DT, N, STEPS, POSITION, ZETA_C = 0.016, 50, 250, 0.1, 0.41
Q, R, U_MAX, X_BOUNDS = 100.0, 0.01, 9.0, (-1.0, 2.0)
MODEL_MISMATCH = 1.1  # allowance for the plant's neglected modes and FE error


@pytest.fixture(scope="module")
def setup():
    pde = ReactionDiffusion(kappa=0.15, eta=1.6631)
    model = modal_model(pde, n_modes=15, dt=DT)
    mpc = build_mmpc(model, N, Q, R, (-U_MAX, U_MAX), X_BOUNDS, ZETA_C)  # the defaults
    plant = plant_module.FiniteElementPlant(pde, dt=DT, n_nodes=401)
    hist = closed_loop.simulate_fixed(
        mpc, plant, x0_profile=lambda z: np.sin(np.pi * z), position=POSITION, steps=STEPS
    )
    return model, mpc, hist


@pytest.fixture(scope="module")
def linear_law(setup):
    """The unconstrained MPC: plan u = L x, its point values, the feedback K = L[0]."""
    model, _, _ = setup
    Bd = model.B(np.full(N, POSITION))
    L = batch_lq_gain(model.A, Bd, Q, R, model.n_unstable, tail_steps=1500)
    Phi, Gamma = prediction_matrices(model.A, Bd)
    S = model.point_functional(ZETA_C)
    # predicted point values S x_k, k = 1..N, as a linear map of the initial modal state
    free = Phi[1:, :, None] * np.eye(model.n_modes)[None]
    point = np.einsum("n,knm->km", S, free + Gamma[1:] @ L)
    return L, point


def release_step(hist, L, point):
    """First step from which every unconstrained plan meets the bounds (29c)-(29e)."""
    plans, values = L @ hist.modes[:, :-1], point @ hist.modes[:, :-1]
    ok = (
        (np.abs(plans).max(axis=0) <= U_MAX)
        & (values.min(axis=0) >= X_BOUNDS[0])
        & (values.max(axis=0) <= X_BOUNDS[1])
    )
    return int(np.max(np.flatnonzero(~ok), initial=-1)) + 1


def test_history_records_the_loop(setup):
    _, _, hist = setup
    assert hist.t.shape == (STEPS + 1,) and hist.t[-1] == pytest.approx(4.0)
    assert hist.u.shape == hist.slack.shape == hist.position.shape == (STEPS,)
    assert hist.constraint_value.shape == hist.l2_norm.shape == (STEPS + 1,)
    assert hist.modes.shape == (15, STEPS + 1)
    assert all(s == "optimal" for s in hist.status)
    assert np.all(np.isfinite(hist.constraint_value)) and np.all(hist.slack >= 0)
    np.testing.assert_array_equal(hist.position, POSITION)
    assert hist.constraint_value[0] == pytest.approx(math.sin(math.pi * ZETA_C), abs=1e-4)


def test_input_bounds_hold_at_every_step(setup):
    _, _, hist = setup
    assert np.all(np.abs(hist.u) <= U_MAX + 1e-7)
    assert np.max(np.abs(hist.u)) == pytest.approx(U_MAX, abs=1e-6)  # and they bind


def test_after_release_the_mpc_is_the_linear_batch_law(setup, linear_law):
    model, _, hist = setup
    L, point = linear_law
    ta = release_step(hist, L, point)
    assert ta < STEPS // 2
    # to the solver tolerance (Clarabel defaults): 1e-5 of the input range
    np.testing.assert_allclose(hist.u[ta:], L[0] @ hist.modes[:, ta:-1], atol=1e-5 * U_MAX)
    assert np.all(hist.slack[ta:] < 1e-9)


def test_loop_stabilizes_within_the_derived_bound(setup, linear_law):
    model, _, hist = setup
    L, point = linear_law
    ta = release_step(hist, L, point)
    A_cl = np.diag(model.A) + np.outer(model.B(POSITION), L[0])
    rate = -math.log(max(abs(np.linalg.eigvals(A_cl)))) / DT
    assert rate > 1.0  # the closed loop is stable, its slowest pole decays at ~1.9/time
    gain = np.linalg.norm(np.linalg.matrix_power(A_cl, STEPS - ta), 2)
    bound = MODEL_MISMATCH * gain * np.linalg.norm(hist.modes[:, ta])
    assert hist.l2_norm[-1] < bound
    assert bound < 0.03 * hist.l2_norm[0]  # and the bound itself means "stabilized"
    assert np.all(np.diff(np.log(hist.l2_norm[ta + 50 :])) < 0)  # monotone decay


def test_slack_covers_the_point_constraint(setup):
    """x(0.41) leaves [-1, 2] only where the plan said it must (up to model mismatch)."""
    _, _, hist = setup
    low, high = X_BOUNDS
    value = hist.constraint_value[1:]  # the step the first slack of each plan is about
    violation = np.maximum(np.maximum(low - value, value - high), 0.0)
    assert np.all(violation <= hist.slack + 0.02)
    assert np.all((violation > 0) <= (hist.slack > 0))


def test_positive_slack_only_when_the_hard_problem_is_infeasible(setup):
    model, _, hist = setup
    hard = build_mmpc(model, N, Q, R, (-U_MAX, U_MAX), X_BOUNDS, ZETA_C, slack_weight=math.inf)
    steps = np.flatnonzero(hist.slack > 1e-8)
    assert steps.size > 0  # the paper's start needs the slack
    for i in steps:
        assert hard.solve(hist.modes[:, i], POSITION).status == "infeasible"
    assert hard.solve(hist.modes[:, steps[-1] + 1], POSITION).ok
