r"""A built DMOC transfer problem and its solution (paper §II-A, (10)).

:class:`DMOCProblem` is what :func:`~workbench.dmoc.build_dmoc` returns: the QP (10) in
physical units, its nondimensional twin (:mod:`workbench.dmoc.scaling`) and
:meth:`DMOCProblem.solve`, which solves the twin, reports infeasibility or a solver
failure with a hint, and returns a :class:`TransferSolution` in physical units.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import cvxpy as cp
import numpy as np

from workbench.core import validate as check
from workbench.core.errors import InfeasibleError, SolveError
from workbench.dmoc.arm import Arm
from workbench.dmoc.qp import dmoc_qp, times
from workbench.dmoc.scaling import Scales, scaled_arm

#: Solver used for every DMOC problem.
SOLVER = cp.CLARABEL


def boundary_value(arm: Arm, name: str, value) -> float | np.ndarray:
    """A checked boundary position or velocity of a transfer of ``arm``.

    For the float arm a finite number; for a matrix arm with d axes a finite array of
    shape (d,). A velocity (``v_start``, ``v_end``) of a matrix arm may be one number,
    the same on every axis (the default 0 is rest); a position may not.
    """
    if not arm.is_matrix:
        return check.finite(name, value)
    return check.array(name, value, (arm.axes,), allow_scalar=name.startswith("v_"))


def _text(x) -> str:
    """A number as ``%g``, a vector as ``(a, b)``."""
    x = np.asarray(x, dtype=float)
    return f"{float(x):g}" if x.ndim == 0 else "(" + ", ".join(f"{v:g}" for v in x) + ")"


@dataclass(frozen=True)
class TransferSolution:
    r"""The optimal DMOC transfer.

    For the float arm the arrays are one-dimensional; for a matrix arm with d axes
    (:class:`~workbench.dmoc.arm.Arm`) ``q``, ``v`` and ``u`` have one row per node or
    step and one column per axis, and ``v_start``, ``v_end`` are arrays of shape (d,).

    Attributes
    ----------
    t : ndarray, shape (steps + 1,)
        Node times :math:`t_k = k h`.
    q : ndarray, shape (steps + 1,) or (steps + 1, d)
        Node positions :math:`q_k`.
    v : ndarray, shape (steps,) or (steps, d)
        Discrete velocities :math:`v_k = (q_{k+1} - q_k)/h`, the mean velocity over
        :math:`[t_k, t_{k+1}]`.
    u : ndarray, shape (steps,) or (steps, d)
        Controls :math:`u_{k+\alpha}`, acting at :math:`t_k + \alpha h`.
    cost : float
        :math:`\sum_k h\, \tfrac12 \|u_{k+\alpha}\|^2`, in N²·s.
    status : str
        The CVXPY status (always ``"optimal"``; other outcomes raise).
    solve_time : float
        Wall time of the (re-)solve through CVXPY, in seconds.
    alpha : float
        The quadrature parameter :math:`\alpha` of the problem.
    v_start, v_end : float or ndarray of shape (d,)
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
    v_start: float | np.ndarray = 0.0
    v_end: float | np.ndarray = 0.0

    @property
    def dt(self) -> float:
        """Time step h."""
        return float(self.t[1] - self.t[0])

    @property
    def t_control(self) -> np.ndarray:
        r"""Times :math:`t_k + \alpha h` at which the controls :math:`u_{k+\alpha}` act."""
        return self.t[:-1] + self.alpha * self.dt


