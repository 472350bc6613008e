r"""Output feedback in the closed loop: the plant read at the sensors, the MPC fed the estimate.

:func:`~workbench.loop.run.closed_loop` takes an :class:`OutputFeedback` as its
``feedback``. At every sample :math:`t_i` the plant's state :math:`s(t_i)` (finite
elements, say) is read at the point sensors,

.. math::

    y_j(i) = x_{\text{plant}}(\zeta_j, t_i) + v_j(i), \qquad v(i) \sim \mathcal N(0, \sigma_v^2 I),

so the readings carry every mode the controller's model truncates (**observation
spillover**), and the Kalman filter of :mod:`workbench.loop.observer` turns them into the
estimate :math:`\hat x(i|i)` that the MPC and the activation policy receive in place of
the true modal state. At :math:`t_0` the prior :math:`\hat x(0|-1)` is zero or the
plant's true modal state (``initial_estimate``), and :math:`\hat x(0|0)` is its
correction by :math:`y(0)`; afterwards :meth:`~workbench.loop.observer.Observer.update`
predicts with the input and actuator position just applied and corrects with the new
reading.

**Back-off.** The MPC enforces the point constraint (29d)–(29e) on the estimate. The
filter's error at :math:`\zeta_c` has standard deviation
:math:`\sigma_c = \sqrt{S P_{i|i} S^T}`, :math:`S_n = \phi_n(\zeta_c)`; with a back-off
factor k the MPC is built with the tightened bounds

.. math::

    x^{min} + k\sigma_c \;\le\; S\,x_i \;\le\; x^{max} - k\sigma_c, \qquad i = 1, \dots, N,

passed through :func:`~workbench.mpc.build_mmpc`'s ``x_bounds`` (no new MPC parameter).
One constant margin over the horizon: it covers the error of the estimate the plan starts
from, not the open-loop growth of that error along the prediction nor the truncated
modes' share of :math:`x(\zeta_c)`, which the full-state loop ignores too. A margin
that puts the equilibrium :math:`x = 0` outside the tightened bounds makes the regulator
fight them (the summary says so).

**Remark 1 meets the estimate.** With the actuator fixed on a node of an unstable mode
(0.5 for :math:`\phi_1`), full-state feedback works from a symmetric profile only
because that mode's coordinate is exactly zero. An estimate never makes it exactly zero,
so the terminal equality (29f) has no solution and the loop has no plan at all.
"""

from __future__ import annotations

import numpy as np

from workbench.loop.observer import Observer, build_observer
from workbench.modal.galerkin import ModalModel, modal_model
from workbench.plant.convergence import sweep_inputs
from workbench.plant.plants import FiniteElementPlant, ModalPlant

#: Back-off factor reported beside the scenario's own in the output-feedback summary.
DEFAULT_BACKOFF = 3.0


def scenario_observer(scenario, model: ModalModel) -> Observer | None:
    """The scenario's Kalman filter on ``model``, or None for full-state feedback."""
    if not scenario.sensors:
        return None
    return build_observer(
        model, scenario.sensors, scenario.measurement_noise, scenario.process_noise
    )


def backed_off_bounds(
    x_bounds: tuple[float, float], observer: Observer | None, zeta_c: float, k: float
) -> tuple[float, float]:
    r"""The point bounds tightened by :math:`k\sigma_c` (see the module docstring).

    Unchanged without an observer or with k = 0. Raises ``ValueError`` naming
    ``backoff`` when the margin closes the interval.
    """
    low, high = x_bounds
    if observer is None or k == 0.0:
        return (low, high)
    margin = k * observer.point_std(zeta_c)
    if low + margin > high - margin:
        raise ValueError(
            f"backoff: k = {k:g} times sigma_c = {observer.point_std(zeta_c):.3g} closes the "
            f"point bounds {x_bounds}; lower backoff or the noises"
        )
    return (low + margin, high - margin)


