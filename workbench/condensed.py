r"""The condensed formulation of the modal MPC: the predicted states eliminated.

With the exact ZOH modal model, the predicted states are linear in the initial state and
the inputs,

.. math::

    x_k = \Phi_k x_0 + \Gamma_k u, \qquad \Phi_k = \tilde A^k, \qquad
    \Gamma_k[:, i] = \tilde A^{k-1-i} \tilde B(q_i) \ (i < k), \ 0 \text{ otherwise},

so the MMPC becomes a dense QP in :math:`z = (u, \epsilon)` alone. This module holds the
numpy pieces of that reduction; :class:`~workbench.mmpc.MMPCProblem` uses them both for
its condensed CVXPY problem and for the direct solver path (``solve(fast=True)``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .galerkin import ModalModel


@dataclass(frozen=True)
class CondensedQP:
    r"""A dense QP :math:`\min \tfrac12 z^T P z + q^T z + c` s.t. :math:`Gz \le h`,
    :math:`Az = b`, :math:`lb \le z \le ub` (``qpsolvers`` conventions; None = absent).

    Built by :meth:`MMPCProblem.condensed_qp`; :math:`z = (u, \epsilon)`.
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

    def cost(self, z: np.ndarray) -> float:
        """The objective at ``z``, constant included: the MMPC cost (26)."""
        return float(0.5 * z @ self.P @ z + self.q @ z + self.constant)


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


def prediction_data(
    model: ModalModel,
    horizon: int,
    Bd: np.ndarray,
    cost_rows,
    terminal: np.ndarray,
    S: np.ndarray | None,
) -> dict[str, np.ndarray]:
    r"""The position-dependent part of the condensed data: :math:`\Gamma`, its weighted
    form :math:`M = W\Gamma` and its QR factors, the point rows :math:`S\Gamma_k` and the
    terminal rows of the slow modes.

    ``Bd`` holds the per-step input vectors (n, N); ``cost_rows`` selects the modes in the
    stage cost, ``terminal`` the terminal weights; ``S`` is the point functional or None.
    """
    N = horizon
    a = model.A
    powers = a[None, :] ** np.arange(N + 1)[:, None]  # (N+1, n): Φ_k = Ã^k
    lag = np.arange(N + 1)[:, None] - 1 - np.arange(N)[None, :]  # k - 1 - i
    # Γ[k, :, i] = Ã^(k-1-i) B̃(q_i) for i < k, else 0; shape (N+1, n, N)
    Gamma = np.where(lag[:, None, :] >= 0, powers[np.clip(lag, 0, N)].transpose(0, 2, 1), 0.0)
    Gamma = Gamma * Bd[None, :, :]
    weights = np.zeros((N + 1, model.n_modes))
    weights[:N, cost_rows] = 1.0
    weights[N] = np.sqrt(terminal)
    rows = weights.ravel() > 0
    M = (weights[:, :, None] * Gamma).reshape(-1, N)[rows]  # W Γ
    QG, RG = np.linalg.qr(M, mode="reduced")
    k = min(M.shape)
    data = {
        "M": M,
        "MtM": M.T @ M,
        "Gamma": Gamma,
        "powers": powers,
        "QG": QG[:, :k],
        "G": np.vstack([RG[:k], np.zeros((1, N))]),
        "W_Phi": weights * powers,  # (N+1, n): W_k Ã^k, applied to x0 elementwise
        "rows": rows,
    }
    if S is not None:
        data["H"] = np.einsum("n,knj->kj", S, Gamma[1:])  # S Γ_k, k = 1..N
        data["Phi_S"] = powers[1:] * S  # S Ã^k, k = 1..N
    if model.n_unstable:
        data["E"] = Gamma[N, model.slow]
        data["Phi_N_slow"] = powers[N, model.slow]
    return data
