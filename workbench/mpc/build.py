r"""Modal model predictive control with slack-softened point-state constraints (§II-D, III).

:func:`build_mmpc` builds the finite-horizon problem (26), (28), (29a)–(29f) of the paper
as one readable, parametrized (DPP) :class:`cvxpy.Problem` on the modal model of
:mod:`workbench.modal.galerkin`. :meth:`MMPCProblem.solve` sets the parameters (initial modal
state, the actuator position at each step of the horizon, the previous input) and returns
an :class:`MMPCSolution`. Re-solves reuse CVXPY's compiled problem: only the numbers change.

Two formulations of the same problem: ``"sparse"`` (the default, states as variables, the
equations as printed, :mod:`workbench.mpc.sparse`) and ``"condensed"`` (states
eliminated along pre-stabilized predictions :math:`u_i = K_i x_i + c_i`, so that the data
stay well conditioned at any horizon, :mod:`workbench.mpc.condensing` and
:mod:`workbench.mpc.condensed`). :meth:`MMPCProblem.condensed_qp` gives the latter as a
dense QP for any solver, and ``solve(..., fast=True)`` hands it to DAQP directly and
certifies the answer (:mod:`workbench.mpc.fast`). The solution object is
:mod:`workbench.mpc.solution`; ``benchmarks/mmpc_solve.py`` measures every path.

The modules, in reading order: this one (the constructor and its checks),
:mod:`~workbench.mpc.sparse` (the problem as printed), :mod:`~workbench.mpc.condensing`
and :mod:`~workbench.mpc.condensed` (the condensed form), :mod:`~workbench.mpc.fast` (the
fast path and its KKT certificate), :mod:`~workbench.mpc.problem` (parameters, solving,
the certified fallback) and :mod:`~workbench.mpc.solution`.

Readings of the paper used here:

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

import dataclasses
import math

import cvxpy as cp
import numpy as np

from workbench.core import validate as check
from workbench.modal.galerkin import ModalModel
from workbench.mpc.condensing import MEMORY_BUDGET_BYTES, condensed_bytes
from workbench.mpc.problem import MMPCProblem, MMPCSettings

__all__ = [
    "COST_MODES",
    "DEFAULT_SLACK_QUADRATIC_WEIGHT",
    "DEFAULT_SLACK_WEIGHT",
    "FORMULATIONS",
    "QP_SOLVERS",
    "build_mmpc",
]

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


def build_mmpc(
    model: ModalModel,
    horizon: int,
    Q: float,
    R: float,
    u_bounds: tuple[float, float] | None,
    x_bounds: tuple[float, float] | None,
    constraint_point: float | tuple[float, float] | None,
    slack_weight: float = DEFAULT_SLACK_WEIGHT,
    slack_quadratic_weight: float = DEFAULT_SLACK_QUADRATIC_WEIGHT,
    du_weight: float = 0.0,
    du_max: float | None = None,
    cost_modes: str = "all",
    formulation: str = "sparse",
    solver: str = "CLARABEL",
    solver_opts: dict | None = None,
    n_inputs: int | None = None,
) -> MMPCProblem:
    r"""Build the modal MPC problem (26), (28), (29a)–(29f) as one DPP CVXPY problem.

    The problem is stated once, in :func:`~workbench.mpc.sparse.sparse_mmpc` (the
    ``"sparse"`` formulation builds exactly it). The weights :math:`Q, R, P, \rho,
    \sigma` and the bounds are this function's arguments:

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
        Hard input bounds :math:`(u_{min}, u_{max})` of (29c); one side (or both) may be
        open, ``-inf`` below or ``+inf`` above; ``(inf, inf)`` and ``(-inf, -inf)`` are
        refused.
    x_bounds : (float, float) or None
        Bounds :math:`(x^{min}, x^{max})` of the point value :math:`x(\zeta_c, t)`,
        (29d)–(29e); ``None`` for no point constraint.
    constraint_point : float, (float, float) or None
        :math:`\zeta_c` in :math:`[0, l]`; on the plate (a model whose PDE has a
        ``domain``) a point :math:`(\zeta_{c,1}, \zeta_{c,2})` of the plate. Required
        with ``x_bounds``.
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
        ``"condensed"`` eliminates them along pre-stabilized predictions (see
        :mod:`workbench.mpc.condensing`); its dense data must fit the memory budget
        :data:`~workbench.mpc.condensing.MEMORY_BUDGET_BYTES` (1 GiB, about N = 4700 at
        15 modes), else a ValueError names the figure.
    solver : str
        An installed CVXPY QP solver (:data:`QP_SOLVERS`). Default ``"CLARABEL"``.
    solver_opts : dict, optional
        Keyword options passed to the solver on every solve, e.g. tolerances. None (the
        default) uses :data:`~workbench.mpc.problem.DEFAULT_SOLVER_OPTS` (Clarabel without
        iterative refinement); a dict, even an empty one, replaces them.
    n_inputs : int, optional
        :math:`m \ge 1` actuators, each its own input
        (:func:`~workbench.mpc.sparse.sparse_mmpc_inputs`). None (the default) is one
        actuator with scalar weights, the path above. With ``n_inputs=m``: ``R`` and
        ``du_weight`` are a number :math:`r` (for :math:`r I`) or an (m, m) symmetric
        positive definite matrix (``du_weight`` may also be 0); ``u_bounds`` one pair for
        every input or m pairs; ``du_max`` a number or m numbers; ``solve`` takes
        positions of shape (m,) or (N, m) ((m, 2) or (N, m, 2) on the plate), ``u_prev``
        of shape (m,), and returns ``u`` of shape (N, m).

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
    model = _check_model(model)
    horizon = check.integer_at_least("horizon", horizon, 1)
    Q = check.nonnegative("Q", check.real_number("Q", Q))
    if n_inputs is not None:
        return _build_inputs(
            model, horizon, Q, R, u_bounds, x_bounds, constraint_point, slack_weight,
            slack_quadratic_weight, du_weight, du_max, cost_modes, formulation, solver,
            solver_opts, n_inputs,
        )  # fmt: skip
    R = check.positive("R", check.real_number("R", R))
    u_bounds = check.open_bounds("u_bounds", check.bounds("u_bounds", u_bounds))
    x_bounds = check.open_bounds("x_bounds", check.bounds("x_bounds", x_bounds))
    if constraint_point is not None and model.pde.domain is not None:
        constraint_point = _check_point(model, constraint_point)
    elif constraint_point is not None:
        constraint_point = check.real_number("constraint_point", constraint_point)
        constraint_point = float(model.pde.check_position("constraint_point", constraint_point))
    if x_bounds is not None and constraint_point is None:
        raise ValueError("constraint_point must be given with x_bounds, got None")
    if x_bounds is not None and not any(math.isfinite(v) for v in x_bounds):
        x_bounds = None
    slack_weight = check.real_number("slack_weight", slack_weight)
    if slack_weight != math.inf:
        slack_weight = check.positive("slack_weight", slack_weight)
    sigma = check.real_number("slack_quadratic_weight", slack_quadratic_weight)
    sigma = check.nonnegative("slack_quadratic_weight", sigma)
    du_weight = check.nonnegative("du_weight", check.real_number("du_weight", du_weight))
    if du_max is not None:
        du_max = check.positive("du_max", check.real_number("du_max", du_max))
    if cost_modes not in COST_MODES:
        raise ValueError(f"cost_modes must be one of {COST_MODES}, got {cost_modes!r}")
    if formulation not in FORMULATIONS:
        raise ValueError(f"formulation must be one of {FORMULATIONS}, got {formulation!r}")
    solver = _check_solver(solver)
    if solver_opts is not None and not isinstance(solver_opts, dict):
        raise ValueError(f"solver_opts must be a dict or None, got {type(solver_opts).__name__}")
    if formulation == "condensed":
        need = condensed_bytes(horizon, model.n_modes)
        if need > MEMORY_BUDGET_BYTES:
            raise ValueError(
                f"horizon = {horizon}: the condensed formulation needs about "
                f"{need / 2**30:.1f} GiB of dense data per actuator path ({model.n_modes} "
                f"modes), above its memory budget of {MEMORY_BUDGET_BYTES / 2**30:g} GiB "
                "(workbench.mpc.condensing.MEMORY_BUDGET_BYTES); use formulation='sparse' or a "
                "shorter horizon"
            )
    settings = MMPCSettings(
        Q=Q, R=R, u_bounds=u_bounds, x_bounds=x_bounds,
        constraint_point=constraint_point, slack_weight=slack_weight,
        slack_quadratic_weight=sigma, du_weight=du_weight, du_max=du_max,
        cost_modes=cost_modes,
    )  # fmt: skip
    return MMPCProblem(model, horizon, settings, formulation, solver, solver_opts)


