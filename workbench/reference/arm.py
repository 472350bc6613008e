r"""Continuous-time truth for the actuator arm (2), independent of the DMOC code.

The arm :math:`M\ddot q + C\dot q + Kq = u` is written in first-order form with the
state :math:`x = (q, \dot q)`,

.. math::

    \dot x = A x + B u, \qquad
    A = \begin{pmatrix} 0 & 1 \\ -K/M & -C/M \end{pmatrix}, \qquad
    B = \begin{pmatrix} 0 \\ 1/M \end{pmatrix}.

The minimum-energy transfer from :math:`x_0` to :math:`x_T` in time :math:`T`,

.. math::

    \min_u \int_0^T \tfrac12 u(t)^2\, dt
    \quad\text{s.t.}\quad \dot x = Ax + Bu,\; x(0) = x_0,\; x(T) = x_T,

has the closed-form optimum

.. math::

    J^\star = \tfrac12\, d^\top W_T^{-1} d, \qquad
    u^\star(t) = B^\top e^{A^\top (T - t)} W_T^{-1} d, \qquad
    d = x_T - e^{AT} x_0,

with the controllability Gramian
:math:`W_t = \int_0^t e^{As} B B^\top e^{A^\top s}\, ds`. The Gramian is computed with
Van Loan's block matrix exponential (C. F. Van Loan, *Computing integrals involving the
matrix exponential*, IEEE TAC 23 (1978)):

.. math::

    \exp\!\left(\begin{pmatrix} -A & BB^\top \\ 0 & A^\top \end{pmatrix} t\right)
    = \begin{pmatrix} F_{11} & F_{12} \\ 0 & F_{22} \end{pmatrix},
    \qquad W_t = F_{22}^\top F_{12}.

The optimal state is :math:`x^\star(t) = e^{At}x_0 + W_t\, e^{A^\top (T-t)} W_T^{-1} d`.

This module also holds the explicit (forward) Euler scheme for the arm. It is not a
reference solution but the *naive* discretization that the DMOC lesson contrasts with
the variational integrator; it lives here because, like everything in this package, it
is written straight from the continuous equations and shares no code with
:mod:`workbench.dmoc`.

The transfer functions and :func:`euler` take an ``arm``: any object with the
attributes ``mass`` (kg), ``damping`` (N·s/m) and ``stiffness`` (N/m), in any consistent
units. A :class:`workbench.Arm` will do; only those three numbers are read, so no DMOC
code runs. :func:`state_space` takes the three numbers directly.

An arm with d axes
    The transfer functions also take an arm whose three attributes are (d, d) matrices
    (a gantry or a coupled arm, :math:`M` invertible). The state is then
    :math:`x = (q, \dot q) \in \mathbb{R}^{2d}`, the positions first, and

    .. math::

        A = \begin{pmatrix} 0 & I \\ -M^{-1}K & -M^{-1}C \end{pmatrix}, \qquad
        B = \begin{pmatrix} 0 \\ M^{-1} \end{pmatrix},

    with :math:`\int_0^T \tfrac12 \|u\|^2\,dt`; the formulas above hold as written.
    Positions and velocities are then arrays of shape (d,). :func:`euler` is for one
    axis only.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
import scipy.linalg

from workbench.core import validate as check


def state_space(mass, damping, stiffness) -> tuple[np.ndarray, np.ndarray]:
    """First-order matrices ``A`` (2, 2) and ``B`` (2, 1) of the arm in the state (q, q̇).

    With (d, d) matrices ``A`` is (2d, 2d) and ``B`` (2d, d), for the state (q, q̇).
    """
    if np.ndim(mass) == 0:
        A = np.array([[0.0, 1.0], [-stiffness / mass, -damping / mass]])
        B = np.array([[0.0], [1.0 / mass]])
        return A, B
    M, C, K = (np.asarray(x, dtype=float) for x in (mass, damping, stiffness))
    d = M.shape[0]
    Minv = np.linalg.inv(M)
    A = np.block([[np.zeros((d, d)), np.eye(d)], [-Minv @ K, -Minv @ C]])
    B = np.vstack([np.zeros((d, d)), Minv])
    return A, B


def gramian(A: np.ndarray, B: np.ndarray, t: float) -> np.ndarray:
    r"""Controllability Gramian :math:`W_t = \int_0^t e^{As}BB^\top e^{A^\top s}\,ds`.

    Computed by Van Loan's method from one matrix exponential of size 2n. ``t`` may be
    an array of times; the result then has shape ``t.shape + (n, n)``.
    """
    n = A.shape[0]
    Z = np.zeros((2 * n, 2 * n))
    Z[:n, :n] = -A
    Z[:n, n:] = B @ B.T
    Z[n:, n:] = A.T
    t = np.asarray(t, dtype=float)
    F = scipy.linalg.expm(Z * t[..., None, None])
    W = np.swapaxes(F[..., n:, n:], -1, -2) @ F[..., :n, n:]
    return 0.5 * (W + np.swapaxes(W, -1, -2))


@dataclass(frozen=True)
class MinimumEnergyTransfer:
    r"""The continuous minimum-energy transfer of the arm, :math:`\min \int_0^T \frac12 u^2`.

    Build it with :func:`min_energy_transfer`.

    Attributes
    ----------
    A, B : ndarray
        State-space matrices of the arm.
    x0, xT : ndarray, shape (2,) or (2d,)
        Initial and final states (position, velocity); for d axes the d positions,
        then the d velocities.
    duration : float
        Transfer time T.
    """

    A: np.ndarray
    B: np.ndarray
    x0: np.ndarray
    xT: np.ndarray
    duration: float

    @cached_property
    def d(self) -> np.ndarray:
        r"""The state defect :math:`d = x_T - e^{AT}x_0` that the control must remove."""
        return self.xT - scipy.linalg.expm(self.A * self.duration) @ self.x0

    @cached_property
    def multiplier(self) -> np.ndarray:
        r""":math:`\lambda = W_T^{-1} d`."""
        return np.linalg.solve(gramian(self.A, self.B, self.duration), self.d)

    @cached_property
    def cost(self) -> float:
        r"""The optimal cost :math:`J^\star = \frac12 d^\top W_T^{-1} d`."""
        return 0.5 * float(self.d @ self.multiplier)

    def costate(self, t) -> np.ndarray:
        r"""The costate :math:`\mu(t) = e^{A^\top(T-t)} W_T^{-1} d`, shape (len(t), 2d)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        return scipy.linalg.expm(self.A.T * (self.duration - t)[:, None, None]) @ self.multiplier

    def control(self, t) -> np.ndarray:
        r"""The optimal control :math:`u^\star(t) = B^\top \mu(t)`, shape (len(t),)
        for one axis, (len(t), d) for d axes."""
        u = self.costate(t) @ self.B
        return u[:, 0] if self.B.shape[1] == 1 else u

    def state(self, t) -> np.ndarray:
        r"""The optimal state :math:`x^\star(t) = e^{At}x_0 + W_t\,\mu(t)`, shape (len(t), 2d).

        The columns are q and q̇ (for d axes: the d positions, then the d velocities).
        """
        t = np.atleast_1d(np.asarray(t, dtype=float))
        free = scipy.linalg.expm(self.A * t[:, None, None]) @ self.x0
        forced = (gramian(self.A, self.B, t) @ self.costate(t)[..., None])[..., 0]
        return free + forced


