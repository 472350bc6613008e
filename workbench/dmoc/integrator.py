r"""The variational integrator of the arm: the discrete equations (9), (10) stepped forward.

:func:`integrate` steps the same discrete Lagrange–d'Alembert equations that
:func:`~workbench.dmoc.build_dmoc` imposes as constraints, from an initial state;
:func:`energy` is the mechanical energy :math:`E = \tfrac12 M v^2 + \tfrac12 K q^2`
used to judge it.

Why a variational integrator
    For a linear arm the :math:`\alpha = \tfrac12` integrator is the implicit midpoint
    rule in :math:`(q, p)`, which conserves every quadratic invariant: in the free
    undamped flow the energy is conserved to round-off. For :math:`\alpha \in \{0, 1\}`
    it is symplectic Euler, which exactly conserves the modified energy
    :math:`E \mp \tfrac{h K}{2M} q p`; since :math:`|qp| \le E/\omega`, the relative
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


def _controls(u, steps: int) -> np.ndarray:
    if u is None:
        return np.zeros(steps)
    u = np.asarray(u, dtype=float)
    if u.ndim == 0:
        u = np.full(steps, float(u))
    if u.shape != (steps,) or not np.all(np.isfinite(u)):
        raise ValueError(f"u must be None, a number or {steps} finite values, got shape {u.shape}")
    return u


def integrate(
    arm: Arm,
    q0: float,
    v0: float,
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

    for :math:`v_k` (it is linear: :math:`v_k\,[M + \alpha(1-\alpha)h^2K + (1-\alpha)hC]
    = p_k + (1-\alpha)h(u_{k+\alpha} - Kq_k)`), sets :math:`q_{k+1} = q_k + h v_k`, and
    takes the new momentum from the right-end equation, the (10c) form,

    .. math::

        p_{k+1} = M v_k + \alpha h\,(u_{k+\alpha} - C v_k - K q_{k+\alpha}).

    Eliminating :math:`p_k` between two consecutive steps gives exactly (10b), so this
    integrator and :func:`~workbench.dmoc.build_dmoc` share one set of discrete equations.

    Parameters
    ----------
    arm : Arm
    q0, v0 : float
        Initial position and velocity; :math:`p_0 = M v_0`.
    dt : float
        Time step h > 0.
    steps : int
        Number of steps ≥ 1.
    alpha : float
        Quadrature point in [0, 1].
    u : None, float or array of shape (steps,)
        Controls :math:`u_{k+\alpha}`; None for the free flow.

    Returns
    -------
    t, q, v : ndarray, shape (steps + 1,)
        Node times, positions and node velocities :math:`p_k / M` (the velocities of
        the discrete Legendre transform, so :func:`energy` of ``(q, v)`` is the energy
        of the discrete state). Discrete velocities are ``np.diff(q) / dt``.
    """
    if not isinstance(arm, Arm):
        raise ArgumentTypeError(f"arm must be an Arm, got {type(arm).__name__}")
    q0 = check.finite("q0", q0)
    v0 = check.finite("v0", v0)
    h = check.positive("dt", dt)
    steps = check.integer_at_least("steps", steps, 1)
    check.within_budget("steps", 4 * 8 * (steps + 1), f"{steps} steps of q, p, t and u")
    alpha = check.in_interval("alpha", alpha, 0.0, 1.0)
    u = _controls(u, steps)
    M, C, K = float(arm.mass), float(arm.damping), float(arm.stiffness)
    lhs = M + alpha * (1 - alpha) * h * h * K + (1 - alpha) * h * C
    q = np.empty(steps + 1)
    p = np.empty(steps + 1)
    q[0], p[0] = q0, M * v0
    for k in range(steps):
        vk = (p[k] + (1 - alpha) * h * (u[k] - K * q[k])) / lhs
        q[k + 1] = q[k] + h * vk
        q_a = q[k] + alpha * h * vk
        p[k + 1] = M * vk + alpha * h * (u[k] - C * vk - K * q_a)
    return h * np.arange(steps + 1), q, p / M


def energy(arm: Arm, q, v) -> np.ndarray:
    r"""Mechanical energy :math:`E = \tfrac12 M v^2 + \tfrac12 K q^2` of a state, in J.

    For a discrete state pass the node velocity :math:`p_k/M` returned by
    :func:`integrate`.
    """
    q = np.asarray(q, dtype=float)
    v = np.asarray(v, dtype=float)
    return 0.5 * arm.mass * v**2 + 0.5 * arm.stiffness * q**2
