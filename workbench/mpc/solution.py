r"""The result of one MMPC solve: :class:`MMPCSolution`, and what its statuses mean.

A plan is ``ok`` only when a solver proved it optimal (status ``"optimal"``) and every
number in it is finite. ``"optimal_inaccurate"`` and iteration-limited results
(``"user_limit"``) are not plans to apply: the closed loop treats them as failures and
records them (:mod:`workbench.loop.run`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property

import cvxpy as cp
import numpy as np

from workbench.core.errors import InfeasibleError, SolveError

#: The only status under which a plan is applied.
OK_STATUSES = (cp.OPTIMAL,)
INFEASIBLE_STATUSES = (cp.INFEASIBLE, cp.INFEASIBLE_INACCURATE)


@dataclass(frozen=True)
class MMPCSolution:
    r"""One MMPC plan, as returned by :meth:`MMPCProblem.solve`.

    When the solver found no optimum (``ok`` is False) the arrays ``u``, ``x``, ``slack``
    and ``constraint_value`` are ``None``, never NaN, and ``cost`` is ``+inf``.

    ``x`` and ``constraint_value`` are computed on first access (the closed loop applies
    ``u[0]`` and never needs them); the solver that made the plan has already made sure
    they are finite (see :class:`LazyStates`).

    Attributes
    ----------
    u : ndarray, shape (N,), or None
        Planned inputs :math:`u(\iota + i|\iota)`, :math:`i = 0 \dots N-1`; with
        ``n_inputs=m`` shape (N, m), row i the inputs of step i (``first_input`` then is
        the row :math:`u(\iota|\iota) \in \mathbb{R}^m`).
    x : ndarray, shape (n, N + 1), or None
        Predicted modal states, column :math:`i` at step :math:`i`; column 0 is ``x0``.
    slack : ndarray, shape (N,), or None
        Slacks :math:`\epsilon_i \ge 0` of the point constraint at steps
        :math:`i = 1 \dots N` (zeros when there is no point constraint).
    constraint_value : ndarray, shape (N + 1,), or None
        Predicted point value :math:`x(\zeta_c) = S x_i`, :math:`i = 0 \dots N`
        (``None`` also when the problem has no constraint point).
    cost : float
        Optimal value of (26): the infinite-horizon cost (25) of the plan plus the slack
        penalty. ``+inf`` when no optimum was found.
    status : str
        CVXPY status (``"optimal"``, ``"infeasible"``, ``"solver_error"``, …).
    solve_time : float
        Wall-clock seconds of :meth:`MMPCProblem.solve` (parameter update, CVXPY, solver).
    solver_time : float
        Seconds the solver itself reported (NaN if it reported none).
    positions : ndarray, shape (N,) or (N, 2)
        Actuator position held during each step of the horizon (on the plate, a point
        per step).
    dt : float
        Sample time h of the model.
    u_bounds, x_bounds : tuple of float, or None
        The input bounds (29c) and point-state bounds (29d)–(29e) of the problem.
    hint : str
        What to change when the problem is infeasible; empty otherwise.
    fallback : bool
        True when the first answer (the fast path's, or a solver's error) was not
        certified and the result comes from the certifying solve instead (sparse
        formulation, Clarabel), or when a CVXPY answer of the sparse problem disagreed
        with the KKT-certified optimum of the fast path and that certified plan is
        returned instead; see :meth:`MMPCProblem.solve`.
    """

    u: np.ndarray | None
    _x: np.ndarray | LazyStates | None = field(repr=False)
    slack: np.ndarray | None
    _S: np.ndarray | None = field(repr=False)  # the point functional, None without one
    cost: float
    status: str
    solve_time: float
    solver_time: float
    positions: np.ndarray
    dt: float
    u_bounds: tuple[float, float] | None = None
    x_bounds: tuple[float, float] | None = None
    hint: str = field(default="", repr=False)
    fallback: bool = False

    @cached_property
    def x(self) -> np.ndarray | None:
        """Predicted modal states, shape (n, N + 1) (see the class docstring)."""
        return self._x() if isinstance(self._x, LazyStates) else self._x

    @cached_property
    def constraint_value(self) -> np.ndarray | None:
        """Predicted point value :math:`S x_i`, shape (N + 1,) (see the class docstring)."""
        return None if self._S is None or self.x is None else self.x.T @ self._S

    @property
    def ok(self) -> bool:
        """True when a solver proved the plan optimal and all its numbers are finite."""
        return (
            self.status in OK_STATUSES
            and self.u is not None
            and math.isfinite(self.cost)
            and bool(np.isfinite(self.u).all())
        )

    @property
    def t(self) -> np.ndarray:
        """Prediction times :math:`i h`, :math:`i = 0 \\dots N`, shape (N + 1,)."""
        return self.dt * np.arange(len(self.positions) + 1)

    @property
    def first_input(self) -> float:
        r"""The move :math:`u(\iota|\iota)` to apply. Raises if the plan was not solved."""
        self.raise_for_status()
        return float(self.u[0]) if self.u.ndim == 1 else self.u[0].copy()

    def raise_for_status(self) -> MMPCSolution:
        """Return ``self`` if ``ok``; raise :class:`InfeasibleError` or :class:`SolveError`."""
        if self.ok:
            return self
        if self.status in INFEASIBLE_STATUSES:
            raise InfeasibleError("the MMPC problem is infeasible", self.status, self.hint)
        raise SolveError("the MMPC solver found no optimum", self.status, self.hint)


class LazyStates:
    """The predicted states of a plan, computed by ``fn()`` on first use, then kept.

    The caller guarantees they are finite (the fast path checks a bound on them, see
    :meth:`workbench.mpc.problem.MMPCProblem.solve`). A pickle holds the array, not
    ``fn``.
    """

    __slots__ = ("fn", "value")

    def __init__(self, fn) -> None:
        self.fn, self.value = fn, None

    def __call__(self) -> np.ndarray:
        if self.value is None:
            self.value, self.fn = self.fn(), None
        return self.value

    def __reduce__(self):
        return (_states_of, (self(),))


def _states_of(value: np.ndarray) -> LazyStates:
    lazy = LazyStates(None)
    lazy.value = value
    return lazy


def all_finite(*arrays) -> bool:
    """True when every given array or number (None skipped) is finite."""
    for a in arrays:
        if a is None:
            continue
        if isinstance(a, float):
            if not math.isfinite(a):
                return False
        elif not np.isfinite(a).all():
            return False
    return True
