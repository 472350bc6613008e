"""The gantry's DMOC (issue 25): the arm with matrix mass, damping and stiffness.

Independent truth:

* a diagonal gantry is its axes side by side: each axis equals the one-axis DMOC of
  that axis solved alone;
* a coupled arm converges to the continuous minimum-energy optimum of the 2d-state
  system from the controllability Gramian (workbench.reference.arm, which shares no
  code with workbench.dmoc), at the orders the bar shows (tests/test_dmoc.py);
* a diagonal arm in rotated coordinates gives the rotated solution;
* the discrete equations of motion, evaluated with plain numpy matrices.
"""

from __future__ import annotations

import dataclasses
import math
import pickle
from copy import deepcopy

import numpy as np
import pytest
import scipy.integrate
import scipy.linalg

import workbench as wb
from workbench.dmoc.integrator import energy, integrate
from workbench.reference.arm import gramian, min_energy_cost, min_energy_transfer

# A gantry: two independent axes with their own mass, damping and stiffness.
GANTRY = dict(mass=[2.0, 5.0], damping=[0.3, 0.1], stiffness=[4.0, 1.0])
# A coupled arm: symmetric positive definite M, C and K with off-diagonal terms;
# natural frequencies 1.69 and 4.14 rad/s, so omega T = 4.1 at the top over T = 1.
M2 = np.array([[2.0, 0.6], [0.6, 1.0]])
C2 = np.array([[0.3, -0.1], [-0.1, 0.2]])
K2 = np.array([[16.0, -4.0], [-4.0, 6.0]])
COUPLED = wb.Arm(M2, C2, K2)
# Moving boundary states on both axes, so that (10a) and (10c) carry momenta.
CASE = dict(start=[0.0, 0.2], end=[1.0, -0.4], v_start=[0.5, 0.0], v_end=[-0.3, 0.2], T=1.0)


def rotation(theta: float) -> np.ndarray:
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, -s], [s, c]])


#: Clarabel settings for comparisons at active bounds, where the default tolerances leave
#: the primal solution accurate to about 3e-6 only
TIGHT = dict(tol_gap_abs=1e-12, tol_gap_rel=1e-12, tol_feas=1e-12, tol_ktratio=1e-10)


def transfer(arm, case, N, alpha=0.5, tight=False, **kwargs):
    tr = wb.build_dmoc(
        arm,
        case["start"],
        case["end"],
        N,
        case["T"] / N,
        alpha=alpha,
        v_start=case["v_start"],
        v_end=case["v_end"],
        **kwargs,
    )
    return (dataclasses.replace(tr, solver_options=TIGHT) if tight else tr).solve()


def truth(arm, case) -> float:
    return min_energy_cost(
        arm, case["start"], case["v_start"], case["end"], case["v_end"], case["T"]
    )


def observed_order(arm, case, alpha, Ns) -> float:
    """Least-squares slope of log|J_N - J*| against log h, as in tests/test_dmoc.py."""
    ref = truth(arm, case)
    err = np.array([abs(transfer(arm, case, N, alpha).cost - ref) for N in Ns])
    return float(np.polyfit(np.log(1.0 / np.asarray(Ns)), np.log(err), 1)[0])


# --------------------------------------------------------------------------------------
# The arm with matrices
# --------------------------------------------------------------------------------------
def test_a_gantry_is_diagonal_and_a_number_with_a_matrix_is_the_identity_times_it():
    arm = wb.Arm.gantry(mass=[2.0, 5.0], damping=0.5)
    assert arm.is_matrix and arm.axes == 2
    np.testing.assert_array_equal(arm.mass, np.diag([2.0, 5.0]))
    np.testing.assert_array_equal(arm.damping, 0.5 * np.eye(2))
    np.testing.assert_array_equal(arm.stiffness, np.zeros((2, 2)))
    assert arm == wb.Arm(np.diag([2.0, 5.0]), 0.5, [[0.0, 0.0], [0.0, 0.0]])
    np.testing.assert_allclose(
        wb.Arm.gantry(**GANTRY).natural_frequency,
        np.sqrt([1.0 / 5.0, 4.0 / 2.0]),
        rtol=1e-14,  # ascending
    )


