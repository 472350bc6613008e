"""DMOC (§II-A) against independent truth.

The truth is the continuous minimum-energy transfer of M q̈ + C q̇ + K q = u from the
controllability Gramian (workbench.reference.arm, which shares no code with
workbench.dmoc), closed-form formulas, and the discrete equations of motion evaluated
with plain numpy.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
import scipy.integrate
import scipy.linalg
from matplotlib.figure import Figure

import workbench as wb
from workbench.dmoc.integrator import energy, integrate
from workbench.plots.dmoc import plot_energy, plot_transfer
from workbench.reference.arm import (
    euler,
    gramian,
    min_energy_cost,
    min_energy_transfer,
    state_space,
)

# The Fig. 2 arm (L = 10) and its transfer 0.1 -> 0.3 at rest over T = N_d h = 0.4.
FIG2 = wb.Arm.scaled(10.0)
FIG2_CASE = dict(start=0.1, end=0.3, v_start=0.0, v_end=0.0, T=0.4)
# A stiff, lightly damped arm: omega = 4 rad/s, omega T = 4 rad, damping ratio 0.025,
# with moving boundary states so that (10a) and (10c) carry nonzero momenta.
STIFF = wb.Arm(mass=1.0, damping=0.2, stiffness=16.0)
STIFF_CASE = dict(start=0.0, end=1.0, v_start=0.5, v_end=-0.3, T=1.0)
STIFF_UNDAMPED = wb.Arm(mass=1.0, damping=0.0, stiffness=16.0)
REST_CASE = dict(start=0.0, end=1.0, v_start=0.0, v_end=0.0, T=1.0)


def truth(arm: wb.Arm, case: dict) -> float:
    return min_energy_cost(
        arm,
        case["start"],
        case["v_start"],
        case["end"],
        case["v_end"],
        case["T"],
    )


def dmoc_cost(arm: wb.Arm, case: dict, N: int, alpha: float) -> float:
    tr = wb.build_dmoc(
        arm,
        case["start"],
        case["end"],
        N,
        case["T"] / N,
        alpha=alpha,
        v_start=case["v_start"],
        v_end=case["v_end"],
    )
    return tr.solve().cost


def observed_order(arm: wb.Arm, case: dict, alpha: float, Ns: list[int]) -> float:
    """Least-squares slope of log|J_N - J*| against log h."""
    ref = truth(arm, case)
    err = np.array([abs(dmoc_cost(arm, case, N, alpha) - ref) for N in Ns])
    return float(np.polyfit(np.log(1.0 / np.asarray(Ns)), np.log(err), 1)[0])


# --------------------------------------------------------------------------------------
# The reference itself, checked once against closed forms and quadrature
# --------------------------------------------------------------------------------------
def test_van_loan_gramian_matches_double_integrator_formula():
    T, M = 0.7, 3.0
    A, B = state_space(M, 0.0, 0.0)
    expected = np.array([[T**3 / 3, T**2 / 2], [T**2 / 2, T]]) / M**2
    np.testing.assert_allclose(gramian(A, B, T), expected, rtol=1e-12)
    d = 0.4  # rest to rest: min ∫ ½u² = 6 M² d² / T³
    point_mass = SimpleNamespace(mass=M, damping=0.0, stiffness=0.0)
    cost = min_energy_cost(point_mass, 0.0, 0.0, d, 0.0, T)
    assert cost == pytest.approx(6 * M**2 * d**2 / T**3, rel=1e-12)


def test_van_loan_gramian_matches_quadrature_for_damped_spring():
    A, B = state_space(STIFF.mass, STIFF.damping, STIFF.stiffness)
    T = 1.3

    def integrand(s):
        E = scipy.linalg.expm(A * s) @ B
        return E @ E.T

    W, _ = scipy.integrate.quad_vec(integrand, 0.0, T, epsabs=1e-13, epsrel=1e-12)
    np.testing.assert_allclose(gramian(A, B, T), W, rtol=1e-10, atol=1e-14)


def test_reference_control_reaches_the_target_with_the_reference_cost():
    # Integrate the state together with the costate mu' = -A^T mu, u = B^T mu, and the
    # spent energy; this uses the reference only for mu(0) = e^{A^T T} W^{-1} d.
    ref = min_energy_transfer(STIFF, 0.0, 0.5, 1.0, -0.3, 1.0)
    A, B = ref.A, ref.B[:, 0]

    def rhs(t, z):
        x, mu = z[:2], z[2:4]
        u = B @ mu
        return np.r_[A @ x + B * u, -A.T @ mu, 0.5 * u**2]

    mu0 = scipy.linalg.expm(A.T * 1.0) @ ref.multiplier
    z0 = np.r_[ref.x0, mu0, 0.0]
    out = scipy.integrate.solve_ivp(rhs, (0.0, 1.0), z0, rtol=1e-12, atol=1e-12, dense_output=True)
    np.testing.assert_allclose(out.y[:2, -1], ref.xT, atol=1e-8)
    assert out.y[4, -1] == pytest.approx(ref.cost, rel=1e-9)
    t = np.linspace(0.0, 1.0, 11)
    z = out.sol(t)
    np.testing.assert_allclose(ref.control(t), B @ z[2:4], rtol=1e-8, atol=1e-9)
    np.testing.assert_allclose(ref.state(t), z[:2].T, atol=1e-8)


# --------------------------------------------------------------------------------------
# Convergence of the DMOC cost to the continuous optimum
# --------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("arm", "case"), [(FIG2, FIG2_CASE), (STIFF, STIFF_CASE)], ids=["fig2", "stiff"]
)
def test_midpoint_dmoc_converges_with_order_two(arm, case):
    # Observed 2.005 (Fig. 2 arm) and 1.989 (stiff arm) over N_d = 10 ... 80.
    order = observed_order(arm, case, 0.5, [10, 20, 40, 80])
    assert order == pytest.approx(2.0, abs=0.2)


@pytest.mark.parametrize("alpha", [0.0, 1.0])
def test_endpoint_dmoc_on_fig2_arm_shows_order_two(alpha):
    # C/M = 1e-5: the first-order damping error is far below the O(h²) error of the
    # cost quadrature over any practical refinement. Observed 2.004 and 2.005.
    order = observed_order(FIG2, FIG2_CASE, alpha, [10, 20, 40, 80])
    assert order == pytest.approx(2.0, abs=0.2)


@pytest.mark.parametrize("alpha", [0.0, 1.0])
@pytest.mark.parametrize("arm", [STIFF, STIFF_UNDAMPED], ids=["damped", "undamped"])
def test_endpoint_dmoc_on_stiff_arm_with_moving_ends_is_first_order(arm, alpha):
    # Damped: observed 1.05 (α = 0) and 0.94 (α = 1) over N_d = 160 ... 640, with the
    # local orders tending to 1 from either side (pairs 1.07, 1.03 and 0.92, 0.96).
    # Undamped but with moving ends: 0.97 and 1.03. The tolerance allows for the
    # pre-asymptotic drift; order 2 would fail it.
    order = observed_order(arm, STIFF_CASE, alpha, [160, 320, 640])
    assert order == pytest.approx(1.0, abs=0.12)


@pytest.mark.parametrize("alpha", [0.0, 1.0])
def test_endpoint_dmoc_undamped_rest_to_rest_is_second_order(alpha):
    # Without damping and at rest at both ends the first-order terms cancel. Observed 2.00.
    order = observed_order(STIFF_UNDAMPED, REST_CASE, alpha, [10, 20, 40, 80])
    assert order == pytest.approx(2.0, abs=0.2)


def test_midpoint_trajectory_converges_to_continuous_optimum():
    ref = min_energy_transfer(STIFF, 0.0, 0.5, 1.0, -0.3, 1.0)
    t_common = np.linspace(0.0, 1.0, 21)  # nodes shared by N_d = 20, 40, 80
    q_ref = ref.state(t_common)[:, 0]
    errors = []
    for N in (20, 40, 80):
        sol = wb.build_dmoc(STIFF, 0.0, 1.0, N, 1.0 / N, v_start=0.5, v_end=-0.3).solve()
        errors.append(np.max(np.abs(sol.q[:: N // 20] - q_ref)))
    rates = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    np.testing.assert_allclose(rates, 2.0, atol=0.2)  # observed 1.99, 2.00
    # the controls u_{k+1/2} approach u*(t_k + h/2): max error 5.7e-3 at N_d = 80
    assert np.max(np.abs(sol.u - ref.control(sol.t_control))) < 1e-2


# --------------------------------------------------------------------------------------
# The discrete equations of motion at the solution, in plain numpy
# --------------------------------------------------------------------------------------
def eom_relative_residual(arm: wb.Arm, sol, alpha: float) -> float:
    """max |residual of (10a)-(10c)| divided by the largest term in those equations."""
    M, C, K, h, a = arm.mass, arm.damping, arm.stiffness, sol.dt, alpha
    q, u = np.asarray(sol.q), np.asarray(sol.u)
    v = (q[1:] - q[:-1]) / h
    qa = (1 - a) * q[:-1] + a * q[1:]
    f = u - C * v
    r_first = (M * v[0] - M * sol.v_start) / h + (1 - a) * K * qa[0] - (1 - a) * f[0]
    r_mid = (
        M * (v[1:] - v[:-1]) / h
        + (1 - a) * K * qa[1:]
        + a * K * qa[:-1]
        - (1 - a) * f[1:]
        - a * f[:-1]
    )
    r_last = (M * sol.v_end - M * v[-1]) / h + a * K * qa[-1] - a * f[-1]
    residual = np.max(np.abs(np.r_[r_first, r_mid, r_last]))
    scale = max(
        M * np.max(np.abs(np.r_[v, sol.v_start, sol.v_end])) / h,
        K * np.max(np.abs(q)),
        np.max(np.abs(u)),
        C * np.max(np.abs(v)),
    )
    return residual / scale


@pytest.mark.parametrize("alpha", [0.0, 0.5, 1.0])
def test_equations_of_motion_hold_with_moving_ends_and_active_bounds(alpha):
    # Unbounded, this transfer needs |u| up to ~7.2e3 and |v| up to ~0.73; the bounds
    # cut both.
    tr = wb.build_dmoc(
        FIG2,
        0.1,
        0.3,
        25,
        0.016,
        alpha=alpha,
        v_start=0.2,
        v_end=-0.1,
        force_bounds=(-7000.0, 7000.0),
        velocity_bounds=0.7,
    )
    sol = tr.solve()
    assert eom_relative_residual(FIG2, sol, alpha) < 1e-8
    assert sol.q[0] == pytest.approx(0.1, abs=1e-9)
    assert sol.q[-1] == pytest.approx(0.3, abs=1e-9)
    assert np.max(np.abs(sol.u)) == pytest.approx(7000.0, rel=1e-6)  # active
    assert np.max(np.abs(sol.v)) == pytest.approx(0.7, rel=1e-6)  # active
    assert np.all(np.abs(sol.u) <= 7000.0 * (1 + 1e-7))
    assert sol.cost == pytest.approx(0.5 * sol.dt * np.sum(sol.u**2), rel=1e-9)
    unbounded = wb.build_dmoc(FIG2, 0.1, 0.3, 25, 0.016, alpha, 0.2, -0.1).solve()
    assert sol.cost > unbounded.cost


def test_equations_of_motion_hold_on_the_stiff_arm():
    tr = wb.build_dmoc(STIFF, 0.0, 1.0, 30, 1 / 30, alpha=0.3, v_start=0.5, v_end=-0.3)
    sol = tr.solve()
    assert eom_relative_residual(STIFF, sol, 0.3) < 1e-8


def test_solution_arrays_have_the_documented_shapes():
    sol = wb.build_dmoc(FIG2, 0.1, 0.3, 25, 0.016).solve()
    assert sol.t.shape == sol.q.shape == (26,)
    assert sol.v.shape == sol.u.shape == (25,)
    np.testing.assert_allclose(sol.t[-1], 0.4)
    np.testing.assert_allclose(sol.v, np.diff(sol.q) / 0.016)
    assert sol.status == "optimal"
    assert sol.solve_time > 0


# --------------------------------------------------------------------------------------
# Trivial transfers
# --------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("arm", "position"),
    [(FIG2, 0.0), (wb.Arm(mass=1000.0, damping=0.01, stiffness=0.0), 0.3)],
    ids=["spring-at-rest-position", "no-spring"],
)
def test_zero_transfer_costs_nothing(arm, position):
    # Staying put is free only at an equilibrium: q = 0 for a spring, anywhere without.
    sol = wb.build_dmoc(arm, position, position, 25, 0.016).solve()
    assert abs(sol.cost) < 1e-9
    np.testing.assert_allclose(sol.u, 0.0, atol=1e-6)
    np.testing.assert_allclose(sol.q, position, atol=1e-9)


# --------------------------------------------------------------------------------------
# DPP: re-solving the compiled problem with new boundary values
# --------------------------------------------------------------------------------------
def test_problem_is_dpp_with_named_parameters():
    tr = wb.build_dmoc(FIG2, 0.1, 0.3, 25, 0.016)
    assert tr.problem.is_dcp(dpp=True)
    names = {p.name() for p in tr.problem.parameters()}
    assert names == {"start", "end", "v_start", "v_end"}
    assert {v.name() for v in tr.problem.variables()} == {"q", "u"}
    assert set(tr.constraints) >= {"boundary", "10a", "10b", "10c", "10d", "velocity"}


def test_resolve_with_new_boundary_values_matches_the_gramian():
    # A fine grid so that the O(h²) discretization error (~6e-6 relative at N_d = 400)
    # is well below the tolerance.
    N, T = 400, 0.4
    tr = wb.build_dmoc(FIG2, 0.1, 0.3, N, T / N)
    positions = [0.1, 0.5, 0.9]
    for a in positions:
        for b in positions:
            if a == b:
                continue
            sol = tr.solve(start=a, end=b)
            ref = min_energy_cost(FIG2, a, 0.0, b, 0.0, T)
            assert sol.cost == pytest.approx(ref, rel=1e-4)
            assert sol.q[0] == pytest.approx(a, abs=1e-9)
            assert sol.q[-1] == pytest.approx(b, abs=1e-9)
    sol = tr.solve(start=0.2, end=0.6, v_start=0.3, v_end=-0.2)
    ref = min_energy_cost(FIG2, 0.2, 0.3, 0.6, -0.2, T)
    assert sol.cost == pytest.approx(ref, rel=1e-4)
    assert sol.v_start == 0.3 and sol.v_end == -0.2


# --------------------------------------------------------------------------------------
# Why DMOC: energy of the free flow
# --------------------------------------------------------------------------------------
FREE = wb.Arm(mass=1.0, damping=0.0, stiffness=(2 * np.pi) ** 2)  # period 1
FREE_H, FREE_STEPS = 0.005, 10_000  # omega h = 0.0314, 50 periods


def test_midpoint_variational_integrator_conserves_energy_to_round_off():
    # For a linear system α = ½ is the implicit midpoint rule in (q, p), which conserves
    # every quadratic invariant exactly; what remains is round-off (~1e-14 here).
    t, q, v = integrate(FREE, 1.0, 0.0, FREE_H, FREE_STEPS, alpha=0.5)
    E = energy(FREE, q, v)
    assert np.max(np.abs(E / E[0] - 1)) < 1e-11
    # and it is a true oscillation with the right period: q(t) = cos(2πt) to O((ωh)²)
    assert np.max(np.abs(q[:201] - np.cos(2 * np.pi * t[:201]))) < 2 * (FREE_H * 2 * np.pi) ** 2


@pytest.mark.parametrize("alpha", [0.0, 1.0])
def test_endpoint_variational_integrator_energy_error_is_bounded(alpha):
    # α = 0 (α = 1) is symplectic Euler; it conserves E - s·(hK/2M)·q·p exactly, with
    # s = +1 (−1). From q0 = 1, p0 = 0 and |q p| <= E/ω this bounds the relative
    # energy error by (ωh/2)/(1 - ωh/2) for all time; the bound is attained.
    t, q, v = integrate(FREE, 1.0, 0.0, FREE_H, FREE_STEPS, alpha=alpha)
    E = energy(FREE, q, v)
    rel = np.abs(E / E[0] - 1)
    wh = FREE.natural_frequency * FREE_H
    bound = (wh / 2) / (1 - wh / 2)
    assert rel.max() <= bound * (1 + 1e-9)
    assert rel.max() > 0.99 * bound
    half = FREE_STEPS // 2
    assert rel[half:].max() == pytest.approx(rel[:half].max(), rel=1e-3)  # no drift


def test_explicit_euler_energy_grows_geometrically():
    t, q, v = euler(FREE, 1.0, 0.0, FREE_H, FREE_STEPS)
    E = energy(FREE, q, v)
    wh = FREE.natural_frequency * FREE_H
    # Each Euler step multiplies the energy by exactly 1 + (ωh)².
    np.testing.assert_allclose(E / E[0], (1 + wh**2) ** np.arange(FREE_STEPS + 1), rtol=1e-9)
    assert E[-1] / E[0] > 1e4


def test_integrator_steps_the_same_equations_as_the_qp():
    # Feed the QP's optimal controls to the forward integrator from the same initial
    # state: it must retrace the optimal positions (eq. 10b, stepped forward).
    for alpha in (0.0, 0.5, 1.0):
        sol = wb.build_dmoc(STIFF, 0.0, 1.0, 40, 1 / 40, alpha, 0.5, -0.3).solve()
        t, q, v = integrate(STIFF, 0.0, 0.5, 1 / 40, 40, alpha=alpha, u=sol.u)
        np.testing.assert_allclose(q, sol.q, atol=1e-7)
        assert v[-1] == pytest.approx(-0.3, abs=1e-6)  # (10c): p_N = M v_end


# --------------------------------------------------------------------------------------
# Figures
# --------------------------------------------------------------------------------------
def test_plot_transfer_returns_figure_with_three_axes():
    sol = wb.build_dmoc(FIG2, 0.1, 0.3, 25, 0.016).solve()
    ref = min_energy_transfer(FIG2, 0.1, 0.0, 0.3, 0.0, 0.4)
    tt = np.linspace(0, 0.4, 41)
    x = ref.state(tt)
    fig = plot_transfer(sol, reference={"t": tt, "q": x[:, 0], "v": x[:, 1]}, title="Fig. 2")
    assert isinstance(fig, Figure)
    assert len(fig.axes) == 3


def test_plot_energy_returns_figure_with_one_axes():
    t, q, v = integrate(FREE, 1.0, 0.0, FREE_H, FREE_STEPS)
    _, qe, ve = euler(FREE, 1.0, 0.0, FREE_H, FREE_STEPS)
    fig = plot_energy(
        t, {"variational, α = ½": energy(FREE, q, v), "explicit Euler": energy(FREE, qe, ve)}
    )
    assert isinstance(fig, Figure)
    assert len(fig.axes) == 1
    assert len(fig.axes[0].lines) == 2
