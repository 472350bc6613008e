r"""Discrete mechanics and optimal control (DMOC) of the actuator arm (paper §II-A, Fig. 2).

The arm (2), :math:`M\ddot q + C\dot q + Kq = u`, has the Lagrangian and the
non-conservative force

.. math::

    L(q, v) = \tfrac12 M v^2 - \tfrac12 K q^2, \qquad f = u - C v .

DMOC discretizes the Lagrange–d'Alembert principle (7) itself rather than the equations
of motion. With nodes :math:`q_0, \dots, q_{N_d}`, step :math:`h = T/N_d`, the discrete
velocity :math:`v_k = (q_{k+1} - q_k)/h` and the quadrature point
:math:`x_{k+\alpha} = (1-\alpha)x_k + \alpha x_{k+1}`, the discrete principle (8)
(here with the quadrature weight h written out; it cancels)

.. math::

    \delta \sum_{k=0}^{N_d-1} h\, L\big(q_{k+\alpha}, v_k\big)
    + \sum_{k=0}^{N_d-1} h\, f_{k+\alpha}\, \delta q_{k+\alpha} = 0

gives, by varying each interior node :math:`q_k`, the discrete equations of motion (9).
With :math:`\partial_v L_k = M v_k` and :math:`\partial_q L_k = -K q_{k+\alpha}` they read

.. math::

    \frac{M}{h}(v_k - v_{k-1}) + (1-\alpha) K q_{k+\alpha} + \alpha K q_{k-1+\alpha}
    = (1-\alpha)(u_{k+\alpha} - C v_k) + \alpha (u_{k-1+\alpha} - C v_{k-1}).

Varying the end nodes gives the discrete Legendre transforms; matching them to the
given momenta :math:`p(0) = M\dot q(0)` and :math:`p(T) = M\dot q(T)` gives the boundary
equations (10a) and (10c). :func:`build_dmoc` states the whole quadratic program.

.. note:: **A slip in the printed paper.** The printed linear example and its copy
   (29g)–(29i) carry :math:`-K` where :math:`\partial_q L = -Kq` makes it
   :math:`+K` (the printed sign models a negative spring), write :math:`q_0` in (29g)
   where :math:`q_{0+\alpha}` belongs, and write :math:`q_{N}` in (29i) where
   :math:`q_{N_d-1+\alpha}` belongs. (10d) indexes the forces :math:`k = 0 \dots N_d`,
   but there are only the :math:`N_d` forces :math:`f_{k+\alpha}`,
   :math:`k = 0 \dots N_d - 1`. This module uses the derived equations; the tests check
   that their solution converges to the continuous optimum of (2).

Which force is bounded
    (10d) bounds the force. Here the bound applies to the *control* :math:`u_{k+\alpha}`,
    the force the motor delivers; damping is not actuated, so bounding
    :math:`u - Cv` would not model a motor limit.

Observed convergence (see ``tests/test_dmoc.py``)
    The DMOC cost :math:`\sum_k h\,\tfrac12 u_{k+\alpha}^2` converges to the continuous
    minimum energy :math:`\tfrac12 d^\top W_T^{-1} d` (:mod:`workbench.reference.arm`).
    Orders are least-squares slopes of log error against log h:

    ============================================  ===========  ==========  ===========
    arm and transfer                               α = 0        α = ½       α = 1
    ============================================  ===========  ==========  ===========
    Fig. 2 arm, 0.1 → 0.3 at rest, N_d 10…80       2.00         2.00        2.00
    stiff arm (ωT = 4, C/M = 0.2), moving ends,    1.41         1.99        0.50
    N_d 10…80 (pre-asymptotic)
    same, N_d 160…640                              1.05         2.00        0.94
    stiff arm undamped, rest to rest, N_d 10…80    2.00         1.99        2.00
    stiff arm undamped, moving ends, N_d 160…640   0.97         2.00        1.03
    ============================================  ===========  ==========  ===========

    So :math:`\alpha = \tfrac12` (midpoint) is second order on every arm. The end-point
    rules :math:`\alpha \in \{0, 1\}` are first order: the damping force
    :math:`-C v_k` and the boundary momenta are matched at one end of a step. The
    first-order term vanishes for a rest-to-rest transfer of an undamped arm and grows
    with the damping :math:`C/M` and the boundary velocities otherwise; on the Fig. 2
    transfer (at rest, :math:`C/M = 10^{-5}`) it hides under the :math:`O(h^2)` error
    over every practical refinement. The positions of the :math:`\alpha = \tfrac12`
    solution converge with order 2 as well.

A matrix arm: a gantry or a coupled arm (issue 25)
    With d axes, :math:`q_k \in \mathbb{R}^d` and :math:`M, C, K` symmetric (d, d)
    matrices (:class:`Arm`), :math:`L = \tfrac12 v^\top M v - \tfrac12 q^\top K q`,
    :math:`\partial_v L_k = M v_k`, :math:`\partial_q L_k = -K q_{k+\alpha}`, and the
    equations above hold as written, each a vector equation; the cost is
    :math:`\sum_k h\,\tfrac12 \|u_{k+\alpha}\|^2`. The one-axis arm is the case d = 1,
    and the code is the same (:func:`~workbench.dmoc.qp.dmoc_qp`). For a diagonal
    gantry the QP separates: each axis is the one-axis transfer of that axis
    (``tests/test_dmoc_gantry.py`` checks this to 1e-8, observed 4e-10; it checks a
    coupled arm against the Gramian optimum of the 2d-state system, and a diagonal arm
    in rotated coordinates against the rotated solution). Observed on a coupled damped
    arm with moving ends (ωT = 1.7 and 4.1): order 2.00 for α = ½ over
    :math:`N_d` 10…80; 1.00 for α = 0 and 1 over :math:`N_d` 160…640, as for one axis.

The arm and its variational integrator
    :class:`Arm` lives in :mod:`workbench.dmoc.arm`; stepping the discrete equations (10)
    forward (:func:`integrate`, :func:`energy`) in :mod:`workbench.dmoc.integrator`, whose
    docstring explains why a variational integrator conserves energy. The units in
    which the QP is solved are in :mod:`workbench.dmoc.scaling`, the built problem and
    its solution in :mod:`workbench.dmoc.problem`. All are importable from here too.

DPP
    ``start``, ``end``, ``v_start`` and ``v_end`` are :class:`cvxpy.Parameter` s that
    enter the constraints affinely, so the problem is DPP: :meth:`DMOCProblem.solve`
    with new values re-uses the compiled problem (a transfer table of 20 transfers
    costs 20 solver calls, one compilation).
"""

