r"""High-fidelity plants: the "truth" that the 15-mode controller acts on (DESIGN reading 10).

Two plants of the PDE (11), (13) with the moving point actuator
:math:`b_q = \delta(\zeta - q)` share one interface, so that the closed loop can use
either:

* :class:`FiniteElementPlant` — an independent solver. P1 (piecewise-linear) finite
  elements on a uniform grid of ``n_nodes`` nodes with the consistent mass matrix
  :math:`M` and stiffness matrix :math:`K`,

  .. math::

      M \dot{\mathbf{x}} = (\eta M - \kappa K)\,\mathbf{x} + \boldsymbol{\psi}(q)\, u,
      \qquad \psi_j(q) = \int_0^l \psi_j(\zeta)\,\delta(\zeta - q)\,d\zeta = \psi_j(q),

  where :math:`\psi_j` are the hat functions. The load of the Dirac actuator is exact:
  the two hats of the element that holds :math:`q`, evaluated at :math:`q`. Neumann
  conditions are natural (nothing to impose); Dirichlet conditions remove the two
  boundary nodes, whose values stay 0. Over each zero-order-hold step the semi-discrete
  system is integrated exactly,

  .. math::

      \mathbf{x}_{i+1} = e^{A h}\,\mathbf{x}_i
          + \Big(\int_0^h e^{A s}\,ds\Big) M^{-1} \boldsymbol{\psi}(q_i)\, u_i,
      \qquad A = M^{-1}(\eta M - \kappa K),

  so the plant has no time-stepping error at all, only the spatial error of the grid.
  Both matrices are computed once, either from the generalized eigendecomposition
  :math:`K V = M V \operatorname{diag}(\mu)`, :math:`V^T M V = I`
  (``integrator="eigh"``, the default, fast), or from the matrix exponential of the
  augmented matrix (``integrator="expm"``, a second, independent route that never
  inverts :math:`A`, which is singular when some :math:`\lambda = 0`):

  .. math::

      \exp\!\left(h \begin{bmatrix} A & M^{-1} \\ 0 & 0 \end{bmatrix}\right)
        = \begin{bmatrix} e^{A h} & \int_0^h e^{A s} ds\, M^{-1} \\ 0 & I \end{bmatrix}.

  A step is then one dense mat-vec plus two columns for the hat-function load.

* :class:`ModalPlant` — the same modal model as the controller, with many more modes
  (200 by default). It shares the exact eigenfunctions with the controller's model, so it
  cannot catch an error in them (the finite-element plant does); what it measures
  honestly is *truncation*: the input :math:`\delta(\zeta - q)` excites every mode
  equally, :math:`|B_n(q)| = |\phi_n(q)| \le \sqrt{2/l}`, and the modes the controller
  leaves out (spillover) shape the profile, the point value :math:`x(\zeta_c)` and, in
  closed loop, the modal state the controller measures.

A note on what the 15-mode model gets right: the modes decouple, so in open loop its 15
coordinates are *exactly* the first 15 coordinates of the PDE solution. Its error is the
part of the profile that lives in the neglected modes. The finite-element plant instead
carries an :math:`O(h^2)` error in every coordinate.

Units as in :mod:`workbench.galerkin`: positions in length units, times in time units.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import cached_property

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp

from . import _validate as check
from .errors import ArgumentTypeError
from .galerkin import (
    MAX_EXPONENT,
    ReactionDiffusion,
    check_project_budget,
    modal_model,
    zoh_factor,
)

INTEGRATORS = ("eigh", "expm")
MIN_NODES = 5
MAX_NODES = 2001
_GAUSS_ORDER = 6


# -- finite-element building blocks -----------------------------------------------------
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
    left, theta = _locate(np.atleast_1d(z), n_nodes, length)
    rows = np.repeat(np.arange(left.size), 2)
    cols = np.stack([left, left + 1], axis=1).ravel()
    vals = np.stack([1.0 - theta, theta], axis=1).ravel()
    return sp.csr_matrix((vals, (rows, cols)), shape=(left.size, n_nodes))


def _locate(z: np.ndarray, n_nodes: int, length: float) -> tuple[np.ndarray, np.ndarray]:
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


# -- the shared interface ---------------------------------------------------------------
class _Plant:
    """What both plants share: argument checks and :meth:`run`. Not public."""

    pde: ReactionDiffusion
    dt: float
    dim: int

    def _check_state(self, s) -> np.ndarray:
        s = check.array("s", s, np.shape(s))
        if s.ndim not in (1, 2) or s.shape[-1] != self.dim:
            raise ValueError(f"s must have shape ({self.dim},) or (T, {self.dim}), got {s.shape}")
        return s

    def _check_modes(self, n_modes) -> int:
        return check.integer_at_least("n_modes", n_modes, 1)

    def _sample(self, f: Callable, z: np.ndarray) -> np.ndarray:
        if not callable(f):
            raise ArgumentTypeError("f must be a callable profile f(z)")
        return check.array("f(z)", f(z), z.shape, allow_scalar=True)

    def point_value(self, s, zeta: float):
        r"""The point-state value :math:`x(\zeta) = \int_0^l \delta(\zeta - z)\,x(z)\,dz`.

        A float for a single state (dim,), shape (T,) for stacked states (T, dim).
        """
        zeta = self.pde.check_position("zeta", zeta)
        if zeta.ndim != 0:
            raise ValueError(f"zeta must be a single position, got shape {zeta.shape}")
        v = self.profile(s, zeta[None])
        return float(v[0]) if v.ndim == 1 else v[0]

    def step(self, s: np.ndarray, u: float, q: float) -> np.ndarray:
        """One exact zero-order-hold step of length ``dt``: input ``u`` held, actuator at ``q``."""
        s = self._check_state(s)
        if s.ndim != 1:
            raise ValueError(f"s must be one state of shape ({self.dim},), got {s.shape}")
        u = check.finite("u", u)
        q = self.pde.check_position("q", q)
        if q.ndim != 0:
            raise ValueError(f"q must be a single position, got shape {q.shape}")
        return self._step(s, u, float(q))

    def run(self, f: Callable, u, positions) -> PlantRun:
        r"""Simulate from the profile ``f`` with inputs ``u`` (T,) held over each step.

        ``positions`` is the actuator position during each step, shape (T,), or a float
        for a fixed actuator. Returns a :class:`PlantRun` with the states at
        :math:`t_i = i h`, :math:`i = 0, \dots, T`.
        """
        u = np.atleast_1d(check.array("u", u, np.shape(u)))
        if u.ndim != 1 or u.size == 0:
            raise ValueError(f"u must be a non-empty 1-D sequence of finite inputs, got {u!r}")
        q = self.pde.check_position("positions", positions)
        if q.ndim > 0 and q.shape != u.shape:
            raise ValueError(
                f"positions must be a float or have the shape of u {u.shape}, got {q.shape}"
            )
        q = np.broadcast_to(q, u.shape)
        states = np.empty((u.size + 1, self.dim))
        states[0] = self.initial_state(f)
        for i in range(u.size):
            states[i + 1] = self._step(states[i], float(u[i]), float(q[i]))
        return PlantRun(
            plant=self,
            t=_readonly(np.arange(u.size + 1) * self.dt),
            u=_readonly(u.copy()),
            positions=_readonly(np.array(q)),
            states=_readonly(states),
        )


def _readonly(a: np.ndarray) -> np.ndarray:
    a.flags.writeable = False
    return a


@dataclass(frozen=True)
class PlantRun:
    """A plant simulation of ``T`` steps.

    Attributes
    ----------
    plant : FiniteElementPlant or ModalPlant
        The plant that produced the run (used to read the states).
    t : ndarray, shape (T+1,)
        Sample times :math:`t_i = i h`, in time units.
    u : ndarray, shape (T,)
        Input held over step i (source strength, state × length / time).
    positions : ndarray, shape (T,)
        Actuator position held over step i, in length units.
    states : ndarray, shape (T+1, dim)
        Plant states at the sample times: nodal values or modal coordinates.
    """

    plant: FiniteElementPlant | ModalPlant
    t: np.ndarray
    u: np.ndarray
    positions: np.ndarray
    states: np.ndarray

    def modal_coordinates(self, n_modes: int) -> np.ndarray:
        """L2 projections onto the first ``n_modes`` eigenfunctions, shape (n_modes, T+1)."""
        return self.plant.modal_coordinates(self.states, n_modes)

    def profile(self, z) -> np.ndarray:
        """Profile values on the points ``z``, shape (len(z), T+1)."""
        return self.plant.profile(self.states, z)

    def point_values(self, zeta: float) -> np.ndarray:
        r"""Point values :math:`x(\zeta, t_i)`, shape (T+1,)."""
        return self.plant.point_value(self.states, zeta)

    def l2_norms(self) -> np.ndarray:
        r""":math:`\|x(\cdot, t_i)\|_{L^2(0,l)}`, shape (T+1,)."""
        return self.plant.l2_norm(self.states)


# -- the finite-element plant -----------------------------------------------------------
class FiniteElementPlant(_Plant):
    r"""P1 finite elements in space, exact matrix exponential over each ZOH step.

    Parameters
    ----------
    pde : ReactionDiffusion
        The PDE (Neumann or Dirichlet).
    dt : float
        Sample time :math:`h` > 0 of the zero-order hold, in time units. Default 0.016,
        the paper's.
    n_nodes : int
        Grid nodes, including both ends, in [5, 2001]. Default 401 (element size
        :math:`l/400`). The dense precomputation costs :math:`O(n^3)`: about 0.05 s at
        401 nodes with ``"eigh"``.
    integrator : {"eigh", "expm"}
        How :math:`e^{Ah}` and :math:`\int_0^h e^{As}ds\,M^{-1}` are computed (see the
        module docstring). Both are exact up to rounding; ``"expm"`` is slower and is
        kept as an independent check.

    Attributes
    ----------
    nodes : ndarray, shape (n_nodes,)
        Grid positions, in length units. The state is the vector of nodal values
        (``dim = n_nodes``); under Dirichlet conditions the two end values are 0.
    mass, stiffness : scipy.sparse matrix, shape (n_nodes, n_nodes)
        :math:`M` and :math:`K` of :func:`p1_matrices` on all nodes.
    free : ndarray of int
        Indices of the unknown nodes (all nodes, or the interior ones for Dirichlet).
    """

    def __init__(
        self,
        pde: ReactionDiffusion,
        dt: float = 0.016,
        n_nodes: int = 401,
        integrator: str = "eigh",
    ) -> None:
        if not isinstance(pde, ReactionDiffusion):
            raise ArgumentTypeError(f"pde must be a ReactionDiffusion, got {type(pde).__name__}")
        self.pde = pde
        self.dt = check.positive("dt", dt)
        check.integer_in_range("n_nodes", n_nodes, MIN_NODES, MAX_NODES)
        if pde.eta * self.dt > MAX_EXPONENT:  # every eigenvalue of the grid is <= eta
            raise ValueError(
                f"dt = {self.dt:g} with eta = {pde.eta:g} gives eta dt = {pde.eta * self.dt:.3g}"
                f" > {MAX_EXPONENT:g}, where exp(A dt) overflows; lower dt or eta"
            )
        check.one_of("integrator", integrator, INTEGRATORS)
        self.n_nodes = self.dim = int(n_nodes)
        self.integrator = integrator
        self.nodes = _readonly(np.linspace(0.0, pde.length, self.n_nodes))
        self.mass, self.stiffness = p1_matrices(self.n_nodes, pde.length)
        if pde.boundary == "dirichlet":
            self.free = np.arange(1, self.n_nodes - 1)
        else:
            self.free = np.arange(self.n_nodes)
        E, G = self._propagators()
        self._E = _readonly(E)
        # Rows of G^T are the columns of G, contiguous: the load picks two of them.
        self._G_columns = _readonly(np.ascontiguousarray(G.T))
        self._projections: dict[int, np.ndarray] = {}

    def __repr__(self) -> str:
        return (
            f"FiniteElementPlant(pde={self.pde!r}, dt={self.dt!r}, n_nodes={self.n_nodes}, "
            f"integrator={self.integrator!r})"
        )

    # -- precomputation ---------------------------------------------------------------
    def _free_matrices(self) -> tuple[np.ndarray, np.ndarray]:
        idx = np.ix_(self.free, self.free)
        return self.mass.toarray()[idx], self.stiffness.toarray()[idx]

    @cached_property
    def _pencil(self) -> tuple[np.ndarray, np.ndarray]:
        """Generalized eigenpairs ``(mu, V)`` of ``K V = M V diag(mu)``, ``V^T M V = I``."""
        M, K = self._free_matrices()
        return sla.eigh(K, M)

    def _propagators(self) -> tuple[np.ndarray, np.ndarray]:
        r"""Embed :math:`e^{Ah}` and :math:`\Gamma M^{-1}` on the free nodes in (N, N) arrays."""
        if self.integrator == "eigh":
            E_f, G_f = self._propagators_eigh()
        else:
            E_f, G_f = self._propagators_expm()
        E = np.zeros((self.n_nodes, self.n_nodes))
        G = np.zeros_like(E)
        idx = np.ix_(self.free, self.free)
        E[idx], G[idx] = E_f, G_f
        return E, G

    def _propagators_eigh(self) -> tuple[np.ndarray, np.ndarray]:
        r"""With :math:`V^T M V = I`: :math:`e^{Ah} = V e^{\Lambda h} V^T M` and
        :math:`\Gamma M^{-1} = V\,\frac{e^{\Lambda h} - 1}{\Lambda}\,V^T`."""
        M, _ = self._free_matrices()
        mu, V = self._pencil
        lam = self.pde.eta - self.pde.kappa * mu
        E = (V * np.exp(lam * self.dt)) @ (V.T @ M)
        G = (V * zoh_factor(lam, self.dt)) @ V.T
        return E, G

    def _propagators_expm(self) -> tuple[np.ndarray, np.ndarray]:
        """Top blocks of the exponential of the augmented matrix (no inverse of A)."""
        M, K = self._free_matrices()
        m = M.shape[0]
        M_inv = sla.cho_solve(sla.cho_factor(M), np.eye(m))
        A = self.pde.eta * np.eye(m) - self.pde.kappa * (M_inv @ K)
        aug = np.zeros((2 * m, 2 * m))
        aug[:m, :m], aug[:m, m:] = A, M_inv
        F = sla.expm(self.dt * aug)
        return F[:m, :m], F[:m, m:]

    # -- the interface ----------------------------------------------------------------
    def eigenvalues(self, n_modes: int) -> np.ndarray:
        r"""The ``n_modes`` largest eigenvalues :math:`\lambda^h_n = \eta - \kappa\mu^h_n` of
        the semi-discrete operator, where :math:`K v = \mu^h M v`. They converge to
        :math:`\lambda_n` from below at :math:`O(h^2)`."""
        n = self._check_modes(n_modes)
        mu, _ = self._pencil
        if n > mu.size:
            raise ValueError(f"n_modes must be <= {mu.size} for this grid, got {n}")
        return self.pde.eta - self.pde.kappa * mu[:n]

    def initial_state(self, f: Callable) -> np.ndarray:
        r"""Nodal values of the :math:`L^2` projection of the profile ``f`` onto the P1 space.

        .. math::

            M_{ff}\,\mathbf{x}_f = \Big(\int_0^l f\,\psi_j\,d\zeta\Big)_{j \in f},

        with :math:`f` the free nodes (Dirichlet end values are 0), and the integrals by
        Gauss–Legendre quadrature on each element. The projection is the best
        :math:`L^2` approximation in the grid's space, consistent with the Galerkin
        equations; nodal interpolation would be equally :math:`O(h^2)`.
        """
        z, w = element_gauss_rule(self.n_nodes, self.pde.length)
        rhs = hat_matrix(z, self.n_nodes, self.pde.length).T @ (w * self._sample(f, z))
        s = np.zeros(self.n_nodes)
        s[self.free] = sla.cho_solve(self._mass_factor, rhs[self.free])
        return s

    @cached_property
    def _mass_factor(self):
        return sla.cho_factor(self._free_matrices()[0])

    def _step(self, s: np.ndarray, u: float, q: float) -> np.ndarray:
        left, theta = _locate(np.array([q]), self.n_nodes, self.pde.length)
        j, th = int(left[0]), float(theta[0])
        load = (1.0 - th) * self._G_columns[j] + th * self._G_columns[j + 1]
        return self._E @ s + u * load

    def _projection(self, n_modes: int) -> np.ndarray:
        r"""Exact :math:`P_{nj} = \int_0^l \phi_n \psi_j\,d\zeta`, shape (n_modes, N).

        The hat :math:`\psi_j` is a triangle of half-width :math:`h` centred at
        :math:`z_j`, and :math:`\phi_n = s_n\cos(k_n\zeta + p)`, so (the odd part of the
        cosine about :math:`z_j` integrates to zero)

        .. math::

            P_{nj} = \phi_n(z_j)\, w_j\, \operatorname{sinc}^2\!\Big(\frac{k_n h}{2}\Big),
            \qquad w_j = h \text{ inside}, \quad w_j = h/2 \text{ at the Neumann ends},

        with :math:`\operatorname{sinc}(s) = \sin(s)/s`. This holds for every :math:`n`,
        also for modes the grid cannot resolve. Under Dirichlet conditions the end columns
        are 0 (the end values are 0).
        """
        if n_modes not in self._projections:
            h = self.pde.length / (self.n_nodes - 1)
            k = self.pde.wavenumbers(n_modes) * np.pi / self.pde.length
            weight = np.zeros(self.n_nodes)
            weight[self.free] = h
            if self.pde.boundary == "neumann":
                weight[[0, -1]] = h / 2
            taper = np.sinc(k * h / (2 * np.pi)) ** 2
            phi = self.pde.eigenfunctions(n_modes, self.nodes)
            P = (phi * weight[:, None] * taper[None, :]).T
            self._projections[n_modes] = _readonly(np.ascontiguousarray(P))
        return self._projections[n_modes]

    def modal_coordinates(self, s, n_modes: int) -> np.ndarray:
        r"""Projections :math:`x_n = \int_0^l x_h(\zeta)\,\phi_n(\zeta)\,d\zeta` of the P1 state.

        Exact (closed form, see :meth:`_projection`) for every mode. Shape (n_modes,) for
        one state, (n_modes, T) for stacked states (T, dim).
        """
        s = self._check_state(s)
        P = self._projection(self._check_modes(n_modes))
        return P @ s.T

    def profile(self, s, z) -> np.ndarray:
        r"""Piecewise-linear profile :math:`x_h(z) = \sum_j x_j \psi_j(z)`.

        Shape (len(z),) for one state, (len(z), T) for stacked states (T, dim).
        """
        s = self._check_state(s)
        z = np.atleast_1d(self.pde.check_position("z", z))
        left, theta = _locate(z, self.n_nodes, self.pde.length)
        values = s[..., left] * (1.0 - theta) + s[..., left + 1] * theta
        return values.T

    def l2_norm(self, s):
        r"""Exact :math:`\|x_h\|_{L^2(0,l)}` of the P1 state, element by element.

        .. math::

            \|x_h\|^2 = \mathbf{x}^T M \mathbf{x}
                = \frac{h}{3}\sum_{e} \left(x_e^2 + x_e x_{e+1} + x_{e+1}^2\right).
        """
        s = self._check_state(s)
        a, b = s[..., :-1], s[..., 1:]
        h = self.pde.length / (self.n_nodes - 1)
        norm = np.sqrt(h / 3.0 * np.sum(a * a + a * b + b * b, axis=-1))
        return float(norm) if s.ndim == 1 else norm


# -- the many-mode modal plant ----------------------------------------------------------
class ModalPlant(_Plant):
    r"""The exact-ZOH modal model with many modes, used as a plant.

    Parameters
    ----------
    pde : ReactionDiffusion
        The PDE.
    dt : float
        Sample time :math:`h` > 0, in time units. Default 0.016.
    n_modes : int
        Number of modes kept, >= 1 and at most 2048 (the memory budget of the projection
        that gives the initial state; see :func:`~workbench.galerkin.check_project_budget`).
        Default 200.

    Attributes
    ----------
    model : ModalModel
        The underlying :func:`~workbench.galerkin.modal_model`. The state is its modal
        coordinate vector (``dim = n_modes``).
    """

    def __init__(self, pde: ReactionDiffusion, dt: float = 0.016, n_modes: int = 200) -> None:
        self.model = modal_model(pde, n_modes, dt)
        check_project_budget(n_modes)  # the initial state is a projection onto n_modes
        self.pde, self.dt = pde, float(dt)
        self.n_modes = self.dim = int(n_modes)

    def __repr__(self) -> str:
        return f"ModalPlant(pde={self.pde!r}, dt={self.dt!r}, n_modes={self.n_modes})"

    def initial_state(self, f: Callable) -> np.ndarray:
        r"""Modal coordinates :math:`x_n = (f, \phi_n)`, by :meth:`ModalModel.project`."""
        return self.model.project(f)

    def _step(self, s: np.ndarray, u: float, q: float) -> np.ndarray:
        return self.model.step(s, u, q)

    def modal_coordinates(self, s, n_modes: int) -> np.ndarray:
        """The first ``n_modes`` coordinates: (n_modes,), or (n_modes, T) for (T, dim)."""
        s = self._check_state(s)
        n = self._check_modes(n_modes)
        if n > self.n_modes:
            raise ValueError(f"n_modes must be <= the plant's {self.n_modes} modes, got {n}")
        return s[..., :n].T.copy()

    def profile(self, s, z) -> np.ndarray:
        r""":math:`\sum_n x_n\phi_n(z)`: shape (len(z),), or (len(z), T) for (T, dim)."""
        s = self._check_state(s)
        z = np.atleast_1d(self.pde.check_position("z", z))
        return self.model.basis(z) @ s.T

    def l2_norm(self, s):
        r""":math:`\|x\|_{L^2} = (\sum_n x_n^2)^{1/2}` by Parseval (orthonormal basis)."""
        s = self._check_state(s)
        norm = np.linalg.norm(s, axis=-1)
        return float(norm) if s.ndim == 1 else norm


Plant = FiniteElementPlant | ModalPlant


# -- the open-loop convergence study ----------------------------------------------------
def sweep_inputs(
    steps: int = 150,
    dt: float = 0.016,
    amplitude: float = 9.0,
    start: float = 0.1,
    end: float = 0.9,
) -> tuple[np.ndarray, np.ndarray]:
    r"""An open-loop test signal: a smooth bounded input and an actuator sweeping the bar.

    .. math::

        u_i = a \sin\!\big(3\pi\, i / T\big), \qquad
        q_i = q_\text{start} + (q_\text{end} - q_\text{start})\, \frac{i}{T - 1},
        \qquad i = 0, \dots, T - 1,

    so :math:`|u_i| \le a` (the paper's bound is 9) and the actuator moves every step.
    Returns ``(u, positions)``, each of shape (steps,).
    """
    T = check.integer_at_least("steps", steps, 2)
    check.positive("dt", dt)
    check.finite("amplitude", amplitude)
    check.finite("start", start)
    check.finite("end", end)
    i = np.arange(T)
    return amplitude * np.sin(3 * np.pi * i / T), start + (end - start) * i / (T - 1)


def _fit_rate(x: np.ndarray, err: np.ndarray) -> float:
    """Least-squares slope of log(err) against log(x) (the observed convergence order)."""
    return float(np.polyfit(np.log(x), np.log(err), 1)[0])


@dataclass(frozen=True)
class ConvergenceStudy:
    r"""Open-loop agreement of the modal models and the finite-element plant.

    All errors are the maximum over the sample times :math:`t_0, \dots, t_T`.

    Attributes
    ----------
    t : ndarray, shape (T+1,)
        Sample times, in time units.
    u, positions : ndarray, shape (T,)
        The input and actuator path used.
    scale : float
        :math:`\max_i \|x(\cdot, t_i)\|_{L^2}` of the reference, to read errors relatively.
    mode_counts : ndarray of int
        Numbers of modes N of the modal models compared.
    mode_l2_error : ndarray
        :math:`\|x_N - x_\text{FE}\|_{L^2}` against the finest finite-element plant.
    mode_tail : ndarray
        :math:`\|x_N - x_\text{ref}\|_{L^2}` against the ``reference_modes``-mode series
        (Parseval: the norm of the neglected coordinates; it shares the eigenfunctions).
    mode_point_error : ndarray
        :math:`|x_N(\zeta_c) - x_\text{FE}(\zeta_c)|` at the constraint point.
    node_counts : ndarray of int
        Grids of the finite-element plants compared.
    node_modal_error : ndarray
        Euclidean error of the first ``n_compare`` modal coordinates of the plant against
        the exact ones (those of the ``n_compare``-mode model, exact in open loop).
    node_l2_error : ndarray
        :math:`\|x_h - x_\text{ref}\|_{L^2}` against the ``reference_modes``-mode series.
    n_compare, reference_modes : int
        The controller's number of modes, and the size of the series reference.
    constraint_point : float
        :math:`\zeta_c`, in length units.
    z : ndarray, shape (n_z,)
        Grid of the stored profiles, in length units.
    reference_profile, model_profile : ndarray, shape (n_z, T+1)
        Profiles of the finest finite-element plant and of the ``n_compare``-mode model.
    """

    t: np.ndarray
    u: np.ndarray
    positions: np.ndarray
    scale: float
    mode_counts: np.ndarray
    mode_l2_error: np.ndarray
    mode_tail: np.ndarray
    mode_point_error: np.ndarray
    node_counts: np.ndarray
    node_modal_error: np.ndarray
    node_l2_error: np.ndarray
    n_compare: int
    reference_modes: int
    constraint_point: float
    z: np.ndarray
    reference_profile: np.ndarray
    model_profile: np.ndarray

    @property
    def mode_rate(self) -> float:
        """Observed order of the truncation error in N (about -1.5 for a point actuator)."""
        return _fit_rate(self.mode_counts, self.mode_tail)

    @property
    def spacing(self) -> np.ndarray:
        """Element sizes h of the finite-element grids, in length units."""
        return self.z[-1] / (self.node_counts - 1)

    @property
    def node_modal_rate(self) -> float:
        """Observed order in the element size h of the modal-coordinate error (about 2)."""
        return _fit_rate(self.spacing, self.node_modal_error)

    @property
    def node_l2_rate(self) -> float:
        """Observed order in h of the L2 profile error (1.5 with the actuator off the nodes)."""
        return _fit_rate(self.spacing, self.node_l2_error)

    def table(self) -> str:
        """The two convergence tables as plain text (modes, then grids)."""
        nodes = int(self.node_counts[-1])
        lines = [
            f"Modal models vs the finite-element plant ({nodes} nodes) and the "
            f"{self.reference_modes}-mode series; max over t, max ||x|| = {self.scale:.4g}",
            f"{'modes':>6} {'L2 vs FE':>11} {'L2 vs series':>13} {'relative':>10} "
            f"{'|x(zc)| err':>12}",
        ]
        for row in zip(
            self.mode_counts,
            self.mode_l2_error,
            self.mode_tail,
            self.mode_point_error,
            strict=True,
        ):
            N, e, tail, pe = row
            lines.append(
                f"{N:>6d} {e:>11.3e} {tail:>13.3e} {tail / self.scale:>10.2e} {pe:>12.3e}"
            )
        lines.append(f"observed order in N: {self.mode_rate:.2f}")
        lines.append("")
        lines.append(
            f"Finite-element plants vs the exact first {self.n_compare} modal coordinates "
            f"and the {self.reference_modes}-mode series"
        )
        lines.append(f"{'nodes':>6} {'h':>9} {'modal err':>11} {'L2 err':>11}")
        for N, h, em, el in zip(
            self.node_counts, self.spacing, self.node_modal_error, self.node_l2_error, strict=True
        ):
            lines.append(f"{N:>6d} {h:>9.2e} {em:>11.3e} {el:>11.3e}")
        lines.append(
            f"observed order in h: modal {self.node_modal_rate:.2f}, L2 {self.node_l2_rate:.2f}"
        )
        return "\n".join(lines)


def open_loop_study(
    pde: ReactionDiffusion,
    dt: float = 0.016,
    steps: int = 150,
    f: Callable | None = None,
    mode_counts: tuple[int, ...] = (5, 10, 15, 30, 60, 120, 200),
    node_counts: tuple[int, ...] = (51, 101, 201, 401, 801),
    n_compare: int = 15,
    reference_modes: int = 2000,
    constraint_point: float = 0.41,
    n_z: int = 201,
) -> ConvergenceStudy:
    r"""Run the modal models and the finite-element plants on one open-loop experiment.

    The input and the sweeping actuator come from :func:`sweep_inputs`; the initial
    profile ``f`` defaults to the paper's :math:`\sin(\pi\zeta)`. Errors are measured as

    .. math::

        \|x_a - x_b\|_{L^2}^2 = \|x_a\|^2 - 2\,(x_a, x_b) + \|x_b\|^2,

    with the exact P1 norms and projections of :class:`FiniteElementPlant`, and
    Parseval's identity for modal states. The largest ``node_counts`` entry is the
    finite-element reference. With many nodes this takes a few seconds (the dense
    precomputation is :math:`O(n^3)`).
    """
    l = pde.length
    f = (lambda z: np.sin(np.pi * z / l)) if f is None else f
    u, q = sweep_inputs(steps, dt, start=0.1 * l, end=0.9 * l)
    zeta_c = float(pde.check_position("constraint_point", constraint_point))
    mode_counts = np.array(sorted(mode_counts), dtype=int)
    node_counts = np.array(sorted(node_counts), dtype=int)
    if reference_modes < max(mode_counts[-1], n_compare):
        raise ValueError(
            f"reference_modes must be >= the largest mode count {mode_counts[-1]} "
            f"and n_compare {n_compare}, got {reference_modes}"
        )

    series = ModalPlant(pde, dt, reference_modes).run(f, u, q).states.T  # (R, T+1)
    fe = {int(N): FiniteElementPlant(pde, dt, int(N)).run(f, u, q) for N in node_counts}
    ref = fe[int(node_counts[-1])]
    ref_norm2 = ref.l2_norms() ** 2

    mode_l2, mode_tail, mode_point = [], [], []
    for N in mode_counts:
        model = modal_model(pde, int(N), dt)
        X = model.simulate(model.project(f), u, q)
        cross = np.sum(ref.modal_coordinates(int(N)) * X, axis=0)
        mode_l2.append(np.sqrt(np.maximum(ref_norm2 - 2 * cross + np.sum(X**2, 0), 0)).max())
        tail2 = np.sum((X - series[:N]) ** 2, 0) + np.sum(series[N:] ** 2, 0)
        mode_tail.append(np.sqrt(tail2).max())
        mode_point.append(
            np.abs(model.point_functional(zeta_c) @ X - ref.point_values(zeta_c)).max()
        )

    compare = modal_model(pde, n_compare, dt)
    exact = compare.simulate(compare.project(f), u, q)
    node_modal, node_l2 = [], []
    for N in node_counts:
        run = fe[int(N)]
        node_modal.append(np.linalg.norm(run.modal_coordinates(n_compare) - exact, axis=0).max())
        cross = np.sum(run.modal_coordinates(reference_modes) * series, axis=0)
        sq = run.l2_norms() ** 2 - 2 * cross + np.sum(series**2, 0)
        node_l2.append(np.sqrt(np.maximum(sq, 0.0)).max())

    z = np.linspace(0.0, l, n_z)
    return ConvergenceStudy(
        t=ref.t,
        u=ref.u,
        positions=ref.positions,
        scale=float(np.sqrt(ref_norm2.max())),
        mode_counts=mode_counts,
        mode_l2_error=np.array(mode_l2),
        mode_tail=np.array(mode_tail),
        mode_point_error=np.array(mode_point),
        node_counts=node_counts,
        node_modal_error=np.array(node_modal),
        node_l2_error=np.array(node_l2),
        n_compare=int(n_compare),
        reference_modes=int(reference_modes),
        constraint_point=zeta_c,
        z=z,
        reference_profile=ref.profile(z),
        model_profile=compare.profile(exact, z),
    )


__all__ = [
    "ConvergenceStudy",
    "FiniteElementPlant",
    "ModalPlant",
    "Plant",
    "PlantRun",
    "open_loop_study",
    "sweep_inputs",
    "element_gauss_rule",
    "hat_matrix",
    "p1_matrices",
]
