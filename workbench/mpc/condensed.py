r"""The condensed MMPC: states eliminated along pre-stabilized predictions.

With the Riccati feedback of :mod:`workbench.mpc.condensing` the plan is
:math:`u_i = K_i x_i + c_i` and, in the unknowns :math:`z = (c, \epsilon)`, the problem
(26), (28), (29a)–(29f) reads

.. math::

    \begin{aligned}
    \min_{c,\,\epsilon}\quad
      & x_0^T P_0 x_0 + \sum_{i=0}^{N-1} r_i c_i^2
        + R_0 \|u\|^2 + P \|D u - d\|^2
        + \sum_{i=1}^{N} \big(\rho\,\epsilon_i + \sigma\epsilon_i^2\big)
        && \text{(25), (26), (28)} \\
    \text{s.t.}\quad
      & u = U_x x_0 + T c && \\
      & u_{min} \le u_i \le u_{max} && \text{(29c)} \\
      & |(D u - d)_i| \le \Delta u_{max} && \text{(26)} \\
      & F_x x_0 + H c \le x^{max} + \epsilon, \quad
        -(F_x x_0 + H c) \le -x^{min} + \epsilon, \quad \epsilon \ge 0
        && \text{(29d)–(29e)} \\
      & E_x x_0 + E c = 0 && \text{(29f)}
    \end{aligned}

with :math:`d = (u_{prev}, 0, \dots, 0)` and :math:`R_0 = R` only when ``Q = 0`` (else
the input weight is inside :math:`r_i`). The dynamics (29a)–(29b) are satisfied by
construction. :class:`CondensedData` holds the matrices of one actuator path (they do not
depend on :math:`x_0`); :meth:`CondensedData.vectors` the right-hand sides of one solve.
:func:`condensed_problem` writes the same problem in CVXPY.
"""

from __future__ import annotations

import math
from functools import cached_property

import cvxpy as cp
import numpy as np

from workbench.mpc.condensing import CondensedQP, Prediction, difference_matrix, prediction
from workbench.mpc.sparse import input_constraints, point_constraints


