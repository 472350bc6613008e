r"""High-fidelity plants: the "truth" that the 15-mode controller acts on (reading 10).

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

  A step is then one dense mat-vec (``"expm"``), or two thin ones without the modes
  that decay below 1e-30 within the step (``"eigh"``), plus two columns for the
  hat-function load.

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

The building blocks are in :mod:`workbench.plant.fem` (P1 matrices, hat functions,
quadrature), the interface every plant shares and :class:`PlantRun` in
:mod:`workbench.plant.interface`; the open-loop convergence study
(:func:`sweep_inputs`, :class:`ConvergenceStudy`, :func:`open_loop_study`) is in
:mod:`workbench.plant.convergence`. All are importable from :mod:`workbench.plant`.

Units as in :mod:`workbench.modal.galerkin`: positions in length units, times in time units.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from functools import cached_property

import numpy as np
import scipy.linalg as sla

from workbench.core import paper
from workbench.core import validate as check
from workbench.core.errors import ArgumentTypeError
from workbench.modal.galerkin import MAX_EXPONENT, check_project_budget, modal_model, zoh_factor
from workbench.modal.pde import ReactionDiffusion
from workbench.plant.fem import element_gauss_rule, hat_matrix, locate, p1_matrices
from workbench.plant.interface import Plant, readonly

INTEGRATORS = ("eigh", "expm")
#: A finite-element mode with :math:`e^{\lambda h}` below this vanishes within one step
#: (``"eigh"``; see :meth:`FiniteElementPlant._decaying_factors`).
DECAYED = 1e-30
MIN_NODES = 5
MAX_NODES = 2001


# -- the finite-element plant -----------------------------------------------------------
class FiniteElementPlant(Plant):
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
        dt: float = paper.SAMPLE_TIME,
        n_nodes: int = 401,
        integrator: str = "eigh",
    ) -> None:
        if not isinstance(pde, ReactionDiffusion):
            raise ArgumentTypeError(f"pde must be a ReactionDiffusion, got {type(pde).__name__}")
        if pde.domain is not None:
            raise ValueError(
                "pde must be on the bar (domain=None) for FiniteElementPlant; on the plate "
                f"use PlateFiniteElementPlant, got domain={pde.domain!r}"
            )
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
        self.nodes = readonly(np.linspace(0.0, pde.length, self.n_nodes))
        self.mass, self.stiffness = p1_matrices(self.n_nodes, pde.length)
        if pde.boundary == "dirichlet":
            self.free = np.arange(1, self.n_nodes - 1)
        else:
            self.free = np.arange(self.n_nodes)
        E, G = self._propagators()
        self._E = None if E is None else readonly(E)
        self._E_factors = self._decaying_factors() if E is None else None
        # Rows of G^T are the columns of G, contiguous: the load picks two of them.
        self._G_columns = readonly(np.ascontiguousarray(G.T))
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

    def _propagators(self) -> tuple[np.ndarray | None, np.ndarray]:
        r"""Embed :math:`e^{Ah}` and :math:`\Gamma M^{-1}` on the free nodes in (N, N) arrays.

        With ``"eigh"`` :math:`e^{Ah}` is not formed (None): :meth:`_decaying_factors`
        keeps it as thin factors instead.
        """
        idx = np.ix_(self.free, self.free)
        G = np.zeros((self.n_nodes, self.n_nodes))
        if self.integrator == "eigh":
            G[idx] = self._propagators_eigh()
            return None, G
        E_f, G_f = self._propagators_expm()
        E = np.zeros_like(G)
        E[idx], G[idx] = E_f, G_f
        return E, G

    def _propagators_eigh(self) -> np.ndarray:
        r"""With :math:`V^T M V = I`: :math:`\Gamma M^{-1} = V\,\frac{e^{\Lambda h} - 1}
        {\Lambda}\,V^T` (and :math:`e^{Ah} = V e^{\Lambda h} V^T M`, see
        :meth:`_decaying_factors`)."""
        mu, V = self._pencil
        lam = self.pde.eta - self.pde.kappa * mu
        return (V * zoh_factor(lam, self.dt)) @ V.T

    def _decaying_factors(self) -> tuple[np.ndarray, np.ndarray]:
        r""":math:`e^{Ah} = V e^{\Lambda h} V^T M` without the modes that vanish in one step.

        A mode with :math:`e^{\lambda h} <` :data:`DECAYED` (1e-30) carries less than
        1e-30 of the state into the next one, far below rounding, so it is dropped:
        :math:`e^{Ah} = L R` with :math:`L = V_r e^{\Lambda_r h}` (N, r) and
        :math:`R = V_r^T M` (r, N), embedded on the free nodes. At the paper's values
        (401 nodes, :math:`\kappa = 0.15`, h = 0.016) r = 54 of 401, so a step is two
        thin mat-vecs instead of one (401, 401) one, and the loop's cache keeps the MPC.
        """
        M, _ = self._free_matrices()
        mu, V = self._pencil
        e = np.exp((self.pde.eta - self.pde.kappa * mu) * self.dt)
        keep = e >= DECAYED
        L = np.zeros((self.n_nodes, int(keep.sum())))
        R = np.zeros((L.shape[1], self.n_nodes))
        L[self.free] = V[:, keep] * e[keep]
        R[:, self.free] = V[:, keep].T @ M
        return readonly(L), readonly(R)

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
        # the element holding q and q's local coordinate th in it, as in locate
        r = q * (self.n_nodes - 1) / self.pde.length
        j = min(max(math.floor(r), 0), self.n_nodes - 2)
        th = r - j
        G = self._G_columns
        if self._E is None:
            L, R = self._E_factors
            Es = L @ (R @ s)
        else:
            Es = self._E @ s
        return Es + (u * (1.0 - th)) * G[j] + (u * th) * G[j + 1]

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
            self._projections[n_modes] = readonly(np.ascontiguousarray(P))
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
        left, theta = locate(z, self.n_nodes, self.pde.length)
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
class ModalPlant(Plant):
    r"""The exact-ZOH modal model with many modes, used as a plant.

    Parameters
    ----------
    pde : ReactionDiffusion
        The PDE.
    dt : float
        Sample time :math:`h` > 0, in time units. Default 0.016.
    n_modes : int
        Number of modes kept, >= 1 and at most 2048 (the memory budget of the projection
        that gives the initial state; see :func:`~workbench.modal.galerkin.check_project_budget`).
        Default 200.

    Attributes
    ----------
    model : ModalModel
        The underlying :func:`~workbench.modal.galerkin.modal_model`. The state is its modal
        coordinate vector (``dim = n_modes``).
    """

    def __init__(
        self, pde: ReactionDiffusion, dt: float = paper.SAMPLE_TIME, n_modes: int = 200
    ) -> None:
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


__all__ = [
    "FiniteElementPlant",
    "ModalPlant",
    "Plant",
]