class OutputFeedback:
    """The sensing and estimation of one closed-loop run (a fresh one per run).

    Parameters
    ----------
    observer : Observer
        The Kalman filter (point sensors).
    measurement_noise : float
        :math:`\\sigma_v` of the noise added to each reading.
    seed : int
        Seed of the noise generator (:func:`numpy.random.default_rng`).
    initial_estimate : {"zero", "exact"}
        The prior :math:`\\hat x(0|-1)`.

    Attributes
    ----------
    measurements : list of ndarray
        The readings :math:`y(i)`, one (m,) array per sample read so far.
    """

    def __init__(
        self, observer: Observer, measurement_noise: float, seed: int, initial_estimate: str
    ) -> None:
        if observer.sensor_shape != "point":
            raise ValueError(
                "the closed loop reads point sensors; build the observer with "
                f"sensor_shape='point', got {observer.sensor_shape!r}"
            )
        if initial_estimate not in ("zero", "exact"):
            raise ValueError(
                f"initial_estimate must be 'zero' or 'exact', got {initial_estimate!r}"
            )
        self.observer = observer
        self.sigma = float(measurement_noise)
        self.rng = np.random.default_rng(seed)
        self.initial_estimate = initial_estimate
        self.measurements: list[np.ndarray] = []
        self._sensors = np.array(observer.sensors)
        self._x_hat: np.ndarray | None = None
        self._reader: tuple | None = None  # (plant, R): see _reading_matrix

    def read(self, plant, s: np.ndarray) -> np.ndarray:
        """The noisy readings of the plant state ``s`` at the sensors, shape (m,)."""
        y = self._reading_matrix(plant) @ s
        if self.sigma > 0.0:
            y = y + self.sigma * self.rng.standard_normal(y.size)
        self.measurements.append(y)
        return y

    def _reading_matrix(self, plant) -> np.ndarray:
        """The rows R with R s = the plant's profile at the sensors (linear in s), kept."""
        if self._reader is None or self._reader[0] is not plant:
            R = np.atleast_2d(plant.profile(np.eye(plant.dim), self._sensors))
            self._reader = (plant, R)
        return self._reader[1]

    def estimate(self, plant, s: np.ndarray, u_prev: float, q_prev: float | None) -> np.ndarray:
        r"""Read the plant and return :math:`\hat x(i|i)`.

        ``u_prev`` and ``q_prev`` are the input and actuator position held over the last
        sample (``q_prev`` None at :math:`t_0`).
        """
        obs = self.observer
        y = self.read(plant, s)
        if self._x_hat is None:
            n = obs.model.n_modes
            exact = self.initial_estimate == "exact"
            prior = plant.modal_coordinates(s, n) if exact else np.zeros(n)
            self._x_hat = obs.correct(prior, y)
        else:
            self._x_hat = obs.update(self._x_hat, u_prev, y, q_prev)
        return self._x_hat.copy()


def innovations(observer: Observer, hist) -> np.ndarray:
    r"""The innovations :math:`y(i) - C\hat x(i|i-1)`, :math:`i = 1 \dots T`, of a run.

    Recomputed from the run's record (``estimate``, ``u``, ``position``,
    ``measurements``); shape (T, m).
    """
    T = hist.u.size
    out = np.empty((T, observer.n_sensors))
    for i in range(T):
        pred = observer.predict(hist.estimate[:, i], hist.u[i], hist.position[i])
        out[i] = observer.innovation(pred, hist.measurements[:, i + 1])
    return out


