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

DPP
    ``start``, ``end``, ``v_start`` and ``v_end`` are :class:`cvxpy.Parameter` s that
    enter the constraints affinely, so the problem is DPP: :meth:`DMOCProblem.solve`
    with new values re-uses the compiled problem (a transfer table of 20 transfers
    costs 20 solver calls, one compilation).
"""

from __future__ import annotations

import math
import numbers
import time
from dataclasses import dataclass, field

import cvxpy as cp
import numpy as np

from . import _validate as check
from .errors import ArgumentTypeError, InfeasibleError, SolveError

#: Solver used for every DMOC problem.
SOLVER = cp.CLARABEL
#: Most steps of one DMOC transfer. Building and solving N = 5000 steps takes about 2 s
#: (CVXPY's compilation grows with N), while α = ½ is already accurate to 1e-6 in the
#: cost at N = 1000 (for a rigid arm the relative error is 1/(N² − 1)); longer transfers
#: are refused.
MAX_STEPS = 5000


@dataclass(frozen=True)
class Arm:
    r"""The linear actuator arm (2), :math:`M\ddot q + C\dot q + Kq = u`.

    The paper writes the motor force of (2) as f; its DMOC example calls it u and
    keeps f = u − C v for the whole non-conservative force. This module follows the
    example.

    Parameters
    ----------
    mass : float
        Inertia :math:`M` > 0, in kg.
    damping : float
        Viscous damping :math:`C` ≥ 0, in N·s/m.
    stiffness : float
        Spring constant :math:`K` ≥ 0, in N/m.

    Any consistent set of units works; positions are then in the length unit of the
    PDE domain (the paper's bar has length 1) and forces in mass·length/time².
    """

    mass: float
    damping: float = 0.0
    stiffness: float = 0.0

    def __post_init__(self) -> None:
        # Store plain floats: a numpy scalar or an int is a number, a bool or str is not.
        object.__setattr__(self, "mass", check.positive("mass", self.mass))
        object.__setattr__(self, "damping", check.nonnegative("damping", self.damping))
        object.__setattr__(self, "stiffness", check.nonnegative("stiffness", self.stiffness))

    @classmethod
    def scaled(cls, L: float = 10.0) -> Arm:
        r"""The scaled arm of Fig. 2: :math:`M = 10L^2`, :math:`C = 10^{-3}L`, :math:`K = 2L`."""
        L = check.positive("L", L)
        return cls(mass=10.0 * L**2, damping=1e-3 * L, stiffness=2.0 * L)

    @property
    def natural_frequency(self) -> float:
        r"""Undamped natural frequency :math:`\omega = \sqrt{K/M}`, in rad/s."""
        return math.sqrt(self.stiffness / self.mass)


@dataclass(frozen=True)
class TransferSolution:
    r"""The optimal DMOC transfer.

    Attributes
    ----------
    t : ndarray, shape (steps + 1,)
        Node times :math:`t_k = k h`.
    q : ndarray, shape (steps + 1,)
        Node positions :math:`q_k`.
    v : ndarray, shape (steps,)
        Discrete velocities :math:`v_k = (q_{k+1} - q_k)/h`, the mean velocity over
        :math:`[t_k, t_{k+1}]`.
    u : ndarray, shape (steps,)
        Controls :math:`u_{k+\alpha}`, acting at :math:`t_k + \alpha h`.
    cost : float
        :math:`\sum_k h\, \tfrac12 u_{k+\alpha}^2`, in N²·s.
    status : str
        The CVXPY status (always ``"optimal"``; other outcomes raise).
    solve_time : float
        Wall time of the (re-)solve through CVXPY, in seconds.
    alpha : float
        The quadrature parameter :math:`\alpha` of the problem.
    v_start, v_end : float
        The boundary velocities :math:`\dot q(0)`, :math:`\dot q(T)` that were imposed.
    """

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    u: np.ndarray
    cost: float
    status: str
    solve_time: float
    alpha: float = 0.5
    v_start: float = 0.0
    v_end: float = 0.0

    @property
    def dt(self) -> float:
        """Time step h."""
        return float(self.t[1] - self.t[0])

    @property
    def t_control(self) -> np.ndarray:
        r"""Times :math:`t_k + \alpha h` at which the controls :math:`u_{k+\alpha}` act."""
        return self.t[:-1] + self.alpha * self.dt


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


@dataclass(frozen=True)
class Scales:
    r"""The units in which :func:`build_dmoc` solves the QP: the transfer is O(1) in them.

    With the distance :math:`D`, the duration :math:`T = N_d h` and the force
    :math:`F = D\,(M/T^2 + C/T + K)` (the force that accelerates, damps or holds the arm
    over the distance :math:`D` in the time :math:`T`), the dimensionless quantities are

    .. math::

        \hat q = q / D, \quad \hat u = u / F, \quad \hat h = h / T = 1/N_d, \quad
        \hat v = v\,T / D, \quad
        \hat M = \frac{M D}{T^2 F}, \quad \hat C = \frac{C D}{T F}, \quad
        \hat K = \frac{K D}{F},

    so that :math:`\hat M + \hat C + \hat K = 1`. Dividing (10a)–(10c) by :math:`F`
    gives the *same* equations with every symbol hatted, and the cost is
    :math:`J = T F^2 \hat J`.

    Attributes
    ----------
    distance, time, force : float
        :math:`D` (length), :math:`T` (time) and :math:`F` (force).
    """

    distance: float
    time: float
    force: float

    @property
    def velocity(self) -> float:
        """:math:`D/T`, the unit of the dimensionless velocity."""
        return self.distance / self.time

    @property
    def cost(self) -> float:
        r""":math:`T F^2`, the unit of the dimensionless cost :math:`\hat J`."""
        return self.time * self.force**2


def transfer_scales(arm: Arm, start, end, v_start, v_end, duration: float) -> Scales:
    r"""The :class:`Scales` of a transfer: :math:`D` is the distance to cover,

    .. math::

        D = \max\big(|q(T) - q(0)|,\; |\dot q(0)|\,T,\; |\dot q(T)|\,T\big),

    or :math:`\max(|q(0)|, |q(T)|, 1)` for a transfer that covers no distance at all.
    """
    D = max(abs(end - start), abs(v_start) * duration, abs(v_end) * duration)
    if not D > 0 or not math.isfinite(D):
        D = max(abs(start), abs(end), 1.0)
    T = duration
    F = D * (arm.mass / T**2 + arm.damping / T + arm.stiffness)
    return Scales(distance=D, time=T, force=F)


@dataclass(frozen=True, eq=False)
class DMOCProblem:
    r"""A built DMOC transfer problem; see :func:`build_dmoc`.

    Attributes
    ----------
    problem : cvxpy.Problem
        The quadratic program (10) in physical units, as the paper writes it. DPP in its
        parameters. It is the problem to read and to check a trajectory against
        (set ``q.value`` and ``u.value``, evaluate the constraints); :meth:`solve`
        solves its nondimensional twin ``scaled_problem`` and writes the physical
        solution back into ``q`` and ``u``.
    q, u : cvxpy.Variable
        Node positions :math:`q_0 \dots q_{N_d}` and controls :math:`u_{k+\alpha}`.
    start, end, v_start, v_end : cvxpy.Parameter
        Boundary positions and velocities, shared by both problems.
    constraints : dict[str, list of cvxpy.Constraint]
        The constraints grouped by the paper's equation numbers: ``"boundary"``,
        ``"10a"``, ``"10b"``, ``"10c"``, ``"10d"`` (force bounds) and ``"velocity"``.
    scaled_problem : cvxpy.Problem
        The same equations in the units of ``scales`` (variables ``q_hat``, ``u_hat``),
        which is what the solver sees; see :class:`Scales`.
    scaled_constraints : dict
        Its constraints, grouped as ``constraints``.
    scales : Scales
        :math:`D`, :math:`T`, :math:`F`.
    arm : Arm
    steps : int
        :math:`N_d`.
    dt : float
        :math:`h`.
    alpha : float
    force_bounds, velocity_bounds : (float, float) or None
        The bounds as (low, high) pairs.
    solver_options : dict
        Extra keyword arguments for ``problem.solve`` (Clarabel settings such as
        ``tol_feas``); set them with ``dataclasses.replace(tr, solver_options={...})``.
        They act on the scaled problem, where the tolerances are relative to O(1)
        quantities.
    """

    problem: cp.Problem = field(repr=False)
    q: cp.Variable = field(repr=False)
    u: cp.Variable = field(repr=False)
    start: cp.Parameter = field(repr=False)
    end: cp.Parameter = field(repr=False)
    v_start: cp.Parameter = field(repr=False)
    v_end: cp.Parameter = field(repr=False)
    constraints: dict = field(repr=False)
    arm: Arm
    steps: int
    dt: float
    alpha: float
    force_bounds: tuple[float, float] | None = None
    velocity_bounds: tuple[float, float] | None = None
    solver_options: dict = field(default_factory=dict, repr=False)
    scaled_problem: cp.Problem | None = field(default=None, repr=False)
    scaled_constraints: dict = field(default_factory=dict, repr=False)
    scales: Scales | None = None
    q_hat: cp.Variable | None = field(default=None, repr=False)
    u_hat: cp.Variable | None = field(default=None, repr=False)

    @property
    def duration(self) -> float:
        """Transfer time :math:`T = N_d h`."""
        return self.steps * self.dt

    @property
    def t(self) -> np.ndarray:
        """Node times, shape (steps + 1,)."""
        return self.dt * np.arange(self.steps + 1)

    def solve(
        self,
        start: float | None = None,
        end: float | None = None,
        v_start: float | None = None,
        v_end: float | None = None,
    ) -> TransferSolution:
        """Solve the transfer, optionally with new boundary values.

        Keyword values set the parameters before solving; the compiled problem is
        re-used (DPP), so a re-solve costs about a millisecond.

        Raises
        ------
        ValueError
            If a given value is not a finite real number.
        InfeasibleError
            If the force or velocity bounds leave no feasible transfer.
        SolveError
            For any other outcome than an optimal solution.
        """
        new = {}
        for name, value in (
            ("start", start),
            ("end", end),
            ("v_start", v_start),
            ("v_end", v_end),
        ):
            if value is not None:
                new[name] = check.finite(name, value)
        for name, value in new.items():
            getattr(self, name).value = value
        t0 = time.perf_counter()
        try:
            self.scaled_problem.solve(solver=SOLVER, enforce_dpp=True, **self.solver_options)
        except cp.error.SolverError as exc:
            raise SolveError(
                f"Clarabel failed on the DMOC transfer {self._describe()}: {exc}",
                "solver_error",
                "check that the arm parameters and the time step are finite and of sensible scale",
            ) from exc
        elapsed = time.perf_counter() - t0
        status = self.scaled_problem.status
        if status in (cp.INFEASIBLE, cp.INFEASIBLE_INACCURATE):
            raise self._infeasible(status)
        if status != cp.OPTIMAL:
            raise SolveError(
                f"the DMOC transfer {self._describe()} was not solved to optimality",
                status,
                "a bound may sit at the feasibility limit; widen it slightly or give the "
                "transfer more time",
            )
        sc = self.scales
        q = sc.distance * np.asarray(self.q_hat.value, dtype=float)
        u = sc.force * np.asarray(self.u_hat.value, dtype=float)
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(u))):
            raise SolveError(
                f"the DMOC transfer {self._describe()} returned non-finite values",
                "solver_error",
                "check that the arm parameters and the time step are of sensible scale",
            )
        self.q.value, self.u.value = q, u
        return TransferSolution(
            t=self.t,
            q=q,
            v=np.diff(q) / self.dt,
            u=u,
            cost=float(self.dt * 0.5 * np.sum(u**2)),
            status=status,
            solve_time=elapsed,
            alpha=self.alpha,
            v_start=float(self.v_start.value),
            v_end=float(self.v_end.value),
        )

    def _describe(self) -> str:
        return (
            f"{self.start.value:g} -> {self.end.value:g} (velocities {self.v_start.value:g}, "
            f"{self.v_end.value:g}) in {self.steps} steps of {self.dt:g}"
        )

    def _unbounded_peak(self) -> float | None:
        """Peak |u| of the same transfer without any bound, or None if that fails too."""
        free = build_dmoc(
            self.arm,
            float(self.start.value),
            float(self.end.value),
            self.steps,
            self.dt,
            self.alpha,
            float(self.v_start.value),
            float(self.v_end.value),
        )
        try:
            return float(np.max(np.abs(free.solve().u)))
        except SolveError:
            return None

    def _infeasible(self, status: str) -> InfeasibleError | SolveError:
        given = {
            name: value
            for name, value in (
                ("force_bounds", self.force_bounds),
                ("velocity_bounds", self.velocity_bounds),
            )
            if value is not None
        }
        if not given:
            # Without bounds the discrete equations always have a solution (2N + 1
            # unknowns, N + 3 independent equations): this is a numerical failure.
            return SolveError(
                f"the solver reported the unbounded DMOC transfer {self._describe()} "
                "infeasible, which it is not",
                status,
                "the arm parameters or the time step are so extreme that even the scaled "
                "problem is ill-conditioned; check their units",
            )
        culprit = " and ".join(f"{n}={v}" for n, v in given.items())
        hint = ""
        if self.force_bounds is not None:
            peak = self._unbounded_peak()
            if peak is not None:
                low, high = self.force_bounds
                hint = (
                    f"without bounds the optimal transfer peaks at |u| = {peak:.4g}, while "
                    f"force_bounds allow [{low:g}, {high:g}]; "
                )
        return InfeasibleError(
            f"the DMOC transfer {self._describe()} is infeasible with {culprit}",
            status,
            f"{hint}widen {' or '.join(given)}, give the transfer more time (more steps "
            "or a larger dt), or move a shorter distance",
        )


def _transfer_program(M, C, K, h, alpha, q, u, q_0, q_T, p_0, p_T, force_bounds, velocity_bounds):
    r"""The constraints (10) and the cost of a transfer, in whatever units they are given.

    Called once in physical units and once in the units of :class:`Scales` (every symbol
    hatted): the equations have the same form in both.
    """
    v = (q[1:] - q[:-1]) / h  # v_k = (q_{k+1} - q_k)/h
    q_a = (1 - alpha) * q[:-1] + alpha * q[1:]  # q_{k+α}
    f = u - C * v  # f_{k+α} = u_{k+α} - C v_k
    dL_dv = M * v  # ∂_v L_k
    dL_dq = -K * q_a  # ∂_q L_k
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
    return objective, constraints


def _scaled_pair(pair, unit: float):
    return None if pair is None else (pair[0] / unit, pair[1] / unit)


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

    With :math:`N = N_d` steps of :math:`h`, discrete velocities
    :math:`v_k = (q_{k+1} - q_k)/h` and forces :math:`f_{k+\alpha} = u_{k+\alpha} - C v_k`:

    .. math::

        \min_{q_{0:N},\, u_{0:N-1}} \quad & \sum_{k=0}^{N-1} h\, \tfrac12 u_{k+\alpha}^2 \\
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
    start, end : float
        Positions :math:`q(0)` and :math:`q(T)`. Become parameters.
    steps : int
        Number of steps :math:`N_d`, from 2 to :data:`MAX_STEPS` (5000).
    dt : float
        Time step :math:`h` > 0. The transfer lasts :math:`T = N_d h`.
    alpha : float
        Quadrature point :math:`\alpha \in [0, 1]`; ½ is second-order accurate.
    v_start, v_end : float
        Velocities :math:`\dot q(0)`, :math:`\dot q(T)`. Become parameters.
    force_bounds : None, float or (float, float)
        Bounds (10d) on the control :math:`u_{k+\alpha}`: a pair (low, high), or one
        number b ≥ 0 for (−b, b). One side of a pair may be infinite (that side is
        free); None, not (−inf, inf), means no bound.
    velocity_bounds : None, float or (float, float)
        Bounds on the discrete velocities :math:`v_k`: a pair (low, high), or one
        number :math:`v_{\max}` for :math:`|v_k| \le v_{\max}`; infinite sides as for
        ``force_bounds``.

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
    """
    if not isinstance(arm, Arm):
        raise ArgumentTypeError(f"arm must be an Arm, got {type(arm).__name__}")
    alpha = check.in_interval("alpha", alpha, 0.0, 1.0)
    N = check.integer_in_range("steps", steps, 2, MAX_STEPS)
    h = check.positive("dt", dt)
    values = {
        name: check.finite(name, value)
        for name, value in (("start", start), ("end", end), ("v_start", v_start), ("v_end", v_end))
    }
    force_bounds = _pair("force_bounds", force_bounds)
    velocity_bounds = _pair("velocity_bounds", velocity_bounds)
    M, C, K = float(arm.mass), float(arm.damping), float(arm.stiffness)
    try:
        sc = transfer_scales(arm, *values.values(), duration=N * h)
        # The dimensionless solution is O(1) to O(N^2): keep a margin of 1e8 to overflow.
        finite_scales = all(
            math.isfinite(1e8 * x) and x > 0 for x in (sc.distance, sc.time, sc.force, sc.cost)
        )
    except OverflowError:
        finite_scales = False
    if not finite_scales:
        raise ValueError(
            "start, end, v_start, v_end, dt and steps with this arm give a transfer whose "
            "force or cost overflows a float (force scale D (M/T^2 + C/T + K), cost scale "
            "T F^2); check their units"
        )

    params = {name: cp.Parameter(name=name, value=value) for name, value in values.items()}
    q = cp.Variable(N + 1, name="q")  # q_0 … q_N
    u = cp.Variable(N, name="u")  # u_{k+α}, k = 0 … N-1
    objective, constraints = _transfer_program(
        M, C, K, h, alpha, q, u,
        q_0=params["start"],
        q_T=params["end"],
        p_0=M * params["v_start"],  # p(0) = M q̇(0)
        p_T=M * params["v_end"],  # p(T) = M q̇(T)
        force_bounds=force_bounds,
        velocity_bounds=velocity_bounds,
    )  # fmt: skip
    problem = cp.Problem(objective, [c for group in constraints.values() for c in group])

    # The same program in the units D, T, F of `sc` (see Scales): what the solver sees.
    D, T, F = sc.distance, sc.time, sc.force
    M_, C_, K_ = M * D / (T**2 * F), C * D / (T * F), K * D / F
    q_hat = cp.Variable(N + 1, name="q_hat")  # q / D
    u_hat = cp.Variable(N, name="u_hat")  # u / F
    scaled_objective, scaled_constraints = _transfer_program(
        M_, C_, K_, h / T, alpha, q_hat, u_hat,
        q_0=params["start"] / D,
        q_T=params["end"] / D,
        p_0=M_ * (T / D) * params["v_start"],
        p_T=M_ * (T / D) * params["v_end"],
        force_bounds=_scaled_pair(force_bounds, F),
        velocity_bounds=_scaled_pair(velocity_bounds, D / T),
    )  # fmt: skip
    scaled = cp.Problem(
        scaled_objective, [c for group in scaled_constraints.values() for c in group]
    )
    return DMOCProblem(
        problem=problem,
        q=q,
        u=u,
        constraints=constraints,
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
    integrator and :func:`build_dmoc` share one set of discrete equations.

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