class CondensedData:
    r"""The dense QP of one actuator path in DAQP's two-sided form.

    .. math::

        \min_z \tfrac12 z^T H z + f^T z + \text{const} \quad\text{s.t.}\quad
        l_b \le z \le u_b, \quad b_l \le A z \le b_u,

    with the rows of ``A`` in the order: input bounds (29c), point rows (29d)–(29e) (two
    one-sided rows per step when soft, one two-sided row when hard), Δu rows (26), and
    the terminal equalities (29f) (``equality`` marks them).
    """

    def __init__(self, pred: Prediction, weights: dict, structure: dict) -> None:
        self.pred = pred
        N = pred.T.shape[0]
        self.N = N
        self.weights = dict(weights)
        self.structure = dict(structure)
        self.soft = structure["soft"]
        nz = 2 * N if self.soft else N
        self.nz = nz
        R0 = weights["R"] if weights["Q"] == 0 else 0.0
        P_du = weights["du_weight"]
        self.R0, self.P_du = R0, P_du
        self.D = difference_matrix(N)
        self.DT = self.D @ pred.T
        Hc = np.diag(pred.r)
        if R0 > 0:
            Hc = Hc + R0 * pred.T.T @ pred.T
        if P_du > 0:
            Hc = Hc + P_du * self.DT.T @ self.DT
        H = np.zeros((nz, nz))
        H[:N, :N] = 2.0 * Hc
        if self.soft:
            H[N:, N:] = 2.0 * weights["slack_quadratic_weight"] * np.eye(N)
        self.H = H
        self.lb = np.full(nz, -np.inf)
        self.ub = np.full(nz, np.inf)
        self.lb[N:] = 0.0  # ε >= 0
        zeros = np.zeros((N, nz - N))
        rows = []
        self.slack_blocks: list[tuple[int, float]] = []  # (first row, sign of its ε block)
        if structure["u_bounds"]:
            rows.append(np.hstack([pred.T, zeros]))  # (29c) on u = U_x x0 + T c
        if structure["x_max"] or structure["x_min"]:
            if self.soft:
                if structure["x_max"]:
                    self.slack_blocks.append((sum(map(len, rows)), -1.0))
                    rows.append(np.hstack([pred.H, -np.eye(N)]))  # (29d): H c - ε <= ..
                if structure["x_min"]:
                    self.slack_blocks.append((sum(map(len, rows)), 1.0))
                    rows.append(np.hstack([pred.H, np.eye(N)]))  # (29e): H c + ε >= ..
            else:
                rows.append(pred.H)  # (29d)-(29e), one two-sided row per step
        if structure["du_max"]:
            rows.append(np.hstack([self.DT, np.zeros((N + 1, nz - N))]))  # (26)
        n_general = sum(len(r) for r in rows)
        n_s = pred.E.shape[0]
        if n_s:
            rows.append(np.hstack([pred.E, np.zeros((n_s, nz - N))]))  # (29f)
        self.A = np.vstack(rows) if rows else np.zeros((0, nz))
        self.equality = np.zeros(len(self.A), dtype=bool)
        self.equality[n_general:] = True

    def vectors(self, x0: np.ndarray, u_prev: float, bounds: dict):
        r"""``(f, b_l, b_u, const)`` of the solve from ``x0`` with previous input ``u_prev``.

        ``bounds`` holds the current ``u_bounds``, ``x_bounds`` and ``du_max``.
        """
        pred, N, nz = self.pred, self.N, self.nz
        t = pred.Ux @ x0  # free response of the inputs
        f = np.zeros(nz)
        const = float(x0 @ pred.P0 @ x0)
        if self.soft:
            f[N:] = self.weights["slack_weight"]
        if self.R0 > 0:
            f[:N] += 2.0 * self.R0 * (pred.T.T @ t)
            const += self.R0 * float(t @ t)
        d = np.zeros(N + 1)
        d[0] = u_prev
        Dt_d = self.D @ t - d  # Δu of the free response
        if self.P_du > 0:
            f[:N] += 2.0 * self.P_du * (self.DT.T @ Dt_d)
            const += self.P_du * float(Dt_d @ Dt_d)
        lo, hi = [], []
        s = self.structure
        if s["u_bounds"]:
            u_min, u_max = bounds["u_bounds"]
            lo.append(u_min - t)
            hi.append(u_max - t)
        if s["x_max"] or s["x_min"]:
            h = pred.Fx @ x0
            x_min, x_max = bounds["x_bounds"]
            inf = np.full(N, np.inf)
            if self.soft:
                if s["x_max"]:
                    lo.append(-inf)
                    hi.append(x_max - h)
                if s["x_min"]:
                    lo.append(x_min - h)
                    hi.append(inf)
            else:
                lo.append(x_min - h)
                hi.append(x_max - h)
        if s["du_max"]:
            du_max = bounds["du_max"]
            lo.append(-du_max - Dt_d)
            hi.append(du_max - Dt_d)
        if pred.E.shape[0]:
            e = -(pred.Ex @ x0)
            lo.append(e)
            hi.append(e)
        bl = np.concatenate(lo) if lo else np.zeros(0)
        bu = np.concatenate(hi) if hi else np.zeros(0)
        return f, bl, bu, const

    def affine_vectors(self, x0: np.ndarray, u_prev: float, bounds: dict, scale: float = 1.0):
        r""":meth:`vectors` through their affine maps in :math:`y = (x_0, u_{prev})`, in
        units of ``scale`` :math:`s`: the vectors of the QP in :math:`\hat z = z / s`,
        ``f / s``, ``b_l / s``, ``b_u / s`` and ``const / s**2`` (the QP's objective over
        :math:`s^2`; exact when :math:`s` is a power of two).

        ``f``, ``b_l`` and ``b_u`` are affine in :math:`y` and ``const`` is a quadratic
        form :math:`y^T C y`, so the maps are taken once per path and bounds (from
        :meth:`vectors` at :math:`y = 0` and the unit vectors) and a re-solve costs one
        matrix-vector product; the fast path uses this.

        Returns ``(f, b_l, b_u, const, finite)``: the vectors are views of one buffer,
        valid until the next call; ``finite`` is False when the data overflowed (the
        part that depends on :math:`y`, or ``const``, is not finite; the infinite
        entries of ``b_l``, ``b_u`` are the absent sides of one-sided rows).
        """
        key = (bounds["u_bounds"], bounds["x_bounds"], bounds["du_max"])
        maps = self.__dict__.get("_affine")
        if maps is None or maps[0] != key:
            maps = self.__dict__["_affine"] = (key, *self._affine_maps(bounds))
        _, base, J, C, (nz, m), y, v = maps
        n = y.size - 1
        inverse = 1.0 / scale
        np.multiply(x0, inverse, out=y[:n])
        y[n] = u_prev * inverse
        np.matmul(J, y, out=v)
        const = float(y @ C @ y)
        finite = bool(np.isfinite(v).all()) and math.isfinite(const)
        v += base if scale == 1.0 else base * inverse
        return v[:nz], v[nz : nz + m], v[nz + m :], const, finite

    def _affine_maps(self, bounds: dict):
        n = self.pred.Ux.shape[1]
        f0, bl0, bu0, _ = self.vectors(np.zeros(n), 0.0, bounds)
        base = np.concatenate([f0, bl0, bu0])
        columns = []
        for j in range(n + 1):
            y = np.zeros(n + 1)
            y[j] = 1.0
            f, bl, bu, _ = self.vectors(y[:n], y[n], bounds)
            with np.errstate(invalid="ignore"):
                columns.append(np.concatenate([f, bl, bu]) - base)
        J = np.where(np.isfinite(base)[:, None], np.column_stack(columns), 0.0)
        # const = x0^T P0 x0 + R_0 |U_x x0|^2 + P |D U_x x0 - u_prev e_0|^2 = y^T C y
        M = [np.hstack([np.zeros((0, n)), np.zeros((0, 1))])]
        if self.R0 > 0:
            M.append(np.sqrt(self.R0) * np.hstack([self.pred.Ux, np.zeros((self.N, 1))]))
        if self.P_du > 0:
            e0 = np.zeros((self.N + 1, 1))
            e0[0] = -1.0
            M.append(np.sqrt(self.P_du) * np.hstack([self.D @ self.pred.Ux, e0]))
        M = np.vstack(M)
        C = M.T @ M
        C[:n, :n] += self.pred.P0
        y, v = np.zeros(n + 1), np.zeros(base.size)  # the buffers of affine_vectors
        return base, J, C, (self.nz, bl0.size), y, v

    def plan_cost(self, x0: np.ndarray, c: np.ndarray, slack, u: np.ndarray, u_prev: float):
        r"""The cost (26) of the plan :math:`u = U_x x_0 + T c` with slacks ``slack``,
        recomputed from the plan as a sum of nonnegative terms (no cancellation):

        .. math::

            x_0^T P_0 x_0 + \sum_i r_i c_i^2 + R_0 \|u\|^2 + P \|D u - d\|^2
            + \sum_i \big(\rho\,\epsilon_i + \sigma \epsilon_i^2\big).
        """
        w = self.weights
        cost = float(x0 @ self.pred.P0 @ x0) + float(self.pred.r @ (c * c))
        if self.R0 > 0:
            cost += self.R0 * float(u @ u)
        if self.P_du > 0:
            du = np.diff(u, prepend=u_prev, append=0.0)
            cost += self.P_du * float(du @ du)
        if self.soft:
            cost += w["slack_weight"] * float(slack.sum())
            cost += w["slack_quadratic_weight"] * float(slack @ slack)
        return cost

    def qp(self, x0: np.ndarray, u_prev: float, bounds: dict) -> CondensedQP:
        """The same QP in ``qpsolvers`` form (one-sided rows ``G z <= h``, ``A z = b``)."""
        f, bl, bu, const = self.vectors(x0, u_prev, bounds)
        A, eq = self.A, self.equality
        G_rows, h_rows = [], []
        upper, lower = ~eq & np.isfinite(bu), ~eq & np.isfinite(bl)
        if upper.any():
            G_rows.append(A[upper])
            h_rows.append(bu[upper])
        if lower.any():
            G_rows.append(-A[lower])
            h_rows.append(-bl[lower])
        return CondensedQP(
            P=self.H,
            q=f,
            G=np.vstack(G_rows) if G_rows else None,
            h=np.concatenate(h_rows) if h_rows else None,
            A=A[eq] if eq.any() else None,
            b=bu[eq] if eq.any() else None,
            lb=self.lb.copy(),
            ub=self.ub.copy(),
            constant=const,
            T=self.pred.T,
            t=self.pred.Ux @ x0,
        )

    @cached_property
    def _c_columns(self) -> np.ndarray:
        r"""The blocks of :math:`H`, :math:`A` and :math:`T` that multiply :math:`c`,
        stacked: :math:`[H_{cc};\ A_c;\ T]`."""
        N = self.N
        return np.vstack([self.H[:N, :N], self.A[:, :N], self.pred.T])

    def products(self, z: np.ndarray):
        r""":math:`(Hz,\ Az,\ Tc)` of :math:`z = (c, \epsilon)`, for the fast path's KKT check.

        Only :math:`c` meets a dense block: the slack's part of :math:`H` is
        :math:`2\sigma I` and its columns of :math:`A` are the :math:`\mp I` blocks of
        (29d)–(29e). So one product with :meth:`_c_columns` and a few additions give all
        three, with a quarter of the dense product's arithmetic and memory.
        """
        N = self.N
        out = self._c_columns @ z[:N]
        Az, Tc = out[N:-N], out[-N:]
        if not self.soft:
            return out[:N], Az, Tc
        eps = z[N:]
        Hz = np.concatenate([out[:N], 2.0 * self.weights["slack_quadratic_weight"] * eps])
        for first, sign in self.slack_blocks:
            Az[first : first + N] += sign * eps
        return Hz, Az, Tc

    def transposed_product(self, lam_rows: np.ndarray) -> np.ndarray:
        r""":math:`A^T \lambda` for multipliers ``lam_rows`` of the rows of :math:`A`, with
        the slack's columns from their :math:`\mp I` blocks (as in :meth:`products`)."""
        N = self.N
        out = np.zeros(self.nz)
        np.matmul(lam_rows, self._c_columns[N:-N], out=out[:N])
        for first, sign in self.slack_blocks:
            out[N:] += sign * lam_rows[first : first + N]
        return out

    @cached_property
    def least_squares(self):
        r"""QR factors of the dense part :math:`R_0\|u\|^2 + P\|Du - d\|^2` of the cost.

        :math:`M = [\sqrt{R_0}\,T;\ \sqrt{P}\,DT] = Q_M R_M`, or None when both are 0.
        """
        parts = []
        if self.R0 > 0:
            parts.append(math.sqrt(self.R0) * self.pred.T)
        if self.P_du > 0:
            parts.append(math.sqrt(self.P_du) * self.DT)
        if not parts:
            return None
        Qm, Rm = np.linalg.qr(np.vstack(parts), mode="reduced")
        return Qm, Rm

    def cvxpy_values(self, x0: np.ndarray, u_prev: float) -> dict[str, np.ndarray]:
        r"""Values of the parameters of :func:`condensed_problem` for this solve.

        The dense cost part becomes :math:`\|G c + g\|^2` with :math:`G = [R_M; 0]` and
        :math:`g = [Q_M^T m;\ \sqrt{x_0^T P_0 x_0 + \|m - Q_M Q_M^T m\|^2}]`, exact,
        constant included.
        """
        pred, N = self.pred, self.N
        t = pred.Ux @ x0
        const = float(x0 @ pred.P0 @ x0)
        G = np.zeros((N + 1, N))
        g = np.zeros(N + 1)
        ls = self.least_squares
        if ls is not None:
            Qm, Rm = ls
            parts = []
            if self.R0 > 0:
                parts.append(math.sqrt(self.R0) * t)
            if self.P_du > 0:
                d = np.zeros(N + 1)
                d[0] = u_prev
                parts.append(math.sqrt(self.P_du) * (self.D @ t - d))
            m = np.concatenate(parts)
            g[:N] = Qm.T @ m
            const += float(np.sum((m - Qm @ g[:N]) ** 2))
            G[:N] = Rm
        g[N] = math.sqrt(max(const, 0.0))
        values = {"r_sqrt": np.sqrt(pred.r), "G": G, "g": g, "T": pred.T, "t": t}
        if pred.H is not None:
            values["H"], values["h"] = pred.H, pred.Fx @ x0
        if pred.E.shape[0]:
            values["E"], values["e"] = pred.E, pred.Ex @ x0
        return values