def _coefficients(arm) -> tuple:
    """(M, C, K) of any object with ``mass``, ``damping`` and ``stiffness`` attributes:
    numbers, or (d, d) arrays when the mass is a matrix."""
    try:
        values = arm.mass, arm.damping, arm.stiffness
    except AttributeError:
        raise ValueError(
            f"arm must have mass, damping and stiffness attributes, got {arm!r}"
        ) from None
    if np.ndim(values[0]) > 0:
        M, C, K = (
            check.array(f"arm.{n}", v, np.shape(values[0]))
            for n, v in zip(("mass", "damping", "stiffness"), values, strict=True)
        )
        if M.ndim != 2 or M.shape[0] != M.shape[1] or np.linalg.matrix_rank(M) < M.shape[0]:
            raise ValueError(f"arm.mass must be an invertible (d, d) matrix, got {M!r}")
        return M, C, K
    M, C, K = (
        check.finite(f"arm.{n}", v)
        for n, v in zip(("mass", "damping", "stiffness"), values, strict=True)
    )
    if M <= 0:
        raise ValueError(f"arm.mass must be > 0, got {M!r}")
    return M, C, K


def min_energy_transfer(
    arm, q0: float, v0: float, qT: float, vT: float, duration: float
) -> MinimumEnergyTransfer:
    """The continuous minimum-energy transfer from (q0, v0) to (qT, vT) in ``duration``.

    ``arm`` is any object with ``mass``, ``damping`` and ``stiffness`` attributes, e.g. a
    :class:`workbench.Arm` (only those three numbers are read). For an arm with (d, d)
    matrices the positions and velocities are arrays of shape (d,).
    """
    M, C, K = _coefficients(arm)
    A, B = state_space(M, C, K)
    if np.ndim(M) == 0:
        x0 = np.array([check.finite("q0", q0), check.finite("v0", v0)])
        xT = np.array([check.finite("qT", qT), check.finite("vT", vT)])
    else:
        d = (M.shape[0],)
        x0 = np.concatenate([check.array("q0", q0, d), check.array("v0", v0, d)])
        xT = np.concatenate([check.array("qT", qT, d), check.array("vT", vT, d)])
    return MinimumEnergyTransfer(A, B, x0, xT, check.positive("duration", duration))


def min_energy_cost(arm, q0: float, v0: float, qT: float, vT: float, duration: float) -> float:
    r"""The optimal cost :math:`\frac12 d^\top W_T^{-1} d` of the continuous transfer."""
    return min_energy_transfer(arm, q0, v0, qT, vT, duration).cost


def euler(
    arm, q0: float, v0: float, dt: float, steps: int, u=None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    r"""Explicit Euler for :math:`M\ddot q + C\dot q + Kq = u`.

    .. math::

        q_{k+1} = q_k + h\,\dot q_k, \qquad
        \dot q_{k+1} = \dot q_k + \frac{h}{M}\left(u_k - C\dot q_k - K q_k\right).

    For the free undamped flow its energy grows by the factor :math:`1 + (\omega h)^2`
    every step, :math:`\omega^2 = K/M`: after n steps by :math:`(1 + \omega^2h^2)^n`.

    Parameters
    ----------
    arm : object with ``mass``, ``damping``, ``stiffness``
    q0, v0 : float
        Initial position and velocity.
    dt : float
        Time step h.
    steps : int
        Number of steps.
    u : None or array of shape (steps,)
        Control held over each step; None for the free flow.

    Returns
    -------
    t, q, v : ndarray, shape (steps + 1,)
        Times, positions and velocities.
    """
    M, C, K = _coefficients(arm)
    u = np.zeros(steps) if u is None else np.asarray(u, dtype=float)
    if u.shape != (steps,):
        raise ValueError(f"u must have shape ({steps},), got {u.shape}")
    q = np.empty(steps + 1)
    v = np.empty(steps + 1)
    q[0], v[0] = q0, v0
    for k in range(steps):
        q[k + 1] = q[k] + dt * v[k]
        v[k + 1] = v[k] + dt / M * (u[k] - C * v[k] - K * q[k])
    return dt * np.arange(steps + 1), q, v
