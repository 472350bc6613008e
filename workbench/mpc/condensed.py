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
        m = self.m = pred.m
        self.multi = pred.Bd.ndim == 3
        Nc = pred.T.shape[0]  # the unknowns c: N m
        N = Nc // m
        self.N, self.Nc = N, Nc
        self.weights = dict(weights)
        self.structure = dict(structure)
        self.soft = structure["soft"]
        nz = Nc + N if self.soft else Nc
        self.nz = nz
        if not self.multi:
            R0 = weights["R"] if weights["Q"] == 0 else 0.0
            P_du = weights["du_weight"]
            self.D = difference_matrix(N)
        else:  # m × m weights; R0 = 0 and P_du = 0 stand for absent terms, as for m = 1
            R = np.asarray(weights["R"], dtype=float)
            Pm = np.asarray(weights["du_weight"], dtype=float)
            R0 = R if weights["Q"] == 0 else 0.0
            P_du = Pm if Pm.any() else 0.0
            self.D = np.kron(difference_matrix(N), np.eye(m))
        self.R0, self.P_du = R0, P_du
        self.DT = self.D @ pred.T
        if not self.multi:
            Hc = np.diag(pred.r)
            if R0 > 0:
                Hc = Hc + R0 * pred.T.T @ pred.T
            if P_du > 0:
                Hc = Hc + P_du * self.DT.T @ self.DT
        else:
            Hc = np.zeros((Nc, Nc))
            for i in range(N):  # blockdiag(r_i)
                Hc[i * m : (i + 1) * m, i * m : (i + 1) * m] = pred.r[i]
            if self._has(R0):
                Hc = Hc + pred.T.T @ np.kron(np.eye(N), R0) @ pred.T
            if self._has(P_du):
                Hc = Hc + self.DT.T @ np.kron(np.eye(N + 1), P_du) @ self.DT
            Hc = 0.5 * (Hc + Hc.T)
        H = np.zeros((nz, nz))
        H[:Nc, :Nc] = 2.0 * Hc
        if self.soft:
            H[Nc:, Nc:] = 2.0 * weights["slack_quadratic_weight"] * np.eye(N)
        self.H = H
        self.lb = np.full(nz, -np.inf)
        self.ub = np.full(nz, np.inf)
        self.lb[Nc:] = 0.0  # ε >= 0
        zeros = np.zeros((Nc, nz - Nc))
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
            rows.append(np.hstack([self.DT, np.zeros(((N + 1) * m, nz - Nc))]))  # (26)
        n_general = sum(len(r) for r in rows)
        n_s = pred.E.shape[0]
        if n_s:
            rows.append(np.hstack([pred.E, np.zeros((n_s, nz - Nc))]))  # (29f)
        self.A = np.vstack(rows) if rows else np.zeros((0, nz))
        self.equality = np.zeros(len(self.A), dtype=bool)
        self.equality[n_general:] = True

    @staticmethod
    def _has(weight) -> bool:
        """Whether a weight (a number, or an m × m matrix) is present (nonzero)."""
        return bool(np.any(weight)) if np.ndim(weight) else weight > 0

    def _big(self, weight, steps: int) -> np.ndarray:
        """The weight on every one of ``steps`` stacked inputs: kron(I, W)."""
        return np.kron(np.eye(steps), weight)

    def vectors(self, x0: np.ndarray, u_prev, bounds: dict):
        r"""``(f, b_l, b_u, const)`` of the solve from ``x0`` with previous input ``u_prev``
        (a number, or m numbers).

        ``bounds`` holds the current ``u_bounds``, ``x_bounds`` and ``du_max`` (with m > 1
        inputs: ``u_bounds`` a pair of (m,) arrays, ``du_max`` an (m,) array).
        """
        pred, N, nz, Nc, m = self.pred, self.N, self.nz, self.Nc, self.m
        t = pred.Ux @ x0  # free response of the inputs
        f = np.zeros(nz)
        const = float(x0 @ pred.P0 @ x0)
        if self.soft:
            f[Nc:] = self.weights["slack_weight"]
        if not self.multi:
            if self.R0 > 0:
                f[:N] += 2.0 * self.R0 * (pred.T.T @ t)
                const += self.R0 * float(t @ t)
            d = np.zeros(N + 1)
            d[0] = u_prev
            Dt_d = self.D @ t - d  # Δu of the free response
            if self.P_du > 0:
                f[:N] += 2.0 * self.P_du * (self.DT.T @ Dt_d)
                const += self.P_du * float(Dt_d @ Dt_d)
        else:
            if self._has(self.R0):
                Rt = self._big(self.R0, N) @ t
                f[:Nc] += 2.0 * (pred.T.T @ Rt)
                const += float(t @ Rt)
            d = np.zeros((N + 1) * m)
            d[:m] = u_prev
            Dt_d = self.D @ t - d  # Δu of the free response
            if self._has(self.P_du):
                Pd = self._big(self.P_du, N + 1) @ Dt_d
                f[:Nc] += 2.0 * (self.DT.T @ Pd)
                const += float(Dt_d @ Pd)
        lo, hi = [], []
        s = self.structure
        if s["u_bounds"]:
            u_min, u_max = bounds["u_bounds"]
            if self.multi:
                u_min, u_max = np.tile(u_min, N), np.tile(u_max, N)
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
            du_max = bounds["du_max"] if not self.multi else np.tile(bounds["du_max"], N + 1)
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
        if self.multi:  # arrays: their bytes
            key = tuple(
                np.asarray(v, dtype=float).tobytes() if v is not None else None for v in key
            )
        maps = self.__dict__.get("_affine")
        if maps is None or maps[0] != key:
            maps = self.__dict__["_affine"] = (key, *self._affine_maps(bounds))
        _, base, J, C, (nz, m), y, v = maps
        n = y.size - self.m
        inverse = 1.0 / scale
        np.multiply(x0, inverse, out=y[:n])
        if not self.multi:
            y[n] = u_prev * inverse
        else:
            y[n:] = np.asarray(u_prev) * inverse
        np.matmul(J, y, out=v)
        const = float(y @ C @ y)
        finite = bool(np.isfinite(v).all()) and math.isfinite(const)
        v += base if scale == 1.0 else base * inverse
        return v[:nz], v[nz : nz + m], v[nz + m :], const, finite

    def _affine_maps(self, bounds: dict):
        n, m = self.pred.Ux.shape[1], self.m
        f0, bl0, bu0, _ = self.vectors(np.zeros(n), 0.0 if not self.multi else np.zeros(m), bounds)
        base = np.concatenate([f0, bl0, bu0])
        columns = []
        for j in range(n + m):
            y = np.zeros(n + m)
            y[j] = 1.0
            f, bl, bu, _ = self.vectors(y[:n], y[n] if not self.multi else y[n:], bounds)
            with np.errstate(invalid="ignore"):
                columns.append(np.concatenate([f, bl, bu]) - base)
        J = np.where(np.isfinite(base)[:, None], np.column_stack(columns), 0.0)
        # const = x0^T P0 x0 + R_0 |U_x x0|^2 + P |D U_x x0 - u_prev e_0|^2 = y^T C y
        M = [np.hstack([np.zeros((0, n)), np.zeros((0, m))])]
        Nc = self.Nc
        if self._has(self.R0):
            F = self._factor(self.R0, self.N)
            M.append(F @ np.hstack([self.pred.Ux, np.zeros((Nc, m))]))
        if self._has(self.P_du):
            e0 = np.zeros((Nc + m, m))
            e0[:m] = -np.eye(m)
            F = self._factor(self.P_du, self.N + 1)
            M.append(F @ np.hstack([self.D @ self.pred.Ux, e0]))
        M = np.vstack(M)
        C = M.T @ M
        C[:n, :n] += self.pred.P0
        y, v = np.zeros(n + m), np.zeros(base.size)  # the buffers of affine_vectors
        return base, J, C, (self.nz, bl0.size), y, v

    def plan_cost(self, x0: np.ndarray, c: np.ndarray, slack, u: np.ndarray, u_prev: float):
        r"""The cost (26) of the plan :math:`u = U_x x_0 + T c` with slacks ``slack``,
        recomputed from the plan as a sum of nonnegative terms (no cancellation):

        .. math::

            x_0^T P_0 x_0 + \sum_i r_i c_i^2 + R_0 \|u\|^2 + P \|D u - d\|^2
            + \sum_i \big(\rho\,\epsilon_i + \sigma \epsilon_i^2\big).
        """
        w = self.weights
        if self.multi:
            return self._plan_cost_inputs(x0, c, slack, u, u_prev)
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

    def _factor(self, weight, steps: int) -> np.ndarray:
        """F with F^T F = kron(I_steps, W): sqrt(W) I for a number, L^T blocks (W = L L^T)."""
        if not self.multi:
            return math.sqrt(weight) * np.eye(steps)
        return np.kron(np.eye(steps), np.linalg.cholesky(weight).T)

    def _plan_cost_inputs(self, x0, c, slack, u, u_prev):
        """:meth:`plan_cost` with m inputs (``u`` of shape (N, m) or (N m,))."""
        w, m, N = self.weights, self.m, self.N
        cm = c.reshape(N, m)
        cost = float(x0 @ self.pred.P0 @ x0) + float(np.einsum("ij,ijk,ik->", cm, self.pred.r, cm))
        um = np.reshape(u, (N, m))
        if self._has(self.R0):
            cost += float(np.einsum("ij,jk,ik->", um, self.R0, um))
        if self._has(self.P_du):
            du = np.diff(um, axis=0, prepend=np.reshape(u_prev, (1, m)), append=np.zeros((1, m)))
            cost += float(np.einsum("ij,jk,ik->", du, self.P_du, du))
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
        N = self.Nc
        return np.vstack([self.H[:N, :N], self.A[:, :N], self.pred.T])

    def products(self, z: np.ndarray):
        r""":math:`(Hz,\ Az,\ Tc)` of :math:`z = (c, \epsilon)`, for the fast path's KKT check.

        Only :math:`c` meets a dense block: the slack's part of :math:`H` is
        :math:`2\sigma I` and its columns of :math:`A` are the :math:`\mp I` blocks of
        (29d)–(29e). So one product with :meth:`_c_columns` and a few additions give all
        three, with a quarter of the dense product's arithmetic and memory.
        """
        N, Ns = self.Nc, self.N
        out = self._c_columns @ z[:N]
        Az, Tc = out[N:-N], out[-N:]
        if not self.soft:
            return out[:N], Az, Tc
        eps = z[N:]
        Hz = np.concatenate([out[:N], 2.0 * self.weights["slack_quadratic_weight"] * eps])
        for first, sign in self.slack_blocks:
            Az[first : first + Ns] += sign * eps
        return Hz, Az, Tc

    def transposed_product(self, lam_rows: np.ndarray) -> np.ndarray:
        r""":math:`A^T \lambda` for multipliers ``lam_rows`` of the rows of :math:`A`, with
        the slack's columns from their :math:`\mp I` blocks (as in :meth:`products`)."""
        N, Ns = self.Nc, self.N
        out = np.zeros(self.nz)
        np.matmul(lam_rows, self._c_columns[N:-N], out=out[:N])
        for first, sign in self.slack_blocks:
            out[N:] += sign * lam_rows[first : first + Ns]
        return out

    @cached_property
    def least_squares(self):
        r"""QR factors of the dense part :math:`R_0\|u\|^2 + P\|Du - d\|^2` of the cost.

        :math:`M = [\sqrt{R_0}\,T;\ \sqrt{P}\,DT] = Q_M R_M`, or None when both are 0.
        """
        parts = []
        if self.multi:
            if self._has(self.R0):
                parts.append(self._factor(self.R0, self.N) @ self.pred.T)
            if self._has(self.P_du):
                parts.append(self._factor(self.P_du, self.N + 1) @ self.DT)
        if not self.multi and self.R0 > 0:
            parts.append(math.sqrt(self.R0) * self.pred.T)
        if not self.multi and self.P_du > 0:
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
        pred, N, k = self.pred, self.Nc, self.m
        t = pred.Ux @ x0
        const = float(x0 @ pred.P0 @ x0)
        G = np.zeros((N + 1, N))
        g = np.zeros(N + 1)
        ls = self.least_squares
        if ls is not None:
            Qm, Rm = ls
            parts = []
            if self._has(self.R0):
                parts.append(self._factor(self.R0, self.N) @ t)
            if self._has(self.P_du):
                d = np.zeros(N + k)
                d[:k] = u_prev
                parts.append(self._factor(self.P_du, self.N + 1) @ (self.D @ t - d))
            m = np.concatenate(parts)
            g[:N] = Qm.T @ m
            const += float(np.sum((m - Qm @ g[:N]) ** 2))
            G[:N] = Rm
        g[N] = math.sqrt(max(const, 0.0))
        if not self.multi:
            r_sqrt = np.sqrt(pred.r)
        else:  # blockdiag(L_i^T), r_i = L_i L_i^T (zero blocks when Q = 0)
            r_sqrt = np.zeros((N, N))
            for i in range(self.N):
                ri = pred.r[i]
                if ri.any():
                    r_sqrt[i * k : (i + 1) * k, i * k : (i + 1) * k] = np.linalg.cholesky(ri).T
        values = {"r_sqrt": r_sqrt, "G": G, "g": g, "T": pred.T, "t": t}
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
    m, multi = mpc.n_inputs, mpc.multi
    Ns, N = N, N * m  # N: the unknowns c (N m of them), Ns: the steps (slacks, points)
    c = cp.Variable(N, name="c")  # c_i = u_i - K_i x_i, the pre-stabilized unknowns
    mpc.variables = {"c": c}
    if not multi:
        p["r_sqrt"] = cp.Parameter(N, nonneg=True, name="r_sqrt", value=np.ones(N))
    else:  # blockdiag of the factors L_i^T of r_i
        p["r_sqrt"] = cp.Parameter((N, N), name="r_sqrt", value=np.eye(N))
    p["G"] = cp.Parameter((N + 1, N), name="G", value=np.zeros((N + 1, N)))
    p["g"] = cp.Parameter(N + 1, name="g", value=np.zeros(N + 1))
    p["T"] = cp.Parameter((N, N), name="T", value=np.eye(N))
    p["t"] = cp.Parameter(N, name="t", value=np.zeros(N))
    u = p["T"] @ c + p["t"]  # u = U_x x0 + T c
    if not multi:
        du = cp.hstack([u, 0.0]) - cp.hstack([p["u_prev"], u])  # Δu = D u - d
        r_term = cp.sum_squares(cp.multiply(p["r_sqrt"], c))
    else:  # u as (N, m): row i is u_i
        u = cp.reshape(u, (Ns, m), order="C")
        u_prev = cp.reshape(p["u_prev"], (1, m), order="C")
        du = cp.vstack([u, np.zeros((1, m))]) - cp.vstack([u_prev, u])
        r_term = cp.sum_squares(p["r_sqrt"] @ c)

    # (25), (26), (28): x0^T P0 x0 + Σ r_i c_i² + R_0‖u‖² + P‖Δu‖², the last two and the
    # constant in ‖G c + g‖²; the slack penalty is added with (29d)-(29e) below
    objective = r_term + cp.sum_squares(p["G"] @ c + p["g"])
    # (29c) and (26) on u and Δu
    constraints = input_constraints(p, u, du, mpc.u_columns if multi else None)
    # (29d)-(29e) on the point values S x_k = F_x x0 + H c, k = 1..N
    if mpc.x_bounds is not None:
        p["H"] = cp.Parameter((Ns, N), name="H", value=np.zeros((Ns, N)))
        p["h"] = cp.Parameter(Ns, name="h", value=np.zeros(Ns))
        point = point_constraints(p, Ns, p["H"] @ c + p["h"])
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
        model.A, mpc._input_map(q), model.n_unstable, mpc.Q, mpc.R, weights, mpc.terminal, S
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