from __future__ import annotations

import math
import numbers

import cvxpy as cp
import numpy as np

from workbench.core import validate as check
from workbench.core.errors import ArgumentTypeError
from workbench.dmoc.arm import Arm
from workbench.dmoc.problem import DMOCProblem, boundary_value
from workbench.dmoc.qp import dmoc_qp, named, times
from workbench.dmoc.scaling import scaled_arm, scaled_pair, transfer_scales

#: Most steps of one DMOC transfer. Building and solving N = 5000 steps takes about 2 s
#: (CVXPY's compilation grows with N), while α = ½ is already accurate to 1e-6 in the
#: cost at N = 1000 (for a rigid arm the relative error is 1/(N² − 1)); longer transfers
#: are refused.
MAX_STEPS = 5000


def _pair(name: str, value) -> tuple[float, float] | None:
    """A bound given as None, a number b (meaning (-b, b)) or a pair (low, high).

    One side of a pair may be infinite (that side is free); both sides infinite is
    refused, since "no bound" is ``None``.
    """
    if value is None:
        return None
    if isinstance(value, numbers.Real) and not isinstance(value, bool | np.bool_):
        b = check.real(name, value)
        if not (math.isfinite(b) and b >= 0):
            raise ValueError(
                f"{name} given as one number b (meaning (-b, b)) must be finite and >= 0, "
                f"got {value!r}; use None for no bound"
            )
        return -b, b
    return check.bounds(name, value)