def test_the_float_arm_is_unchanged():
    arm = wb.Arm(mass=1000.0)
    assert (arm.mass, arm.damping, arm.stiffness) == (1000.0, 0.0, 0.0)
    assert all(type(x) is float for x in (arm.mass, arm.damping, arm.stiffness))
    assert not arm.is_matrix and arm.axes == 1
    M, C, K = arm.matrices
    assert M.shape == C.shape == K.shape == (1, 1) and M[0, 0] == 1000.0


def test_matrix_arms_are_read_only_hashable_and_equal_by_value():
    a = wb.Arm(M2, C2, K2)
    b = wb.Arm(M2.tolist(), C2.tolist(), K2.tolist())
    assert a == b and hash(a) == hash(b)
    assert len({a, b, COUPLED}) == 1
    assert a != wb.Arm(M2, C2, 2 * K2)
    assert wb.Arm([[2.0]]) != wb.Arm(2.0)  # a matrix arm and a float arm differ
    assert wb.Arm(np.zeros((2, 2)) + np.eye(2), -0.0 * np.eye(2)) == wb.Arm(np.eye(2))
    assert hash(wb.Arm(np.eye(2), -0.0 * np.eye(2))) == hash(wb.Arm(np.eye(2)))
    with pytest.raises(ValueError):
        a.mass[0, 0] = 3.0
    with pytest.raises(AttributeError):
        a.mass = np.eye(2)  # type: ignore[misc]
    for copy in (pickle.loads(pickle.dumps(a)), deepcopy(a)):
        assert copy == a and not copy.mass.flags.writeable
    source = M2.copy()
    arm = wb.Arm(source)
    source[0, 0] = 99.0
    assert arm.mass[0, 0] == 2.0  # the arm keeps its own copy


def test_a_nearly_symmetric_matrix_is_stored_symmetric():
    M = M2 + np.array([[0.0, 1e-13], [0.0, 0.0]])
    arm = wb.Arm(M)
    np.testing.assert_array_equal(arm.mass, arm.mass.T)


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        (dict(mass=[[1.0, 0.5], [0.0, 1.0]]), "mass"),  # not symmetric
        (dict(mass=[[1.0, 2.0], [2.0, 1.0]]), "mass"),  # indefinite
        (dict(mass=[[1.0, 1.0], [1.0, 1.0]]), "mass"),  # singular
        (dict(mass=-np.eye(2)), "mass"),  # negative definite
        (dict(mass=np.diag([1.0, 0.0])), "mass"),  # a zero on the diagonal
        (dict(mass=[[1.0, 0.0], [0.0, math.nan]]), "mass"),
        (dict(mass=[1.0, 2.0]), "mass"),  # 1-D: a diagonal or a mistake, refused
        (dict(mass=np.eye(2), damping=np.ones(2)), "damping"),
        (dict(mass=[[1.0, 0.0], [0.0]]), "mass"),  # ragged
        (dict(mass=np.eye(2), damping=[[math.inf, 0.0], [0.0, 1.0]]), "damping"),
        (dict(mass=np.eye(2), damping=[[0.0, 1.0], [1.0, 0.0]]), "damping"),  # indefinite
        (dict(mass=np.eye(2), stiffness=-np.eye(2)), "stiffness"),  # negative definite
        (dict(mass=np.eye(2), stiffness=[[1.0, 0.0], [3.0, 1.0]]), "stiffness"),
        (dict(mass=np.eye(2), stiffness=-1.0), "stiffness"),  # -1 times the identity
        (dict(mass=np.eye(2), damping=np.eye(3)), "damping"),  # mismatched shapes
        (dict(mass=np.eye(3), stiffness=np.eye(2)), "stiffness"),
        (dict(mass=1.0, damping=np.eye(2), stiffness=np.eye(3)), "stiffness"),
        (dict(mass=[[1.0, 0.0, 0.0]]), "mass"),  # not square
        (dict(mass=np.ones((2, 2, 2))), "mass"),
        (dict(mass=[]), "mass"),
        (dict(mass=np.eye(2), damping=math.nan), "damping"),
        (dict(mass=[[1.0, "a"], ["a", 1.0]]), "mass"),
        (dict(mass=[[True, False], [False, True]]), "mass"),
    ],
)
def test_bad_matrices_are_refused_naming_the_field(kwargs, field):
    with pytest.raises(ValueError, match=field):
        wb.Arm(**kwargs)


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        (dict(mass=[2.0, -5.0]), "mass"),
        (dict(mass=[2.0, 5.0], stiffness=[1.0, 2.0, 3.0]), "stiffness"),
        (dict(mass=[2.0, 5.0], damping=[[1.0, 0.0], [0.0, 1.0]]), "damping"),
        (dict(mass=[2.0, math.nan]), "mass"),
        (dict(mass=1.0, damping=[0.1, 0.2], stiffness=-1.0), "stiffness"),
        (dict(mass=[2.0, 5.0], damping="0"), "damping"),
        (dict(mass=2.0), "mass"),  # no axis count given
        (dict(mass=[[2.0, 1.0], [3.0]]), "mass"),
    ],
)
def test_bad_gantry_diagonals_are_refused_naming_the_field(kwargs, field):
    with pytest.raises(ValueError, match=field):
        wb.Arm.gantry(**kwargs)


