r"""The parametrized MMPC problem, :class:`MMPCProblem`: set parameters, solve, certify.

:func:`workbench.mpc.build_mmpc` builds it. Which paths a solve can take:

* ``formulation="sparse"`` (the default): the readable problem of
  :mod:`workbench.mpc.sparse` through CVXPY;
* ``formulation="condensed"``: the pre-stabilized condensed problem of
  :mod:`workbench.mpc.condensed` through CVXPY, or, with ``solve(..., fast=True)``,
  straight to DAQP with a KKT check (:mod:`workbench.mpc.fast`).

Whatever path runs, a plan is returned as ``"optimal"`` only when it was proven so. An
uncertified answer (the fast path failing its KKT check, a DAQP error, a solver error or
an ``optimal_inaccurate`` status) is replaced by a *certified solve*: the sparse problem
with Clarabel at tight tolerances (:data:`CERTIFIER_OPTS`), whose optimality or
infeasibility certificate decides; the solution then has ``fallback=True`` and
:attr:`MMPCProblem.fallbacks` counts it. A user's own iteration limit (``"user_limit"``)
is reported as it is.

**Every check is relative to the problem's own scale.** With every bound and the slack
weight divided by a power of two :math:`s` the problem is homogeneous,
:math:`(x, u, \epsilon) = s(\hat x, \hat u, \hat\epsilon)` and :math:`J = s^2 \hat J`,
and the scaling is exact. The fast path solves in units of the state's scale
(:func:`problem_scale`), so that DAQP's absolute tolerances act relative to the state;
a solve through CVXPY in units of the largest of the state and the bounds
(:func:`solver_scale`), where an interior-point solver's floor of 1 is the problem's own
scale. The readable problem is unchanged: only its parameter values are scaled for the
solve, and afterwards its parameters, variables and multipliers are set back to the
problem's own units. A plan is then returned as ``"optimal"`` only if it meets every
constraint to :data:`PLAN_TOLERANCE` relative to the state's scale, and its ``cost`` is
always recomputed from the plan, never taken from a solver.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections import OrderedDict
from dataclasses import dataclass
from functools import cached_property, partial
from typing import NamedTuple

import cvxpy as cp
import numpy as np

from workbench.core import validate as check
from workbench.modal.galerkin import ModalModel
from workbench.mpc import checks
from workbench.mpc.condensed import condensed_problem, path_data
from workbench.mpc.condensing import CondensedQP, condensed_bytes
from workbench.mpc.fast import (
    DAQP_INFEASIBLE,
    DAQP_OPTIMAL,
    MIN_SCALE,
    SLACK_ROUNDOFF,
    WEIGHT_CAP,
    DaqpPath,
    certify,
)
from workbench.mpc.solution import LazyStates, MMPCSolution, all_finite
from workbench.mpc.sparse import sparse_mmpc, terminal_weights

#: CVXPY's COO canonicalization backend compiles these problems several times faster than
#: the default and in time linear in N; None falls back to CVXPY's default.
CANON_BACKEND = getattr(cp.settings, "COO_CANON_BACKEND", None)
#: Extra arguments of ``Problem.solve`` per solver. PROXQP: CVXPY 1.9's warm re-solve
#: calls proxsuite's ``update()`` with arguments proxsuite 0.8 rejects, so start cold.
_SOLVE_KW = {"PROXQP": {"warm_start": False}}
#: Options used when ``build_mmpc`` is given no ``solver_opts`` (given ones replace them).
#: Clarabel: no iterative refinement of its KKT solves, which took a third of its time
#: on the sparse problem at N = 50 and changed the optimal cost by at most 1e-8 relative
#: there (``benchmarks/mmpc_solve.py --sparse``); its stopping tests are unchanged, so a
#: plan is still "optimal" only to Clarabel's default tolerances (1e-8).
DEFAULT_SOLVER_OPTS = {"CLARABEL": {"iterative_refinement_enable": False}}
#: Clarabel's tolerances in the certified solve (in units of the scale, see above).
CERTIFIER_OPTS = {"tol_gap_abs": 1e-10, "tol_gap_rel": 1e-10, "tol_feas": 1e-10}
#: Memory the condensed data of recent actuator paths may take (see ``_path``).
CACHE_BUDGET_BYTES = 256 * 2**20
#: At most this many actuator paths are cached.
CACHE_SIZE = 64
#: How close, relative to the cost, a condensed answer through CVXPY must come to the
#: KKT-certified optimum to be kept (:meth:`MMPCProblem._checked`).
CVXPY_COST_TOLERANCE = 1e-7
#: The readable (sparse) problem's answers are checked against the fast path's certified
#: optimum where the condensed data of the path takes at most this many bytes (about
#: N = 570 at 15 modes, see :func:`~workbench.mpc.condensing.condensed_bytes`).
CROSS_CHECK_BYTES = 16 * 2**20
#: Largest violation of a constraint, relative to the scale of the state and of its
#: bound, of a plan returned as optimal by a CVXPY solver (:meth:`MMPCProblem._plan_check`).
PLAN_TOLERANCE = 1e-6
#: Statuses after which the certified solve decides (see the module docstring).
UNCERTIFIED = (cp.SOLVER_ERROR, cp.OPTIMAL_INACCURATE, cp.INFEASIBLE_INACCURATE, cp.UNBOUNDED)


@dataclass(frozen=True)
class MMPCSettings:
    """The checked arguments of :func:`~workbench.mpc.build_mmpc` that shape the problem.

    Units as in :func:`~workbench.mpc.build_mmpc`: ``u_bounds`` in the input's units,
    ``x_bounds`` in the state's, ``constraint_point`` in length units (None without the
    point constraint; on the plate a tuple, a point of the plate), ``du_max`` in input
    units per sample (None: no rate limit).
    """

    Q: float
    R: float
    u_bounds: tuple[float, float] | None
    x_bounds: tuple[float, float] | None
    constraint_point: float | tuple[float, ...] | None
    slack_weight: float
    slack_quadratic_weight: float
    du_weight: float
    du_max: float | None
    cost_modes: str
    #: None: one actuator, scalar weights and bounds (the default path). An int m: m
    #: actuators; then R and du_weight are (m, m) arrays, u_bounds a pair of m-tuples
    #: (lows, highs), du_max an m-tuple or None.
    n_inputs: int | None = None


class _Result(NamedTuple):
    status: str
    u: np.ndarray | None = None
    x: np.ndarray | None = None
    slack: np.ndarray | None = None
    cost: float = math.inf
    solver_time: float = math.nan
    fallback: bool = False
    note: str = ""


class MMPCProblem:
    r"""The parametrized MMPC problem built by :func:`~workbench.mpc.build_mmpc`.

    Attributes
    ----------
    problem : cvxpy.Problem
        The DPP problem (26), (28), (29a)–(29f) (sparse) or its condensed form; its
        parameters are listed in ``parameters`` and :meth:`solve` sets them.
    model : ModalModel
        The modal model the controller predicts with.
    horizon : int
        Horizon N, in steps of ``model.dt``.
    formulation : {"sparse", "condensed"}
    cost_modes : {"all", "slow"}
    solver : str
        CVXPY solver name (for ``fast=True``: DAQP's model object is used directly).
    parameters : dict[str, cvxpy.Parameter]
    variables : dict[str, cvxpy.Variable]
        Sparse: ``"x"``, ``"u"``, ``"du"``, ``"epsilon"`` (soft point constraint);
        condensed: ``"c"`` (:math:`c_i = u_i - K_i x_i`) and ``"epsilon"``.
    point_constraints : list[cvxpy.Constraint]
        The rows (29d)–(29e); after a solve their ``dual_value`` are the multipliers.
    constraints : dict[str, list[cvxpy.Constraint]]
        Sparse: every constraint of ``problem`` once, by the paper's equation number
        (:class:`~workbench.mpc.sparse.SparseMMPC`), which :func:`workbench.show` prints;
        condensed: empty (its rows are not the paper's).
    Q, R, du_weight, slack_weight, slack_quadratic_weight : float
        Current weights (change them with :meth:`update`).
    u_bounds, x_bounds : (float, float) or None
    du_max : float or None
    constraint_point : float, tuple of float, or None
        A point (2-tuple) on the plate.
    fallbacks : int
        How many solves so far were decided by the certified solve.
    """

    def __init__(
        self,
        model: ModalModel,
        horizon: int,
        settings: MMPCSettings,
        formulation: str,
        solver: str,
        solver_opts: dict | None,
    ) -> None:
        self.model, self.horizon = model, horizon
        self.formulation, self.solver = formulation, solver
        if solver_opts is None:
            solver_opts = DEFAULT_SOLVER_OPTS.get(solver, {})
        self.solver_opts = dict(solver_opts)
        self.settings = settings
        self.cost_modes = settings.cost_modes
        self.constraint_point = settings.constraint_point
        self.u_bounds, self.du_max = settings.u_bounds, settings.du_max
        self.x_bounds = settings.x_bounds if self.constraint_point is not None else None
        for name in ("Q", "R", "du_weight", "slack_weight", "slack_quadratic_weight"):
            setattr(self, name, getattr(settings, name))
        self.soft = math.isfinite(self.slack_weight)
        self.multi = settings.n_inputs is not None
        self.n_inputs = m = settings.n_inputs or 1
        n = model.n_modes
        self.cost_rows = slice(0, n) if self.cost_modes == "all" else model.slow  # the set I
        self.terminal = terminal_weights(model) if self.cost_modes == "all" else np.zeros(n)
        self.point_constraints: list[cp.Constraint] = []
        self.constraints: dict[str, list[cp.Constraint]] = {}
        self.fallbacks = 0
        self._paths: OrderedDict[bytes, dict] = OrderedDict()
        self._cache_size = max(
            1, min(CACHE_SIZE, CACHE_BUDGET_BYTES // condensed_bytes(horizon, n))
        )
        self._error = ""
        p = self.parameters = {}
        if formulation == "sparse":
            p["x0"] = cp.Parameter(n, name="x0", value=np.zeros(n))
            p["Q"] = cp.Parameter(nonneg=True, name="Q", value=self.Q)
            if self.multi:  # the factors L of R = L L^T and P = L L^T
                p["R_factor"] = cp.Parameter((m, m), name="R_factor", value=_factor(self.R))
                p["du_weight_factor"] = cp.Parameter(
                    (m, m), name="du_weight_factor", value=_factor(self.du_weight)
                )
            else:
                p["R"] = cp.Parameter(nonneg=True, name="R", value=self.R)
                p["du_weight"] = cp.Parameter(nonneg=True, name="du_weight", value=self.du_weight)
        if self.multi:
            p["u_prev"] = cp.Parameter(m, name="u_prev", value=np.zeros(m))
            self.u_columns = {}
            if self.u_bounds is not None:
                for side, values in zip(("u_min", "u_max"), self.u_bounds, strict=True):
                    idx = [j for j, v in enumerate(values) if math.isfinite(v)]
                    if idx:
                        self.u_columns[side] = idx
                        p[side] = cp.Parameter(
                            len(idx), name=side, value=np.array([values[j] for j in idx])
                        )
            if self.du_max is not None:
                p["du_max"] = cp.Parameter(
                    m, nonneg=True, name="du_max", value=np.array(self.du_max)
                )
        else:
            p["u_prev"] = cp.Parameter(name="u_prev", value=0.0)
        if self.soft and self.x_bounds is not None:
            p["slack_weight"] = cp.Parameter(
                nonneg=True, name="slack_weight", value=self.slack_weight
            )
            p["slack_quadratic_weight"] = cp.Parameter(
                nonneg=True, name="slack_quadratic_weight", value=self.slack_quadratic_weight
            )
        for name, pair in (("u", self.u_bounds), ("x", self.x_bounds)):
            if name == "u" and self.multi:
                continue
            for side, value in zip(("min", "max"), pair or (), strict=False):
                if math.isfinite(value):
                    p[f"{name}_{side}"] = cp.Parameter(name=f"{name}_{side}", value=value)
        if self.du_max is not None and not self.multi:
            p["du_max"] = cp.Parameter(nonneg=True, name="du_max", value=self.du_max)
        if formulation == "sparse":
            if self.x_bounds is not None:
                p["S"] = cp.Parameter(n, name="S", value=self._S)
            sparse = sparse_mmpc(
                model, horizon, p, self.cost_modes, m, self.u_columns if self.multi else None
            )
            self.problem, self.variables = sparse.problem, sparse.variables
            self.B_blocks, self.block_slices = sparse.B_blocks, sparse.block_slices
            self.point_constraints = sparse.point_constraints
            self.constraints = sparse.constraints
            p.update(sparse.parameters)
        else:
            self.problem = condensed_problem(self)

    # -- solving ----------------------------------------------------------------------------
    def solve(self, x0, positions, u_prev: float = 0.0, fast: bool = False) -> MMPCSolution:
        r"""Solve the MMPC problem from modal state ``x0`` with the actuator at ``positions``.

        Parameters
        ----------
        x0 : array_like, shape (n,)
            Measured modal state :math:`x(\iota)`.
        positions : float or array_like, shape (N,)
            Actuator position, or one position :math:`q_i` per step of the horizon (the
            actuator may move inside the horizon). Each in :math:`[0, l]`. On the plate
            (a model whose PDE has a ``domain``): one point, shape (2,), or one point per
            step, shape (N, 2), each in the plate.
        u_prev : float
            The input applied in the previous step, for :math:`\Delta u_0`. Default 0.
        fast : bool
            Only for ``formulation="condensed"``: skip CVXPY and hand the dense QP to
            DAQP's model object, set up once per actuator path and hot-started from the
            previous active set; the answer is kept only if it passes the KKT check of
            :mod:`workbench.mpc.fast`, else the certified solve decides.
            ``benchmarks/mmpc_solve.py`` measures every path.

        Returns
        -------
        MMPCSolution
            Never raises for an infeasible problem; see :meth:`MMPCSolution.raise_for_status`.
        """
        start = time.perf_counter()
        x0 = self._check_x0(x0)
        q, key = self._check_positions(positions)
        if self.multi:
            u_prev = checks.inputs(self, u_prev)
        else:
            u_prev = check.real_number("u_prev", u_prev)
            if not math.isfinite(u_prev):
                raise ValueError(f"u_prev must be finite, got {u_prev!r}")
        if not isinstance(fast, bool | np.bool_):
            raise TypeError(f"fast must be True or False, got {fast!r}")
        if fast and self.formulation != "condensed":
            raise ValueError("fast=True needs formulation='condensed'")
        if fast:
            result = self._solve_fast(x0, q, key, u_prev)
        else:
            result = self._solve_cvxpy(x0, q, key, u_prev)
            if result.status == cp.OPTIMAL:
                result = self._checked(result, x0, q, key, u_prev)
        if result.status in UNCERTIFIED and self._certifier is not None:
            result = self._certified(x0, q, u_prev)
        return self._solution(result, q, start)

    def _solution(self, r: _Result, q, start) -> MMPCSolution:
        status, note = r.status, r.note
        # lazy states are proven finite by the fast path (see _solve_fast)
        x = None if isinstance(r.x, LazyStates) else r.x
        if status == cp.OPTIMAL and not all_finite(r.u, x, r.slack, r.cost):
            status, note = cp.SOLVER_ERROR, "the plan has non-finite numbers"
        ok = status == cp.OPTIMAL
        return MMPCSolution(
            u=r.u if ok else None,
            _x=r.x if ok else None,
            slack=r.slack if ok else None,
            _S=self._S if ok and self.constraint_point is not None else None,
            cost=float(r.cost) if ok else math.inf,
            status=status,
            solve_time=time.perf_counter() - start,
            solver_time=r.solver_time,
            positions=q,
            dt=self.model.dt,
            u_bounds=self.u_bounds,
            x_bounds=self.x_bounds,
            hint="" if ok else self._hint(q, status, note),
            fallback=r.fallback,
        )

    def _solve_cvxpy(self, x0, q, key, u_prev) -> _Result:
        """Set the parameters and solve ``self.problem`` through CVXPY, in scaled units.

        The parameters get the values of the problem in units of :func:`solver_scale`;
        after the solve the parameters, variables and multipliers are put back in the
        problem's own units, the plan is checked (:meth:`_plan_check`) against the
        state's scale :func:`problem_scale`, and its cost recomputed.
        """
        s = solver_scale(self._scale(x0, u_prev), self._bounds())
        if self.formulation == "sparse" and self.multi:
            Bd, nb = self._input_map(q), len(self.block_slices)
            for i, Bk in enumerate(self.B_blocks):
                Bk.value = Bd[:, self.block_slices[i % nb], i // nb]
        elif self.formulation == "sparse":
            Bd = self.model.B(q)
            for b, Bk in zip(self.block_slices, self.B_blocks, strict=True):
                Bk.value = Bd[:, b]
        self._set_parameters(x0, u_prev, s)
        if self.formulation == "condensed":
            data = self._path(q, key)["data"]
            values = data.cvxpy_values(x0 / s, u_prev / s)
            if not all_finite(*values.values()):
                self._set_parameters(x0, u_prev, 1.0)
                return _Result(cp.SOLVER_ERROR, note=_OVERFLOW)
            for name, value in values.items():
                self.parameters[name].value = value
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
        self._unscale(x0, u_prev, s, values if self.formulation == "condensed" else None)
        stats = self.problem.solver_stats
        t = getattr(stats, "solve_time", None) if stats is not None else None
        solver_time = float(t) if t is not None else math.nan
        if status != cp.OPTIMAL:
            return _Result(status, solver_time=solver_time)
        eps = self.variables.get("epsilon")
        # the solver meets ε >= 0 to its tolerance; report the slack as nonnegative
        slack = np.zeros(self.horizon) if eps is None else np.maximum(eps.value, 0.0)
        if self.formulation == "sparse":
            u = np.array(self.variables["u"].value, dtype=float)
            x = np.array(self.variables["x"].value, dtype=float)
        else:
            c = np.array(self.variables["c"].value, dtype=float)
            u = data.pred.Ux @ x0 + data.pred.T @ c
            x = data.pred.predict(x0, c)
            if self.multi:
                u = u.reshape(self.horizon, self.n_inputs)
        return self._plan_check(
            _Result(status, u, x, slack, self._plan_cost(u, x, slack, u_prev), solver_time),
            x0, q, u_prev, self._size(x0, u_prev),
        )  # fmt: skip

    def _set_parameters(self, x0, u_prev, s: float) -> None:
        """The parameter values of the problem in units of ``s``; ``s = 1`` sets the
        problem's own values."""
        p = self.parameters
        p["u_prev"].value = u_prev / s
        if self.formulation == "sparse":
            p["x0"].value = x0 / s
        if "slack_weight" in p:  # ρ ε: ε scales with s and the cost with s²
            p["slack_weight"].value = self.slack_weight / s
        for name, pair in (("u", self.u_bounds), ("x", self.x_bounds)):
            for side, value in zip(("min", "max"), pair or (), strict=False):
                if f"{name}_{side}" in p:
                    if name == "u" and self.multi:
                        value = np.array(value)[self.u_columns[f"u_{side}"]]
                    p[f"{name}_{side}"].value = value / s
        if "du_max" in p:
            p["du_max"].value = np.divide(self.du_max, s)

    def _unscale(self, x0, u_prev, s: float, values) -> None:
        """After a scaled solve: the parameters, variables, multipliers and value of
        ``self.problem`` back in the problem's own units (exact: s is a power of two).

        A multiplier scales with :math:`s`: the Lagrangian of the scaled problem is that
        of the problem over :math:`s^2`, and its constraints are over :math:`s`.
        """
        if s == 1.0:
            return
        self._set_parameters(x0, u_prev, 1.0)
        if values is not None:  # condensed: the parameters linear in (x0, u_prev)
            for name in ("g", "t", "h", "e"):
                if name in values:
                    self.parameters[name].value = values[name] * s
        for v in self.problem.variables():
            if v.value is not None:
                v.value = v.value * s
        for constraint in self.problem.constraints:
            for dual in constraint.dual_variables:
                if dual.value is not None:
                    dual.value = dual.value * s
        if self.problem.value is not None and math.isfinite(self.problem.value):
            # CVXPY keeps the optimal value in `_value` and has no setter for it
            self.problem._value = self.problem.value * (s * s)

    def _plan_cost(self, u, x, slack, u_prev) -> float:
        r"""The cost (26) of the plan ``u`` with states ``x``, recomputed from the plan
        as a sum of nonnegative terms, as :func:`~workbench.mpc.sparse.sparse_mmpc`
        writes it."""
        N = self.horizon
        xc = x[self.cost_rows, :N]
        stage = float(np.sum(xc * xc)) + float(self.terminal @ (x[:, N] * x[:, N]))
        if self.multi:
            m = self.n_inputs
            du = np.diff(u, axis=0, prepend=np.reshape(u_prev, (1, m)), append=np.zeros((1, m)))
            cost = self.Q * stage + float(np.einsum("ij,jk,ik->", u, self.R, u))
            cost += float(np.einsum("ij,jk,ik->", du, self.du_weight, du))
        else:
            du = np.diff(u, prepend=u_prev, append=0.0)
            cost = self.Q * stage + self.R * float(u @ u) + self.du_weight * float(du @ du)
        if self.soft and self.x_bounds is not None:
            cost += self.slack_weight * float(slack.sum())
            cost += self.slack_quadratic_weight * float(slack @ slack)
        return cost

    def _plan_check(self, r: _Result, x0, q, u_prev, s: float) -> _Result:
        r"""``r`` if its plan meets every constraint to :data:`PLAN_TOLERANCE` relative to
        the scale, else a solver error (then the certified solve decides).

        See :func:`~workbench.mpc.checks.plan_violation`; ``s`` is :func:`state_size`.
        """
        violation = checks.plan_violation(self, x0, q, u_prev, r.u, r.x, r.slack, s)
        if violation <= PLAN_TOLERANCE:
            return r
        return _Result(
            cp.SOLVER_ERROR, solver_time=r.solver_time,
            note=f"{self.solver} returned a plan that violates its constraints by "
            f"{violation:.1e} relative to the problem's scale",
        )  # fmt: skip

    def _solve_fast(self, x0, q, key, u_prev) -> _Result:
        r"""The dense QP straight to DAQP, accepted only with a KKT certificate.

        Everything that depends only on the actuator path (the affine maps of the QP's
        vectors, DAQP's model, the stacked rows :math:`[H; A; T\,0]`) is made once per
        path; a re-solve is a few matrix-vector products, the DAQP call and the check.
        The predicted states are left to :class:`~workbench.mpc.solution.LazyStates`
        when a bound proves them finite, else computed and checked here.
        """
        with np.errstate(over="ignore", invalid="ignore"):  # overflow is checked below
            return self._fast_plan(x0, q, key, u_prev)

    def _fast_plan(self, x0, q, key, u_prev) -> _Result:
        entry = self._path(q, key)
        data = entry["data"]
        s = self._scale(x0, u_prev)
        if s < MIN_SCALE:  # the cost, quadratic in the state, would be below 1e-300
            return _Result(cp.SOLVER_ERROR, note="state below 2^-500: the cost underflows")
        # the QP in units of s: ẑ = z / s, f / s, bounds / s, const / s² (see mmpc_fast)
        f, bl, bu, const, finite = data.affine_vectors(x0, u_prev, self._bounds(), s)
        if not finite:
            return _Result(cp.SOLVER_ERROR, note=_OVERFLOW)
        N = self.horizon
        # The slack's linear weight ρ is ρ/s in units of s: at a state of 1e-11 it is 1e16,
        # beyond DAQP's arithmetic. It is capped at WEIGHT_CAP; a certified plan of the
        # capped QP whose slack is zero is also optimal for ρ (any weight above the point
        # constraint's multiplier gives the same plan: the penalty is exact), so such a
        # plan is kept only with a zero slack.
        Nc = data.Nc  # the unknowns c: N m
        heavy = data.soft and bool((f[Nc:] > WEIGHT_CAP).any())
        if heavy:
            f = f.copy()
            f[Nc:] = np.minimum(f[Nc:], WEIGHT_CAP)
        if entry.get("daqp") is None:
            entry["daqp"] = DaqpPath(data, self.solver_opts if self.solver == "DAQP" else None)
        z, lam, flag, solver_time, lo, hi = entry["daqp"].solve(f, bl, bu)
        if flag == DAQP_INFEASIBLE and not (entry["daqp"].capped or heavy):
            return _Result(cp.INFEASIBLE, solver_time=solver_time)
        if flag == DAQP_INFEASIBLE:  # the capped problem only: the certified solve decides
            return _Result(cp.SOLVER_ERROR, solver_time=solver_time, note="DAQP exit -1, capped")
        if flag not in DAQP_OPTIMAL:
            return _Result(cp.SOLVER_ERROR, solver_time=solver_time, note=f"DAQP exit {flag}")
        if heavy:
            # DAQP leaves a slack it never moved off zero at round-off (2.6e-26 against a
            # plan of 20, seen in the paper's loop): such a slack is set to its bound 0
            # here, and the check below decides whether the plan so set is optimal.
            size = max(1.0, float(np.abs(z[:Nc]).max()))
            z[Nc:][np.abs(z[Nc:]) <= SLACK_ROUNDOFF * size] = 0.0
        nz = data.nz
        Hz, Az, Tc = data.products(z)  # a non-finite number fails the check
        rows = np.concatenate([z, Az])
        ATlam = data.transposed_product(lam[nz:])
        c = z[:Nc] * s
        slack = np.maximum(z[Nc:], 0.0) * s if data.soft else np.zeros(N)
        pred = data.pred
        u = pred.Ux @ x0
        u += Tc * s
        if self.multi:
            u = u.reshape(N, self.n_inputs)
        cost = data.plan_cost(x0, c, slack, u, u_prev)  # from the plan, no cancellation
        scaled_cost = cost / (s * s)
        if not certify(data.H, f, data.A, lo, hi, z, lam, scaled_cost, Hz, rows, ATlam).ok:
            return _Result(cp.SOLVER_ERROR, solver_time=solver_time, note="KKT check failed")
        if heavy and slack.any():
            return _Result(cp.SOLVER_ERROR, solver_time=solver_time, note="capped ρ, slack > 0")
        # x = [Φ Γ](x0, c) from the kept state map: |x_k| <= state_gain max(|x0|, |c|)
        # and |S x_k| <= ‖S‖_1 max|x_k|, so far from overflow the states are finite and
        # are computed only if asked for (step by step, without the map: computed now)
        size = max(float(np.abs(x0).max()), float(np.abs(c).max()))
        if pred.states is not None and pred.state_gain * self._S_norm * size < _SAFE:
            x = LazyStates(partial(pred.predict, x0.copy(), c))
        else:
            x = pred.predict(x0, c)
            if not all_finite(x, x.T @ self._S if self.constraint_point is not None else None):
                return _Result(cp.SOLVER_ERROR, note=_OVERFLOW)
        return _Result(cp.OPTIMAL, u, x, slack, cost, solver_time)

    def _checked(self, result: _Result, x0, q, key, u_prev) -> _Result:
        r"""An answer through CVXPY, kept only if it is optimal.

        CVXPY hands back no multipliers in the QP's own form, so the check is against
        the optimum :math:`J^\star` that the fast path certifies by its KKT check: the
        answer's cost, recomputed from its plan, must lie within
        :data:`CVXPY_COST_TOLERANCE` of it relative to the cost, on either side (a cost
        below :math:`J^\star` means an infeasible point); its constraints were checked
        relative to the scale already (:meth:`_plan_check`).

        * Condensed: otherwise the status is a solver error and the certified solve
          decides.
        * Sparse (the readable default, and the certified solve itself): an
          interior-point solver's tolerances have absolute floors that no scaling
          removes when the state is far below the bounds. Where the condensed data of
          the path fits :data:`CROSS_CHECK_BYTES`, an answer that disagrees with the
          certified optimum is replaced by that certified plan (``fallback=True``).
          Without a certified optimum (the fast path failed its check, or the data is
          too large) the solver's status and the plan check decide.
        """
        sparse = self.formulation == "sparse"
        if sparse and condensed_bytes(self.horizon, self.model.n_modes) > CROSS_CHECK_BYTES:
            return result
        best = self._solve_fast(x0, q, key, u_prev)
        if best.status == cp.OPTIMAL and abs(result.cost - best.cost) <= (
            CVXPY_COST_TOLERANCE * max(abs(best.cost), abs(result.cost))
        ):
            return result
        if sparse:
            if best.status != cp.OPTIMAL:
                return result
            self.fallbacks += 1
            return best._replace(solver_time=result.solver_time, fallback=True)
        return _Result(
            cp.SOLVER_ERROR, solver_time=result.solver_time,
            note=f"{self.solver} through CVXPY returned cost {result.cost:.9g}, but the "
            "KKT-certified optimum " + (f"is {best.cost:.9g}" if best.status == cp.OPTIMAL
                                        else f"was not found ({best.status})"),
        )  # fmt: skip

    def _certified(self, x0, q, u_prev) -> _Result:
        """The certified solve: the sparse problem, Clarabel at :data:`CERTIFIER_OPTS`."""
        self.fallbacks += 1
        sol = self._certifier.solve(x0, q, u_prev)
        return _Result(
            sol.status, sol.u, sol.x, sol.slack, sol.cost, sol.solver_time, True,
            "the certified solve (sparse, Clarabel) found no optimum either",
        )  # fmt: skip

    @cached_property
    def _certifier(self) -> MMPCProblem | None:
        """The sparse problem with Clarabel at tight tolerances (None if that is this one)."""
        if self.formulation == "sparse" and self.solver == "CLARABEL":
            if self.solver_opts == CERTIFIER_OPTS:
                return None
        # the current weights and bounds: the arguments build_mmpc checked, as changed since
        now = {k: getattr(self, k) for k in _WEIGHTS + ("u_bounds", "x_bounds", "du_max")}
        settings = dataclasses.replace(self.settings, **now)
        return MMPCProblem(
            self.model, self.horizon, settings, "sparse", "CLARABEL", CERTIFIER_OPTS
        )

    def compile(self) -> float:
        """Compile the problem for its solver now; return the seconds CVXPY took."""
        self.problem.get_problem_data(self.solver, canon_backend=CANON_BACKEND)
        return float(self.problem.compilation_time)

    def condensed_qp(self, x0, positions, u_prev: float = 0.0) -> CondensedQP:
        r"""The condensed problem as a dense QP in :math:`z = (c, \epsilon)`, for any solver.

        See :class:`~workbench.mpc.condensed.CondensedData`; the plan of a point ``z`` is
        ``qp.u_of(z)``. Needs ``formulation="condensed"``.
        """
        if self.formulation != "condensed":
            raise ValueError("condensed_qp needs formulation='condensed'")
        x0 = self._check_x0(x0)
        q, key = self._check_positions(positions)
        if self.multi:
            u_prev = checks.inputs(self, u_prev)
        else:
            u_prev = check.finite("u_prev", check.real_number("u_prev", u_prev))
        return self._path(q, key)["data"].qp(x0, u_prev, self._bounds())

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
        stays so; to change the structure, build a new problem. New weights drop the
        cached condensed data (the feedback and the Hessian depend on them).
        """
        p, new = self.parameters, {}
        if self.multi and any(v is not None for v in (R, du_weight, u_bounds, du_max)):
            raise ValueError(
                "R, du_weight, u_bounds, du_max: update() changes them only for one "
                "actuator (n_inputs=None); build a new problem for several"
            )
        checks = {
            "Q": (Q, check.nonnegative), "R": (R, check.positive),
            "du_weight": (du_weight, check.nonnegative),
            "slack_weight": (slack_weight, check.positive),
            "slack_quadratic_weight": (slack_quadratic_weight, check.nonnegative),
        }  # fmt: skip
        for name, (value, rule) in checks.items():
            if value is not None:
                new[name] = rule(name, check.real_number(name, value))
                if name.startswith("slack") and name not in p:
                    raise ValueError(f"{name}: this problem has no soft point constraint")
        if du_max is not None:
            value = check.positive("du_max", check.real_number("du_max", du_max))
            if "du_max" not in p:
                raise ValueError("du_max: this problem was built without a Δu limit")
            new["du_max"] = value
        for name, old, pair in (("u", self.u_bounds, u_bounds), ("x", self.x_bounds, x_bounds)):
            if pair is None:
                continue
            pair = check.bounds(f"{name}_bounds", pair)
            if old is None or [math.isfinite(v) for v in pair] != [math.isfinite(v) for v in old]:
                raise ValueError(
                    f"{name}_bounds: which sides are finite is fixed at build time "
                    f"(built with {old!r}); build a new problem to change it"
                )
            new[f"{name}_bounds"] = pair
        for name, value in new.items():  # all checked: now apply
            setattr(self, name, value)
            if name in p:
                p[name].value = value
            if name.endswith("_bounds"):
                for side, v in zip(("min", "max"), value, strict=True):
                    if math.isfinite(v):
                        p[f"{name[0]}_{side}"].value = v
        if new.keys() & set(_WEIGHTS):
            self._paths.clear()
        if new and "_certifier" in self.__dict__ and self._certifier is not None:
            self._certifier.update(**new)
        return self

    # -- helpers ----------------------------------------------------------------------------
    def _bounds(self) -> dict:
        return {"u_bounds": self.u_bounds, "x_bounds": self.x_bounds, "du_max": self.du_max}

    def _path(self, q: np.ndarray, key: bytes) -> dict:
        """The condensed data of the path ``q``, cached (LRU) for recent actuator paths.

        The activation policy scores the same few candidate paths at every decision, so
        most of its solves are a lookup, a hot-started DAQP call and the KKT check.
        """
        entry = self._paths.get(key)
        if entry is None:
            entry = {"data": path_data(self, q)}
            while len(self._paths) >= self._cache_size:
                self._paths.popitem(last=False)
            self._paths[key] = entry
        else:
            self._paths.move_to_end(key)  # most recent last
        return entry

    def _size(self, x0, u_prev: float) -> float:
        """:func:`state_size` of this solve (``u_prev`` counts only where it enters (26):
        with a Δu weight or limit)."""
        if self.multi:
            du_terms = bool(np.any(self.du_weight)) or self.du_max is not None
            u_prev = float(np.abs(u_prev).max()) if du_terms else 0.0
            u_bounds = None
            if self.u_bounds is not None:  # the bound farthest from 0 on each side
                u_bounds = (max(self.u_bounds[0]), min(self.u_bounds[1]))
            return state_size(x0, u_prev, u_bounds, self.x_bounds)
        du_terms = self.du_weight > 0 or self.du_max is not None
        return state_size(x0, u_prev if du_terms else 0.0, self.u_bounds, self.x_bounds)

    def _input_map(self, q: np.ndarray) -> np.ndarray:
        r"""The input map :math:`\tilde B(q_i)` along the path: (n, N) for one actuator
        (``n_inputs=None``), else (n, N, m), column j of step i actuator j's vector."""
        if not self.multi:
            return self.model.B(q)
        N, m, n = self.horizon, self.n_inputs, self.model.n_modes
        flat = q.reshape(N * m, -1) if q.ndim == 3 else q.reshape(N * m)
        return self.model.B(flat).reshape(n, N, m)

    def _scale(self, x0, u_prev: float) -> float:
        """:func:`problem_scale` of this solve."""
        return _power_of_two(self._size(x0, u_prev))

    @cached_property
    def _S(self) -> np.ndarray:
        return self.model.point_functional(self.constraint_point)

    @cached_property
    def _S_norm(self) -> float:
        r""":math:`1 + \|S\|_1`, the bound of the point values per unit state."""
        if self.constraint_point is None:
            return 1.0
        return 1.0 + float(np.abs(self._S).sum())

    def _check_x0(self, x0) -> np.ndarray:
        return checks.state(self, x0)

    def _check_positions(self, positions) -> tuple[np.ndarray, bytes]:
        """Positions as an (N,) array and its cache key; checked unless already cached."""
        return checks.positions(self, positions)

    def _hint(self, q: np.ndarray, status: str, note: str = "") -> str:
        return checks.hint(self, q, status, note)


def state_size(x0, u_prev: float, u_bounds, x_bounds) -> float:
    r"""The size of one solve, what its checks are relative to:

    .. math::

        \max\big(\|x_0\|_\infty,\ |u_{prev}|,\ \text{the distance of 0 from the
        bounds}\big),

    or 1 when that is 0.
    """
    size = max(float(np.abs(x0).max()), abs(float(u_prev)))
    for pair in (u_bounds, x_bounds):
        if pair is not None:
            low, high = pair
            size = max(
                size, low if math.isfinite(low) else 0.0, -high if math.isfinite(high) else 0.0
            )
    return size if 0.0 < size < math.inf else 1.0


def problem_scale(x0, u_prev: float, u_bounds, x_bounds) -> float:
    """The unit :math:`s` of the fast path: the power of two nearest above
    :func:`state_size`. In units of :math:`s` the state is at most 1, and a bound that
    excludes a zero plan is at most 1 too; a power of two, so that dividing by it and
    multiplying back is exact."""
    return _power_of_two(state_size(x0, u_prev, u_bounds, x_bounds))


def solver_scale(state_scale: float, bounds: dict) -> float:
    r"""The unit of a solve through CVXPY: the power of two nearest above the largest of
    ``state_scale`` and the finite bounds (``u_bounds``, ``x_bounds``, ``du_max``).

    An interior-point solver such as Clarabel measures its residuals relative to
    :math:`\max(1, \|b\|_\infty + \dots)`, where :math:`b` holds the bounds. In these
    units that floor is the problem's own scale: bounds of the state's size (a tight
    constraint at a small state) are no longer measured against 1, and bounds far above
    the state are not blown up by the state's scale (which makes the solver stop
    early). What is left of the floors (a state far below the bounds) the cross-check
    of :meth:`MMPCProblem._checked` catches.
    """
    u_bounds = np.ravel(bounds["u_bounds"]) if bounds["u_bounds"] is not None else ()
    sizes = [abs(v) for v in (*u_bounds, *(bounds["x_bounds"] or ()))]
    if bounds["du_max"] is not None:
        sizes.append(float(np.max(bounds["du_max"])))
    return _power_of_two(max([state_scale] + [v for v in sizes if v < math.inf]))


def _factor(W: np.ndarray) -> np.ndarray:
    """L with W = L L^T (zero for W = 0: no Δu weight)."""
    W = np.asarray(W, dtype=float)
    return np.linalg.cholesky(W) if W.any() else np.zeros_like(W)


def _power_of_two(size: float) -> float:
    if not (0.0 < size < math.inf):
        return 1.0
    _, exponent = math.frexp(size)  # size = m 2^e, 1/2 <= m < 1
    return math.ldexp(1.0, min(max(exponent, -1000), 1000))


#: States below this bound in magnitude are finite with margin (see ``_solve_fast``).
_SAFE = 1e300
_WEIGHTS = ("Q", "R", "du_weight", "slack_weight", "slack_quadratic_weight")
_OVERFLOW = (
    "the problem data overflow (x0 or u_prev too large for floating point); the optimum "
    "cannot be represented"
)