class DisturbedModalPlant(ModalPlant):
    r"""A modal plant disturbed by the process noise a Kalman filter assumes.

    After every step, :math:`w \sim \mathcal N(0, \sigma_w^2 I)` is added to the first
    ``disturbed_modes`` coordinates. With as many modes as the filter's model and
    ``std`` equal to its ``process_noise``, the filter's assumptions hold exactly: the
    truth of the consistency (χ²) checks.
    """

    def __init__(self, pde, dt: float, n_modes: int, std: float, seed: int, disturbed_modes=None):
        super().__init__(pde, dt=dt, n_modes=n_modes)
        self.std = float(std)
        self.disturbed_modes = n_modes if disturbed_modes is None else int(disturbed_modes)
        self.rng = np.random.default_rng(seed)

    def _step(self, s: np.ndarray, u: float, q: float) -> np.ndarray:
        s = super()._step(s, u, q)
        s[: self.disturbed_modes] += self.std * self.rng.standard_normal(self.disturbed_modes)
        return s


# -- observation spillover in open loop ----------------------------------------------------
def spillover_study(
    pde,
    dt: float,
    sensors,
    mode_counts=(5, 15, 40),
    measurement_noise: float = 1e-3,
    process_noise: float | None = None,
    steps: int = 150,
    n_nodes: int = 401,
    compare_modes: int = 5,
) -> dict:
    r"""The filter's estimation error on the finite-element plant, for several model sizes.

    The plant (:class:`~workbench.plant.FiniteElementPlant`, ``n_nodes`` nodes) runs in
    open loop from :math:`\sin(\pi\zeta/l)` with the bounded input and sweeping actuator
    of :func:`~workbench.plant.sweep_inputs`, and is read noise-free at the sensors, so
    the only model error the filters see is what their truncated modes leave in the
    readings (observation spillover) plus the plant's grid error. Each filter (n modes,
    designed for ``measurement_noise``) starts from the plant's true modal state.

    Returns a dict with ``mode_counts`` and, per count, ``rms_error`` and ``max_error``
    of :math:`\|\hat x_{0..k-1} - \mathcal P_k x_{FE}\|` over the run for the first
    ``compare_modes`` = k modes (common to every model), and ``l2_rms_error``, the RMS
    over the run of :math:`\|\sum_n \hat x_n\phi_n - x_{FE}\|_{L^2}` (what the model
    cannot represent included).
    """
    l = pde.length
    u, q = sweep_inputs(steps, dt, start=0.1 * l, end=0.9 * l)
    plant = FiniteElementPlant(pde, dt, n_nodes)
    run = plant.run(lambda z: np.sin(np.pi * z / l), u, q)
    Y = run.profile(np.asarray(sensors, dtype=float))  # (m, T+1)
    norms2 = run.l2_norms() ** 2
    out = {"mode_counts": list(mode_counts), "rms_error": [], "max_error": [], "l2_rms_error": []}
    for n in mode_counts:
        model = modal_model(pde, int(n), dt)
        obs = build_observer(model, sensors, measurement_noise, process_noise)
        X = run.modal_coordinates(int(n))  # the plant's true modal state, (n, T+1)
        est = np.empty_like(X)
        est[:, 0] = obs.correct(X[:, 0], Y[:, 0])
        for i in range(steps):
            est[:, i + 1] = obs.update(est[:, i], u[i], Y[:, i + 1], q[i])
        k = min(compare_modes, int(n))
        err = np.linalg.norm(est[:k] - X[:k], axis=0)
        # ||x_hat - x||^2 = ||x_hat||^2 - 2 (x_hat, x) + ||x||^2 (Parseval, exact P1 norms)
        l2 = np.sqrt(np.maximum(np.sum(est**2, 0) - 2 * np.sum(est * X, 0) + norms2, 0.0))
        out["rms_error"].append(float(np.sqrt(np.mean(err**2))))
        out["max_error"].append(float(err.max()))
        out["l2_rms_error"].append(float(np.sqrt(np.mean(l2**2))))
    return out


__all__ = [
    "DEFAULT_BACKOFF",
    "DisturbedModalPlant",
    "OutputFeedback",
    "backed_off_bounds",
    "innovations",
    "scenario_observer",
    "spillover_study",
]