def test_a_positive_semidefinite_stiffness_is_allowed():
    # A rank-one spring between the axes; rotated, round-off makes an eigenvalue -1e-17.
    R = rotation(0.3)
    K = R.T @ np.diag([4.0, 0.0]) @ R
    arm = wb.Arm(M2, 0.0, K)
    assert np.linalg.eigvalsh(arm.stiffness)[0] == pytest.approx(0.0, abs=1e-14)


# --------------------------------------------------------------------------------------
# The one-axis arm is the case d = 1
# --------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("arm", "case", "bounds"),
    [
        (wb.Arm.scaled(), dict(start=0.1, end=0.3, v_start=0.0, v_end=0.0, T=0.4), {}),
        (
            wb.Arm.scaled(),
            dict(start=0.1, end=0.3, v_start=0.2, v_end=-0.1, T=0.4),
            dict(force_bounds=7000.0, velocity_bounds=0.7),
        ),
        (wb.Arm(1.0, 0.2, 16.0), dict(start=0.0, end=1.0, v_start=0.5, v_end=-0.3, T=1.0), {}),
    ],
    ids=["fig2", "fig2-bounded", "stiff"],
)
@pytest.mark.parametrize("alpha", [0.0, 0.5, 1.0])
def test_the_one_axis_arm_as_a_1x1_matrix_equals_the_float_arm(arm, case, bounds, alpha):
    one = wb.Arm([[arm.mass]], [[arm.damping]], [[arm.stiffness]])
    vector_case = {k: [v] if k != "T" else v for k, v in case.items()}
    sol = transfer(arm, case, 25, alpha, **bounds)
    matrix_sol = transfer(one, vector_case, 25, alpha, **bounds)
    assert matrix_sol.q.shape == (26, 1) and matrix_sol.u.shape == (25, 1)
    assert sol.q.shape == (26,)
    # Observed: identical to the last bit (the same QP, the same solver path).
    np.testing.assert_allclose(matrix_sol.q[:, 0], sol.q, rtol=0, atol=1e-12 * np.abs(sol.q).max())
    np.testing.assert_allclose(matrix_sol.u[:, 0], sol.u, rtol=0, atol=1e-12 * np.abs(sol.u).max())
    assert matrix_sol.cost == pytest.approx(sol.cost, rel=1e-12)
    if bounds:
        assert np.max(np.abs(sol.u)) == pytest.approx(7000.0, rel=1e-6)  # active