def _scalar_settings(*args) -> MMPCSettings:
    """The checked settings of one actuator (for :func:`_build_inputs`)."""
    return build_mmpc(*args).settings


def _build_inputs(
    model, horizon, Q, R, u_bounds, x_bounds, constraint_point, slack_weight,
    slack_quadratic_weight, du_weight, du_max, cost_modes, formulation, solver,
    solver_opts, n_inputs,
) -> MMPCProblem:  # fmt: skip
    """:func:`build_mmpc` with ``n_inputs=m``: check the per-input arguments, then build
    with the scalar checks of the rest (one representative input)."""
    if isinstance(n_inputs, bool) or not isinstance(n_inputs, int | np.integer):
        raise TypeError(f"n_inputs must be an int >= 1 or None, got {n_inputs!r}")
    m = check.integer_at_least("n_inputs", int(n_inputs), 1)
    R = _weight_matrix("R", R, m, allow_zero=False)
    P = _weight_matrix("du_weight", du_weight, m, allow_zero=True)
    pairs = None
    if u_bounds is not None:
        arr = np.asarray(u_bounds, dtype=object)
        if arr.ndim == 1 and arr.shape == (2,) and not isinstance(u_bounds[0], tuple | list):
            u_bounds = [u_bounds] * m
        if len(u_bounds) != m:
            raise ValueError(
                f"u_bounds must be one pair (low, high) or n_inputs = {m} pairs, got "
                f"{len(u_bounds)} pairs"
            )
        pairs = [check.open_bounds("u_bounds", check.bounds("u_bounds", b)) for b in u_bounds]
        pairs = (tuple(b[0] for b in pairs), tuple(b[1] for b in pairs))
    rates = None
    if du_max is not None:
        values = np.atleast_1d(np.asarray(du_max, dtype=float))
        if values.size == 1:
            values = np.full(m, float(values[0]))
        if values.shape != (m,):
            raise ValueError(
                f"du_max must be a number or n_inputs = {m} numbers, got shape {values.shape}"
            )
        rates = tuple(
            check.positive("du_max", check.real_number("du_max", float(v))) for v in values
        )
    # the scalar checks of everything else (the first input stands for the others)
    one = _scalar_settings(
        model, horizon, Q, 1.0, None, x_bounds, constraint_point, slack_weight,
        slack_quadratic_weight, 0.0, None, cost_modes, formulation, solver, solver_opts,
    )  # fmt: skip
    if formulation == "condensed":
        need = condensed_bytes(horizon * m, model.n_modes)
        if need > MEMORY_BUDGET_BYTES:
            raise ValueError(
                f"horizon = {horizon}, n_inputs = {m}: the condensed formulation needs about "
                f"{need / 2**30:.1f} GiB, above its memory budget; use formulation='sparse'"
            )
    settings = dataclasses.replace(one, R=R, u_bounds=pairs, du_weight=P, du_max=rates, n_inputs=m)
    return MMPCProblem(model, horizon, settings, formulation, solver, solver_opts)


