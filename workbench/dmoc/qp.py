r"""The readable DMOC quadratic program (10a)-(10d) of the actuator arm (paper §II-A).

Written once, in vector form: for an arm with d axes the positions are the rows
:math:`q_k^\top` of a (N + 1, d) variable and :math:`M, C, K` are symmetric (d, d)
matrices, so that ``v @ M`` has the rows :math:`(M v_k)^\top`. For the paper's one-axis
arm (numbers :math:`M, C, K`) the variables are vectors and ``M * v`` is the same
product; the equations are the same lines of code.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import cvxpy as cp
import numpy as np


class DMOCQP(NamedTuple):
    """What :func:`dmoc_qp` returns: the problem and its named parts."""

    problem: cp.Problem
    q: cp.Variable
    u: cp.Variable
    constraints: dict[str, list[cp.Constraint]]
    #: the named expressions the constraints are written in: ``v`` (v_k), ``q_alpha``
    #: (q_{k+α}), ``f`` (f_{k+α}), ``L_v`` (∂_v L_k = M v_k), ``L_q`` (∂_q L_k = -K q_{k+α});
    #: :func:`workbench.show` prints them by name; for a matrix arm also the constants
    #: ``M``, ``C`` and ``K``
    definitions: dict[str, cp.Expression]


def named(M, C, K) -> tuple:
    """``M``, ``C``, ``K`` as the cvxpy constants named ``M``, ``C``, ``K`` (matrices), or
    unchanged (numbers): :func:`workbench.show` then prints a matrix by its name."""
    if not isinstance(M, np.ndarray):
        return M, C, K
    return tuple(cp.Constant(A, name=n) for A, n in ((M, "M"), (C, "C"), (K, "K")))


def times(A, x):
    r""":math:`A x`, row by row: ``A * x`` for a number ``A``; for a symmetric matrix
    ``A`` (an array or a cvxpy constant) ``A @ x`` for a vector ``x`` and ``x @ A`` for
    an array whose rows are vectors :math:`x_k^\top` (its rows are then
    :math:`(A x_k)^\top`)."""
    if not isinstance(A, np.ndarray | cp.Constant):
        return A * x
    return A @ x if len(np.shape(x)) <= 1 else x @ A


def _box(name: str, x: cp.Expression, limits: tuple[float, float] | None) -> list:
    """``low <= x <= high`` with the infinite sides left out."""
    if limits is None:
        return []
    low, high = limits
    out = []
    if math.isfinite(low):
        out.append(x >= low)
    if math.isfinite(high):
        out.append(x <= high)
    return out


def dmoc_qp(
    M, C, K, h, alpha, steps: int, q_0, q_T, p_0, p_T,
    force_bounds: tuple[float, float] | None = None,
    velocity_bounds: tuple[float, float] | None = None,
    suffix: str = "",
) -> DMOCQP:  # fmt: skip
    r"""The DMOC quadratic program (10) of a transfer in ``steps`` steps of ``h``.

    With :math:`N = N_d` steps of :math:`h`, discrete velocities
    :math:`v_k = (q_{k+1} - q_k)/h` and forces :math:`f_{k+\alpha} = u_{k+\alpha} - C v_k`:

    .. math::

        \min_{q_{0:N},\, u_{0:N-1}} \quad & \sum_{k=0}^{N-1} h\, \tfrac12
            \|u_{k+\alpha}\|^2 \\
        \text{s.t.} \quad & q_0 = q(0), \qquad q_N = q(T) \\
        \text{(10a)} \quad & \frac{M v_0 - p(0)}{h} + (1-\alpha) K q_{\alpha}
            = (1-\alpha) f_{\alpha} \\
        \text{(10b)} \quad & \frac{M}{h}(v_k - v_{k-1}) + (1-\alpha) K q_{k+\alpha}
            + \alpha K q_{k-1+\alpha}
            = (1-\alpha) f_{k+\alpha} + \alpha f_{k-1+\alpha},
            \quad k = 1 \dots N-1 \\
        \text{(10c)} \quad & \frac{p(T) - M v_{N-1}}{h} + \alpha K q_{N-1+\alpha}
            = \alpha f_{N-1+\alpha} \\
        \text{(10d)} \quad & f_{\min} \le u_{k+\alpha} \le f_{\max},
            \quad k = 0 \dots N-1 \\
        & v_{\min} \le v_k \le v_{\max}, \quad k = 0 \dots N-1

    with :math:`p(0) = M \dot q(0)` and :math:`p(T) = M \dot q(T)`. These are the
    paper's (10a)–(10c) with :math:`\partial_v L_k = M v_k` and
    :math:`\partial_q L_k = -K q_{k+\alpha}`; the code writes them in that form.

    For an arm with d axes, :math:`q_k, u_{k+\alpha}, v_k \in \mathbb{R}^d`,
    :math:`M, C, K` are symmetric (d, d) matrices, :math:`\|u\|^2 = u^\top u`, and the
    bounds (10d) and on :math:`v_k` hold for every component (a box, the same pair on
    every axis). The variables are (N + 1, d) and (N, d) arrays whose rows are
    :math:`q_k^\top` and :math:`u_{k+\alpha}^\top`.

    Called by :func:`~workbench.dmoc.build_dmoc` once in physical units and once in the
    units of :class:`~workbench.dmoc.scaling.Scales` (every symbol hatted, variables
    named with ``suffix``): the equations have the same form in both.

    Parameters
    ----------
    M, C, K : float, ndarray of shape (d, d) or cvxpy.Constant
        Mass, damping and stiffness: numbers for the one-axis arm, symmetric matrices
        for an arm with d axes (arrays are wrapped by :func:`named`).
    h, alpha : float
        Time step :math:`h` and quadrature point :math:`\alpha`.
    steps : int
        :math:`N = N_d`.
    q_0, q_T, p_0, p_T : float, array of shape (d,) or cvxpy.Expression
        Boundary positions and momenta (parameters, or affine in them: the problem is DPP).
    force_bounds, velocity_bounds : (float, float) or None
        Checked (low, high) pairs; an infinite side is left out, None means no bound.
    suffix : str
        Appended to the variables' names ``q`` and ``u``.

    Returns
    -------
    DMOCQP
        The problem, its variables ``q`` (nodes :math:`q_0 \dots q_N`, shape (N + 1,)
        or (N + 1, d)) and ``u`` (:math:`u_{k+\alpha}`, shape (N,) or (N, d)), and its
        constraints grouped by equation number:
        ``"boundary"``, ``"10a"``, ``"10b"``, ``"10c"``, ``"10d"`` and ``"velocity"``.
    """
    matrix = isinstance(M, np.ndarray | cp.Constant)
    axes = (M.shape[0],) if matrix else ()
    if isinstance(M, np.ndarray):
        M, C, K = named(M, C, K)
    q = cp.Variable((steps + 1, *axes), name="q" + suffix)  # q_0 … q_N
    u = cp.Variable((steps, *axes), name="u" + suffix)  # u_{k+α}, k = 0 … N-1
    v = (q[1:] - q[:-1]) / h  # v_k = (q_{k+1} - q_k)/h
    q_a = (1 - alpha) * q[:-1] + alpha * q[1:]  # q_{k+α}
    f = u - times(C, v)  # f_{k+α} = u_{k+α} - C v_k
    dL_dv = times(M, v)  # ∂_v L_k
    dL_dq = -times(K, q_a)  # ∂_q L_k
    N = u.shape[0]
    constraints = {
        "boundary": [q[0] == q_0, q[N] == q_T],
        "10a": [(dL_dv[0] - p_0) / h - (1 - alpha) * dL_dq[0] == (1 - alpha) * f[0]],
        "10b": [
            (dL_dv[1:] - dL_dv[:-1]) / h - (1 - alpha) * dL_dq[1:] - alpha * dL_dq[:-1]
            == (1 - alpha) * f[1:] + alpha * f[:-1]
        ],
        "10c": [(p_T - dL_dv[-1]) / h - alpha * dL_dq[-1] == alpha * f[-1]],
        "10d": _box("force_bounds", u, force_bounds),
        "velocity": _box("velocity_bounds", v, velocity_bounds),
    }
    objective = cp.Minimize(h * 0.5 * cp.sum_squares(u))
    problem = cp.Problem(objective, [c for group in constraints.values() for c in group])
    definitions = {"M": M, "C": C, "K": K} if matrix else {}
    definitions |= {"v": v, "q_alpha": q_a, "f": f, "L_v": dL_dv, "L_q": dL_dq}
    return DMOCQP(problem, q, u, constraints, definitions)
