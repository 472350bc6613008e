r"""Closed-form references for the modal MPC (no CVXPY).

* :func:`prediction_matrices` simulates the diagonal modal model step by step to get
  :math:`x_k = \Phi_k x_0 + \Gamma_k u`.
* :func:`open_loop_tail` sums the stage cost of the free (u = 0) response term by term.
* :func:`batch_lq_mpc` solves the MPC without inequality constraints (no input or state
  bounds, no slacks) in closed form: an equality-constrained least-squares problem whose
  KKT system is solved with numpy. The infinite tail of the stable modes is not taken
  from a Lyapunov formula: the prediction is simply extended by ``tail_steps`` steps of
  zero input and the stage cost summed over them, which is (25) read literally.
* :func:`batch_lq_gain` is the same plan as a linear map of the initial state,
  :math:`u = L x_0`; its first row is the unconstrained MPC's state feedback.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def prediction_matrices(a: np.ndarray, Bd: np.ndarray, steps: int | None = None):
    r"""Free and forced responses of :math:`x_{k+1} = \operatorname{diag}(a) x_k + B_k u_k`.

    Parameters
    ----------
    a : ndarray, shape (n,)
        Diagonal of the discrete dynamics.
    Bd : ndarray, shape (n, N)
        Input vector of each step; inputs after step N - 1 are zero.
    steps : int, optional
        Number of steps K >= N to predict. Default N.

    Returns
    -------
    Phi : ndarray, shape (K + 1, n)
        :math:`\Phi_k = a^k`, elementwise.
    Gamma : ndarray, shape (K + 1, n, N)
        :math:`x_k = \Phi_k x_0 + \Gamma_k u`.
    """
    a = np.asarray(a, dtype=float)
    n, N = Bd.shape
    K = N if steps is None else steps
    Phi = np.empty((K + 1, n))
    Gamma = np.zeros((K + 1, n, N))
    Phi[0] = 1.0
    for k in range(K):  # one step of the recursion: x_{k+1} = a x_k + B_k u_k
        Phi[k + 1] = a * Phi[k]
        Gamma[k + 1] = a[:, None] * Gamma[k]
        if k < N:
            Gamma[k + 1, :, k] += Bd[:, k]
    return Phi, Gamma


def open_loop_tail(a: np.ndarray, x: np.ndarray, rtol: float = 1e-17, max_steps: int = 10**6):
    r"""The tail :math:`\sum_{k \ge 0} \|a^k x\|^2` of the free response, summed term by term.

    Stops when a term falls below ``rtol`` times the sum. All :math:`|a_n| < 1`.
    """
    a, x = np.asarray(a, dtype=float), np.asarray(x, dtype=float)
    if np.any(np.abs(a) >= 1.0):
        raise ValueError("open_loop_tail needs stable modes, |a| < 1")
    total, state = 0.0, x.copy()
    for _ in range(max_steps):
        term = float(state @ state)
        total += term
        if term <= rtol * total:
            return total
        state = a * state
    raise RuntimeError("open_loop_tail did not converge")


@dataclass(frozen=True)
class BatchSolution:
    """Closed-form MPC plan: inputs ``u`` (N,), states ``x`` (n, N + 1), optimal ``cost``."""

    u: np.ndarray
    x: np.ndarray
    cost: float


def _batch_lq_kkt(a, Bd, Q, R, n_unstable, cost_modes, du_weight, tail_steps):
    """KKT matrix and the linear maps of the batch problem (see :func:`batch_lq_mpc`)."""
    a = np.asarray(a, dtype=float)
    n, N = Bd.shape
    slow = np.arange(n) < n_unstable
    K = N + (tail_steps if cost_modes == "all" else 0)
    Phi, Gamma = prediction_matrices(a, Bd, K)

    # weight of mode n at step k, as in (25)/(28): stage steps 0..N-1, then the tail
    w = np.zeros((K + 1, n))
    w[:N] = 1.0 if cost_modes == "all" else slow.astype(float)
    w[N:, ~slow] = 1.0 if cost_modes == "all" else 0.0

    # Δu = D u - d with d = (u_prev, 0, ..., 0), rows i = 0..N
    D = np.zeros((N + 1, N))
    for i in range(N + 1):
        if i < N:
            D[i, i] = 1.0
        if i >= 1:
            D[i, i - 1] = -1.0

    # cost = u^T H u + 2 u^T (F x0 - du_weight D^T d) + x0^T C x0 + du_weight d^T d
    H = R * np.eye(N) + du_weight * D.T @ D
    F = np.zeros((N, n))
    C = np.zeros((n, n))
    for k in range(K + 1):
        Wk = Q * w[k]
        H += Gamma[k].T @ (Wk[:, None] * Gamma[k])
        F += Gamma[k].T * (Wk * Phi[k])[None, :]  # Γ_k^T W_k Φ_k
        C += np.diag(Wk * Phi[k] ** 2)
    E = Gamma[N][slow]  # (29f): E u + diag(Phi_N)[slow] x0 = 0
    Ex = np.diag(Phi[N])[slow]
    m = E.shape[0]
    kkt = np.block([[H, E.T], [E, np.zeros((m, m))]])
    return kkt, H, F, C, D, E, Ex, Phi, Gamma


def batch_lq_gain(
    a: np.ndarray,
    Bd: np.ndarray,
    Q: float,
    R: float,
    n_unstable: int,
    cost_modes: str = "all",
    tail_steps: int = 4000,
) -> np.ndarray:
    r"""The linear law :math:`u = L x_0`, shape (N, n), of :func:`batch_lq_mpc` (P = 0).

    Without inequality constraints the plan is linear in the initial state; its first
    row :math:`K = L_0` is the MPC's state feedback, and :math:`\tilde A + \tilde B K`
    the closed loop.
    """
    N = Bd.shape[1]
    kkt, H, F, C, D, E, Ex, Phi, Gamma = _batch_lq_kkt(
        a, Bd, Q, R, n_unstable, cost_modes, 0.0, tail_steps
    )
    rhs = np.vstack([-F, -Ex])
    return np.linalg.solve(kkt, rhs)[:N]


def batch_lq_mpc(
    a: np.ndarray,
    Bd: np.ndarray,
    x0: np.ndarray,
    Q: float,
    R: float,
    n_unstable: int,
    cost_modes: str = "all",
    du_weight: float = 0.0,
    u_prev: float = 0.0,
    tail_steps: int = 4000,
) -> BatchSolution:
    r"""The MPC without inequality constraints, by batch least squares with numpy.

    Minimizes

    .. math::

        Q \sum_{k=0}^{N-1} \|x_k\|_{\mathcal I}^2
        + Q \sum_{k=N}^{N+K} \|x_{f,k}\|^2 + R \sum_{i=0}^{N-1} u_i^2
        + P \sum_{i=0}^{N} (u_i - u_{i-1})^2,
        \qquad u_{-1} = u_{prev},\ u_N = 0,

    subject to :math:`x_{s,N} = 0` (the first ``n_unstable`` modes), over the inputs
    :math:`u_0 \dots u_{N-1}` with zero input afterwards. The tail term (stable modes only,
    :math:`K` = ``tail_steps``, present for ``cost_modes="all"``) stands for the infinite
    sum; the unstable modes are zero from N on and contribute nothing. The KKT system

    .. math::

        \begin{bmatrix} H & E^T \\ E & 0 \end{bmatrix}
        \begin{bmatrix} u \\ \nu \end{bmatrix} =
        \begin{bmatrix} -f \\ -e \end{bmatrix}

    is solved with :func:`numpy.linalg.solve`.
    """
    N = Bd.shape[1]
    x0 = np.asarray(x0, dtype=float)
    kkt, H, F, C, D, E, Ex, Phi, Gamma = _batch_lq_kkt(
        a, Bd, Q, R, n_unstable, cost_modes, du_weight, tail_steps
    )
    d = np.zeros(N + 1)
    d[0] = u_prev
    f = F @ x0 - du_weight * D.T @ d
    sol = np.linalg.solve(kkt, np.concatenate([-f, -Ex @ x0]))
    u = sol[:N]
    x = (Phi[: N + 1] * x0 + Gamma[: N + 1] @ u).T
    cost = float(u @ H @ u + 2 * f @ u + x0 @ C @ x0 + du_weight * d @ d)
    return BatchSolution(u=u, x=x, cost=cost)