def _weight_matrix(name: str, value, m: int, allow_zero: bool) -> np.ndarray:
    """A number r (for r I) or an (m, m) symmetric positive definite matrix, as an array
    (with ``allow_zero``, 0 too: no such term)."""
    try:
        W = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(
            f"{name} must be a number or an ({m}, {m}) matrix, got {value!r}"
        ) from None
    if W.ndim == 0:
        W = float(W) * np.eye(m)
    if W.shape != (m, m):
        raise ValueError(f"{name} must be a number or an ({m}, {m}) matrix, got shape {W.shape}")
    if not np.isfinite(W).all() or not np.array_equal(W, W.T):
        raise ValueError(f"{name} must be finite and symmetric")
    if allow_zero and not W.any():
        return W
    if np.linalg.eigvalsh(W).min() <= 0:
        raise ValueError(
            f"{name} must be positive definite, got eigenvalues {np.linalg.eigvalsh(W)}"
        )
    return W


def _check_model(model) -> ModalModel:
    if not isinstance(model, ModalModel):
        raise ValueError(f"model must be a ModalModel, got {type(model).__name__}")
    return model


def _check_point(model: ModalModel, point) -> tuple[float, ...]:
    """A constraint point of the model's domain, as a tuple of floats."""
    p = model.pde.check_position("constraint_point", point)
    d = model.pde.dimension
    if p.shape != (d,):
        raise ValueError(
            f"constraint_point must be one point of shape ({d},), got shape {p.shape}"
        )
    return tuple(float(v) for v in p)


def _check_solver(solver) -> str:
    """Return the solver name in upper case if CVXPY has it installed and it takes QPs."""
    name = solver.upper() if isinstance(solver, str) else solver
    available = set(cp.installed_solvers())  # once: each call tries every solver's import
    installed = [s for s in QP_SOLVERS if s in available]
    if name not in installed:
        raise ValueError(
            f"solver must be one of the installed QP solvers {installed}, got {solver!r}"
        )
    return name
