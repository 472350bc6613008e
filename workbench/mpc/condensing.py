r"""The condensed formulation of the modal MPC, on pre-stabilized predictions.

Eliminating the states with the open-loop model, :math:`x_k = \tilde A^k x_0 + \dots`,
puts the growth :math:`e^{\lambda_0 k h}` of the unstable modes into the QP data: at
:math:`N = 600` on the paper's problem its condition number is about :math:`10^{17}` and
a dense solver returns a wrong plan. This module removes the growth at its root. Along
the actuator path the unconstrained problem's Riccati recursion (scalar input, diagonal
:math:`\tilde A`, :math:`B_i = \tilde B(q_i)`)

.. math::

    P_N = Q\,\mathrm{diag}(w_f), \qquad
    r_i = R + B_i^T P_{i+1} B_i, \qquad
    K_i = -\frac{B_i^T P_{i+1} \tilde A}{r_i}, \qquad
    P_i = Q W + \tilde A P_{i+1} \tilde A - r_i K_i^T K_i

gives the feedback :math:`K_i`, and the plan is written as
:math:`u_i = K_i x_i + c_i` in the new unknowns :math:`c_i`. The predictions then follow
the *stabilized* loop,

.. math::

    x_{i+1} = (\tilde A + B_i K_i)\, x_i + B_i c_i, \qquad
    x_k = \Phi_k x_0 + \Gamma_k c,

whose transition matrices are bounded (:math:`Q \|x_k\|^2 \le x_j^T P_j x_j` for the
free response from step j), and completing the square telescopes the cost to

.. math::

    \sum_{i=0}^{N-1} \big(Q\,x_i^T W x_i + R u_i^2\big) + x_N^T P_N x_N
    = x_0^T P_0 x_0 + \sum_{i=0}^{N-1} r_i c_i^2 ,

a *diagonal* Hessian :math:`\mathrm{diag}(r_i) \ge R`. The constraints (29c)–(29f) become
rows in :math:`c`: :math:`u = U_x x_0 + T c` with :math:`T` unit lower triangular, the
point values :math:`S x_k = F_k x_0 + H_k c`, and :math:`x_{s,N} = E_x x_0 + E c`.
:math:`W` weighs the cost modes (``cost_modes``), :math:`w_f` are the exact tail weights
of :func:`~workbench.mpc.sparse.terminal_weights`.

With ``Q = 0`` there is no state cost to build the feedback from; then :math:`K_i` comes
from the design weights :math:`(R\,I, R)` instead and the cost :math:`R\|u\|^2` is kept
explicitly (:math:`r_i = 0`, and :math:`R\,T^T T` enters the Hessian).

Everything here is numpy; :mod:`workbench.mpc.condensed` writes the CVXPY problem and
:mod:`workbench.mpc.fast` the direct DAQP path on top of it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: Largest size in bytes of the stored state map :math:`[\Phi_k\ \Gamma_k]` of one path;
#: above it the predicted states are recomputed step by step from the plan.
STATE_MAP_BYTES = 16 * 2**20
#: Memory budget of the condensed formulation: the dense data of one actuator path
#: (about ``8 (6 N^2 + 4 N n)`` bytes, see :func:`condensed_bytes`) must fit in it.
MEMORY_BUDGET_BYTES = 2**30


def condensed_bytes(horizon: int, n_modes: int) -> int:
    """Estimated bytes of the dense data of one actuator path (the budget's measure).

    The rows :math:`T`, :math:`H`, the Hessian and DAQP's constraint matrix, each of
    order :math:`N \\times 2N`, dominate: about six :math:`N \\times N` float arrays.
    """
    N, n = int(horizon), int(n_modes)
    return 8 * (6 * N * N + 4 * N * n)


@dataclass(frozen=True)
class CondensedQP:
    r"""A dense QP :math:`\min \tfrac12 z^T P z + q^T z + c` s.t. :math:`Gz \le h`,
    :math:`Az = b`, :math:`lb \le z \le ub` (``qpsolvers`` conventions; None = absent).

    Built by :meth:`MMPCProblem.condensed_qp`; :math:`z = (c, \epsilon)`, where
    :math:`c_i = u_i - K_i x_i` are the pre-stabilized unknowns and the plan is
    :math:`u = U_x x_0 + T c` (``u_of``).
    """

    P: np.ndarray
    q: np.ndarray
    G: np.ndarray | None
    h: np.ndarray | None
    A: np.ndarray | None
    b: np.ndarray | None
    lb: np.ndarray
    ub: np.ndarray
    constant: float
    T: np.ndarray
    t: np.ndarray

    def cost(self, z: np.ndarray) -> float:
        """The objective at ``z``, constant included: the MMPC cost (26)."""
        return float(0.5 * z @ self.P @ z + self.q @ z + self.constant)

    def u_of(self, z: np.ndarray) -> np.ndarray:
        """The inputs :math:`u = U_x x_0 + T c` of the point ``z = (c, ε)``."""
        N = self.T.shape[0]
        return self.t + self.T @ z[:N]


def difference_matrix(N: int) -> np.ndarray:
    r"""D with :math:`(Du)_i = u_i - u_{i-1}`, :math:`i = 0 \dots N`, :math:`u_{-1} = u_N = 0`."""
    return np.eye(N + 1, N) - np.eye(N + 1, N, k=-1)


def violation(qp: CondensedQP, z: np.ndarray) -> float:
    """Largest violation of the condensed QP's constraints at ``z``, relative to scale."""
    worst = 0.0
    if qp.G is not None and len(qp.G):
        r = qp.G @ z - qp.h
        worst = max(worst, float(np.max(r)) / (1.0 + float(np.max(np.abs(qp.h)))))
    if qp.A is not None and len(qp.A):
        r = qp.A @ z - qp.b
        worst = max(worst, float(np.max(np.abs(r))) / (1.0 + float(np.max(np.abs(qp.b)))))
    lo = np.where(np.isfinite(qp.lb), qp.lb - z, 0.0)
    hi = np.where(np.isfinite(qp.ub), z - qp.ub, 0.0)
    return max(worst, float(np.max(lo)), float(np.max(hi)), 0.0)


@dataclass(frozen=True)
class Prediction:
    r"""The position-dependent data of one actuator path (see the module docstring).

    Shapes for ``n`` modes, horizon ``N`` and ``n_s`` unstable modes:

    ``K`` (N, n) feedback rows; ``r`` (N,) diagonal of the cost in c (zeros when Q = 0);
    ``P0`` (n, n) the cost-to-go at step 0; ``Ux`` (N, n) and ``T`` (N, N) with
    :math:`u = U_x x_0 + T c`; ``Fx`` (N, n) and ``H`` (N, N) with point values
    :math:`S x_k = F_x x_0 + H c` at k = 1..N (None without a constraint point);
    ``Ex`` (n_s, n) and ``E`` (n_s, N) with :math:`x_{s,N} = E_x x_0 + E c`;
    ``states`` ((N+1) n, n + N) the map :math:`x = [\Phi\ \Gamma](x_0, c)`, or None when
    it would exceed :data:`STATE_MAP_BYTES`; ``Bd`` (n, N) the input vectors;
    ``state_gain`` the largest row sum :math:`\max_k \|[\Phi_k\ \Gamma_k]\|_\infty` of the
    kept map (inf without it), so that every predicted state is at most ``state_gain``
    times :math:`\max(\|x_0\|_\infty, \|c\|_\infty)` in magnitude.
    """

    K: np.ndarray
    r: np.ndarray
    P0: np.ndarray
    Ux: np.ndarray
    T: np.ndarray
    Fx: np.ndarray | None
    H: np.ndarray | None
    Ex: np.ndarray
    E: np.ndarray
    states: np.ndarray | None
    Bd: np.ndarray
    a: np.ndarray
    state_gain: float
    #: number of inputs m; with m > 1 ``K`` is (N, m, n), ``r`` (N, m, m), ``Bd``
    #: (n, N, m), and every N of ``c`` and ``u`` above reads N m (step-major: entry
    #: i m + j is input j at step i)
    m: int = 1

    def predict(self, x0: np.ndarray, c: np.ndarray) -> np.ndarray:
        """Predicted states, shape (n, N + 1), along the stabilized loop."""
        n, N = self.K.shape[-1], self.K.shape[0]
        if self.states is not None:
            return (self.states @ np.concatenate([x0, c])).reshape(N + 1, n).T
        x = np.empty((n, N + 1))
        x[:, 0] = x0
        if self.m > 1:
            cm = c.reshape(N, self.m)
            for i in range(N):  # x_{i+1} = (Ã + B_i K_i) x_i + B_i c_i
                xi = x[:, i]
                x[:, i + 1] = self.a * xi + self.Bd[:, i] @ (self.K[i] @ xi + cm[i])
            return x
        for i in range(N):  # x_{i+1} = (Ã + B_i K_i) x_i + B_i c_i
            xi = x[:, i]
            x[:, i + 1] = self.a * xi + self.Bd[:, i] * (self.K[i] @ xi + c[i])
        return x


def riccati(a, Bd, Qw, R, PN):
    r"""The time-varying Riccati recursion of the module docstring, backwards from ``PN``.

    ``a`` (n,) diagonal of :math:`\tilde A`, ``Bd`` (n, N), ``Qw`` (n,) the diagonal of
    the stage weight :math:`Q W`, ``R`` > 0, ``PN`` (n,) the diagonal of :math:`P_N`.
    Returns ``K`` (N, n), ``r`` (N,) and ``P0`` (n, n).

    With :math:`g = \tilde A P_{i+1} B_i` the update is
    :math:`P_i = \tilde A P_{i+1} \tilde A - s s^T + QW` with :math:`s = g / \sqrt{r_i}`:
    every term is exactly symmetric in floating point, so :math:`P` stays symmetric
    without being symmetrized, and it is updated in place (one buffer for the loop).
    """
    n, N = Bd.shape
    P = np.diag(np.asarray(PN, dtype=float))
    diagonal = P.reshape(-1)[:: n + 1]  # a view of P's diagonal
    aa = np.outer(a, a)
    K = np.empty((N, n))
    r = np.empty(N)
    for i in range(N - 1, -1, -1):
        B = Bd[:, i]
        PB = P @ B
        ri = R + float(B @ PB)
        r[i] = ri
        g = a * PB  # Ã^T P B
        np.multiply(g, -1.0 / ri, out=K[i])
        s = g * (1.0 / math.sqrt(ri))
        P *= aa
        P -= np.outer(s, s)
        diagonal += Qw
    return K, r, P


def riccati_inputs(a, Bd, Qw, R, PN):
    r""":func:`riccati` with m inputs: ``Bd`` (n, N, m), ``R`` (m, m) positive definite.

    :math:`r_i = R + B_i^T P_{i+1} B_i` (m, m), :math:`K_i = -r_i^{-1} B_i^T P_{i+1}
    \tilde A`, :math:`P_i = QW + \tilde A P_{i+1} \tilde A - K_i^T r_i K_i`, with the
    last term written :math:`g r_i^{-1} g^T`, :math:`g = \tilde A P_{i+1} B_i`, and P
    symmetrized each step. Returns ``K`` (N, m, n), ``r`` (N, m, m) and ``P0`` (n, n).
    """
    n, N, m = Bd.shape
    P = np.diag(np.asarray(PN, dtype=float))
    K = np.empty((N, m, n))
    r = np.empty((N, m, m))
    aa = np.outer(a, a)
    for i in range(N - 1, -1, -1):
        B = Bd[:, i, :]
        PB = P @ B
        ri = R + B.T @ PB
        ri = 0.5 * (ri + ri.T)
        r[i] = ri
        g = a[:, None] * PB  # Ã^T P B, (n, m)
        L = np.linalg.cholesky(ri)
        s = np.linalg.solve(L, g.T)  # L^{-1} g^T, (m, n)
        K[i] = -np.linalg.solve(L.T, s)  # -r^{-1} g^T
        P = P * aa - s.T @ s
        P = 0.5 * (P + P.T)
        P[np.diag_indices(n)] += Qw
    return K, r, P


def prediction_inputs(a, Bd, n_unstable, Q, R, cost_weights, terminal, S) -> Prediction:
    """:func:`prediction` with m inputs: ``Bd`` (n, N, m), ``R`` (m, m)."""
    n, N, m = Bd.shape
    Nc = N * m
    if Q > 0:
        K, r, P0 = riccati_inputs(a, Bd, Q * cost_weights, R, Q * terminal)
    else:  # no state cost: stabilize with design weights, keep u^T R u explicit
        K, _, _ = riccati_inputs(a, Bd, np.full(n, float(np.trace(R)) / m), R, np.zeros(n))
        r, P0 = np.zeros((N, m, m)), np.zeros((n, n))
    keep = 8 * (N + 1) * n * (n + Nc) <= STATE_MAP_BYTES
    X = np.empty((N + 1, n, n + Nc)) if keep else np.empty((2, n, n + Nc))
    X[0] = 0.0
    X[0, :, :n] = np.eye(n)
    U = np.empty((Nc, n + Nc))
    point = np.empty((N, n + Nc)) if S is not None else None
    a_col = a[:, None]
    for k in range(N):
        Xk, Xnext = (X[k], X[k + 1]) if keep else (X[k % 2], X[1 - k % 2])
        Uk = U[k * m : (k + 1) * m]
        np.matmul(K[k], Xk, out=Uk)
        Uk[np.arange(m), n + k * m + np.arange(m)] += 1.0  # u_k = K_k x_k + c_k
        np.multiply(a_col, Xk, out=Xnext)
        Xnext += Bd[:, k, :] @ Uk
        if S is not None:
            np.matmul(S, Xnext, out=point[k])  # S x_{k+1}
    states = X.reshape((N + 1) * n, n + Nc) if keep else None
    X = X[N] if keep else X[N % 2]
    gain = float(np.abs(states).sum(axis=1).max()) if keep else np.inf
    slow = slice(0, n_unstable)
    return Prediction(
        K=K, r=r, P0=P0, Ux=U[:, :n], T=U[:, n:],
        Fx=None if S is None else point[:, :n], H=None if S is None else point[:, n:],
        Ex=X[slow, :n], E=X[slow, n:], states=states, Bd=Bd,
        a=np.asarray(a, dtype=float), state_gain=gain, m=m,
    )  # fmt: skip


def prediction(
    a: np.ndarray,
    Bd: np.ndarray,
    n_unstable: int,
    Q: float,
    R: float,
    cost_weights: np.ndarray,
    terminal: np.ndarray,
    S: np.ndarray | None,
) -> Prediction:
    r"""Build the :class:`Prediction` of one actuator path.

    ``cost_weights`` (n,) is 1 on the modes of the stage cost and 0 elsewhere,
    ``terminal`` (n,) the tail weights per unit of Q; ``S`` the point functional or None.
    """
    if Bd.ndim == 3:
        return prediction_inputs(a, Bd, n_unstable, Q, R, cost_weights, terminal, S)
    n, N = Bd.shape
    if Q > 0:
        K, r, P0 = riccati(a, Bd, Q * cost_weights, R, Q * terminal)
    else:  # no state cost: stabilize with design weights, keep R‖u‖² explicit
        K, _, _ = riccati(a, Bd, np.full(n, R), R, np.zeros(n))
        r, P0 = np.zeros(N), np.zeros((n, n))
    # X_k = [Φ_k Γ_k] (n, n + N): X_0 = [I 0], X_{k+1} = Ã X_k + B_k (K_k X_k + e_{n+k}),
    # each X_k written in place into the kept map (or into one of two buffers)
    keep = 8 * (N + 1) * n * (n + N) <= STATE_MAP_BYTES
    X = np.empty((N + 1, n, n + N)) if keep else np.empty((2, n, n + N))
    X[0] = 0.0
    X[0, :, :n] = np.eye(n)
    U = np.empty((N, n + N))
    point = np.empty((N, n + N)) if S is not None else None
    a_col = a[:, None]
    for k in range(N):
        Xk, Xnext = (X[k], X[k + 1]) if keep else (X[k % 2], X[1 - k % 2])
        Uk = U[k]
        np.matmul(K[k], Xk, out=Uk)
        Uk[n + k] += 1.0  # u_k = K_k x_k + c_k
        np.multiply(a_col, Xk, out=Xnext)
        Xnext += np.outer(Bd[:, k], Uk)
        if S is not None:
            np.matmul(S, Xnext, out=point[k])  # S x_{k+1}
    states = X.reshape((N + 1) * n, n + N) if keep else None
    X = X[N] if keep else X[N % 2]
    if keep:
        gain = float(np.abs(states).sum(axis=1).max())  # NaN if the map overflowed
    slow = slice(0, n_unstable)
    return Prediction(
        K=K,
        r=r,
        P0=P0,
        Ux=U[:, :n],
        T=U[:, n:],
        Fx=None if S is None else point[:, :n],
        H=None if S is None else point[:, n:],
        Ex=X[slow, :n],
        E=X[slow, n:],
        states=states,
        Bd=Bd,
        a=np.asarray(a, dtype=float),
        state_gain=gain if keep else np.inf,
    )