def condensed_problem(mpc) -> cp.Problem:
    r"""The problem of the module docstring as a DPP CVXPY problem for ``mpc``.

    Its parameters (``r_sqrt``, ``G``, ``g``, ``T``, ``t``, ``H``, ``h``, ``E``, ``e``)
    are computed in numpy by :meth:`CondensedData.cvxpy_values`; Q, R and the Δu weight
    are folded into them (DPP forbids a parameter times :math:`\|G c + g\|^2`).
    """
    model, N, p = mpc.model, mpc.horizon, mpc.parameters
    c = cp.Variable(N, name="c")  # c_i = u_i - K_i x_i, the pre-stabilized unknowns
    mpc.variables = {"c": c}
    p["r_sqrt"] = cp.Parameter(N, nonneg=True, name="r_sqrt", value=np.ones(N))
    p["G"] = cp.Parameter((N + 1, N), name="G", value=np.zeros((N + 1, N)))
    p["g"] = cp.Parameter(N + 1, name="g", value=np.zeros(N + 1))
    p["T"] = cp.Parameter((N, N), name="T", value=np.eye(N))
    p["t"] = cp.Parameter(N, name="t", value=np.zeros(N))
    u = p["T"] @ c + p["t"]  # u = U_x x0 + T c
    du = cp.hstack([u, 0.0]) - cp.hstack([p["u_prev"], u])  # Δu = D u - d

    # (25), (26), (28): x0^T P0 x0 + Σ r_i c_i² + R_0‖u‖² + P‖Δu‖², the last two and the
    # constant in ‖G c + g‖²; the slack penalty is added with (29d)-(29e) below
    objective = cp.sum_squares(cp.multiply(p["r_sqrt"], c)) + cp.sum_squares(p["G"] @ c + p["g"])
    # (29c) and (26) on u and Δu
    constraints = input_constraints(p, u, du)
    # (29d)-(29e) on the point values S x_k = F_x x0 + H c, k = 1..N
    if mpc.x_bounds is not None:
        p["H"] = cp.Parameter((N, N), name="H", value=np.zeros((N, N)))
        p["h"] = cp.Parameter(N, name="h", value=np.zeros(N))
        point = point_constraints(p, N, p["H"] @ c + p["h"])
        constraints += point.rows
        objective = objective + point.penalty
        mpc.point_constraints = point.rows
        if point.epsilon is not None:
            mpc.variables["epsilon"] = point.epsilon
    # (29f): x_us(N) = E_x x0 + E c = 0
    if model.n_unstable:
        n_s = model.n_unstable
        p["E"] = cp.Parameter((n_s, N), name="E", value=np.zeros((n_s, N)))
        p["e"] = cp.Parameter(n_s, name="e", value=np.zeros(n_s))
        constraints += [p["E"] @ c + p["e"] == 0]
    return cp.Problem(cp.Minimize(objective), constraints)


def path_data(mpc, q: np.ndarray) -> CondensedData:
    """The :class:`CondensedData` of the actuator path ``q`` for the current weights of
    the :class:`~workbench.mpc.problem.MMPCProblem` ``mpc``."""
    model = mpc.model
    weights = np.zeros(model.n_modes)
    weights[mpc.cost_rows] = 1.0
    S = mpc._S if mpc.x_bounds is not None else None
    pred = prediction(
        model.A, model.B(q), model.n_unstable, mpc.Q, mpc.R, weights, mpc.terminal, S
    )
    structure = {
        "soft": mpc.soft and mpc.x_bounds is not None,
        "u_bounds": mpc.u_bounds is not None,
        "x_max": "x_max" in mpc.parameters,
        "x_min": "x_min" in mpc.parameters,
        "du_max": mpc.du_max is not None,
    }
    names = ("Q", "R", "du_weight", "slack_weight", "slack_quadratic_weight")
    return CondensedData(pred, {k: getattr(mpc, k) for k in names}, structure)
