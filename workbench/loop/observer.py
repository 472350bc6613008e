r"""Point sensors and a steady-state Kalman filter on the modal model (the paper's future work).

The paper closes its loop on the whole modal state and names output feedback, "the
accurate estimation of the modal dynamics", as the open extension. This module adds the
sensors of (12), (22b) and the estimator.

**Sensors.** Sensor :math:`j` at :math:`\zeta_j` reads
:math:`y_j = \int_0^l c_{d_j}(\zeta)\, x(\zeta, t)\, d\zeta` (12). For a point sensor
:math:`c_{d_j} = \delta(\zeta - \zeta_j)`, and in modal coordinates

.. math::

    y(i) = C x(i) + v(i), \qquad C_{jn} = (c_{d_j}, \phi_n) = \phi_n(\zeta_j),
    \qquad v(i) \sim \mathcal N(0, \sigma_v^2 I_m),

the twin of the actuator's :math:`B_n(q) = \phi_n(q)`. On the plate (a model whose PDE
has a ``domain``, :class:`~workbench.modal.rectangle.Rectangle`) each sensor is a point
:math:`\zeta_j = (\zeta_{j,1}, \zeta_{j,2})` and :math:`C_{jn} = \phi_{jk}(\zeta_j)`,
the plate's eigenfunctions there; the rest of this module is unchanged (a nodal line
of an unstable mode plays the node's part). A sensor of finite width uses
the same ``"box"`` and ``"bump"`` footprints as the actuator
(:meth:`~workbench.modal.galerkin.ModalModel.input_vector`).

**Observability (the twin of Remark 1).** The modal :math:`\tilde A` is diagonal with
distinct eigenvalues, so the Popov–Belevitch–Hautus test
:math:`\operatorname{rank}[\,a_n I - \tilde A;\ C\,] = n` reduces to one condition per
mode: mode :math:`n` is observable iff its column :math:`C_{:,n}` is non-zero, i.e. some
sensor is off a node of :math:`\phi_n`. Under Neumann conditions
:math:`\phi_1(l/2) = 0`, so one sensor at the middle cannot see the unstable mode
:math:`\phi_1`, exactly as an actuator there cannot steer it. An unobservable stable mode
is harmless (its error decays by itself); an unobservable unstable mode makes the filter
impossible, and :func:`build_observer` refuses it.

**The filter.** With the process noise :math:`w(i) \sim \mathcal N(0, W)`,
:math:`W = \sigma_w^2 I_n`, on the model
:math:`x(i+1) = \tilde A x(i) + \tilde B(q_i) u(i) + w(i)`, the steady-state Kalman
filter in its **current (filtered) form** is

.. math::

    \hat x(i|i-1) &= \tilde A\, \hat x(i-1|i-1) + \tilde B(q_{i-1})\, u(i-1)
        && \text{(predict)} \\
    \hat x(i|i) &= \hat x(i|i-1) + L\,\big(y(i) - C \hat x(i|i-1)\big)
        && \text{(correct)}

with the gain and covariances

.. math::

    P = \tilde A P \tilde A^T - \tilde A P C^T (C P C^T + V)^{-1} C P \tilde A^T + W,
    \qquad L = P C^T (C P C^T + V)^{-1},
    \qquad P_{i|i} = (I - L C) P,

where :math:`V = \sigma_v^2 I_m`. :math:`P` is the **predicted** error covariance of
:math:`\hat x(i|i-1)`, the stabilizing solution of the filter's discrete algebraic
Riccati equation (:func:`scipy.linalg.solve_discrete_are` on the dual pair
:math:`(\tilde A^T, C^T)`), and :math:`P_{i|i}` the covariance of the **filtered**
estimate :math:`\hat x(i|i)` that the MPC receives: the reading :math:`y(i)` is taken
at :math:`t_i` before :math:`u(i)` is computed. The actuator path does not enter
:math:`P` or :math:`L` (the input is known), so one gain serves the moving actuator.
The estimation error evolves as :math:`e(i|i) = (I - LC)\tilde A\, e(i-1|i-1)` + noise,
so the observer's eigenvalues are those of :math:`(I - L C)\tilde A`.

**Default process noise.** The modal model is exact for its own modes in open loop
(:mod:`workbench.plant`): the real model error is what the sensors see of the truncated
modes (observation spillover), which no :math:`W` on the kept modes describes. So
:math:`W` is a tuning knob: it sets how fast the filter forgets a wrong estimate, and
how large it believes its error is. The default :math:`\sigma_w` =
:data:`DEFAULT_PROCESS_NOISE` = :math:`10^{-3}` (state units per sample) is, for the
paper's model read by three sensors with :math:`\sigma_v = 10^{-3}`, where the filter
is as fast as it gets: the slowest observer eigenvalue has modulus 0.854 (an error
halves in about 4.4 samples, well inside one 25-sample arm transfer), against 0.882 at
:math:`\sigma_w = 10^{-4}` and 0.997 at :math:`\sigma_w = 0`; a larger :math:`\sigma_w`
buys no speed (0.854 at :math:`10^{-2}`) but inflates the covariance, and with it the
back-off, ten-fold.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from workbench.core import validate as check
from workbench.modal.galerkin import ACTUATOR_SHAPES, ModalModel

#: Default standard deviation :math:`\sigma_w` of the modal process noise (see the module).
DEFAULT_PROCESS_NOISE = 1e-3
#: A column of C below this fraction of the largest entry counts as zero (a node).
BLIND_TOLERANCE = 1e-9


@dataclass(frozen=True, eq=False)
class Observer:
    r"""A steady-state Kalman filter of a :class:`~workbench.modal.galerkin.ModalModel`.

    Build it with :func:`build_observer`. All arrays are read-only.

    Attributes
    ----------
    model : ModalModel
        The modal model the filter runs (n modes).
    sensors : tuple of float, or tuple of (float, float)
        Sensor positions :math:`\zeta_1, \dots, \zeta_m`, in length units; on the plate
        one point :math:`(\zeta_1, \zeta_2)` per sensor.
    sensor_shape : {"point", "box", "bump"}
        Footprint of each sensor; ``"point"`` is :math:`\delta(\zeta - \zeta_j)`.
    sensor_width : float or tuple of float
        Width of a ``"box"`` or ``"bump"`` footprint, in length units (0 for a point);
        on the plate a float or one width per axis, as the actuator's.
    measurement_noise : float
        :math:`\sigma_v`, standard deviation of each reading, in state units.
    process_noise : float
        :math:`\sigma_w`, standard deviation of the noise on each modal coordinate per
        sample, in state units (the filter's assumption; see the module docstring).
    C : ndarray, shape (m, n)
        Output matrix :math:`C_{jn} = (c_{d_j}, \phi_n)`.
    gain : ndarray, shape (n, m)
        Steady-state Kalman gain :math:`L` of the current (filtered) form.
    covariance : ndarray, shape (n, n)
        :math:`P_{i|i}`, the error covariance of the filtered estimate :math:`\hat x(i|i)`.
    predicted_covariance : ndarray, shape (n, n)
        :math:`P`, the error covariance of the prediction :math:`\hat x(i|i-1)` (the
        solution of the Riccati equation).
    innovation_covariance : ndarray, shape (m, m)
        :math:`S = C P C^T + V`, the covariance of the innovation
        :math:`y(i) - C\hat x(i|i-1)`.
    """

    model: ModalModel
    sensors: tuple[float, ...]
    sensor_shape: str
    sensor_width: float
    measurement_noise: float
    process_noise: float
    C: np.ndarray
    gain: np.ndarray
    covariance: np.ndarray
    predicted_covariance: np.ndarray
    innovation_covariance: np.ndarray

    @property
    def n_sensors(self) -> int:
        """Number of sensors m."""
        return len(self.sensors)

    @property
    def error_dynamics(self) -> np.ndarray:
        r""":math:`(I - L C)\tilde A`, shape (n, n): the estimation error's one-step map."""
        n = self.model.n_modes
        return (np.eye(n) - self.gain @ self.C) * self.model.A[None, :]

    @property
    def eigenvalues(self) -> np.ndarray:
        r"""Eigenvalues of :math:`(I - LC)\tilde A`, largest modulus first."""
        ev = np.linalg.eigvals(self.error_dynamics)
        return ev[np.argsort(-np.abs(ev))]

    def point_std(self, zeta: float) -> float:
        r"""Standard deviation :math:`\sqrt{S P_{i|i} S^T}` of the estimate's error at ``zeta``.

        :math:`S_n = \phi_n(\zeta)`: the error of :math:`\hat x(\zeta)` on the model's
        modes (the truncated modes are not in the filter and not in this number).
        """
        S = self.model.point_functional(zeta)
        return float(np.sqrt(max(S @ self.covariance @ S, 0.0)))

    # -- the filter ----------------------------------------------------------------------
    def _x(self, name: str, x) -> np.ndarray:
        arr = np.asarray(x, dtype=float)
        n = self.model.n_modes
        if arr.shape != (n,) or not np.isfinite(arr).all():
            raise ValueError(f"{name} must be {n} finite modal coordinates, got {x!r}")
        return arr

    def _y(self, y) -> np.ndarray:
        arr = np.atleast_1d(np.asarray(y, dtype=float))
        if arr.shape != (self.n_sensors,) or not np.isfinite(arr).all():
            raise ValueError(f"y must be {self.n_sensors} finite readings, got {y!r}")
        return arr

    def measure(self, x) -> np.ndarray:
        r"""Noise-free readings :math:`C x` of the modal state ``x`` (n,), shape (m,)."""
        return self.C @ self._x("x", x)

    def predict(self, x_hat, u: float, position: float) -> np.ndarray:
        r""":math:`\hat x(i|i-1) = \tilde A \hat x(i-1|i-1) + \tilde B(q_{i-1}) u(i-1)`."""
        return self.model.step(self._x("x_hat", x_hat), check.finite("u", u), position)

    def innovation(self, x_pred, y) -> np.ndarray:
        r"""The innovation :math:`\nu = y(i) - C \hat x(i|i-1)`, shape (m,)."""
        return self._y(y) - self.C @ self._x("x_pred", x_pred)

    def correct(self, x_pred, y) -> np.ndarray:
        r""":math:`\hat x(i|i) = \hat x(i|i-1) + L\,(y(i) - C\hat x(i|i-1))`."""
        return self._correct(self._x("x_pred", x_pred), self._y(y))

    def _correct(self, x_pred: np.ndarray, y: np.ndarray) -> np.ndarray:
        """:meth:`correct` of arguments already checked."""
        return x_pred + self.gain @ (y - self.C @ x_pred)

    def update(self, x_hat, u: float, y, position: float) -> np.ndarray:
        r"""One filter step: from :math:`\hat x(i-1|i-1)`, the input :math:`u(i-1)` held
        with the actuator at ``position`` :math:`q_{i-1}`, and the new reading
        :math:`y(i)`, return the next estimate :math:`\hat x(i|i)` (predict, then correct).
        """
        # every argument checked once (predict's checks, then the reading's)
        return self._correct(self.predict(x_hat, u, position), self._y(y))

    def nis(self, innovation) -> float:
        r"""Normalized innovation squared :math:`\nu^T S^{-1} \nu` (χ² with m d.o.f.)."""
        nu = self._y(innovation)
        return float(nu @ np.linalg.solve(self.innovation_covariance, nu))


def observability_gramian(model: ModalModel, C: np.ndarray, steps: int = 50) -> np.ndarray:
    r"""Observability Gramian of :math:`(\tilde A, C)` over ``steps`` samples, shape (n, n).

    .. math::

        W_o = \sum_{k=0}^{K-1} (\tilde A^T)^k C^T C\, \tilde A^k,

    over a finite window (default K = 50, the paper's horizon), because the sum
    diverges for the unstable modes. Its smallest eigenvalue measures how well the
    worst-seen direction of the state shows in K readings: 0 when a mode is unobservable.
    """
    return gramian(model.A, np.asarray(C, dtype=float).T, steps)


def gramian(a: np.ndarray, B: np.ndarray, steps: int) -> np.ndarray:
    r"""Finite-window Gramian :math:`\sum_{k=0}^{K-1} \operatorname{diag}(a)^k B B^T
    \operatorname{diag}(a)^k` of a diagonal system, in closed form (geometric sums).

    ``B`` has shape (n, p): the input vectors for the controllability Gramian, or
    :math:`C^T` for the observability Gramian. Shape (n, n).
    """
    a = np.asarray(a, dtype=float)
    K = check.integer_at_least("steps", steps, 1)
    r = np.outer(a, a)
    # (1 - r^K)/(1 - r), read as K where r = 1
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.where(np.isclose(r, 1.0, rtol=0, atol=1e-14), K, (1.0 - r**K) / (1.0 - r))
    return (B @ B.T) * s


def gramian_scan(model: ModalModel, positions, steps: int = 50) -> tuple[np.ndarray, np.ndarray]:
    r"""Smallest eigenvalue of the slow modes' Gramians, one sensor or actuator at each position.

    For a sensor at :math:`\zeta` the observability Gramian of the unstable modes,
    :math:`W_o = \sum_k (\tilde A_s^T)^k C_s^T C_s \tilde A_s^k` with
    :math:`C_s = \phi_s(\zeta)`; for the actuator at :math:`q` the controllability
    Gramian :math:`W_c = \sum_k \tilde A_s^k \tilde B_s(q) \tilde B_s(q)^T
    (\tilde A_s^T)^k`, both over ``steps`` samples (:func:`gramian`). Where a position
    sits on a node of an unstable mode, both vanish: the two faces of Remark 1.

    Returns ``(observability, controllability)``, each of shape (len(positions),). On the
    plate ``positions`` are points (m, 2) (or one (2,)).
    """
    z = np.atleast_1d(model.pde.check_position("positions", positions))
    if model.pde.dimension > 1:  # points of a domain: one row each
        z = z.reshape(-1, model.pde.dimension)
    a = model.A[model.slow]
    obs, ctrl = np.empty(len(z)), np.empty(len(z))
    for k, p in enumerate(z):
        C = model.point_functional(p)[model.slow][:, None]
        B = model.B(p)[model.slow][:, None]
        obs[k] = np.linalg.eigvalsh(gramian(a, C, steps)).min()
        ctrl[k] = np.linalg.eigvalsh(gramian(a, B, steps)).min()
    return np.maximum(obs, 0.0), np.maximum(ctrl, 0.0)


def unobservable_unstable_modes(model: ModalModel, C: np.ndarray) -> list[int]:
    """Indices of the unstable modes whose column of C vanishes (the PBH test, see the module)."""
    C = np.asarray(C, dtype=float)
    scale = max(float(np.abs(C).max()), 1.0) if C.size else 1.0
    return [k for k in range(model.n_unstable) if np.abs(C[:, k]).max() < BLIND_TOLERANCE * scale]


def _check_sensors(model: ModalModel, sensors) -> tuple:
    """The sensor positions as a tuple: floats on the bar, ``(zeta_1, zeta_2)`` pairs on a
    domain of the plane (``sensors`` of shape (m, 2), or (2,) for one sensor)."""
    dim = model.pde.dimension
    if dim > 1:  # points of a domain: the domain's own check names the field
        if isinstance(sensors, tuple | list) and len(sensors) == 0:
            raise ValueError("sensors must hold at least one point (an empty list sees nothing)")
        pts = np.asarray(model.pde.check_position("sensors", sensors)).reshape(-1, dim)
        values = tuple(tuple(float(c) for c in row) for row in pts)
        if not values:
            raise ValueError("sensors must hold at least one point (an empty list sees nothing)")
        if len(set(values)) != len(values):
            raise ValueError(f"sensors must be distinct points, got repeats in {values}")
        return values
    try:
        values = tuple(float(s) for s in np.atleast_1d(np.asarray(sensors, dtype=float)))
    except (TypeError, ValueError):
        raise ValueError(
            f"sensors must be positions in [0, {model.pde.length:g}], got {sensors!r}"
        ) from None
    if not values:
        raise ValueError("sensors must hold at least one position (an empty list sees nothing)")
    model.pde.check_position("sensors", values)
    if len(set(values)) != len(values):
        raise ValueError(f"sensors must be distinct positions, got repeats in {values}")
    return values


def build_observer(
    model: ModalModel,
    sensors,
    measurement_noise: float,
    process_noise: float | None = None,
    sensor_shape: str = "point",
    sensor_width: float = 0.0,
) -> Observer:
    r"""The steady-state Kalman filter of ``model`` read by point sensors at ``sensors``.

    Parameters
    ----------
    model : ModalModel
        The controller's modal model (n modes, sample time h).
    sensors : sequence of float, or array_like (m, 2)
        Distinct sensor positions in :math:`[0, l]`, at least one; on a model of the plate
        (a PDE with a ``domain``) distinct points of the plate, shape (m, 2), and
        :math:`C_{jn} = \phi_n(\zeta_j)`, the plate's eigenfunctions at the points.
    measurement_noise : float
        :math:`\sigma_v \ge 0`, standard deviation of each reading (state units).
    process_noise : float, optional
        :math:`\sigma_w \ge 0` of the noise on each modal coordinate per sample; default
        :data:`DEFAULT_PROCESS_NOISE` (why: see the module docstring). Not both noises
        may be 0.
    sensor_shape : {"point", "box", "bump"}
        Footprint of the sensors, as the actuator's. Default ``"point"``.
    sensor_width : float
        Width of a ``"box"`` or ``"bump"`` footprint (0 for a point).

    Returns
    -------
    Observer
        With ``.C`` (m, n), ``.gain`` (n, m), ``.covariance`` (n, n) and ``.update``.

    Raises
    ------
    ValueError
        Naming ``sensors`` when a position lies outside the domain, the list is empty or
        repeats a position, or an unstable mode is unobservable from the set (PBH); naming
        the noise when it is negative or not finite.
    """
    if not isinstance(model, ModalModel):
        raise ValueError(f"model must be a ModalModel, got {type(model).__name__}")
    sensors = _check_sensors(model, sensors)
    sigma_v = check.nonnegative("measurement_noise", measurement_noise)
    sigma_w = check.nonnegative(
        "process_noise", DEFAULT_PROCESS_NOISE if process_noise is None else process_noise
    )
    if sigma_v == 0.0 and sigma_w == 0.0:
        raise ValueError("measurement_noise and process_noise cannot both be 0: no filter exists")
    if sensor_shape not in ACTUATOR_SHAPES:
        raise ValueError(f"sensor_shape must be one of {ACTUATOR_SHAPES}, got {sensor_shape!r}")
    # The sensor footprint is the actuator's: (c_d, φ_n) is the same integral as B_n(q).
    footprint = dataclasses.replace(model, actuator=sensor_shape, actuator_width=sensor_width)
    C = np.atleast_2d(footprint.input_vector(np.array(sensors)))
    blind = unobservable_unstable_modes(model, C)
    if blind:
        raise ValueError(
            f"sensors {sensors} cannot see the unstable mode(s) {blind}: every sensor sits "
            "on a node of phi_n (C[:, n] = 0, the PBH test), so no filter can estimate them; "
            "move a sensor off the node (e.g. off l/2 for phi_1 under Neumann conditions)"
        )
    n, m = model.n_modes, len(sensors)
    A = np.diag(model.A)
    W = sigma_w**2 * np.eye(n)
    V = sigma_v**2 * np.eye(m)
    try:
        P = sla.solve_discrete_are(A.T, C.T, W, V)
    except (np.linalg.LinAlgError, ValueError) as err:
        raise ValueError(
            f"the filter's Riccati equation has no stabilizing solution for these sensors "
            f"and noises ({err}); give a positive measurement_noise or process_noise"
        ) from None
    P = 0.5 * (P + P.T)
    S = C @ P @ C.T + V
    L = np.linalg.solve(S, C @ P).T  # P C^T S^{-1}, S symmetric
    I_LC = np.eye(n) - L @ C
    P_filtered = I_LC @ P @ I_LC.T + L @ V @ L.T  # Joseph form: symmetric by construction
    if not (np.all(np.isfinite(L)) and np.all(np.isfinite(P_filtered))):
        raise ValueError("the filter's Riccati solution is not finite; check the noises")
    arrays = [np.ascontiguousarray(a) for a in (C, L, P_filtered, P, S)]
    for a in arrays:
        a.flags.writeable = False
    width = float(sensor_width) if np.ndim(sensor_width) == 0 else tuple(map(float, sensor_width))
    return Observer(model, sensors, sensor_shape, width, sigma_v, sigma_w, *arrays)


__all__ = [
    "DEFAULT_PROCESS_NOISE",
    "Observer",
    "build_observer",
    "gramian",
    "gramian_scan",
    "observability_gramian",
    "unobservable_unstable_modes",
]