@dataclass(frozen=True, eq=False)
class DMOCProblem:
    r"""A built DMOC transfer problem; see :func:`~workbench.dmoc.build_dmoc`.

    Attributes
    ----------
    problem : cvxpy.Problem
        The quadratic program (10) in physical units, as the paper writes it. DPP in its
        parameters. It is the problem to read and to check a trajectory against
        (set ``q.value`` and ``u.value``, evaluate the constraints); :meth:`solve`
        solves its nondimensional twin ``scaled_problem`` and writes the physical
        solution back into ``q`` and ``u``.
    q, u : cvxpy.Variable
        Node positions :math:`q_0 \dots q_{N_d}` and controls :math:`u_{k+\alpha}`:
        shapes (N_d + 1,) and (N_d,) for the float arm, (N_d + 1, d) and (N_d, d) for a
        matrix arm with d axes.
    start, end, v_start, v_end : cvxpy.Parameter
        Boundary positions and velocities, shared by both problems: scalars, or of
        shape (d,) for a matrix arm.
    constraints : dict[str, list of cvxpy.Constraint]
        The constraints grouped by the paper's equation numbers: ``"boundary"``,
        ``"10a"``, ``"10b"``, ``"10c"``, ``"10d"`` (force bounds) and ``"velocity"``.
    definitions : dict[str, cvxpy.Expression]
        The named expressions the constraints are written in (``v``, ``q_alpha``, ``f``,
        ``L_v``, ``L_q``; see :func:`~workbench.dmoc.qp.dmoc_qp`), which
        :func:`workbench.show` prints by name.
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
    definitions: dict = field(default_factory=dict, repr=False)

    @property
    def duration(self) -> float:
        """Transfer time :math:`T = N_d h`."""
        return self.steps * self.dt

    @property
    def t(self) -> np.ndarray:
        """Node times, shape (steps + 1,)."""
        return self.dt * np.arange(self.steps + 1)

    @property
    def axes(self) -> int:
        """The number d of the arm's axes (1 for the float arm)."""
        return self.arm.axes

    def solve(
        self,
        start: float | np.ndarray | None = None,
        end: float | np.ndarray | None = None,
        v_start: float | np.ndarray | None = None,
        v_end: float | np.ndarray | None = None,
    ) -> TransferSolution:
        """Solve the transfer, optionally with new boundary values.

        Keyword values set the parameters before solving; the compiled problem is
        re-used (DPP), so a re-solve costs about a millisecond. For a matrix arm with d
        axes the positions are arrays of shape (d,), the velocities arrays of shape
        (d,) or one number for every axis.

        Raises
        ------
        ValueError
            If a given value is not a finite real number (an array of finite numbers of
            shape (d,) for a matrix arm).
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
                new[name] = boundary_value(self.arm, name, value)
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
            v=np.diff(q, axis=0) / self.dt,
            u=u,
            cost=float(self.dt * 0.5 * np.sum(u**2)),
            status=status,
            solve_time=elapsed,
            alpha=self.alpha,
            v_start=self._boundary(self.v_start),
            v_end=self._boundary(self.v_end),
        )

    def _boundary(self, p: cp.Parameter) -> float | np.ndarray:
        return np.array(p.value, dtype=float) if self.arm.is_matrix else float(p.value)

    def _describe(self) -> str:
        return (
            f"{_text(self.start.value)} -> {_text(self.end.value)} (velocities "
            f"{_text(self.v_start.value)}, {_text(self.v_end.value)}) in {self.steps} steps "
            f"of {self.dt:g}"
        )

    def _unbounded_peak(self) -> float | None:
        """Peak |u| of the same transfer without any bound, or None if that fails too."""
        sc = self.scales
        D, T, F = sc.distance, sc.time, sc.force
        M_, C_, K_ = scaled_arm(self.arm, sc)
        free = dmoc_qp(
            M_, C_, K_, self.dt / T, self.alpha, self.steps,
            q_0=self._boundary(self.start) / D,
            q_T=self._boundary(self.end) / D,
            p_0=times(M_ * (T / D), self._boundary(self.v_start)),
            p_T=times(M_ * (T / D), self._boundary(self.v_end)),
        )  # fmt: skip
        try:
            free.problem.solve(solver=SOLVER)
        except cp.error.SolverError:
            return None
        if free.problem.status != cp.OPTIMAL:
            return None
        peak = float(np.max(np.abs(F * np.asarray(free.u.value, dtype=float))))
        return peak if math.isfinite(peak) else None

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