def test_the_integrator_of_a_1x1_matrix_arm_equals_the_float_arm():
    arm = wb.Arm(1.0, 0.1, (2 * np.pi) ** 2)
    one = wb.Arm([[1.0]], [[0.1]], [[(2 * np.pi) ** 2]])
    u = np.sin(np.arange(500))
    _, q, v = integrate(arm, 1.0, 0.3, 0.005, 500, alpha=0.3, u=u)
    _, q1, v1 = integrate(one, [1.0], [0.3], 0.005, 500, alpha=0.3, u=u[:, None])
    assert q1.shape == (501, 1)
    np.testing.assert_allclose(q1[:, 0], q, rtol=1e-13, atol=1e-13)
    np.testing.assert_allclose(energy(one, q1, v1), energy(arm, q, v), rtol=1e-12)


# --------------------------------------------------------------------------------------
# A diagonal gantry: each axis is the one-axis DMOC solved alone
# --------------------------------------------------------------------------------------
@pytest.mark.parametrize("alpha", [0.0, 0.5, 1.0])
@pytest.mark.parametrize("bounded", [False, True], ids=["free", "bounded"])
def test_each_axis_of_a_diagonal_gantry_is_the_one_axis_transfer(alpha, bounded):
    gantry = wb.Arm.gantry(**GANTRY)
    # Unbounded, axis 0 needs |u| up to 8.8 and |v| up to 1.52, axis 1 up to 21.0 and
    # 0.96: the force bound cuts axis 1, the velocity bound axis 0.
    bounds = dict(force_bounds=(-15.0, 15.0), velocity_bounds=1.4) if bounded else {}
    sol = transfer(gantry, CASE, 40, alpha, tight=bounded, **bounds)
    assert sol.q.shape == (41, 2) and sol.u.shape == sol.v.shape == (40, 2)
    cost = 0.0
    for axis in range(2):
        arm = wb.Arm(*(GANTRY[n][axis] for n in ("mass", "damping", "stiffness")))
        case = {k: v if k == "T" else v[axis] for k, v in CASE.items()}
        alone = transfer(arm, case, 40, alpha, tight=bounded, **bounds)
        # Observed, relative to the axis' own largest |q| and |u|: up to 7e-11 (q) and
        # 4e-10 (u) without bounds; with the active bounds, at tight tolerances, up to
        # 2e-10. The cost agrees to 5e-13.
        q_scale, u_scale = np.abs(alone.q).max(), np.abs(alone.u).max()
        np.testing.assert_allclose(sol.q[:, axis], alone.q, rtol=0, atol=1e-8 * q_scale)
        np.testing.assert_allclose(sol.u[:, axis], alone.u, rtol=0, atol=1e-8 * u_scale)
        cost += alone.cost
    assert sol.cost == pytest.approx(cost, rel=1e-8)
    if bounded:
        assert np.max(np.abs(sol.u[:, 1])) == pytest.approx(15.0, rel=1e-6)
        assert np.max(np.abs(sol.v[:, 0])) == pytest.approx(1.4, rel=1e-6)


