r"""The variational integrator of the arm: the discrete equations (9), (10) stepped forward.

:func:`integrate` steps the same discrete Lagrange–d'Alembert equations that
:func:`~workbench.dmoc.build_dmoc` imposes as constraints, from an initial state;
:func:`energy` is the mechanical energy
:math:`E = \tfrac12 v^\top M v + \tfrac12 q^\top K q` used to judge it. Both take the
float arm (positions are numbers) or a matrix arm with d axes (positions are vectors of
length d, :math:`M, C, K` matrices); the equations are the same.

Why a variational integrator
    For a linear arm the :math:`\alpha = \tfrac12` integrator is the implicit midpoint
    rule in :math:`(q, p)`, which conserves every quadratic invariant: in the free
    undamped flow the energy is conserved to round-off. For :math:`\alpha \in \{0, 1\}`
    it is symplectic Euler, which exactly conserves the modified energy
    :math:`E \mp \tfrac{h K}{2M} q p` (one axis); since :math:`|qp| \le E/\omega`, the relative
    energy error stays below :math:`\omega h / (1 - \omega h/2)` for all time, and
    below half that when the flow starts at a turning point (:math:`p_0 = 0`).
    Explicit Euler multiplies the energy by :math:`1 + (\omega h)^2` every step. With
    :math:`\omega h = 0.0314` over :math:`10^4` steps (50 periods) the tests observe a
    largest relative energy error of 2e-14 (α = ½), 0.01596 (α = 0 and 1, the bound
    :math:`(\omega h/2)/(1 - \omega h/2)` attained), and an Euler energy grown
    1.9e4-fold. See :func:`integrate` and :func:`energy`.
"""

from __future__ import annotations

import numpy as np

from workbench.core import validate as check
from workbench.core.errors import ArgumentTypeError
from workbench.dmoc.arm import Arm


def _controls(u, steps: int, axes: tuple[int, ...]) -> np.ndarray:
    shape = (steps, *axes)
    if u is None:
        return np.zeros(shape)
    u = np.asarray(u, dtype=float)
    if u.ndim == 0:
        u = np.full(shape, float(u))
    if u.shape != shape or not np.all(np.isfinite(u)):
        raise ValueError(
            f"u must be None, a number or finite values of shape {shape}, got shape {u.shape}"
        )
    return u


def integrate(
    arm: Arm,
    q0: float | np.ndarray,
    v0: float | np.ndarray,
    dt: float,
    steps: int,
    alpha: float = 0.5,
    u=None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    r"""Step the discrete equations of motion (10) forward: the variational integrator.

    From the node state :math:`(q_k, p_k)` each step solves the left-end momentum
    equation, the (10a) form,

    .. math::

        \frac{M v_k - p_k}{h} + (1-\alpha) K q_{k+\alpha} = (1-\alpha)(u_{k+\alpha} - C v_k)

    for :math:`v_k` (it is linear: :math:`[M + \alpha(1-\alpha)h^2K + (1-\alpha)hC]\,v_k
    = p_k + (1-\alpha)h(u_{k+\alpha} - Kq_k)`), sets :math:`q_{k+1} = q_k + h v_k`, and
    takes the new momentum from the right-end equation, the (10c) form,

    .. math::

        p_{k+1} = M v_k + \alpha h\,(u_{k+\alpha} - C v_k - K q_{k+\alpha}).

    Eliminating :math:`p_k` between two consecutive steps gives exactly (10b), so this
    integrator and :func:`~workbench.dmoc.build_dmoc` share one set of discrete equations.
    For a matrix arm the bracket is a (d, d) matrix, symmetric positive definite, and
    the step solves with it (one factorization for all steps).

    Parameters
    ----------
    arm : Arm
    q0, v0 : float or array of shape (d,)
        Initial position and velocity; :math:`p_0 = M v_0`. Numbers for the float arm;
        for a matrix arm arrays of shape (d,) (``v0`` may be one number for every axis).
    dt : float
        Time step h > 0.
    steps : int
        Number of steps ≥ 1.
    alpha : float
        Quadrature point in [0, 1].
    u : None, float or array of shape (steps,) or (steps, d)
        Controls :math:`u_{k+\alpha}`; None for the free flow.

    Returns
    -------
    t : ndarray, shape (steps + 1,)
        Node times.
    q, v : ndarray, shape (steps + 1,) or (steps + 1, d)
        Node positions and node velocities :math:`M^{-1} p_k` (the velocities of
        the discrete Legendre transform, so :func:`energy` of ``(q, v)`` is the energy
        of the discrete state). Discrete velocities are ``np.diff(q, axis=0) / dt``.
    """
    if not isinstance(arm, Arm):
        raise ArgumentTypeError(f"arm must be an Arm, got {type(arm).__name__}")
    axes = (arm.axes,) if arm.is_matrix else ()
    if arm.is_matrix:
        q0 = check.array("q0", q0, axes)
        v0 = check.array("v0", v0, axes, allow_scalar=True)
    else:
        q0 = check.finite("q0", q0)
        v0 = check.finite("v0", v0)
    h = check.positive("dt", dt)
    steps = check.integer_at_least("steps", steps, 1)
    d = arm.axes
    check.within_budget("steps", 4 * 8 * d * (steps + 1), f"{steps} steps of q, p, t and u")
    alpha = check.in_interval("alpha", alpha, 0.0, 1.0)
    u = _controls(u, steps, axes).reshape(steps, d)
    M, C, K = arm.matrices
    lhs = M + alpha * (1 - alpha) * h * h * K + (1 - alpha) * h * C
    solve = np.linalg.inv(lhs)  # (d, d), symmetric positive definite
    q = np.empty((steps + 1, d))
    p = np.empty((steps + 1, d))
    q[0], p[0] = q0, M @ np.broadcast_to(v0, (d,))
    for k in range(steps):
        vk = solve @ (p[k] + (1 - alpha) * h * (u[k] - K @ q[k]))
        q[k + 1] = q[k] + h * vk
        q_a = q[k] + alpha * h * vk
        p[k + 1] = M @ vk + alpha * h * (u[k] - C @ vk - K @ q_a)
    v = np.linalg.solve(M, p.T).T
    return h * np.arange(steps + 1), q.reshape(steps + 1, *axes), v.reshape(steps + 1, *axes)


def energy(arm: Arm, q, v) -> np.ndarray:
    r"""Mechanical energy :math:`E = \tfrac12 v^\top M v + \tfrac12 q^\top K q` of a state, in J.

    For the float arm ``q`` and ``v`` are numbers or arrays of any shape and
    :math:`E = \tfrac12 M v^2 + \tfrac12 K q^2` elementwise; for a matrix arm their last
    axis has length d and E has the shape of the others. For a discrete state pass the
    node velocity :math:`M^{-1} p_k` returned by :func:`integrate`.
    """
    q = np.asarray(q, dtype=float)
    v = np.asarray(v, dtype=float)
    if not arm.is_matrix:
        return 0.5 * arm.mass * v**2 + 0.5 * arm.stiffness * q**2
    M, _, K = arm.matrices
    return 0.5 * np.einsum("...i,ij,...j->...", v, M, v) + 0.5 * np.einsum(
        "...i,ij,...j->...", q, K, q
    )