def build_dmoc(
    arm: Arm,
    start: float,
    end: float,
    steps: int,
    dt: float,
    alpha: float = 0.5,
    v_start: float = 0.0,
    v_end: float = 0.0,
    force_bounds=None,
    velocity_bounds=None,
) -> DMOCProblem:
    r"""Build the DMOC quadratic program (10) for a transfer of the arm.

    The program is :func:`~workbench.dmoc.qp.dmoc_qp`, (10a)-(10d), with the boundary
    values as parameters.

    Scaling
        In physical units the numbers of this QP span many decades: the Fig. 2 transfer
        costs 3.75e6, and an arm of mass 1e12 or a step of 1e-7 pushes the cost past
        1e18, where a solver's absolute tolerances call a feasible problem infeasible.
        The problem is therefore solved in the units of :class:`Scales`, the transfer
        distance :math:`D`, its duration :math:`T` and the force scale :math:`F`: there
        the positions, controls and cost are O(1) and the equations keep exactly the
        form above, with :math:`\hat M, \hat C, \hat K, \hat h = 1/N_d` in place of
        :math:`M, C, K, h` (``DMOCProblem.scaled_problem``). The solution is returned in
        physical units. ``tests/test_dmoc_validation.py`` checks that masses from 1e-3 to
        1e12 and steps from 1e-7 to 1 solve, against the continuous Gramian optimum.

    Parameters
    ----------
    arm : Arm
        The float arm (one axis), or a matrix arm with d axes (a gantry).
    start, end : float or array of shape (d,)
        Positions :math:`q(0)` and :math:`q(T)`: numbers for the float arm, arrays of
        shape (d,) for a matrix arm. Become parameters.
    steps : int
        Number of steps :math:`N_d`, from 2 to :data:`MAX_STEPS` (5000).
    dt : float
        Time step :math:`h` > 0. The transfer lasts :math:`T = N_d h`.
    alpha : float
        Quadrature point :math:`\alpha \in [0, 1]`; ½ is second-order accurate.
    v_start, v_end : float or array of shape (d,)
        Velocities :math:`\dot q(0)`, :math:`\dot q(T)`; for a matrix arm an array of
        shape (d,), or one number for every axis (the default 0 is rest). Become
        parameters.
    force_bounds : None, float or (float, float)
        Bounds (10d) on the control :math:`u_{k+\alpha}`: a pair (low, high), or one
        number b ≥ 0 for (−b, b). One side of a pair may be infinite (that side is
        free); None, not (−inf, inf), means no bound. For a matrix arm the pair bounds
        every component of every :math:`u_{k+\alpha}` (a box, the same on every axis).
    velocity_bounds : None, float or (float, float)
        Bounds on the discrete velocities :math:`v_k`: a pair (low, high), or one
        number :math:`v_{\max}` for :math:`|v_k| \le v_{\max}`; infinite sides as for
        ``force_bounds``; for a matrix arm a box on every component, as there.

    Returns
    -------
    DMOCProblem
        Call :meth:`DMOCProblem.solve` for a :class:`TransferSolution`.

    Examples
    --------
    >>> import workbench as wb
    >>> tr = wb.build_dmoc(wb.Arm.scaled(), start=0.1, end=0.3, steps=25, dt=0.016)
    >>> sol = tr.solve()
    >>> round(sol.cost / 1e6, 2)
    3.75

    A gantry: two independent axes with their own mass, damping and stiffness (diagonal
    matrices), moved from (0.1, 0.2) to (0.3, 0.5) at rest. It is the two one-axis
    transfers side by side:

    >>> gantry = wb.Arm.gantry(mass=[1000.0, 500.0], damping=[0.01, 0.02], stiffness=[20.0, 0.0])
    >>> sol = wb.build_dmoc(gantry, [0.1, 0.2], [0.3, 0.5], steps=25, dt=0.016).solve()
    >>> sol.q.shape, round(sol.cost / 1e6, 2)
    ((26, 2), 5.87)
    """
    if not isinstance(arm, Arm):
        raise ArgumentTypeError(f"arm must be an Arm, got {type(arm).__name__}")
    alpha = check.in_interval("alpha", alpha, 0.0, 1.0)
    N = check.integer_in_range("steps", steps, 2, MAX_STEPS)
    h = check.positive("dt", dt)
    values = {
        name: boundary_value(arm, name, value)
        for name, value in (("start", start), ("end", end), ("v_start", v_start), ("v_end", v_end))
    }
    force_bounds = _pair("force_bounds", force_bounds)
    velocity_bounds = _pair("velocity_bounds", velocity_bounds)
    M, C, K = (x if arm.is_matrix else float(x) for x in (arm.mass, arm.damping, arm.stiffness))
    try:
        sc = transfer_scales(arm, *values.values(), duration=N * h)
        # The dimensionless solution is O(1) to O(N^2): keep a margin of 1e8 to overflow.
        finite_scales = all(
            math.isfinite(1e8 * x) and x > 0 for x in (sc.distance, sc.time, sc.force, sc.cost)
        )
    except (OverflowError, ZeroDivisionError):  # T**2 overflows, or underflows to 0
        finite_scales = False
    if not finite_scales:
        raise ValueError(
            "start, end, v_start, v_end, dt and steps with this arm give a transfer whose "
            "force or cost overflows a float (force scale D (M/T^2 + C/T + K), cost scale "
            "T F^2); check their units"
        )

    params = {
        name: cp.Parameter(np.shape(value), name=name, value=value)
        for name, value in values.items()
    }
    M, C, K = named(M, C, K)  # matrices: the constants M, C, K, shown by name
    problem, q, u, constraints, definitions = dmoc_qp(
        M, C, K, h, alpha, N,
        q_0=params["start"],
        q_T=params["end"],
        p_0=times(M, params["v_start"]),  # p(0) = M q̇(0)
        p_T=times(M, params["v_end"]),  # p(T) = M q̇(T)
        force_bounds=force_bounds,
        velocity_bounds=velocity_bounds,
    )  # fmt: skip

    # The same program in the units D, T, F of `sc` (see Scales): what the solver sees.
    D, T, F = sc.distance, sc.time, sc.force
    M_, C_, K_ = scaled_arm(arm, sc)
    scaled, q_hat, u_hat, scaled_constraints, _ = dmoc_qp(  # q_hat = q / D, u_hat = u / F
        M_, C_, K_, h / T, alpha, N,
        q_0=params["start"] / D,
        q_T=params["end"] / D,
        p_0=times(M_ * (T / D), params["v_start"]),
        p_T=times(M_ * (T / D), params["v_end"]),
        force_bounds=scaled_pair(force_bounds, F),
        velocity_bounds=scaled_pair(velocity_bounds, D / T),
        suffix="_hat",
    )  # fmt: skip
    return DMOCProblem(
        problem=problem,
        q=q,
        u=u,
        constraints=constraints,
        definitions=definitions,
        arm=arm,
        steps=N,
        dt=h,
        alpha=alpha,
        force_bounds=force_bounds,
        velocity_bounds=velocity_bounds,
        scaled_problem=scaled,
        scaled_constraints=scaled_constraints,
        scales=sc,
        q_hat=q_hat,
        u_hat=u_hat,
        **params,
    )