# --------------------------------------------------------------------------------------
# A diagonal arm in rotated coordinates
# --------------------------------------------------------------------------------------
@pytest.mark.parametrize("alpha", [0.0, 0.5, 1.0])
def test_a_rotated_diagonal_arm_gives_the_rotated_solution(alpha):
    # With q = R q', the arm M q'' + C q' + K q = u reads, in q', with R^T M R, R^T C R,
    # R^T K R and u' = R^T u; the rows of the solution are q_k^T R, and the cost is the same.
    gantry = wb.Arm.gantry(**GANTRY)
    R = rotation(0.7)
    turned = wb.Arm(*(R.T @ getattr(gantry, n) @ R for n in ("mass", "damping", "stiffness")))
    assert not np.allclose(turned.mass, np.diag(np.diag(turned.mass)))  # coupled
    sol = transfer(gantry, CASE, 30, alpha)
    case = {k: v if k == "T" else R.T @ np.asarray(v) for k, v in CASE.items()}
    rot = transfer(turned, case, 30, alpha)
    # Observed: 3.5e-11 (q) and 9e-11 (u) of the largest entry, the cost to 3e-13.
    np.testing.assert_allclose(rot.q, sol.q @ R, rtol=0, atol=1e-8 * np.abs(sol.q).max())
    np.testing.assert_allclose(rot.u, sol.u @ R, rtol=0, atol=1e-8 * np.abs(sol.u).max())
    assert rot.cost == pytest.approx(sol.cost, rel=1e-9)
    np.testing.assert_allclose(rot.v_start, R.T @ np.asarray(CASE["v_start"]), atol=1e-15)


# --------------------------------------------------------------------------------------
# The reference for d axes, checked once against quadrature and the costate equations
# --------------------------------------------------------------------------------------
def test_reference_gramian_of_the_coupled_arm_matches_quadrature():
    ref = min_energy_transfer(COUPLED, [0.0, 0.2], [0.5, 0.0], [1.0, -0.4], [-0.3, 0.2], 1.0)
    A, B = ref.A, ref.B
    assert A.shape == (4, 4) and B.shape == (4, 2)

    def integrand(s):
        E = scipy.linalg.expm(A * s) @ B
        return E @ E.T

    W, _ = scipy.integrate.quad_vec(integrand, 0.0, 1.0, epsabs=1e-13, epsrel=1e-12)
    np.testing.assert_allclose(gramian(A, B, 1.0), W, rtol=1e-10, atol=1e-14)


