"""The modal Kalman filter against independent truths (workbench.loop.observer)."""

from __future__ import annotations

import math

import numpy as np
import pytest

import workbench as wb
from workbench.loop.observer import (
    DEFAULT_PROCESS_NOISE,
    build_observer,
    gramian,
    observability_gramian,
)

SENSORS = (0.2, 0.45, 0.8)


@pytest.fixture(scope="module")
def model():
    return wb.modal_model(wb.ReactionDiffusion(kappa=0.15, eta=1.6631), n_modes=15, dt=0.016)


def riccati_by_iteration(a, C, W, V, iterations=5000):
    """The filter's Riccati recursion P <- A P A^T - A P C^T (C P C^T + V)^-1 C P A^T + W,
    iterated in plain numpy from P = W until it stops changing."""
    A = np.diag(a)
    P = W.copy()
    for _ in range(iterations):
        S = C @ P @ C.T + V
        G = A @ P @ C.T
        new = A @ P @ A.T - G @ np.linalg.inv(S) @ G.T + W
        new = 0.5 * (new + new.T)
        if np.max(np.abs(new - P)) <= 1e-15 * np.max(np.abs(new)):
            return new
        P = new
    return P


@pytest.mark.parametrize("sigma_v, sigma_w", [(1e-3, 1e-3), (1e-2, 1e-3), (1e-3, 1e-2)])
def test_gain_and_covariance_match_a_riccati_iteration(model, sigma_v, sigma_w):
    obs = build_observer(model, SENSORS, sigma_v, sigma_w)
    C = np.sqrt(2.0) * np.cos(np.outer(SENSORS, np.arange(15) * np.pi))
    C[:, 0] = 1.0
    W, V = sigma_w**2 * np.eye(15), sigma_v**2 * np.eye(3)
    P = riccati_by_iteration(model.A, C, W, V)
    S = C @ P @ C.T + V
    L = P @ C.T @ np.linalg.inv(S)
    P_filtered = P - L @ S @ L.T
    scale = np.max(np.abs(P))
    assert np.max(np.abs(obs.C - C)) < 1e-12
    assert np.max(np.abs(obs.predicted_covariance - P)) < 1e-9 * scale
    assert np.max(np.abs(obs.covariance - P_filtered)) < 1e-9 * scale
    assert np.max(np.abs(obs.gain - L)) < 1e-9
    assert np.max(np.abs(obs.innovation_covariance - S)) < 1e-9 * np.max(np.abs(S))
    assert obs.gain.shape == (15, 3) and obs.covariance.shape == (15, 15)
    # the error dynamics of the current form are stable
    assert np.max(np.abs(obs.eigenvalues)) < 1.0


def test_update_is_predict_then_correct(model):
    obs = build_observer(model, SENSORS, 1e-3)
    rng = np.random.default_rng(1)
    x, y, u, q = rng.standard_normal(15), rng.standard_normal(3), 2.5, 0.3
    pred = model.A * x + model.B(q) * u
    expected = pred + obs.gain @ (y - obs.C @ pred)
    assert np.allclose(obs.update(x, u, y, q), expected, rtol=0, atol=1e-14)
    assert obs.process_noise == DEFAULT_PROCESS_NOISE


def test_one_sensor_at_the_middle_cannot_see_phi_1(model):
    """The observability twin of Remark 1: phi_1(l/2) = 0."""
    with pytest.raises(ValueError, match=r"sensors.*unstable mode\(s\) \[1\]"):
        build_observer(model, (0.5,), 1e-3)
    # a node of a stable mode only: accepted (phi_2 vanishes at 0.25)
    assert build_observer(model, (0.25,), 1e-3).C[0, 2] == 0.0
    build_observer(model, (0.5, 0.2), 1e-3)


@pytest.mark.parametrize(
    "sensors, match",
    [((), "sensors"), ((0.2, 0.2), "sensors"), ((-0.1,), "sensors"), ((1.2,), "sensors")],
)
def test_bad_sensor_sets_are_refused(model, sensors, match):
    with pytest.raises(ValueError, match=match):
        build_observer(model, sensors, 1e-3)


@pytest.mark.parametrize("noise", [-1e-3, math.nan, math.inf])
def test_bad_noise_is_refused(model, noise):
    with pytest.raises(ValueError, match="measurement_noise"):
        build_observer(model, SENSORS, noise)
    with pytest.raises(ValueError, match="process_noise"):
        build_observer(model, SENSORS, 1e-3, noise)
    with pytest.raises(ValueError, match="both be 0"):
        build_observer(model, SENSORS, 0.0, 0.0)


def test_a_narrow_box_sensor_tends_to_the_point_sensor(model):
    point = build_observer(model, SENSORS, 1e-3).C
    box = build_observer(model, SENSORS, 1e-3, sensor_shape="box", sensor_width=1e-5).C
    assert np.max(np.abs(box - point)) < 1e-6
    wide = build_observer(model, SENSORS, 1e-3, sensor_shape="bump", sensor_width=0.2).C
    assert np.max(np.abs(wide[:, 10:])) < np.max(np.abs(point[:, 10:]))  # it smooths


def test_gramian_is_the_sum_of_its_terms(model):
    """The closed-form finite-window Gramian against the sum, term by term."""
    C = build_observer(model, SENSORS, 1e-3).C
    A = np.diag(model.A)
    direct = sum(
        np.linalg.matrix_power(A.T, k) @ C.T @ C @ np.linalg.matrix_power(A, k) for k in range(50)
    )
    Wo = observability_gramian(model, C)
    assert np.max(np.abs(Wo - direct)) < 1e-12 * np.max(np.abs(direct))
    assert np.allclose(gramian(np.ones(2), np.eye(2), 7), 7 * np.eye(2))
    blind = model.point_functional(np.array([0.5]))
    assert np.linalg.eigvalsh(observability_gramian(model, blind)).min() < 1e-12
