r"""The plate's high-fidelity plant: bilinear (Q1) finite elements, exact in time.

On a structured grid of :math:`n_1 \times n_2` nodes of the plate
:math:`[0, L_1] \times [0, L_2]` (a :class:`~workbench.modal.rectangle.Rectangle`), the
Q1 basis functions are products of the bar's hat functions,
:math:`\psi_{ab}(\zeta) = \psi^{(1)}_a(\zeta_1)\,\psi^{(2)}_b(\zeta_2)`. Their mass and
stiffness matrices are therefore Kronecker products of the 1-D P1 matrices of
:func:`~workbench.plant.fem.p1_matrices`,

.. math::

    M = M_1 \otimes M_2, \qquad K = K_1 \otimes M_2 + M_1 \otimes K_2,

with the nodes ordered :math:`(a, b) \mapsto a n_2 + b` (row-major, :math:`\zeta_1`
slow). A Dirichlet pair of sides removes the boundary nodes of that axis (their values
stay 0); a Neumann pair is natural. The semi-discrete system of the PDE with a point
actuator at :math:`q`,

.. math::

    M \dot{\mathbf{x}} = (\eta M - \kappa K)\,\mathbf{x} + \boldsymbol{\psi}(q)\,u,
    \qquad \boldsymbol{\psi}(q) = \boldsymbol{\psi}^{(1)}(q_1) \otimes
        \boldsymbol{\psi}^{(2)}(q_2),

(the load of :math:`\delta(\zeta - q)` is the Q1 basis at :math:`q`, the Kronecker
product of the bar's hat rows :func:`~workbench.plant.fem.hat_matrix`) is integrated
*exactly* over each zero-order-hold step through the separable generalized
eigenvectors. With the 1-D pencils :math:`K_i V_i = M_i V_i \operatorname{diag}(\mu^{(i)})`,
:math:`V_i^T M_i V_i = I`, the vectors :math:`V = V_1 \otimes V_2` satisfy
:math:`V^T M V = I` and :math:`V^T K V = \operatorname{diag}(\mu^{(1)}_a + \mu^{(2)}_b)`,
so :math:`\mathbf{y} = V^T M \mathbf{x}` decouples:

.. math::

    y_{ab}(t_{i+1}) = e^{\lambda_{ab} h}\, y_{ab}(t_i)
        + \frac{e^{\lambda_{ab} h} - 1}{\lambda_{ab}}\,
          \big(V_1^T \boldsymbol{\psi}^{(1)}(q_1)\big)_a
          \big(V_2^T \boldsymbol{\psi}^{(2)}(q_2)\big)_b\, u_i,
    \qquad \lambda_{ab} = \eta - \kappa(\mu^{(1)}_a + \mu^{(2)}_b).

Nothing of size :math:`(n_1 n_2)^2` is formed: a step costs :math:`O(n_1 n_2)`, and
the change of coordinates :math:`\mathbf{x} = V\mathbf{y}` is the matrix product
:math:`V_1 Y V_2^T`. The plant has no time-stepping error, only the grid's
:math:`O(h^2)` spatial error.

:class:`PlateFiniteElementPlant` follows the bar's :class:`~workbench.plant.interface.Plant`
(``run``, ``step``, ``initial_state``, ``profile``, ``point_value``,
``modal_coordinates``, ``l2_norm``) but positions are points of the plane, so it does
not subclass it, and its runs are :class:`PlateRun`, the plate's counterpart of
:class:`~workbench.plant.interface.PlantRun` (whose positions are a 1-D sequence).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp

from workbench.core import paper
from workbench.core import validate as check
from workbench.core.errors import ArgumentTypeError
from workbench.modal.galerkin import MAX_EXPONENT, zoh_factor
from workbench.modal.rectangle import Rectangle
from workbench.plant.fem import element_gauss_rule, hat_matrix, p1_matrices
from workbench.plant.interface import readonly
from workbench.plant.plants import MAX_NODES, MIN_NODES, FiniteElementPlant


@dataclass(frozen=True)
class _Axis:
    """One axis of the grid: its P1 matrices, free nodes and M-orthonormal pencil."""

    n_nodes: int
    length: float
    mass: np.ndarray  # dense (n, n), all nodes
    stiffness: np.ndarray
    free: np.ndarray
    mu: np.ndarray  # generalized eigenvalues on the free nodes
    V: np.ndarray  # (n_free, n_free), V^T M_ff V = I
    VtM: np.ndarray  # V^T M_ff, the map from nodal to decoupled coordinates


def _axis(n_nodes: int, length: float, boundary: str) -> _Axis:
    M, K = (A.toarray() for A in p1_matrices(n_nodes, length))
    free = np.arange(1, n_nodes - 1) if boundary == "dirichlet" else np.arange(n_nodes)
    idx = np.ix_(free, free)
    mu, V = sla.eigh(K[idx], M[idx])
    arrays = (M, K, free, mu, V, V.T @ M[idx])
    return _Axis(n_nodes, length, *(readonly(a) for a in arrays))


class PlateFiniteElementPlant:
    r"""Q1 finite elements on the plate, exact over each zero-order-hold step.

    Parameters
    ----------
    plate : Rectangle
        The rectangle and its boundary conditions.
    kappa : float
        Diffusivity :math:`\kappa` > 0.
    eta : float
        Reaction rate :math:`\eta`.
    dt : float
        Sample time :math:`h` > 0 of the zero-order hold. Default 0.016, the paper's.
    n_nodes : int or (int, int)
        Grid nodes :math:`(n_1, n_2)` along each axis, sides included, each in
        [5, 2001]; one int for both. Default 41 (elements :math:`L_i/40`).

    Attributes
    ----------
    nodes_1, nodes_2 : ndarray
        Grid coordinates along each axis. The state is the vector of nodal values,
        ``dim = n_1 n_2``, node :math:`(a, b)` at index :math:`a n_2 + b`; nodes on a
        Dirichlet side hold 0.
    dim : int
        :math:`n_1 n_2`.
    """

    def __init__(
        self,
        plate: Rectangle,
        kappa: float,
        eta: float,
        dt: float = paper.SAMPLE_TIME,
        n_nodes: int | tuple[int, int] = 41,
    ) -> None:
        if not isinstance(plate, Rectangle):
            raise ArgumentTypeError(f"plate must be a Rectangle, got {type(plate).__name__}")
        self.plate = plate
        self.kappa = check.positive("kappa", kappa)
        self.eta = check.finite("eta", eta)
        self.dt = check.positive("dt", dt)
        if self.eta * self.dt > MAX_EXPONENT:  # every eigenvalue of the grid is <= eta
            raise ValueError(
                f"dt = {self.dt:g} with eta = {self.eta:g} gives eta dt = "
                f"{self.eta * self.dt:.3g} > {MAX_EXPONENT:g}, where exp overflows; "
                "lower dt or eta"
            )
        pair = n_nodes if isinstance(n_nodes, tuple | list) else (n_nodes, n_nodes)
        if len(pair) != 2:
            raise ValueError(f"n_nodes must be an int or a pair (n_1, n_2), got {n_nodes!r}")
        n1, n2 = (check.integer_in_range("n_nodes", n, MIN_NODES, MAX_NODES) for n in pair)
        self.n_nodes = (n1, n2)
        self.dim = n1 * n2
        self._axes = (
            _axis(n1, plate.length_1, plate.boundary_1),
            _axis(n2, plate.length_2, plate.boundary_2),
        )
        self.nodes_1 = readonly(np.linspace(0.0, plate.length_1, n1))
        self.nodes_2 = readonly(np.linspace(0.0, plate.length_2, n2))
        a1, a2 = self._axes
        lam = self.eta - self.kappa * (a1.mu[:, None] + a2.mu[None, :])
        self._lambda = readonly(lam)
        self._decay = readonly(np.exp(lam * self.dt))
        self._gain = readonly(zoh_factor(lam, self.dt))
        self._loads: dict[tuple[float, float], np.ndarray] = {}
        self._projections: dict[tuple[int, int], np.ndarray] = {}

    def __repr__(self) -> str:
        return (
            f"PlateFiniteElementPlant(plate={self.plate!r}, kappa={self.kappa!r}, "
            f"eta={self.eta!r}, dt={self.dt!r}, n_nodes={self.n_nodes!r})"
        )

    # -- the matrices -------------------------------------------------------------------
    def matrices(self):
        r"""The Q1 mass and stiffness matrices on the free nodes, sparse.

        .. math::

            M = M_1 \otimes M_2, \qquad K = K_1 \otimes M_2 + M_1 \otimes K_2,

        each 1-D matrix restricted to its axis's free nodes. Returns ``(M, K, free)``:
        ``free`` are the indices, in the full state, of the free nodes.
        """
        a1, a2 = self._axes
        M1, K1 = (sp.csr_matrix(A[np.ix_(a1.free, a1.free)]) for A in (a1.mass, a1.stiffness))
        M2, K2 = (sp.csr_matrix(A[np.ix_(a2.free, a2.free)]) for A in (a2.mass, a2.stiffness))
        M = sp.kron(M1, M2, format="csr")
        K = (sp.kron(K1, M2) + sp.kron(M1, K2)).tocsr()
        free = (a1.free[:, None] * self.n_nodes[1] + a2.free[None, :]).ravel()
        return M, K, free

    def eigenvalues(self, n_modes: int) -> np.ndarray:
        r"""The ``n_modes`` largest eigenvalues :math:`\eta - \kappa(\mu^{(1)}_a + \mu^{(2)}_b)`
        of the semi-discrete operator, decreasing. They converge to
        :meth:`~workbench.modal.rectangle.Rectangle.eigenvalues` from below at
        :math:`O(h^2)`."""
        n = check.integer_at_least("n_modes", n_modes, 1)
        lam = np.sort(self._lambda.ravel())[::-1]
        if n > lam.size:
            raise ValueError(f"n_modes must be <= {lam.size} for this grid, got {n}")
        return lam[:n].copy()

    # -- coordinates --------------------------------------------------------------------
    def _to_modal(self, X: np.ndarray) -> np.ndarray:
        r""":math:`Y = V_1^T M_1 X M_2 V_2` on the free nodes; ``X`` (..., n_1, n_2)."""
        a1, a2 = self._axes
        Xf = X[..., a1.free[:, None], a2.free[None, :]]
        return a1.VtM @ Xf @ a2.VtM.T

    def _to_nodal(self, Y: np.ndarray) -> np.ndarray:
        r""":math:`X = V_1 Y V_2^T`, embedded in the full grid, shape (..., n_1 n_2)."""
        a1, a2 = self._axes
        X = np.zeros((*Y.shape[:-2], *self.n_nodes))
        X[..., a1.free[:, None], a2.free[None, :]] = a1.V @ Y @ a2.V.T
        return X.reshape(*Y.shape[:-2], self.dim)

    def _load(self, q1: float, q2: float) -> np.ndarray:
        r"""Modal load :math:`(V_1^T\psi^{(1)}(q_1)) (V_2^T\psi^{(2)}(q_2))^T` times the
        ZOH factor, (n_1f, n_2f); the last 512 positions are kept."""
        key = (q1, q2)
        G = self._loads.get(key)
        if G is None:
            a1, a2 = self._axes
            h1 = hat_matrix(np.array([q1]), a1.n_nodes, a1.length).toarray()[0]
            h2 = hat_matrix(np.array([q2]), a2.n_nodes, a2.length).toarray()[0]
            g1, g2 = a1.V.T @ h1[a1.free], a2.V.T @ h2[a2.free]
            G = readonly(self._gain * np.outer(g1, g2))
            if len(self._loads) >= 512:
                self._loads.pop(next(iter(self._loads)))
            self._loads[key] = G
        return G

    def _check_state(self, s) -> np.ndarray:
        s = check.array("s", s, np.shape(s))
        if s.ndim not in (1, 2) or s.shape[-1] != self.dim:
            raise ValueError(f"s must have shape ({self.dim},) or (T, {self.dim}), got {s.shape}")
        return s

    def _grid(self, s: np.ndarray) -> np.ndarray:
        return s.reshape(*s.shape[:-1], *self.n_nodes)

    # -- the plant ----------------------------------------------------------------------
    def initial_state(self, f: Callable) -> np.ndarray:
        r"""Nodal values of the :math:`L^2` projection of ``f(zeta_1, zeta_2)`` onto Q1.

        .. math::

            (M_1 \otimes M_2)_{ff}\,\mathbf{x}_f
                = \Big(\int f\,\psi^{(1)}_a \psi^{(2)}_b\,d\zeta\Big)_{(a, b) \in f},

        the integrals by the tensor Gauss–Legendre rule of the bar's elements
        (:func:`~workbench.plant.fem.element_gauss_rule`). ``f`` is called once with
        arrays ``zeta_1`` of shape (p_1, 1) and ``zeta_2`` of shape (1, p_2) and must
        return values broadcastable to (p_1, p_2) (a constant is fine).
        """
        if not callable(f):
            raise ArgumentTypeError("f must be a callable profile f(zeta_1, zeta_2)")
        a1, a2 = self._axes
        z1, w1 = element_gauss_rule(a1.n_nodes, a1.length)
        z2, w2 = element_gauss_rule(a2.n_nodes, a2.length)
        values = np.asarray(f(z1[:, None], z2[None, :]))
        F = check.array("f(zeta)", np.broadcast_to(values, (z1.size, z2.size)), (z1.size, z2.size))
        H1 = hat_matrix(z1, a1.n_nodes, a1.length)
        H2 = hat_matrix(z2, a2.n_nodes, a2.length)
        R = np.asarray(H1.T @ (H2.T @ (w1[:, None] * F * w2[None, :]).T).T)
        # y = V^T M x = V^T R on the free nodes (M x = R)
        Y = a1.V.T @ R[np.ix_(a1.free, a2.free)] @ a2.V
        return self._to_nodal(Y)

    def step(self, s, u: float, q) -> np.ndarray:
        """One exact zero-order-hold step of length ``dt``: input ``u`` held, actuator at ``q``."""
        s = self._check_state(s)
        if s.ndim != 1:
            raise ValueError(f"s must be one state of shape ({self.dim},), got {s.shape}")
        u = check.finite("u", u)
        q = self.plate.check_position("q", q)
        if q.ndim != 1:
            raise ValueError(f"q must be a single point (2,), got shape {q.shape}")
        Y = self._to_modal(self._grid(s))
        return self._to_nodal(self._decay * Y + u * self._load(float(q[0]), float(q[1])))

    def run(self, f: Callable, u, positions) -> PlateRun:
        r"""Simulate from the profile ``f`` with inputs ``u`` (T,) held over each step.

        ``positions`` is the actuator's point during each step, shape (T, 2), or one
        point (2,) for a fixed actuator. Returns a :class:`PlateRun` with the states at
        :math:`t_i = i h`, :math:`i = 0, \dots, T`. The steps run in the decoupled
        coordinates :math:`\mathbf{y}`; the nodal states are formed once at the end.
        """
        u = np.atleast_1d(check.array("u", u, np.shape(u)))
        if u.ndim != 1 or u.size == 0:
            raise ValueError(f"u must be a non-empty 1-D sequence of finite inputs, got {u!r}")
        q = self.plate.check_position("positions", positions)
        if q.ndim == 2 and q.shape != (u.size, 2):
            raise ValueError(
                f"positions must be one point (2,) or have shape ({u.size}, 2), got {q.shape}"
            )
        q = np.broadcast_to(q, (u.size, 2))
        check.within_budget(
            "u", 16.0 * (u.size + 1) * self.dim, f"{u.size + 1} states of {self.dim} nodes"
        )
        x0 = self.initial_state(f)
        Y = np.empty((u.size + 1, *self._decay.shape))
        Y[0] = self._to_modal(self._grid(x0))
        for i in range(u.size):
            Y[i + 1] = self._decay * Y[i] + u[i] * self._load(float(q[i, 0]), float(q[i, 1]))
        states = self._to_nodal(Y)
        states[0] = x0
        return PlateRun(
            plant=self,
            t=readonly(np.arange(u.size + 1) * self.dt),
            u=readonly(u.copy()),
            positions=readonly(np.array(q)),
            states=readonly(states),
        )

    # -- reading a state ----------------------------------------------------------------
    def profile(self, s, points) -> np.ndarray:
        r"""The bilinear field :math:`x_h(\zeta) = \sum_{ab} x_{ab}\psi_{ab}(\zeta)` at points.

        ``points`` (m, 2) or (2,). Shape (m,) for one state, (m, T) for stacked states
        (T, dim).
        """
        s = self._check_state(s)
        p = self.plate.check_position("points", points).reshape(-1, 2)
        a1, a2 = self._axes
        H1 = hat_matrix(p[:, 0], a1.n_nodes, a1.length).toarray()
        H2 = hat_matrix(p[:, 1], a2.n_nodes, a2.length).toarray()
        values = np.einsum("ma,...ab,mb->...m", H1, self._grid(s), H2)
        return values.T

    def point_value(self, s, zeta):
        r"""The point-state value :math:`x(\zeta)`: a float for one state, (T,) for (T, dim)."""
        zeta = self.plate.check_position("zeta", zeta)
        if zeta.ndim != 1:
            raise ValueError(f"zeta must be a single point (2,), got shape {zeta.shape}")
        v = self.profile(s, zeta)
        return float(v[0]) if v.ndim == 1 else v[0]

    def modal_coordinates(self, s, n_modes: int) -> np.ndarray:
        r"""Exact projections :math:`x_{jk} = \int x_h\,\phi_{jk}\,d\zeta` of the Q1 state.

        Separable: with the bar's exact P1 projections :math:`P^{(i)}_{na} = \int
        \phi^{(i)}_n \psi^{(i)}_a\,d\zeta_i`
        (:meth:`~workbench.plant.plants.FiniteElementPlant.modal_coordinates`),

        .. math::

            x_{jk} = \sum_{a, b} P^{(1)}_{ja}\, x_{ab}\, P^{(2)}_{kb}.

        Modes in the order of :meth:`~workbench.modal.rectangle.Rectangle.mode_indices`.
        Shape (n_modes,) for one state, (n_modes, T) for stacked states (T, dim).
        """
        s = self._check_state(s)
        jk = self.plate.mode_indices(n_modes)
        P = [self._projection(axis, jk[:, axis - 1]) for axis in (1, 2)]
        return np.einsum("ma,...ab,mb->m...", P[0], self._grid(s), P[1])

    def _projection(self, axis: int, index: np.ndarray) -> np.ndarray:
        """The bar's exact P1 projection rows of modes ``index`` along ``axis``."""
        bar = self.plate.axis(axis)
        first = int(bar.boundary == "dirichlet")
        n, n_modes = self.n_nodes[axis - 1], int(index.max()) - first + 1
        P = self._projections.get((axis, n_modes))
        if P is None:
            fem = FiniteElementPlant(bar, self.dt, n)  # the bar's own exact projection
            P = readonly(fem.modal_coordinates(np.eye(n), n_modes))
            self._projections[(axis, n_modes)] = P
        return P[index - first]

    def l2_norm(self, s):
        r"""Exact :math:`\|x_h\|_{L^2}`: :math:`\mathbf{x}^T (M_1 \otimes M_2) \mathbf{x}
        = \operatorname{tr}(X^T M_1 X M_2)`. A float, or (T,) for (T, dim)."""
        s = self._check_state(s)
        a1, a2 = self._axes
        X = self._grid(s)
        norm = np.sqrt(np.sum((a1.mass @ X) * (X @ a2.mass), axis=(-2, -1)))
        return float(norm) if s.ndim == 1 else norm


@dataclass(frozen=True)
class PlateRun:
    """A plate simulation of ``T`` steps (the plate's :class:`~workbench.plant.PlantRun`).

    Attributes
    ----------
    plant : PlateFiniteElementPlant
        The plant that produced the run (used to read the states).
    t : ndarray, shape (T+1,)
        Sample times :math:`t_i = i h`.
    u : ndarray, shape (T,)
        Input held over step i.
    positions : ndarray, shape (T, 2)
        The actuator's point held over step i.
    states : ndarray, shape (T+1, dim)
        Nodal values at the sample times.
    """

    plant: PlateFiniteElementPlant
    t: np.ndarray
    u: np.ndarray
    positions: np.ndarray
    states: np.ndarray

    def fields(self) -> np.ndarray:
        """The nodal values as grids, shape (T+1, n_1, n_2) (for heat maps)."""
        return self.states.reshape(-1, *self.plant.n_nodes)

    def modal_coordinates(self, n_modes: int) -> np.ndarray:
        """Projections onto the plate's first ``n_modes`` modes, shape (n_modes, T+1)."""
        return self.plant.modal_coordinates(self.states, n_modes)

    def point_values(self, zeta) -> np.ndarray:
        r"""Point values :math:`x(\zeta, t_i)`, shape (T+1,)."""
        return self.plant.point_value(self.states, zeta)

    def l2_norms(self) -> np.ndarray:
        r""":math:`\|x(\cdot, t_i)\|_{L^2}`, shape (T+1,)."""
        return self.plant.l2_norm(self.states)


__all__ = ["PlateFiniteElementPlant", "PlateRun"]