def test_reference_control_of_the_coupled_arm_reaches_the_target_with_its_cost():
    ref = min_energy_transfer(COUPLED, [0.0, 0.2], [0.5, 0.0], [1.0, -0.4], [-0.3, 0.2], 1.0)
    Minv = np.linalg.inv(M2)

    def rhs(t, z):  # the arm itself, M q'' + C q' + K q = u, with u = B^T mu
        q, v, mu = z[:2], z[2:4], z[4:8]
        u = ref.B.T @ mu
        a = Minv @ (u - C2 @ v - K2 @ q)
        return np.r_[v, a, -ref.A.T @ mu, 0.5 * u @ u]

    mu0 = scipy.linalg.expm(ref.A.T * 1.0) @ ref.multiplier
    z0 = np.r_[ref.x0, mu0, 0.0]
    out = scipy.integrate.solve_ivp(rhs, (0.0, 1.0), z0, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(out.y[:4, -1], ref.xT, atol=1e-8)
    assert out.y[8, -1] == pytest.approx(ref.cost, rel=1e-9)
    assert ref.control([0.0, 0.5]).shape == (2, 2)
    assert ref.state([0.0, 0.5]).shape == (2, 4)


def test_reference_of_a_diagonal_gantry_is_the_sum_of_its_axes():
    gantry = wb.Arm.gantry(**GANTRY)
    alone = sum(
        min_energy_cost(
            wb.Arm(*(GANTRY[n][i] for n in ("mass", "damping", "stiffness"))),
            CASE["start"][i],
            CASE["v_start"][i],
            CASE["end"][i],
            CASE["v_end"][i],
            1.0,
        )
        for i in range(2)
    )
    assert truth(gantry, CASE) == pytest.approx(alone, rel=1e-11)


# --------------------------------------------------------------------------------------
# A coupled arm converges to the continuous optimum at the bar's orders
# --------------------------------------------------------------------------------------
def test_midpoint_dmoc_of_the_coupled_arm_converges_with_order_two():
    # Observed 1.995 over N_d = 10 ... 80 (pairs 1.988, 1.997, 1.999), as the bar's 1.989.
    order = observed_order(COUPLED, CASE, 0.5, [10, 20, 40, 80])
    assert order == pytest.approx(2.0, abs=0.2)


@pytest.mark.parametrize("alpha", [0.0, 1.0])
def test_endpoint_dmoc_of_the_coupled_arm_with_moving_ends_is_first_order(alpha):
    # Observed 1.004 (α = 0) and 0.996 (α = 1) over N_d = 160 ... 640, as the bar's
    # 1.05 and 0.94 on its damped stiff arm; order 2 would fail the tolerance.
    order = observed_order(COUPLED, CASE, alpha, [160, 320, 640])
    assert order == pytest.approx(1.0, abs=0.12)


def test_midpoint_trajectory_of_the_coupled_arm_converges_to_the_optimum():
    ref = min_energy_transfer(COUPLED, [0.0, 0.2], [0.5, 0.0], [1.0, -0.4], [-0.3, 0.2], 1.0)
    t_common = np.linspace(0.0, 1.0, 21)
    q_ref = ref.state(t_common)[:, :2]
    errors = []
    for N in (20, 40, 80):
        sol = transfer(COUPLED, CASE, N)
        errors.append(np.max(np.abs(sol.q[:: N // 20] - q_ref)))
    rates = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    np.testing.assert_allclose(rates, 2.0, atol=0.2)  # observed 1.999, 2.000
    # u_{k+1/2} approaches u*(t_k + h/2): max error 6.0e-3 at N_d = 80
    assert np.max(np.abs(sol.u - ref.control(sol.t_control))) < 1e-2


def test_fine_grid_cost_of_the_coupled_arm_matches_the_gramian():
    # O(h^2): 0.015 / 25.35 = 6e-4 at N_d = 80, so about 2.3e-6 at N_d = 1280.
    ref = truth(COUPLED, CASE)
    assert transfer(COUPLED, CASE, 1280).cost == pytest.approx(ref, rel=1e-5)


# --------------------------------------------------------------------------------------
# The discrete equations of motion at the solution, with numpy matrices
# --------------------------------------------------------------------------------------
def eom_relative_residual(arm, sol, alpha: float) -> float:
    """max |residual of (10a)-(10c)| over the largest term, rows q_k^T, numpy only."""
    M, C, K, h, a = arm.mass, arm.damping, arm.stiffness, sol.dt, alpha
    q, u = np.asarray(sol.q), np.asarray(sol.u)
    v = (q[1:] - q[:-1]) / h
    qa = (1 - a) * q[:-1] + a * q[1:]
    f = u - v @ C.T
    Mv, Kq = v @ M.T, qa @ K.T
    r_first = (Mv[0] - M @ sol.v_start) / h + (1 - a) * Kq[0] - (1 - a) * f[0]
    r_mid = (Mv[1:] - Mv[:-1]) / h + (1 - a) * Kq[1:] + a * Kq[:-1] - (1 - a) * f[1:] - a * f[:-1]
    r_last = (M @ sol.v_end - Mv[-1]) / h + a * Kq[-1] - a * f[-1]
    residual = np.max(np.abs(np.vstack([r_first, r_mid, r_last])))
    scale = max(np.abs(Mv).max() / h, np.abs(Kq).max(), np.abs(u).max(), np.abs(v @ C).max())
    return residual / scale


@pytest.mark.parametrize("alpha", [0.0, 0.3, 0.5, 1.0])
def test_equations_of_motion_of_the_coupled_arm_hold_with_active_bounds(alpha):
    # Unbounded, the transfer needs |u| up to 8.6 ... 8.7 and |v| up to 2.38 ... 2.43.
    sol = transfer(COUPLED, CASE, 30, alpha, force_bounds=8.0, velocity_bounds=2.3)
    assert eom_relative_residual(COUPLED, sol, alpha) < 1e-8
    np.testing.assert_allclose(sol.q[0], CASE["start"], atol=1e-9)
    np.testing.assert_allclose(sol.q[-1], CASE["end"], atol=1e-9)
    assert np.max(np.abs(sol.u)) == pytest.approx(8.0, rel=1e-6)  # active
    assert np.max(np.abs(sol.v)) == pytest.approx(2.3, rel=1e-6)  # active
    assert sol.cost == pytest.approx(0.5 * sol.dt * np.sum(sol.u**2), rel=1e-9)
    assert sol.cost > transfer(COUPLED, CASE, 30, alpha).cost


def test_integrator_of_the_coupled_arm_steps_the_same_equations_as_the_qp():
    for alpha in (0.0, 0.5, 1.0):
        sol = transfer(COUPLED, CASE, 40, alpha)
        t, q, v = integrate(COUPLED, CASE["start"], CASE["v_start"], 1 / 40, 40, alpha, sol.u)
        assert q.shape == v.shape == (41, 2)
        np.testing.assert_allclose(q, sol.q, atol=1e-7)
        np.testing.assert_allclose(v[-1], CASE["v_end"], atol=1e-6)  # (10c): p_N = M v_end


def test_midpoint_integrator_of_the_coupled_arm_conserves_energy():
    arm = wb.Arm(M2, 0.0, K2)
    t, q, v = integrate(arm, [1.0, -0.5], [0.0, 0.3], 0.005, 4000, alpha=0.5)
    E = energy(arm, q, v)
    assert E.shape == (4001,)
    assert E[0] == pytest.approx(
        0.5 * (np.array([0.0, 0.3]) @ M2 @ [0.0, 0.3])
        + 0.5 * (np.array([1.0, -0.5]) @ K2 @ [1.0, -0.5]),
        rel=1e-14,
    )
    assert np.max(np.abs(E / E[0] - 1)) < 1e-11


# --------------------------------------------------------------------------------------
# Scaling, DPP re-solves and errors of a matrix arm
# --------------------------------------------------------------------------------------
@pytest.mark.parametrize(("sigma", "tau"), [(1e-3, 1e-6), (1e9, 1e-6), (1e-3, 1e3), (1e12, 1.0)])
def test_extreme_coupled_arms_solve_as_their_unit_twin(sigma, tau):
    """With t = tau s the arm (sigma tau^2 M, sigma tau C, sigma K) over tau is the arm
    (M, C, K) over 1 with the control times sigma: exactly, in the discrete equations too."""
    twin = transfer(COUPLED, CASE, 25)
    arm = wb.Arm(sigma * tau**2 * M2, sigma * tau * C2, sigma * K2)
    case = CASE | dict(
        v_start=np.asarray(CASE["v_start"]) / tau, v_end=np.asarray(CASE["v_end"]) / tau, T=tau
    )
    sol = transfer(arm, case, 25)
    # Observed: equal to 2e-14, for σ from 1e-3 to 1e12 and τ from 1e-6 to 1e3.
    np.testing.assert_allclose(sol.q, twin.q, rtol=0, atol=1e-10)
    np.testing.assert_allclose(sol.u / sigma, twin.u, rtol=0, atol=1e-10 * np.abs(twin.u).max())
    assert sol.cost / (tau * sigma**2) == pytest.approx(twin.cost, rel=1e-10)


def test_resolve_with_new_vector_boundary_values_matches_a_fresh_build():
    tr = wb.build_dmoc(COUPLED, [0.0, 0.0], [1.0, 1.0], 30, 1 / 30)
    assert tr.problem.is_dcp(dpp=True) and tr.scaled_problem.is_dcp(dpp=True)
    assert {p.name(): p.shape for p in tr.problem.parameters()} == {
        n: (2,) for n in ("start", "end", "v_start", "v_end")
    }
    assert tr.q.shape == (31, 2) and tr.u.shape == (30, 2) and tr.axes == 2
    again = tr.solve(**{k: v for k, v in CASE.items() if k != "T"})
    fresh = transfer(COUPLED, CASE, 30)
    np.testing.assert_allclose(again.q, fresh.q, atol=1e-9)
    assert again.cost == pytest.approx(fresh.cost, rel=1e-9)
    rest = tr.solve(start=[0.2, 0.1], end=[0.6, -0.3], v_start=0.0, v_end=0.0)
    np.testing.assert_array_equal(rest.v_start, [0.0, 0.0])
    # the O(h^2) error of N_d = 30 against the Gramian: observed 6.4e-3
    assert rest.cost == pytest.approx(
        truth(
            COUPLED,
            dict(start=[0.2, 0.1], end=[0.6, -0.3], v_start=[0.0, 0.0], v_end=[0.0, 0.0], T=1.0),
        ),
        rel=1e-2,
    )


@pytest.mark.parametrize(
    ("argument", "value"),
    [
        ("start", 0.1),  # one number for a position of a gantry
        ("start", [0.1, 0.2, 0.3]),
        ("end", [0.1, math.nan]),
        ("v_start", [0.0, 0.0, 0.0]),
        ("v_end", [math.inf, 0.0]),
        ("start", "0.1"),
    ],
)
def test_bad_boundary_vectors_are_refused_by_name(argument, value):
    good = dict(arm=COUPLED, start=[0.0, 0.0], end=[1.0, 1.0], steps=10, dt=0.1)
    with pytest.raises(ValueError, match=argument):
        wb.build_dmoc(**(good | {argument: value}))
    tr = wb.build_dmoc(**good)
    with pytest.raises(ValueError, match=argument):
        tr.solve(**{argument: value})


def test_bad_integrator_inputs_of_a_gantry_are_refused_by_name():
    args = dict(arm=COUPLED, q0=[1.0, 0.0], v0=0.0, dt=0.1, steps=10)
    for kwargs, name in [
        (dict(q0=1.0), "q0"),
        (dict(v0=[0.0, 0.0, 0.0]), "v0"),
        (dict(u=np.ones(10)), "u"),
        (dict(u=np.ones((10, 3))), "u"),
    ]:
        with pytest.raises(ValueError, match=name):
            integrate(**(args | kwargs))


def test_an_infeasible_gantry_transfer_names_the_bound_and_the_peak():
    tr = wb.build_dmoc(COUPLED, CASE["start"], CASE["end"], 20, 0.05, force_bounds=1.0)
    with pytest.raises(wb.InfeasibleError, match="force_bounds") as info:
        tr.solve(v_start=CASE["v_start"], v_end=CASE["v_end"])
    assert "peaks at" in info.value.hint
    assert "(0, 0.2) -> (1, -0.4)" in str(info.value)


# --------------------------------------------------------------------------------------
# wb.show: the gantry's problem under the paper's tags
# --------------------------------------------------------------------------------------
def test_show_prints_the_gantry_problem_under_its_equation_tags():
    tr = wb.build_dmoc(COUPLED, [0.0, 0.2], [1.0, -0.4], 10, 0.1, force_bounds=20.0)
    view = wb.show(tr)
    text = str(view)
    lines = text.splitlines()
    assert lines[1] == "  over u (10, 2), q (11, 2)"
    tags = [
        line.split()[0] for line in text.split("subject to\n")[1].split("\nwhere")[0].splitlines()
    ]
    assert sorted(set(tags)) == ["(10a)", "(10b)", "(10c)", "(10d)", "boundary"]
    assert len(tags) == len(tr.problem.constraints)
    assert "  (10a)     (L_v[0] - M @ v_start) / 0.1 - 0.5 * L_q[0] = 0.5 * f[0]" in lines
    for line in (
        "  M = [2, 0.6, 0.6, 1]",
        "  L_v = v @ M",
        "  f = u - v @ C",
        "  L_q = -(q_alpha @ K)",
    ):
        assert line in lines
    assert "  start (2) = [0, 0.2]" in lines
    tex = view._repr_latex_()
    assert tex.count(r"\text{(10b)}") == 1 and r"\text{(10d)}" in tex
