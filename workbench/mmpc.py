r"""Modal model predictive control with slack-softened point-state constraints (§II-D, III).

:func:`build_mmpc` builds the finite-horizon problem (26), (28), (29a)–(29f) of the paper
as one readable, parametrized (DPP) :class:`cvxpy.Problem` on the modal model of
:mod:`workbench.galerkin`. :meth:`MMPCProblem.solve` sets the parameters (initial modal
state, the actuator position at each step of the horizon, the previous input) and returns
an :class:`MMPCSolution`. Re-solves reuse CVXPY's compiled problem: only the numbers change.

Two formulations of the same problem: ``"sparse"`` (the default, states as variables, the
equations as printed) and ``"condensed"`` (states eliminated in numpy,
:math:`x = \Phi x_0 + \Gamma u`). :meth:`MMPCProblem.condensed_qp` gives the latter as a
dense QP for any solver, and ``solve(..., fast=True)`` hands it to the solver directly
(``benchmarks/mmpc_solve.py`` measures every path).

Readings of the paper used here (see ``DESIGN.md``, readings 6–8):

* **Dual-mode horizon.** (25) is an infinite sum with :math:`u = 0` after :math:`N` steps.
  The unstable modes must then be zero at :math:`N` (29f) and the stable modes carry their
  exact infinite tail as a terminal cost, so the finite problem *is* the infinite one.
* **Stage indices.** (25) prints :math:`i = 1 \dots \infty`, which would drop the first
  move :math:`u(\iota|\iota)` that is applied; we use the :math:`i = 0 \dots N-1` of (28).
  The :math:`i = 0` state term is a constant (the measured state) and is kept, so that
  ``cost`` is the whole infinite-horizon value (25) of the plan plus the slack penalty.
* **Point constraint steps.** (29d)–(29e) act on the predicted states
  :math:`i = 1 \dots N`; the measured :math:`x_0` cannot be changed by the plan.
* **Exact slack penalty.** The paper's (26) penalizes :math:`\epsilon^T Q \epsilon`
  only. A purely quadratic penalty has zero slope at :math:`\epsilon = 0`, so the slack
  is positive whenever the constraint is active, even when it could be met. We add a
  linear term, :math:`\sum_i \rho\,\epsilon_i + \sigma\,\epsilon_i^2`; with :math:`\rho`
  above the largest multiplier of the hard constraint the slack is zero whenever the
  hard problem is feasible (an exact penalty), and positive only when it must be. The
  quadratic weight :math:`\sigma` is kept small (100): a large one would make the
  problem stiff in :math:`\epsilon` and cost accuracy in :math:`u`. (Seen in notebook
  03: with :math:`\sigma = 10^6` Clarabel's default regularization returns a slack off by
  30 %; ``solver_opts={"static_regularization_constant": 1e-12}`` repairs it.)
* **What the horizon does not constrain.** The point constraint covers the predicted
  steps up to N only. After N the dual-mode tail runs with :math:`u = 0`, and its free
  response may still cross the bounds (from the paper's start at 0.1 it dips below
  :math:`-1`). So a longer horizon can *raise* the optimal cost: it adds constrained
  steps that the shorter plan left free.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from functools import cached_property

import cvxpy as cp
import numpy as np

from . import _validate as check
from .condensed import CondensedQP, difference_matrix, prediction_data, violation
from .errors import InfeasibleError, SolveError
from .galerkin import ModalModel, dynamics_constraints

FORMULATIONS = ("sparse", "condensed")
COST_MODES = ("all", "slow")
#: Solvers that take the quadratic programs built here (those CVXPY has installed are used).
QP_SOLVERS = (
    "CLARABEL",
    "OSQP",
    "DAQP",
    "PIQP",
    "PROXQP",
    "HIGHS",
    "SCS",
    "ECOS",
    "CVXOPT",
    "QOCO",
    "GUROBI",
    "MOSEK",
    "CPLEX",
    "XPRESS",
    "COPT",
)
#: Default weight :math:`\rho` of the exact slack penalty, see :func:`build_mmpc`.
DEFAULT_SLACK_WEIGHT = 1.0e5
#: Default weight :math:`\sigma` of the quadratic part of the slack penalty (the paper's
#: :math:`\epsilon^T Q \epsilon` with its Q = 100).
DEFAULT_SLACK_QUADRATIC_WEIGHT = 100.0
#: Largest number of entries of one block of per-step input vectors, see :func:`build_mmpc`.
B_BLOCK_ENTRIES = 750

#: CVXPY's COO canonicalization backend compiles these problems several times faster than
#: the default and in time linear in N (the default grows faster, badly so for the
#: condensed formulation's dense parameters); None falls back to CVXPY's default.
CANON_BACKEND = getattr(cp.settings, "COO_CANON_BACKEND", None)

#: Extra arguments of ``Problem.solve`` per solver. PROXQP: CVXPY 1.9's warm re-solve
#: calls proxsuite's ``update()`` with arguments proxsuite 0.8 rejects, so start cold.
_SOLVE_KW = {"PROXQP": {"warm_start": False}}

#: Largest constraint violation (relative to the data's scale) accepted from the direct
#: solver path before it defers to CVXPY, see ``MMPCProblem.solve(fast=True)``.
DIRECT_FEASIBILITY_TOLERANCE = 1e-6

#: Number of actuator paths whose condensed data are kept (see ``_condensed_data``).
CONDENSED_CACHE_SIZE = 32

OK_STATUSES = (cp.OPTIMAL, cp.OPTIMAL_INACCURATE)
INFEASIBLE_STATUSES = (cp.INFEASIBLE, cp.INFEASIBLE_INACCURATE)


# -- the solution ---------------------------------------------------------------------------
@dataclass(frozen=True)
class MMPCSolution:
    r"""One MMPC plan, as returned by :meth:`MMPCProblem.solve`.

    When the solver found no optimum (``ok`` is False) the arrays ``u``, ``x``, ``slack``
    and ``constraint_value`` are ``None``, never NaN, and ``cost`` is ``+inf``.

    Attributes
    ----------
    u : ndarray, shape (N,), or None
        Planned inputs :math:`u(\iota + i|\iota)`, :math:`i = 0 \dots N-1`.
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
    positions : ndarray, shape (N,)
        Actuator position held during each step of the horizon.
    dt : float
        Sample time h of the model.
    u_bounds, x_bounds : tuple of float, or None
        The input bounds (29c) and point-state bounds (29d)–(29e) of the problem.
    hint : str
        What to change when the problem is infeasible; empty otherwise.
    """

    u: np.ndarray | None
    x: np.ndarray | None
    slack: np.ndarray | None
    constraint_value: np.ndarray | None
    cost: float
    status: str
    solve_time: float
    solver_time: float
    positions: np.ndarray
    dt: float
    u_bounds: tuple[float, float] | None = None
    x_bounds: tuple[float, float] | None = None
    hint: str = field(default="", repr=False)

    @property
    def ok(self) -> bool:
        """True when the solver returned an (possibly inaccurate) optimum."""
        return self.status in OK_STATUSES and self.u is not None

    @property
    def t(self) -> np.ndarray:
        """Prediction times :math:`i h`, :math:`i = 0 \\dots N`, shape (N + 1,)."""
        return self.dt * np.arange(self.positions.size + 1)

    @property
    def first_input(self) -> float:
        r"""The move :math:`u(\iota|\iota)` to apply. Raises if the plan was not solved."""
        self.raise_for_status()
        return float(self.u[0])

    def raise_for_status(self) -> MMPCSolution:
        """Return ``self`` if ``ok``; raise :class:`InfeasibleError` or :class:`SolveError`."""
        if self.ok:
            return self
        if self.status in INFEASIBLE_STATUSES:
            raise InfeasibleError("the MMPC problem is infeasible", self.status, self.hint)
        raise SolveError("the MMPC solver found no optimum", self.status, self.hint)


# -- the problem ----------------------------------------------------------------------------
def terminal_weights(model: ModalModel) -> np.ndarray:
    r"""Diagonal of the exact terminal cost of the stable modes, per unit of Q, shape (n,).

    With :math:`u = 0` from step :math:`N` on, a stable mode evolves as
    :math:`x_{n,N+k} = a_n^k x_{n,N}` with :math:`a_n = e^{\lambda_n h}`, so the tail of
    the stage cost :math:`\|x_i\|^2` from :math:`i = N` on is

    .. math::

        \sum_{k=0}^{\infty} a_n^{2k} x_{n,N}^2 = \frac{x_{n,N}^2}{1 - a_n^2},

    the diagonal solution :math:`P_f = A^T P_f A + I` of the discrete Lyapunov equation.
    The tail starts at :math:`i = N` because the stage sum (28) stops at :math:`N - 1`.
    The slow modes get 0: they are zero at :math:`N` by (29f) and stay there.
    """
    w = np.zeros(model.n_modes)
    a = model.A[model.fast]
    w[model.fast] = 1.0 / (1.0 - a * a)
    return w


def _blocks(horizon: int, n_modes: int) -> list[slice]:
    """Step ranges of the blocks of per-step input vectors (one block for N·n ≤ 750)."""
    size = max(1, B_BLOCK_ENTRIES // n_modes)
    return [slice(k, min(k + size, horizon)) for k in range(0, horizon, size)]


class MMPCProblem:
    r"""The parametrized MMPC problem built by :func:`build_mmpc`.

    Attributes
    ----------
    problem : cvxpy.Problem
        The DPP problem (26), (28), (29a)–(29f). Its parameters are listed in
        ``parameters``; :meth:`solve` sets them.
    model : ModalModel
        The modal model the controller predicts with.
    horizon : int
        Horizon N, in steps of ``model.dt``.
    formulation : {"sparse", "condensed"}
        ``"sparse"`` keeps the modal states as variables; ``"condensed"`` eliminates them.
    cost_modes : {"all", "slow"}
        Modes the state cost weighs.
    solver : str
        CVXPY solver name.
    parameters : dict[str, cvxpy.Parameter]
        The problem's parameters by name.
    variables : dict[str, cvxpy.Variable]
        ``"u"``, ``"epsilon"`` (if the point constraint is soft), ``"du"`` and, for the
        sparse formulation, ``"x"``.
    point_constraints : list[cvxpy.Constraint]
        The rows (29d)–(29e); their ``dual_value`` after a solve are the multipliers
        :math:`\mu_i` that :func:`build_mmpc` compares ``slack_weight`` with.
    Q, R : float
        Current weights (change them with :meth:`update`).
    u_bounds, x_bounds : (float, float) or None
        Current bounds.
    constraint_point : float or None
        :math:`\zeta_c`.
    """

    def __init__(
        self,
        model: ModalModel,
        horizon: int,
        Q: float,
        R: float,
        u_bounds: tuple[float, float] | None,
        x_bounds: tuple[float, float] | None,
        constraint_point: float | None,
        slack_weight: float,
        slack_quadratic_weight: float,
        du_weight: float,
        du_max: float | None,
        cost_modes: str,
        formulation: str,
        solver: str,
        solver_opts: dict | None,
    ) -> None:
        self.model = model
        self.horizon = horizon
        self.cost_modes = cost_modes
        self.formulation = formulation
        self.solver = solver
        self.solver_opts = dict(solver_opts or {})
        self.u_bounds = u_bounds
        self.x_bounds = x_bounds if constraint_point is not None else None
        self.constraint_point = constraint_point
        self.soft = math.isfinite(slack_weight)
        self.du_max = du_max
        n = model.n_modes
        self._cost_rows = slice(0, n) if cost_modes == "all" else model.slow  # the set I
        self._terminal = terminal_weights(model) if cost_modes == "all" else np.zeros(n)
        self._condensed_cache: dict[bytes, dict[str, np.ndarray]] = {}
        self.point_constraints: list[cp.Constraint] = []
        self._error = ""  # what the solver raised on the last solve, for the hint

        p = self.parameters = {}
        p["x0"] = cp.Parameter(n, name="x0", value=np.zeros(n))
        self.Q = Q  # the condensed formulation folds it into G, g (DPP forbids Q·‖G u + g‖²)
        self.R = R
        if formulation == "sparse":
            p["Q"] = cp.Parameter(nonneg=True, name="Q", value=Q)
        p["R"] = cp.Parameter(nonneg=True, name="R", value=R)
        p["du_weight"] = cp.Parameter(nonneg=True, name="du_weight", value=du_weight)
        p["u_prev"] = cp.Parameter(name="u_prev", value=0.0)
        if self.soft and self.x_bounds is not None:
            p["slack_weight"] = cp.Parameter(nonneg=True, name="slack_weight", value=slack_weight)
            p["slack_quadratic_weight"] = cp.Parameter(
                nonneg=True, name="slack_quadratic_weight", value=slack_quadratic_weight
            )
        for name, pair in (("u", u_bounds), ("x", self.x_bounds)):
            if pair is not None:
                for side, value in zip(("min", "max"), pair, strict=True):
                    if math.isfinite(value):
                        p[f"{name}_{side}"] = cp.Parameter(name=f"{name}_{side}", value=value)
        if du_max is not None:
            p["du_max"] = cp.Parameter(nonneg=True, name="du_max", value=du_max)
        if self.x_bounds is not None and formulation == "sparse":
            p["S"] = cp.Parameter(n, name="S", value=model.point_functional(constraint_point))

        if formulation == "sparse":
            self.problem = self._build_sparse()
        else:
            self.problem = self._build_condensed()

    # -- the two formulations -----------------------------------------------------------
    def _build_sparse(self) -> cp.Problem:
        r"""Sparse formulation: the modal states are variables, see :func:`build_mmpc`."""
        model, N, p = self.model, self.horizon, self.parameters
        n, slow, fast = model.n_modes, model.slow, model.fast
        x = cp.Variable((n, N + 1), name="x")  # x(ι+i|ι), i = 0..N
        u = cp.Variable(N, name="u")  # u(ι+i|ι), i = 0..N-1
        du = cp.Variable(N + 1, name="du")  # Δu(ι+i|ι), i = 0..N
        self.variables = {"x": x, "u": u, "du": du}
        # One parameter B (n × N) of per-step input vectors B̃(q_i); for long horizons it is
        # split in column blocks, because CVXPY's first DPP compile of an elementwise
        # parameter × variable product grows with the square of the parameter's size.
        self._block_slices = _blocks(N, n)
        self.B_blocks = [
            cp.Parameter(
                (n, b.stop - b.start),
                name="B" if len(self._block_slices) == 1 else f"B_{k}",
                value=np.zeros((n, b.stop - b.start)),
            )
            for k, b in enumerate(self._block_slices)
        ]
        for Bk in self.B_blocks:
            p[Bk.name()] = Bk
        Q, R, P = p["Q"], p["R"], p["du_weight"]
        cost_rows, w_f = self._cost_rows, np.sqrt(self._terminal[fast])

        # (25), (28): stage cost i = 0..N-1, exact tail of the stable modes from i = N on,
        # input weight, Δu weight P (Δu_N = -u_{N-1} since u = 0 after the horizon)
        stage = cp.sum_squares(x[cost_rows, :N])
        if self.cost_modes == "all":
            stage = stage + cp.sum_squares(cp.multiply(w_f, x[fast, N]))
        objective = Q * stage + R * cp.sum_squares(u) + P * cp.sum_squares(du)

        constraints = [x[:, 0] == p["x0"]]  # x(ι|ι) = x(ι), the measured modal state
        # (29a)-(29b): x_{i+1} = Ã x_i + B̃(q_i) u_i, slow and fast modes, i = 0..N-1
        if len(self.B_blocks) == 1:
            constraints += dynamics_constraints(model, x, u, self.B_blocks[0])
        else:  # the same, block by block
            for b, Bk in zip(self._block_slices, self.B_blocks, strict=True):
                constraints += dynamics_constraints(model, x[:, b.start : b.stop + 1], u[b], Bk)
        # (25): Δu_i = u_i - u_{i-1}, with u_{-1} = u_prev and u_N = 0
        constraints += [du == cp.hstack([u, 0.0]) - cp.hstack([p["u_prev"], u])]
        constraints += self._input_constraints(u, du)
        # (29d)-(29e): x_min - ε_i <= S x_i <= x_max + ε_i, i = 1..N
        if self.x_bounds is not None:
            objective = objective + self._point_constraints(p["S"] @ x[:, 1:], constraints)
        # (29f): x_us(N) = 0, the unstable modes vanish at the end of the horizon
        if model.n_unstable:
            constraints += [x[slow, N] == 0]
        return cp.Problem(cp.Minimize(objective), constraints)

    def _build_condensed(self) -> cp.Problem:
        r"""Condensed formulation: the states are eliminated, :math:`x = \Phi x_0 + \Gamma u`.

        The weighted state cost :math:`\|W(\Phi x_0 + \Gamma u)\|^2` is written through a
        QR factorization :math:`W\Gamma = Q_\Gamma R_\Gamma` as
        :math:`\|G u + g\|^2` with :math:`G = [R_\Gamma; 0]` and
        :math:`g = [Q_\Gamma^T m;\ \|m - Q_\Gamma Q_\Gamma^T m\|]`, :math:`m = W\Phi x_0`,
        which is exact, constant included. :math:`G, g` and the constraint rows
        :math:`E u + e = 0` (29f) and :math:`H u + h` (the point value at steps 1..N) are
        parameters computed in numpy by :meth:`solve`.
        """
        model, N, p = self.model, self.horizon, self.parameters
        n_cost = len(range(model.n_modes)[self._cost_rows])
        n_rows = n_cost * N + int(np.count_nonzero(self._terminal))
        k = min(n_rows, N)
        u = cp.Variable(N, name="u")
        du = cp.Variable(N + 1, name="du")
        self.variables = {"u": u, "du": du}
        p["G"] = cp.Parameter((k + 1, N), name="G", value=np.zeros((k + 1, N)))
        p["g"] = cp.Parameter(k + 1, name="g", value=np.zeros(k + 1))
        R, P = p["R"], p["du_weight"]

        # (25), (28) with x = Φ x0 + Γ u: ‖G u + g‖² is Q times the stage cost plus the
        # exact tail (√Q is folded into G and g)
        objective = cp.sum_squares(p["G"] @ u + p["g"]) + R * cp.sum_squares(u)
        objective = objective + P * cp.sum_squares(du)
        # (25): Δu_i = u_i - u_{i-1}, with u_{-1} = u_prev and u_N = 0
        constraints = [du == cp.hstack([u, 0.0]) - cp.hstack([p["u_prev"], u])]
        constraints += self._input_constraints(u, du)
        # (29d)-(29e) on the point values S x_i = H_i u + h_i, i = 1..N
        if self.x_bounds is not None:
            p["H"] = cp.Parameter((N, N), name="H", value=np.zeros((N, N)))
            p["h"] = cp.Parameter(N, name="h", value=np.zeros(N))
            objective = objective + self._point_constraints(p["H"] @ u + p["h"], constraints)
        # (29f): x_us(N) = E u + e = 0
        if model.n_unstable:
            p["E"] = cp.Parameter(
                (model.n_unstable, N), name="E", value=np.zeros((model.n_unstable, N))
            )
            p["e"] = cp.Parameter(model.n_unstable, name="e", value=np.zeros(model.n_unstable))
            constraints += [p["E"] @ u + p["e"] == 0]
        return cp.Problem(cp.Minimize(objective), constraints)

    def _input_constraints(self, u: cp.Variable, du: cp.Variable) -> list[cp.Constraint]:
        """(29c) hard input bounds and the optional Δu limits of (26), i = 0..N."""
        p, out = self.parameters, []
        if "u_min" in p:
            out.append(p["u_min"] <= u)  # (29c)
        if "u_max" in p:
            out.append(u <= p["u_max"])  # (29c)
        if "du_max" in p:
            out.append(cp.abs(du) <= p["du_max"])  # (26): |Δu_i| <= Δu_max
        return out

    def _point_constraints(self, Sx: cp.Expression, constraints: list) -> cp.Expression:
        """Append (29d)-(29e) on the point values ``Sx``; return the slack penalty (26)."""
        p = self.parameters
        if self.soft:
            eps = cp.Variable(self.horizon, nonneg=True, name="epsilon")
            self.variables["epsilon"] = eps
            rho, sigma = p["slack_weight"], p["slack_quadratic_weight"]
            penalty = rho * cp.sum(eps) + sigma * cp.sum_squares(eps)  # (26), made exact
        else:
            eps, penalty = 0.0, cp.Constant(0.0)
        rows = []
        if "x_max" in p:
            rows.append(Sx <= p["x_max"] + eps)  # (29d)
        if "x_min" in p:
            rows.append(-Sx <= -p["x_min"] + eps)  # (29e)
        self.point_constraints = rows
        constraints += rows
        return penalty

    # -- solving ----------------------------------------------------------------------------
    def solve(self, x0, positions, u_prev: float = 0.0, fast: bool = False) -> MMPCSolution:
        r"""Solve the MMPC problem from modal state ``x0`` with the actuator at ``positions``.

        Parameters
        ----------
        x0 : array_like, shape (n,)
            Measured modal state :math:`x(\iota)`.
        positions : float or array_like, shape (N,)
            Actuator position, or one position :math:`q_i` per step of the horizon (the
            actuator may move inside the horizon). Each in :math:`[0, l]`.
        u_prev : float
            The input applied in the previous step, for :math:`\Delta u_0`. Default 0.
        fast : bool
            Only for ``formulation="condensed"``: skip CVXPY and hand the dense QP of
            :meth:`condensed_qp` to the same solver through ``qpsolvers``. Same problem,
            same solver, so the same plan to the solver's tolerance, without CVXPY's
            overhead: with ``solver="DAQP"`` about 1 ms a solve against 5–9 ms through
            CVXPY (``benchmarks/mmpc_solve.py``). If the direct call finds no solution,
            the CVXPY path runs to report a certified status (e.g. ``"infeasible"``).

        Returns
        -------
        MMPCSolution
            Never raises for an infeasible problem; see :meth:`MMPCSolution.raise_for_status`.
        """
        start = time.perf_counter()
        x0 = self._check_x0(x0)
        q = self._check_positions(positions)
        u_prev = check.finite("u_prev", u_prev)
        if fast and self.formulation != "condensed":
            raise ValueError("fast=True needs formulation='condensed'")
        Bd = self.model.B(q)  # B̃(q_i), (n, N)
        result = self._solve_direct(x0, q, Bd, u_prev) if fast else None
        if result is None:
            result = self._solve_cvxpy(x0, q, Bd, u_prev)
        status, u, slack, cost, solver_time = result
        if u is not None:
            x = self._states(x0, q, u)
            cv = x.T @ self._S if self.constraint_point is not None else None
            hint = ""
        else:
            x = cv = None
            hint = self._hint(q, status)
        return MMPCSolution(
            u=u,
            x=x,
            slack=slack,
            constraint_value=cv,
            cost=cost,
            status=status,
            solve_time=time.perf_counter() - start,
            solver_time=solver_time,
            positions=q,
            dt=self.model.dt,
            u_bounds=self.u_bounds,
            x_bounds=self.x_bounds,
            hint=hint,
        )

    def compile(self) -> float:
        """Compile the problem for its solver now; return the seconds CVXPY took.

        The first solve does this anyway. Afterwards every solve only maps the new
        parameter values into the solver's data (CVXPY's cached DPP program).
        """
        self.problem.get_problem_data(self.solver, canon_backend=CANON_BACKEND)
        return float(self.problem.compilation_time)

    def _solve_cvxpy(self, x0, q, Bd, u_prev):
        """Set the parameters, solve ``self.problem``; (status, u, slack, cost, time)."""
        p = self.parameters
        p["x0"].value = x0
        p["u_prev"].value = u_prev
        if self.formulation == "sparse":
            for b, Bk in zip(self._block_slices, self.B_blocks, strict=True):
                Bk.value = Bd[:, b]
        else:
            self._set_condensed(x0, q, Bd)
        self._error = ""
        try:
            self.problem.solve(
                solver=self.solver,
                canon_backend=CANON_BACKEND,
                **_SOLVE_KW.get(self.solver, {}),
                **self.solver_opts,
            )
            status = str(self.problem.status)
        except Exception as err:  # a solver or its interface failed: report, don't crash
            status, self._error = cp.SOLVER_ERROR, f"{type(err).__name__}: {err}"
        stats = self.problem.solver_stats
        t = getattr(stats, "solve_time", None) if stats is not None else None
        solver_time = float(t) if t is not None else math.nan
        u = self.variables["u"].value
        if status not in OK_STATUSES or u is None:
            return status, None, None, math.inf, solver_time
        eps = self.variables.get("epsilon")
        # the solver meets ε >= 0 to its tolerance; report the slack as nonnegative
        slack = np.zeros(self.horizon) if eps is None else np.maximum(eps.value, 0.0)
        return status, np.array(u, dtype=float), slack, float(self.problem.value), solver_time

    def _solve_direct(self, x0, q, Bd, u_prev):
        """The dense condensed QP through ``qpsolvers``; None if no solution was found."""
        try:
            import qpsolvers
        except ImportError as err:  # pragma: no cover - qpsolvers is a test dependency
            raise ImportError(
                "fast=True needs the qpsolvers package: pip install qpsolvers"
            ) from err
        qp = self.condensed_qp(x0, q, u_prev, _Bd=Bd)
        problem = qpsolvers.Problem(qp.P, qp.q, qp.G, qp.h, qp.A, qp.b, qp.lb, qp.ub)
        try:
            found = qpsolvers.solve_problem(
                problem, solver=self.solver.lower(), **self.solver_opts
            )
        except Exception:  # the CVXPY path then reports what went wrong
            return None
        if not found.found or found.x is None or not np.all(np.isfinite(found.x)):
            return None
        if violation(qp, found.x) > DIRECT_FEASIBILITY_TOLERANCE:
            return None  # an inaccurate answer: let the CVXPY path report it properly
        z, N = found.x, self.horizon
        slack = np.maximum(z[N:], 0.0) if z.size > N else np.zeros(N)
        solver_time = float(getattr(found, "solve_time", math.nan) or math.nan)
        return cp.OPTIMAL, z[:N].copy(), slack, qp.cost(z), solver_time

    def condensed_qp(self, x0, positions, u_prev: float = 0.0, *, _Bd=None) -> CondensedQP:
        r"""The problem as a dense QP in :math:`z = (u, \epsilon)`, states eliminated.

        With :math:`x = \Phi x_0 + \Gamma u`, the weighted stage and tail cost is
        :math:`Q\|M u + m\|^2` (:math:`M = W\Gamma`, :math:`m = W\Phi x_0`) and

        .. math::

            \min_z\ \tfrac12 z^T P z + q^T z + c \quad\text{s.t.}\quad
            G z \le h,\ A z = b,\ lb \le z \le ub,

        with :math:`P = 2\,\mathrm{blkdiag}(Q M^T M + R I + P_{\Delta} D^T D,\ \sigma I)`,
        :math:`q = (2 Q M^T m - 2 P_{\Delta} D^T d,\ \rho \mathbf{1})`, the point rows
        :math:`\pm(H u + h) - \epsilon` of (29d)–(29e), the Δu rows :math:`\pm(D u - d)`
        and :math:`A = [E\ 0]`, :math:`b = -e` for (29f). Numpy only, for any solver.
        """
        x0 = self._check_x0(x0)
        q = self._check_positions(positions)
        u_prev = check.finite("u_prev", u_prev)
        Bd = self.model.B(q) if _Bd is None else _Bd
        data = self._condensed_data(q, Bd)
        p, N = self.parameters, self.horizon
        Q, R, P_du = self.Q, self.R, float(p["du_weight"].value)
        m = (data["W_Phi"] * x0).ravel()[data["rows"]]
        D = difference_matrix(N)
        d = np.zeros(N + 1)
        d[0] = u_prev
        soft = "slack_weight" in p
        nz = 2 * N if soft else N
        P = np.zeros((nz, nz))
        P[:N, :N] = 2.0 * (Q * data["MtM"] + R * np.eye(N) + P_du * D.T @ D)
        qv = np.zeros(nz)
        qv[:N] = 2.0 * (Q * data["M"].T @ m - P_du * D.T @ d)
        if soft:
            P[N:, N:] = 2.0 * float(p["slack_quadratic_weight"].value) * np.eye(N)
            qv[N:] = float(p["slack_weight"].value)
        G_rows, h_rows = [], []
        minus_eps = -np.eye(N) if soft else np.zeros((N, 0))
        if self.x_bounds is not None:
            H, h = data["H"], data["Phi_S"] @ x0
            if "x_max" in p:
                G_rows.append(np.hstack([H, minus_eps]))  # (29d)
                h_rows.append(float(p["x_max"].value) - h)
            if "x_min" in p:
                G_rows.append(np.hstack([-H, minus_eps]))  # (29e)
                h_rows.append(h - float(p["x_min"].value))
        if "du_max" in p:
            Dz = np.hstack([D, np.zeros((N + 1, nz - N))])
            G_rows += [Dz, -Dz]
            h_rows += [float(p["du_max"].value) + d, float(p["du_max"].value) - d]
        A = b = None
        if self.model.n_unstable:
            A = np.hstack([data["E"], np.zeros((self.model.n_unstable, nz - N))])  # (29f)
            b = -data["Phi_N_slow"] * x0[self.model.slow]
        lb, ub = np.full(nz, -np.inf), np.full(nz, np.inf)
        lb[N:] = 0.0  # ε >= 0
        if "u_min" in p:
            lb[:N] = float(p["u_min"].value)  # (29c)
        if "u_max" in p:
            ub[:N] = float(p["u_max"].value)  # (29c)
        return CondensedQP(
            P=P,
            q=qv,
            G=np.vstack(G_rows) if G_rows else None,
            h=np.concatenate(h_rows) if h_rows else None,
            A=A,
            b=b,
            lb=lb,
            ub=ub,
            constant=Q * float(m @ m) + P_du * float(d @ d),
        )

    def update(
        self,
        *,
        Q: float | None = None,
        R: float | None = None,
        slack_weight: float | None = None,
        slack_quadratic_weight: float | None = None,
        du_weight: float | None = None,
        u_bounds: tuple[float, float] | None = None,
        x_bounds: tuple[float, float] | None = None,
        du_max: float | None = None,
    ) -> MMPCProblem:
        """Change weights or bounds without recompiling (for sliders). Returns ``self``.

        Only values change: a bound side that was infinite (or absent) at build time
        stays so; to change the structure, build a new problem.
        """
        p = self.parameters
        if Q is not None:
            self.Q = check.nonnegative("Q", Q)
            if "Q" in p:
                p["Q"].value = self.Q
        if R is not None:
            self.R = p["R"].value = check.positive("R", R)
        if du_weight is not None:
            p["du_weight"].value = check.nonnegative("du_weight", du_weight)
        if slack_weight is not None:
            value = check.positive("slack_weight", slack_weight)
            if "slack_weight" not in p:
                raise ValueError("slack_weight: this problem has no soft point constraint")
            p["slack_weight"].value = value
        if slack_quadratic_weight is not None:
            value = check.nonnegative("slack_quadratic_weight", slack_quadratic_weight)
            if "slack_quadratic_weight" not in p:
                raise ValueError(
                    "slack_quadratic_weight: this problem has no soft point constraint"
                )
            p["slack_quadratic_weight"].value = value
        if du_max is not None:
            if "du_max" not in p:
                raise ValueError("du_max: this problem was built without a Δu limit")
            p["du_max"].value = check.positive("du_max", du_max)
        for name, old, new in (("u", self.u_bounds, u_bounds), ("x", self.x_bounds, x_bounds)):
            if new is None:
                continue
            new = check.bounds(f"{name}_bounds", new)
            if old is None or [math.isfinite(v) for v in new] != [math.isfinite(v) for v in old]:
                raise ValueError(
                    f"{name}_bounds: which sides are finite is fixed at build time "
                    f"(built with {old!r}); build a new problem to change it"
                )
            for side, value in zip(("min", "max"), new, strict=True):
                if math.isfinite(value):
                    p[f"{name}_{side}"].value = value
            setattr(self, f"{name}_bounds", new)
        return self

    # -- helpers ----------------------------------------------------------------------------
    @cached_property
    def _S(self) -> np.ndarray:
        return self.model.point_functional(self.constraint_point)

    def _check_x0(self, x0) -> np.ndarray:
        arr = np.asarray(x0, dtype=float)
        if arr.shape != (self.model.n_modes,):
            raise ValueError(
                f"x0 must have shape ({self.model.n_modes},), one coordinate per mode, "
                f"got shape {arr.shape}"
            )
        if not np.all(np.isfinite(arr)):
            raise ValueError("x0 must be finite")
        return arr

    def _check_positions(self, positions) -> np.ndarray:
        arr = np.asarray(positions, dtype=float)
        if arr.ndim == 0:
            arr = np.full(self.horizon, float(arr))
        if arr.shape != (self.horizon,):
            raise ValueError(
                f"positions must be a float or have length horizon = {self.horizon}, "
                f"got shape {arr.shape}"
            )
        return self.model.pde.check_position("positions", arr)

    def _states(self, x0: np.ndarray, q: np.ndarray, u: np.ndarray) -> np.ndarray:
        if self.formulation == "sparse":
            return np.array(self.variables["x"].value, dtype=float)
        data = self._condensed_cache[q.tobytes()]
        return (data["powers"] * x0 + data["Gamma"] @ u).T  # x_k = Ã^k x0 + Γ_k u

    def _hint(self, q: np.ndarray, status: str) -> str:
        """What to change when the solve failed, for :meth:`MMPCSolution.raise_for_status`."""
        if status not in INFEASIBLE_STATUSES:
            text = (
                "the solver stopped without an optimum; try solver='CLARABEL', a larger "
                "iteration limit in solver_opts, or rescale Q, R and slack_weight"
            )
            return text + (f" (the solver raised {self._error})" if self._error else "")
        B_slow = np.abs(self.model.input_vector(q)[:, self.model.slow])  # |B_n(q_i)|, (N, n_s)
        blind = np.flatnonzero(B_slow.max(axis=0) < 1e-9 * max(B_slow.max(), 1.0))
        hard = "input bounds (29c)" + (" and Δu limit (26)" if self.du_max is not None else "")
        if self.x_bounds is not None and not self.soft:
            hard += " and hard point constraint (29d)-(29e)"
        text = (
            f"the terminal equality (29f) on the unstable modes and the {hard} cannot all "
            "hold: move the actuator off a node of an unstable mode, widen u_bounds, or "
            "lengthen the horizon"
        )
        if blind.size:
            text = (
                f"the actuator sits on a node of unstable mode(s) {blind.tolist()} at every "
                "step (B_n(q) = 0), so it cannot steer them to zero as (29f) demands; " + text
            )
        return text

    # -- the condensed data -----------------------------------------------------------------
    def _set_condensed(self, x0: np.ndarray, q: np.ndarray, Bd: np.ndarray) -> None:
        """Compute the parameters G, g, H, h, E, e of the condensed formulation."""
        data = self._condensed_data(q, Bd)
        m = (data["W_Phi"] * x0).ravel()[data["rows"]]  # W Φ x0, weighted free response
        r = data["QG"].T @ m
        p = self.parameters
        sqrt_Q = math.sqrt(self.Q)
        p["G"].value = sqrt_Q * data["G"]
        p["g"].value = sqrt_Q * np.append(r, np.linalg.norm(m - data["QG"] @ r))
        if "H" in p:
            p["H"].value = data["H"]
            p["h"].value = data["Phi_S"] @ x0
        if "E" in p:
            p["E"].value = data["E"]
            p["e"].value = data["Phi_N_slow"] * x0[self.model.slow]

    def _condensed_data(self, q: np.ndarray, Bd: np.ndarray) -> dict[str, np.ndarray]:
        """The condensed data for positions ``q``, cached for recent actuator paths.

        The activation policy scores the same few candidate paths at every sample, so
        an LRU cache of :data:`CONDENSED_CACHE_SIZE` paths turns most of its solves into
        a lookup plus the solver call.
        """
        key = q.tobytes()
        cache = self._condensed_cache
        data = cache.pop(key, None)
        if data is None:
            data = prediction_data(
                self.model,
                self.horizon,
                Bd,
                self._cost_rows,
                self._terminal,
                self._S if self.x_bounds is not None else None,
            )
            if len(cache) >= CONDENSED_CACHE_SIZE:
                cache.pop(next(iter(cache)))
        cache[key] = data  # most recent last
        return data


# -- the constructor ------------------------------------------------------------------------
def build_mmpc(
    model: ModalModel,
    horizon: int,
    Q: float,
    R: float,
    u_bounds: tuple[float, float] | None,
    x_bounds: tuple[float, float] | None,
    constraint_point: float | None,
    slack_weight: float = DEFAULT_SLACK_WEIGHT,
    slack_quadratic_weight: float = DEFAULT_SLACK_QUADRATIC_WEIGHT,
    du_weight: float = 0.0,
    du_max: float | None = None,
    cost_modes: str = "all",
    formulation: str = "sparse",
    solver: str = "CLARABEL",
    solver_opts: dict | None = None,
) -> MMPCProblem:
    r"""Build the modal MPC problem (26), (28), (29a)–(29f) as one DPP CVXPY problem.

    With modal states :math:`x_i \in \mathbb{R}^n` (slow :math:`x_s` first, fast
    :math:`x_f`), inputs :math:`u_i`, slacks :math:`\epsilon_i` and the actuator at
    :math:`q_i` during step :math:`i`:

    .. math::

        \begin{aligned}
        \min_{x,\,u,\,\epsilon}\quad
          & \sum_{i=0}^{N-1} \Big[ Q \sum_{n \in \mathcal{I}} x_{n,i}^2 + R\, u_i^2 \Big]
            + Q\, x_N^T P_f\, x_N
            + P \sum_{i=0}^{N} \Delta u_i^2
            + \sum_{i=1}^{N} \big(\rho\, \epsilon_i + \sigma \epsilon_i^2\big)
            && \text{(25), (26), (28)} \\
        \text{s.t.}\quad
          & x_0 = x(\iota) && \\
          & x_{s,i+1} = \tilde{A}_s x_{s,i} + \tilde{B}_s(q_i)\, u_i,
            \quad i = 0, \dots, N-1 && \text{(29a)} \\
          & x_{f,i+1} = \tilde{A}_f x_{f,i} + \tilde{B}_f(q_i)\, u_i,
            \quad i = 0, \dots, N-1 && \text{(29b)} \\
          & u_{min} \le u_i \le u_{max}, \quad i = 0, \dots, N-1 && \text{(29c)} \\
          & |\Delta u_i| \le \Delta u_{max},\quad
            \Delta u_i = u_i - u_{i-1},\ u_{-1} = u_{prev},\ u_N = 0,
            \quad i = 0, \dots, N && \text{(26)} \\
          & \tilde{S}_{s} x_{s,i} \le x^{max} - \tilde{S}_{f} x_{f,i} + \epsilon_i,
            \quad i = 1, \dots, N && \text{(29d)} \\
          & -\tilde{S}_{s} x_{s,i} \le -x^{min} + \tilde{S}_{f} x_{f,i} + \epsilon_i,
            \quad \epsilon_i \ge 0, \quad i = 1, \dots, N && \text{(29e)} \\
          & x_{us}(N) = x_{s,N} = 0 && \text{(29f)}
        \end{aligned}

    Here :math:`\tilde A = \operatorname{diag}(a_n)`, :math:`a_n = e^{\lambda_n h}`, and
    :math:`\tilde B(q)` are the exact ZOH model of :mod:`workbench.galerkin`;
    :math:`S_n = \phi_n(\zeta_c)` is the point functional at the constraint point; by
    Parseval :math:`\sum_n x_{n,i}^2 = \|x(\cdot, t_i)\|_{L^2}^2` (DESIGN reading 6).

    * ``cost_modes="all"`` (**the default**): :math:`\mathcal{I}` is every mode, and the
      stable modes carry the exact tail of their cost with :math:`u = 0` after the
      horizon, :math:`P_f = \operatorname{diag}\big(1/(1 - a_n^2)\big)` on :math:`x_f`
      (:func:`terminal_weights`), so the objective equals the infinite sum (25).
    * ``cost_modes="slow"``: the paper's (28), :math:`\mathcal{I}` is the slow modes and
      :math:`P_f = 0` (its :math:`x_s(N)^T \bar Q x_s(N)` vanishes by (29f)).

    Parameters
    ----------
    model : ModalModel
        Galerkin model the controller predicts with (:func:`workbench.modal_model`).
    horizon : int
        Horizon N >= 1, in steps of ``model.dt``.
    Q : float
        Weight >= 0 of the squared L2 norm of the profile (per step).
    R : float
        Weight > 0 of :math:`u^2`.
    u_bounds : (float, float) or None
        Hard input bounds :math:`(u_{min}, u_{max})` of (29c); a side may be infinite.
    x_bounds : (float, float) or None
        Bounds :math:`(x^{min}, x^{max})` of the point value :math:`x(\zeta_c, t)`,
        (29d)–(29e); ``None`` for no point constraint.
    constraint_point : float or None
        :math:`\zeta_c` in :math:`[0, l]`. Required with ``x_bounds``.
    slack_weight : float
        Weight :math:`\rho > 0` of the linear part of the slack penalty;
        ``math.inf`` makes the point constraint hard (no slacks). The linear part makes the
        penalty exact: the slack is zero whenever the hard constraint can be met, as long
        as :math:`\rho` exceeds the largest Lagrange multiplier :math:`\mu_i` of the hard
        constraint (the marginal cost :math:`\partial J/\partial x^{max}` of the bound;
        ``point_constraints[k].dual_value`` of a ``slack_weight=inf`` problem). On the
        paper's problem the multipliers stay below 73 along the closed loop from
        :math:`\sin(\pi\zeta)` (finite-element plant), and of 391 random feasible states
        99 % have :math:`\mu < 160`, the largest :math:`2.9 \cdot 10^4`; they grow
        without bound only at the edge of the feasible set (about
        :math:`\mu \propto d^{-1/2}`: :math:`8 \cdot 10^3` at a relative distance
        :math:`d = 10^{-3}`, :math:`2.5 \cdot 10^4` at :math:`10^{-4}`). The default
        :math:`10^5` clears all of that; it is not larger because the relative accuracy
        of the plan degrades as :math:`\rho` dominates the cost when slacks are active.
        Scale it with Q.
    slack_quadratic_weight : float
        Weight :math:`\sigma \ge 0` of the quadratic part, the paper's
        :math:`\epsilon^T Q \epsilon` of (26). Default 100. Alone (``slack_weight`` tiny)
        it is not exact: its slope at :math:`\epsilon = 0` is zero, so an active
        constraint is always violated a little.
    du_weight : float
        Weight :math:`P \ge 0` of :math:`\Delta u^2`, (25). Default 0.
    du_max : float or None
        Limit :math:`\Delta u_{max} > 0` of (26), or ``None`` (default) for none.
    cost_modes : {"all", "slow"}
        Modes the state cost weighs; see above. Default ``"all"``.
    formulation : {"sparse", "condensed"}
        ``"sparse"`` (default) keeps the states as variables, as printed above;
        ``"condensed"`` eliminates them, :math:`x = \Phi x_0 + \Gamma u`, with
        :math:`\Gamma` and its QR factor computed in numpy and passed as parameters.
    solver : str
        An installed CVXPY QP solver (:data:`QP_SOLVERS`). Default ``"CLARABEL"``.
    solver_opts : dict, optional
        Keyword options passed to the solver on every solve, e.g. tolerances.

    Returns
    -------
    MMPCProblem
        ``.problem`` is the CVXPY problem; ``.solve(x0, positions, u_prev)`` solves it.

    Notes
    -----
    The per-step input vectors :math:`\tilde B(q_i)` form one parameter ``B`` of shape
    (n, N) when :math:`nN \le 750` (the paper's 15 modes and N = 50). For longer horizons
    the parameter is split in column blocks of at most 750 entries, because CVXPY's first
    DPP compile of an elementwise parameter × variable product grows with the square of
    the parameter's size; the blocks make the compile time linear in N.
    """
    if not isinstance(model, ModalModel):
        raise ValueError(f"model must be a ModalModel, got {type(model).__name__}")
    horizon = check.integer_at_least("horizon", horizon, 1)
    Q = check.nonnegative("Q", Q)
    R = check.positive("R", R)
    u_bounds = check.bounds("u_bounds", u_bounds)
    x_bounds = check.bounds("x_bounds", x_bounds)
    if constraint_point is not None:
        constraint_point = float(model.pde.check_position("constraint_point", constraint_point))
    if x_bounds is not None and constraint_point is None:
        raise ValueError("constraint_point must be given with x_bounds, got None")
    if x_bounds is not None and not any(math.isfinite(v) for v in x_bounds):
        x_bounds = None
    slack_weight = (
        check.positive("slack_weight", slack_weight) if slack_weight != math.inf else math.inf
    )
    slack_quadratic_weight = check.nonnegative("slack_quadratic_weight", slack_quadratic_weight)
    du_weight = check.nonnegative("du_weight", du_weight)
    if du_max is not None:
        du_max = check.positive("du_max", du_max)
    if cost_modes not in COST_MODES:
        raise ValueError(f"cost_modes must be one of {COST_MODES}, got {cost_modes!r}")
    if formulation not in FORMULATIONS:
        raise ValueError(f"formulation must be one of {FORMULATIONS}, got {formulation!r}")
    solver = _check_solver(solver)
    if solver_opts is not None and not isinstance(solver_opts, dict):
        raise ValueError(f"solver_opts must be a dict or None, got {type(solver_opts).__name__}")
    return MMPCProblem(
        model,
        horizon,
        Q,
        R,
        u_bounds,
        x_bounds,
        constraint_point,
        slack_weight,
        slack_quadratic_weight,
        du_weight,
        du_max,
        cost_modes,
        formulation,
        solver,
        solver_opts,
    )


def _check_solver(solver) -> str:
    """Return the solver name in upper case if CVXPY has it installed and it takes QPs."""
    name = solver.upper() if isinstance(solver, str) else solver
    installed = [s for s in QP_SOLVERS if s in cp.installed_solvers()]
    if name not in installed:
        raise ValueError(
            f"solver must be one of the installed QP solvers {installed}, got {solver!r}"
        )
    return name
