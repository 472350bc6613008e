r"""Sensors at points of the plate, its Kalman filter and output feedback (issue 25).

Against independent truth:

* the output matrix: :math:`C_{jn} = \phi_n(\zeta_j)`, the plate's closed-form
  eigenfunctions :math:`\phi_{jk} = \phi^{(1)}_j(\zeta_1)\,\phi^{(2)}_k(\zeta_2)`
  written out here (cosines under Neumann conditions) and
  :meth:`~workbench.modal.rectangle.Rectangle.eigenfunctions`;
* the gain and the covariances: the filter's discrete Riccati equation, by plugging the
  workbench's :math:`P` in, by :func:`scipy.linalg.solve_discrete_are` and by a plain
  Riccati iteration (``tests/test_loop_observer.py``);
* the separation principle: the unconstrained loop of plant and filter on a small plate
  has the eigenvalues of :math:`A + BK` (the batch least-squares reference) together
  with those of :math:`(I - LC)A`, as the bar's ``tests/test_loop_output_feedback.py``;
* the loop on the plate's own modal plant, noise-free from the exact estimate: the
  full-state run; on the Q1 plant the readings are the plant's field at the sensors;
* bad input: a sensor outside the plate, a sensor set blind to an unstable mode.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg as sla
from test_loop_observer import riccati_by_iteration  # tests/ is on sys.path under pytest
from test_loop_output_feedback import assert_separation

import workbench as wb
from workbench.loop.output_feedback import OutputFeedback, innovations
from workbench.modal import Rectangle
from workbench.plant import ModalPlant, PlateFiniteElementPlant
from workbench.policy import PlateStudy, simulate_plate

pytest.importorskip("daqp")

KAPPA, ETA, DT = 0.15, 1.6631, 0.016
PLATE = Rectangle(1.0, 0.6)
SENSORS = np.array([(0.2, 0.15), (0.7, 0.4), (0.45, 0.52)])
PDE = wb.ReactionDiffusion(KAPPA, ETA, domain=PLATE)


def neumann_modes(jk, points, L1=1.0, L2=0.6):
    """The orthonormal Neumann eigenfunctions of the rectangle, written out."""
    j, k = jk[:, 0], jk[:, 1]
    z1, z2 = points[:, :1], points[:, 1:]
    c1 = np.where(j == 0, 1.0, 2.0) / L1
    c2 = np.where(k == 0, 1.0, 2.0) / L2
    return np.sqrt(c1 * c2) * np.cos(j * np.pi * z1 / L1) * np.cos(k * np.pi * z2 / L2)


@pytest.fixture(scope="module")
def model():
    return wb.modal_model(PDE, 12, DT)


def test_the_output_matrix_is_the_basis_at_the_sensors(model):
    obs = wb.build_observer(model, sensors=SENSORS, measurement_noise=1e-3)
    assert obs.C.shape == (3, 12)
    assert obs.sensors == tuple(map(tuple, SENSORS.tolist()))
    jk = PLATE.mode_indices(12)
    np.testing.assert_allclose(obs.C, neumann_modes(jk, SENSORS), rtol=1e-13, atol=1e-14)
    np.testing.assert_allclose(obs.C, PLATE.eigenfunctions(12, SENSORS), rtol=1e-14, atol=0)
    # the readings of a modal state are the profile at the sensors
    x = np.linspace(1.0, -0.5, 12)
    np.testing.assert_allclose(obs.measure(x), model.profile(x, SENSORS), rtol=1e-13)
    # one sensor as one point (2,)
    one = wb.build_observer(model, sensors=(0.2, 0.15), measurement_noise=1e-3)
    np.testing.assert_array_equal(one.C, obs.C[:1])


@pytest.mark.parametrize(("sigma_v", "sigma_w"), [(1e-3, 1e-3), (1e-2, 1e-4)])
def test_gain_and_covariance_satisfy_the_riccati_equation(model, sigma_v, sigma_w):
    obs = wb.build_observer(model, SENSORS, sigma_v, sigma_w)
    n, m = 12, 3
    A, C = np.diag(model.A), obs.C
    W, V = sigma_w**2 * np.eye(n), sigma_v**2 * np.eye(m)
    P = obs.predicted_covariance
    S = C @ P @ C.T + V
    residual = A @ P @ A.T - A @ P @ C.T @ np.linalg.solve(S, C @ P @ A.T) + W - P
    assert np.max(np.abs(residual)) < 1e-10 * np.max(np.abs(P))
    P_iter = riccati_by_iteration(model.A, C, W, V)
    np.testing.assert_allclose(P, P_iter, rtol=1e-7, atol=1e-9 * np.abs(P).max())
    np.testing.assert_allclose(P, sla.solve_discrete_are(A.T, C.T, W, V), rtol=1e-9, atol=0)
    L = P @ C.T @ np.linalg.inv(S)
    np.testing.assert_allclose(obs.gain, L, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(obs.innovation_covariance, S, rtol=1e-12)
    np.testing.assert_allclose(
        obs.covariance, (np.eye(n) - L @ C) @ P, rtol=1e-8, atol=1e-9 * np.abs(P).max()
    )
    assert np.abs(obs.eigenvalues).max() < 1.0  # a stable filter, unstable modes included


def test_separation_of_the_unconstrained_linear_loop_on_the_plate():
    """No bounds: the MPC is u = K x_hat. The loop of plant and filter, built from the
    workbench's solve and update, has the eigenvalues of A + B K and of (I - L C) A,
    K from the batch least squares, L from a plain Riccati iteration."""
    model = wb.modal_model(PDE, 6, DT)
    expected = assert_separation(model, SENSORS, np.array([0.15, 0.2]))
    assert np.abs(expected).max() < 1.0


# -- the loop on the plate ----------------------------------------------------------------
GRID = [(a, b) for a in (0.3, 0.7) for b in (0.15, 0.45)]


def _study():
    model = wb.modal_model(PDE, 10, DT)
    mpc = wb.build_mmpc(
        model, 30, 100.0, 0.01, (-9.0, 9.0), (-1.0, 2.0), (0.41, 0.3),
        formulation="condensed", solver="DAQP",
    )  # fmt: skip
    arm = wb.Arm.gantry(mass=[1000.0, 1000.0], damping=0.01, stiffness=[20.0, 20.0])
    return PlateStudy(mpc, arm, GRID, GRID[0], dmoc_steps=25)


def x0_plate(z1, z2):
    return 0.6 * np.cos(np.pi * z1) + 0.4 * np.cos(np.pi * z2 / 0.6) + 0.2 + 0.0 * z1 * z2


def _feedback(study, sigma_v=0.0, seed=0, initial="exact"):
    obs = wb.build_observer(study.model, SENSORS, max(sigma_v, 1e-3))
    return obs, OutputFeedback(obs, sigma_v, seed, initial)


@pytest.mark.parametrize("policy", ["fixed", "switching"])
def test_noise_free_from_the_exact_estimate_equals_full_state_on_the_plate(policy):
    """The plate's modal plant of the model's own modes: the readings are C x, every
    innovation is zero, and the run is the full-state run."""
    study = _study()
    plant = ModalPlant(PDE, dt=DT, n_modes=10)
    full = simulate_plate(study, plant, x0_plate, 40, policy=policy)
    obs, fb = _feedback(study)
    out = simulate_plate(study, plant, x0_plate, 40, policy=policy, feedback=fb)
    assert out.position.shape == (40, 2) and out.measurements.shape == (3, 41)
    np.testing.assert_allclose(out.measurements, obs.C @ out.modes, rtol=0, atol=1e-12)
    assert np.max(np.abs(out.estimate - out.modes)) < 1e-9
    assert np.max(np.abs(out.u - full.u)) < 1e-9
    np.testing.assert_array_equal(out.position, full.position)
    assert np.max(np.abs(innovations(obs, out))) < 1e-9


def test_output_feedback_on_the_q1_plant_reads_the_field_at_the_sensors():
    """On the Q1 plant the readings carry the truncated modes; noise-free they are the
    plant's bilinear field at the sensors, and the filter keeps the loop stable."""
    study = _study()
    plant = PlateFiniteElementPlant(PLATE, KAPPA, ETA, DT, n_nodes=(21, 13))
    obs, fb = _feedback(study, sigma_v=0.0, initial="zero")
    out = simulate_plate(study, plant, x0_plate, 120, policy="switching", feedback=fb)
    states = np.array([plant.initial_state(x0_plate)])  # the reading at t_0, recomputed
    np.testing.assert_allclose(
        out.measurements[:, 0], plant.profile(states, SENSORS)[:, 0], rtol=1e-12, atol=1e-14
    )
    err = np.linalg.norm(out.estimate - out.modes, axis=0)
    print(f"\nestimate error: t0 {err[0]:.3e}, last 20 max {err[-20:].max():.3e}")
    assert err[-20:].max() < 0.05 * err[0]
    assert out.l2_norm[-1] < 0.05 * out.l2_norm[0]


def test_a_sensor_outside_the_plate_is_refused(model):
    with pytest.raises(ValueError, match="sensors"):
        wb.build_observer(model, sensors=[(0.2, 0.1), (1.2, 0.3)], measurement_noise=1e-3)
    with pytest.raises(ValueError, match="sensors"):
        wb.build_observer(model, sensors=[(0.2, 0.1), (0.2, 0.1)], measurement_noise=1e-3)
    with pytest.raises(ValueError, match="sensors"):
        wb.build_observer(model, sensors=[0.2, 0.4, 0.6], measurement_noise=1e-3)
    with pytest.raises(ValueError, match="sensors"):
        wb.build_observer(model, sensors=np.empty((0, 2)), measurement_noise=1e-3)


def test_sensors_on_a_nodal_line_of_an_unstable_mode_are_refused(model):
    """Mode (1, 0) vanishes on zeta_1 = 1/2: sensors only there cannot see it."""
    assert (1, 0) in map(tuple, PLATE.mode_indices(model.n_unstable).tolist())
    with pytest.raises(ValueError, match="sensors"):
        wb.build_observer(model, sensors=[(0.5, 0.1), (0.5, 0.4)], measurement_noise=1e-3)
