r"""P1 finite-element building blocks on a uniform grid of the bar :math:`[0, l]`.

The hat functions :math:`\psi_j` of the nodes :math:`z_j = j h`,
:math:`h = l/(n_\text{nodes} - 1)`, give

* :func:`p1_matrices` — the consistent mass and stiffness matrices
  :math:`M_{jk} = \int_0^l \psi_j\psi_k\,d\zeta`,
  :math:`K_{jk} = \int_0^l \psi_j'\psi_k'\,d\zeta`;
* :func:`hat_matrix` — the values :math:`\psi_j(z_i)`, which are also the exact load
  vector of a Dirac actuator :math:`\delta(\zeta - z_i)`;
* :func:`element_gauss_rule` — Gauss–Legendre quadrature on every element, for load
  integrals :math:`\int_0^l f\,\psi_j\,d\zeta`.

:class:`~workbench.plant.FiniteElementPlant` is built from them.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

_GAUSS_ORDER = 6


def p1_matrices(n_nodes: int, length: float) -> tuple[sp.csr_matrix, sp.csr_matrix]:
    r"""Consistent mass and stiffness matrices of P1 elements on a uniform grid.

    .. math::

        M_{jk} = \int_0^l \psi_j \psi_k\, d\zeta
            = \frac{h}{6}\operatorname{tridiag}(1, 4, 1),
        \qquad K_{jk} = \int_0^l \psi_j' \psi_k'\, d\zeta
            = \frac{1}{h}\operatorname{tridiag}(-1, 2, -1),

    with :math:`h = l/(n_\text{nodes} - 1)` and halved diagonals at the two end nodes.
    Returns ``(M, K)``, sparse, shape (n_nodes, n_nodes), for all nodes (natural
    Neumann conditions).
    """
    h = length / (n_nodes - 1)
    ends = np.ones(n_nodes)
    ends[[0, -1]] = 0.5
    off = np.ones(n_nodes - 1)
    M = sp.diags([off * h / 6, ends * 4 * h / 6, off * h / 6], [-1, 0, 1], format="csr")
    K = sp.diags([-off / h, ends * 2 / h, -off / h], [-1, 0, 1], format="csr")
    return M, K


def hat_matrix(z: np.ndarray, n_nodes: int, length: float) -> sp.csr_matrix:
    r"""Values :math:`\psi_j(z_i)` of the hat functions, sparse, shape (len(z), n_nodes).

    Row :math:`i` holds :math:`1 - \theta` and :math:`\theta` at the two nodes of the
    element that contains :math:`z_i`, :math:`\theta = z_i/h - \lfloor z_i/h \rfloor`.
    Row :math:`i` is also the exact load vector of :math:`\delta(\zeta - z_i)`.
    """
    left, theta = locate(np.atleast_1d(z), n_nodes, length)
    rows = np.repeat(np.arange(left.size), 2)
    cols = np.stack([left, left + 1], axis=1).ravel()
    vals = np.stack([1.0 - theta, theta], axis=1).ravel()
    return sp.csr_matrix((vals, (rows, cols)), shape=(left.size, n_nodes))


def locate(z: np.ndarray, n_nodes: int, length: float) -> tuple[np.ndarray, np.ndarray]:
    """Left node index and local coordinate in [0, 1] of each point of ``z``."""
    h = length / (n_nodes - 1)
    s = np.asarray(z, dtype=float) / h
    left = np.clip(np.floor(s).astype(int), 0, n_nodes - 2)
    return left, s - left


def element_gauss_rule(n_nodes: int, length: float, order: int = _GAUSS_ORDER):
    """Gauss–Legendre points and weights on every element, flattened, element by element.

    ``order`` points per element integrate polynomials of degree ``2 * order - 1``
    exactly on each element; the product of a P1 function with a smooth function is
    integrated to near machine precision.
    """
    xi, wi = np.polynomial.legendre.leggauss(order)
    h = length / (n_nodes - 1)
    left = np.arange(n_nodes - 1) * h
    points = (left[:, None] + 0.5 * h * (1.0 + xi)[None, :]).ravel()
    weights = np.tile(0.5 * h * wi, n_nodes - 1)
    return points, weights


__all__ = ["element_gauss_rule", "hat_matrix", "p1_matrices"]
