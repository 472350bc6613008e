r"""The fast path of the condensed MMPC: DAQP hot-started, and its answer certified.

``solve(..., fast=True)`` hands the dense QP of :class:`~workbench.mpc.condensed.CondensedData`
to DAQP's own model object (:class:`daqp.Model`), one per actuator path. The Hessian and
the constraint rows depend only on the path, so the model is set up once per path and
each re-solve only updates the linear term and the bounds; DAQP then starts from the
active set of the previous solve of that path (a hot start).

No answer is taken on trust. A point :math:`z` with multipliers :math:`\lambda` (DAQP's
convention: :math:`\lambda_i > 0` on an active upper bound, :math:`< 0` on a lower one)
is accepted only if it satisfies the KKT conditions of

.. math::

    \min_z \tfrac12 z^T H z + f^T z \quad\text{s.t.}\quad
    l \le \begin{bmatrix} I \\ A \end{bmatrix} z \le u

to the tolerances of :data:`KKT_TOLERANCES`, each relative to the problem's own scale
and with no absolute floor (a floor such as :math:`1 + |J|` makes a check vacuous for a
small state: at :math:`|x_0| = 10^{-8}` every residual is below it):

* stationarity
  :math:`\|H z + f + [I; A]^T \lambda\|_\infty \le \tau_s \max(\|Hz\|_\infty,
  \|f\|_\infty, \|[I;A]^T\lambda\|_\infty)`, relative to the terms it sums;
* primal feasibility: every row within :math:`\tau_p (s + |\text{bound}|)` of its
  bounds, with :math:`s` the scale of the state (``scale``);
* dual feasibility and complementarity together, as the duality gap
  :math:`\sum_i \lambda_i^+ (u_i - a_i^T z) + \lambda_i^- (a_i^T z - l_i) \le
  \tau_c |J(z)|` (a multiplier on an infinite bound makes it infinite). For a
  primal-feasible point with exact stationarity this sum is the gap between the primal
  and the dual objective, so it bounds :math:`J(z) - J^\star` relative to the cost.

The fast path hands DAQP the QP in units of the state's scale, a power of two :math:`s`
(:func:`workbench.mpc.problem.problem_scale`: :math:`z = s\hat z`, :math:`f/s`, bounds
:math:`/s`, cost :math:`/s^2`), so that DAQP's own absolute tolerances are relative to
the state too, and certifies that QP with ``scale = 1``.

Otherwise (and whenever DAQP reports anything but optimal or infeasible) the caller falls
back to a certified solve; see :meth:`workbench.mpc.MMPCProblem.solve`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: Relative tolerances of the KKT check (see the module docstring): stationarity, primal
#: feasibility relative to the scale of the state and the bounds, and the duality gap
#: relative to :math:`|J|`. DAQP meets every row it can move to ``primal_tol`` (1e-10 of
#: the scale); the primal tolerance is the plan tolerance of the CVXPY paths, 1e-6, for
#: the rows it cannot move: (29f) of a mode whose input vector is 0 (the actuator fixed
#: on its node, as in the paper's study at 0.5, where that mode keeps a value of
#: about 3e-7 of the state near the end of the loop, that no input can change).
KKT_TOLERANCES = {"stationarity": 1e-9, "primal": 1e-6, "gap": 1e-9}
#: DAQP settings of the fast path: a primal tolerance well below the check's.
DAQP_SETTINGS = {"primal_tol": 1e-10}
#: DAQP exit flags (DAQP's ``DAQP_EXIT_*``) and what the fast path does with them.
DAQP_OPTIMAL = (1, 2, 4)  # optimal, soft optimal, optimal inexact: certify
DAQP_INFEASIBLE = -1  # DAQP proved the feasible set empty
#: Largest bound, in units of the state's scale, that DAQP is given (see DaqpPath.solve).
BOUND_CAP = 1e6
#: Largest linear slack weight ρ/s, in units of the state's scale, that DAQP is given
#: (see MMPCProblem._fast_plan).
WEIGHT_CAP = 1e8
#: A slack DAQP returns at or below this fraction of the plan's size (at least 1), with
#: the weight capped, is round-off on its bound 0 and is set to 0 before the check.
SLACK_ROUNDOFF = 1e-12
#: Smallest state scale the fast path solves at: below 2^-500 (3e-151) the cost, quadratic
#: in the state, has no normal double left, so the certified solver answers.
MIN_SCALE = 2.0**-500
DAQP_FLAGS = {
    1: "optimal",
    2: "soft optimal",
    4: "optimal (inexact)",
    -1: "infeasible",
    -2: "cycling",
    -3: "unbounded",
    -4: "iteration limit",
    -5: "nonconvex",
    -6: "overdetermined initial active set",
    -7: "time limit",
}


@dataclass(frozen=True)
class Certificate:
    """The scaled KKT residuals of one answer, and whether all meet their tolerance."""

    stationarity: float
    primal: float
    gap: float

    @property
    def ok(self) -> bool:
        t = KKT_TOLERANCES
        return bool(
            self.stationarity <= t["stationarity"] and self.primal <= t["primal"]
            and self.gap <= t["gap"]
        )  # fmt: skip


def certify(
    H, f, A, lo, hi, z, lam, cost, Hz=None, rows=None, ATlam=None, scale: float = 1.0
) -> Certificate:
    r"""KKT residuals of ``z``, ``lam`` for the QP with simple bounds on every variable.

    ``lo``, ``hi`` hold the variable bounds first, then the bounds of the rows of ``A``;
    ``lam`` the multipliers in the same order. ``Hz`` (:math:`Hz`), ``rows``
    (:math:`[z;\ Az]`) and ``ATlam`` (:math:`A^T \lambda_A`) may be passed if already
    computed (the fast path gets them from the structured products of
    :class:`~workbench.mpc.condensed.CondensedData`); ``H`` and ``A`` are then not
    used. ``scale`` is the scale :math:`s > 0` of the state in the units of ``z``.
    Every residual is one vector operation: no loop over rows.
    """
    nz = z.size
    if not math.isfinite(cost):
        return Certificate(np.inf, np.inf, np.inf)
    Hz = H @ z if Hz is None else Hz
    rows = np.concatenate([z, A @ z]) if rows is None else rows
    terms = np.empty((3, nz))  # the three terms of the gradient of the Lagrangian
    terms[0], terms[1] = Hz, f
    if ATlam is None:
        np.matmul(lam[nz:], A, out=terms[2])  # A^T λ_A
    else:
        terms[2] = ATlam
    terms[2] += lam[:nz]  # [I; A]^T λ
    size = float(np.abs(terms).max())  # NaN unless z, λ finite
    residual = float(np.abs(terms.sum(axis=0)).max())
    stationarity = _ratio(residual, size)
    # Both sides at once: row 0 of `bound` holds the lower bounds, row 1 the upper ones.
    # An infinite bound becomes _BIG: never violated, and a multiplier on it makes the gap
    # astronomically large (dual infeasible) instead of NaN.
    bound = np.array([lo, hi])
    np.maximum(bound, -_BIG, out=bound)
    np.minimum(bound, _BIG, out=bound)
    margin = _SIDES * (rows - bound)  # (a^T z - l, u - a^T z), both >= 0 when feasible
    primal = max(0.0, -float((margin / (scale + np.abs(bound))).min()))
    # λ⁻ = max(-λ, 0) pairs with the lower bound, λ⁺ = max(λ, 0) with the upper one
    multiplier = np.maximum(-_SIDES * lam, 0.0)
    gap = _ratio(float(np.vdot(multiplier, np.abs(margin))), abs(cost))
    return Certificate(*(r if math.isfinite(r) else np.inf for r in (stationarity, primal, gap)))


def _ratio(residual: float, size: float) -> float:
    """``residual / size``, 0 for an exact zero residual (also at ``size = 0``)."""
    if residual == 0.0:
        return 0.0
    return residual / size if size > 0.0 else math.inf


#: The signs of the two sides of a row: +1 for the lower bound, -1 for the upper one.
_SIDES = np.array([[1.0], [-1.0]])
_BIG = 1e300


class DaqpPath:
    """One :class:`daqp.Model` for one actuator path, hot-started across re-solves."""

    def __init__(self, data, solver_opts: dict | None = None) -> None:
        self.data = data
        self.settings = {**DAQP_SETTINGS, **(solver_opts or {})}
        self.model = None
        nz, m = data.nz, len(data.A)
        self.sense = np.zeros(nz + m, dtype=np.int32)
        self.sense[nz:][data.equality] = 5  # DAQP's equality constraint
        self.lo = np.concatenate([data.lb, np.zeros(m)])  # bounds, variables first
        self.hi = np.concatenate([data.ub, np.zeros(m)])
        # A row that is exactly zero (e.g. (29f) of a mode whose input vector is 0 at every
        # step: the actuator on its node) cannot be changed by the plan. DAQP gets it as a
        # free row, and the KKT check measures its violation like any other row's.
        zero = np.concatenate([np.zeros(nz, dtype=bool), ~data.A.any(axis=1)])
        self.zero_rows = np.flatnonzero(zero)
        self.capped = False  # whether the last solve capped a bound (see solve)
        self.sense[self.zero_rows] = 0

    def solve(self, f, bl, bu):
        """Solve with the linear term ``f`` and row bounds ``bl``, ``bu``.

        Returns ``(z, lam, exitflag, solver_time, lo, hi)`` with ``lo``, ``hi`` the bounds
        of every constraint in DAQP's order (variables first): this path's buffers, valid
        until its next solve.
        """
        import daqp

        d = self.data
        lo, hi = self.lo, self.hi
        lo[d.nz :], hi[d.nz :] = bl, bu
        if self.zero_rows.size:  # DAQP gets them free; the check gets the true bounds
            lo, hi = lo.copy(), hi.copy()
            lo[self.zero_rows], hi[self.zero_rows] = -np.inf, np.inf
        # A bound far beyond the state's reach (the input bound 9 in units of a state of
        # 1e-11) is given to DAQP capped at ±BOUND_CAP, where its arithmetic stays
        # accurate; the check gets the true bounds, so a plan that leans on a capped
        # bound fails its complementarity and the certified solve decides. An
        # "infeasible" of a capped problem proves nothing (see `capped`).
        far = (np.abs(lo) > BOUND_CAP) & np.isfinite(lo) | (np.abs(hi) > BOUND_CAP) & np.isfinite(
            hi
        )
        far &= lo != hi
        self.capped = bool(far.any())
        if self.capped:
            lo, hi = lo.copy(), hi.copy()
            lo[far] = np.clip(lo[far], -BOUND_CAP, BOUND_CAP)
            hi[far] = np.clip(hi[far], -BOUND_CAP, BOUND_CAP)
        if self.model is None:
            self.model = daqp.Model()
            self.model.settings = self.settings
            flag, _ = self.model.setup(d.H, f, d.A, hi, lo, self.sense)
            if flag < 0:  # DAQP refused the data (e.g. an empty or dependent equality row)
                self.model = None
                nan = np.full(d.nz, np.nan)
                return nan, np.full(lo.size, np.nan), int(flag), np.nan, lo, hi
        else:  # same H and A: only f and the bounds change; the active set is kept
            self.model.update(f=f, bupper=hi, blower=lo)
        z, _, flag, info = self.model.solve()
        if flag < 0:
            self.model = None  # the working set is not reliable: set up afresh next time
        lo, hi = self.lo, self.hi
        return (
            np.array(z, dtype=float),
            np.array(info["lam"], dtype=float),
            int(flag),
            float(info.get("solve_time", np.nan)),
            lo,
            hi,
        )
