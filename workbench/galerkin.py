r"""Galerkin modal reduction of the reaction-diffusion PDE (paper §II-B, §II-C).

The PDE (11), (13) on :math:`0 \le \zeta \le l`,

.. math::

    \frac{\partial x}{\partial t} = \kappa \frac{\partial^2 x}{\partial \zeta^2}
        + \eta x + \delta(\zeta - q(t))\, u(t),
    \qquad \frac{\partial x}{\partial \zeta}\Big|_{0} = 0 = \frac{\partial x}{\partial \zeta}\Big|_{l},

has the self-adjoint operator :math:`\mathcal{A}\phi = \kappa \phi'' + \eta\phi` (17). Its
eigenfunctions are orthonormal in :math:`L^2(0, l)`:

* Neumann (13): :math:`\phi_0 = 1/\sqrt{l}`, :math:`\phi_n = \sqrt{2/l}\cos(n\pi\zeta/l)`,
  :math:`n = 0, 1, \dots`
* Dirichlet: :math:`\phi_n = \sqrt{2/l}\sin(n\pi\zeta/l)`, :math:`n = 1, 2, \dots`

with eigenvalues :math:`\lambda_n = \eta - \kappa (n\pi/l)^2`. Writing
:math:`x(\zeta, t) = \sum_n x_n(t)\phi_n(\zeta)` and projecting gives the decoupled modal
system

.. math::

    \dot x_n = \lambda_n x_n + B_n(q)\, u, \qquad B_n(q) = (\phi_n, b_q) = \phi_n(q),

and its exact zero-order-hold discretization with sample time :math:`h`,

.. math::

    x_n(i+1) = e^{\lambda_n h} x_n(i) + \frac{e^{\lambda_n h} - 1}{\lambda_n} B_n(q_i)\, u(i),

where :math:`(e^{\lambda h} - 1)/\lambda` is read as :math:`h` when :math:`\lambda = 0`.
The first ``n_unstable`` modes (:math:`\lambda_n \ge 0`) form the slow subsystem
:math:`x_s` of (23); the rest form the stable fast subsystem :math:`x_f`.

Remark 1 of the paper, in modal terms: the actuator at :math:`q` reaches mode :math:`n`
only if :math:`B_n(q) = \phi_n(q) \ne 0`. For Neumann conditions
:math:`\phi_1(l/2) = 0`, so an actuator in the middle of the bar cannot steer the first
cosine mode, which is unstable for the paper's :math:`\kappa, \eta`.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import cvxpy as cp
import numpy as np

from . import _validate as check

BOUNDARIES = ("neumann", "dirichlet")
ACTUATOR_SHAPES = ("point", "box", "bump")


@dataclass(frozen=True)
class ReactionDiffusion:
    r"""The linear parabolic PDE (11) with its boundary conditions.

    Parameters
    ----------
    kappa : float
        Diffusivity :math:`\kappa` > 0, in length² per time unit.
    eta : float
        Reaction (growth) rate :math:`\eta`, in 1 per time unit. Large :math:`\eta`
        makes low modes unstable.
    length : float
        Length :math:`l` > 0 of the bar, in length units. Default 1.
    boundary : {"neumann", "dirichlet"}
        Boundary conditions. ``"neumann"`` is the paper's (13), zero flux at both ends.
    """

    kappa: float
    eta: float
    length: float = 1.0
    boundary: str = "neumann"

    def __post_init__(self) -> None:
        check.positive("kappa", self.kappa)
        check.finite("eta", self.eta)
        check.positive("length", self.length)
        if self.boundary not in BOUNDARIES:
            raise ValueError(f"boundary must be one of {BOUNDARIES}, got {self.boundary!r}")

    def wavenumbers(self, n_modes: int) -> np.ndarray:
        """Mode indices n of the first ``n_modes`` eigenfunctions (0, 1, … or 1, 2, …)."""
        first = 0 if self.boundary == "neumann" else 1
        return np.arange(first, first + n_modes)

    def eigenvalues(self, n_modes: int) -> np.ndarray:
        r"""The first ``n_modes`` eigenvalues :math:`\lambda_n = \eta - \kappa (n\pi/l)^2`."""
        n = self.wavenumbers(n_modes)
        return self.eta - self.kappa * (n * np.pi / self.length) ** 2

    def eigenfunctions(self, n_modes: int, z) -> np.ndarray:
        """Values of the first ``n_modes`` orthonormal eigenfunctions, shape (len(z), n)."""
        z = np.atleast_1d(np.asarray(z, dtype=float))
        n = self.wavenumbers(n_modes)
        arg = np.outer(z, n * np.pi / self.length)
        scale = np.sqrt(2.0 / self.length)
        if self.boundary == "dirichlet":
            return scale * np.sin(arg)
        phi = scale * np.cos(arg)
        phi[:, n == 0] = 1.0 / np.sqrt(self.length)
        return phi

    def check_position(self, name: str, q) -> np.ndarray:
        """Return positions as an array, or raise if any lies outside [0, l]."""
        arr = np.asarray(q, dtype=float)
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"{name} must be finite, got {q!r}")
        if np.any(arr < 0.0) or np.any(arr > self.length):
            raise ValueError(f"{name} must lie in the domain [0, {self.length:g}], got {q!r}")
        return arr


def _gauss_rule(length: float, panels: int = 128, order: int = 8):
    """Composite Gauss–Legendre nodes and weights on [0, length]."""
    xi, wi = np.polynomial.legendre.leggauss(order)
    edges = np.linspace(0.0, length, panels + 1)
    half = 0.5 * np.diff(edges)
    mid = 0.5 * (edges[:-1] + edges[1:])
    nodes = (mid[:, None] + half[:, None] * xi[None, :]).ravel()
    weights = (half[:, None] * wi[None, :]).ravel()
    return nodes, weights


def zoh_factor(eigenvalues: np.ndarray, dt: float) -> np.ndarray:
    r"""Exact ZOH input factor :math:`\int_0^h e^{\lambda s}\,ds = (e^{\lambda h} - 1)/\lambda`.

    Uses ``expm1`` so that it is accurate for small :math:`|\lambda h|`, and equals
    :math:`h` exactly at :math:`\lambda = 0`.
    """
    lam = np.asarray(eigenvalues, dtype=float)
    z = lam * dt
    out = np.full_like(z, dt)
    nz = z != 0.0
    out[nz] = np.expm1(z[nz]) / lam[nz]
    return out


@dataclass(frozen=True)
class ModalModel:
    r"""The ``n_modes``-mode Galerkin model of a :class:`ReactionDiffusion` PDE, sampled at ``dt``.

    Build it with :func:`modal_model`. All arrays are indexed by mode, slow modes first.

    Attributes
    ----------
    pde : ReactionDiffusion
        The PDE this model reduces.
    n_modes : int
        Number of modes n.
    dt : float
        Sample time h of the discretization, in time units.
    actuator : {"point", "box", "bump"}
        Shape of the actuator footprint :math:`b_q(\zeta)`; ``"point"`` is the paper's
        :math:`\delta(\zeta - q)`.
    actuator_width : float
        Width of a ``"box"`` or ``"bump"`` footprint, in length units.
    """

    pde: ReactionDiffusion
    n_modes: int
    dt: float
    actuator: str = "point"
    actuator_width: float = 0.0

    def __post_init__(self) -> None:
        check.integer_at_least("n_modes", self.n_modes, 1)
        check.positive("dt", self.dt)
        if self.actuator not in ACTUATOR_SHAPES:
            raise ValueError(f"actuator must be one of {ACTUATOR_SHAPES}, got {self.actuator!r}")
        if self.actuator == "point":
            if self.actuator_width != 0.0:
                raise ValueError("actuator_width must be 0 for a point actuator")
        else:
            check.in_interval("actuator_width", self.actuator_width, 0.0, self.pde.length)
            if self.actuator_width <= 0.0:
                raise ValueError(
                    f"actuator_width must be > 0 for a {self.actuator!r} actuator, "
                    f"got {self.actuator_width!r}"
                )

    # -- continuous-time model ------------------------------------------------------
    @cached_property
    def eigenvalues(self) -> np.ndarray:
        r"""Continuous-time eigenvalues :math:`\lambda_n`, shape (n,), in decreasing order."""
        return self.pde.eigenvalues(self.n_modes)

    @cached_property
    def n_unstable(self) -> int:
        r"""Number of slow modes, those with :math:`\lambda_n \ge 0` (the :math:`x_s` of (23))."""
        return int(np.count_nonzero(self.eigenvalues >= 0.0))

    @property
    def slow(self) -> slice:
        """Index slice of the slow (unstable) modes x_s."""
        return slice(0, self.n_unstable)

    @property
    def fast(self) -> slice:
        """Index slice of the fast (stable) modes x_f."""
        return slice(self.n_unstable, self.n_modes)

    def basis(self, z) -> np.ndarray:
        r"""Eigenfunction values :math:`\phi_n(z)`, shape (len(z), n)."""
        return self.pde.eigenfunctions(self.n_modes, z)

    def point_functional(self, zeta) -> np.ndarray:
        r"""Row vector :math:`S_n = \phi_n(\zeta_c)` of the point functional
        :math:`x(\zeta_c) = \int \delta(\zeta_c - \zeta) x\, d\zeta` in (5) and (15).

        Also serves a point sensor :math:`c_d = \delta(\zeta - \zeta_d)` of (12).
        Shape (n,) for a scalar ``zeta``, (len(zeta), n) otherwise.
        """
        z = self.pde.check_position("constraint_point", zeta)
        S = self.basis(z)
        return S[0] if z.ndim == 0 else S

    def input_vector(self, q) -> np.ndarray:
        r"""Modal input vector :math:`B_n(q) = (\phi_n, b_q)` for the actuator at ``q``.

        For the paper's point actuator :math:`b_q = \delta(\zeta - q)` this is
        :math:`\phi_n(q)`. A ``"box"`` footprint is :math:`1/w` on
        :math:`[q - w/2, q + w/2]` (clipped to the domain and renormalized to unit
        integral); a ``"bump"`` is the smooth :math:`\cos^2` bump of the same support,
        also of unit integral. Shape (n,) for a scalar ``q``, (len(q), n) otherwise.
        """
        q = self.pde.check_position("position", q)
        scalar = q.ndim == 0
        q = np.atleast_1d(q)
        if self.actuator == "point":
            B = self.basis(q)
        else:
            B = np.stack([self._footprint_vector(qi) for qi in q])
        return B[0] if scalar else B

    def _footprint_vector(self, q: float) -> np.ndarray:
        """(φ_n, b_q) for a finite-width footprint, by Gauss–Legendre on its support."""
        w, l = self.actuator_width, self.pde.length
        lo, hi = max(0.0, q - w / 2), min(l, q + w / 2)
        xi, wi = np.polynomial.legendre.leggauss(64)
        z = 0.5 * (lo + hi) + 0.5 * (hi - lo) * xi
        wz = 0.5 * (hi - lo) * wi
        if self.actuator == "box":
            shape = np.ones_like(z)
        else:
            shape = np.cos(np.pi * (z - q) / w) ** 2
        shape = shape / np.sum(wz * shape)
        return (wz * shape) @ self.basis(z)

    # -- discrete-time model ----------------------------------------------------------
    @cached_property
    def A(self) -> np.ndarray:
        r"""Diagonal of the exact discrete dynamics :math:`\tilde{A} = e^{\lambda_n h}`, shape (n,)."""
        return np.exp(self.eigenvalues * self.dt)

    @cached_property
    def input_gain(self) -> np.ndarray:
        r"""ZOH input factor :math:`(e^{\lambda_n h} - 1)/\lambda_n`, shape (n,)."""
        return zoh_factor(self.eigenvalues, self.dt)

    def B(self, q) -> np.ndarray:
        r"""Discrete input vectors :math:`\tilde{B}(q) = \frac{e^{\lambda h}-1}{\lambda} B(q)`.

        Shape (n,) for a scalar ``q``; (n, len(q)) for a sequence, one column per step.
        """
        Bq = self.input_vector(q)
        return (Bq * self.input_gain).T

    def step(self, x: np.ndarray, u: float, q: float) -> np.ndarray:
        """One exact ZOH step of the modal model from state ``x`` with input ``u`` at ``q``."""
        return self.A * x + self.B(q) * u

    def simulate(self, x0: np.ndarray, u, positions) -> np.ndarray:
        """Modal states for a piecewise-constant input, shape (n, len(u) + 1).

        ``positions[i]`` is the actuator position held during step i.
        """
        u = np.asarray(u, dtype=float)
        Bd = self.B(np.broadcast_to(np.asarray(positions, dtype=float), u.shape))
        X = np.empty((self.n_modes, u.size + 1))
        X[:, 0] = x0
        for i in range(u.size):
            X[:, i + 1] = self.A * X[:, i] + Bd[:, i] * u[i]
        return X

    # -- projection and reconstruction ---------------------------------------------
    def project(self, f) -> np.ndarray:
        r"""Modal coordinates :math:`x_n = \int_0^l f(\zeta)\phi_n(\zeta)\,d\zeta` of a profile.

        ``f`` is a callable of the position. The integral uses composite Gauss–Legendre
        quadrature (128 panels of 8 points), exact for polynomials of degree 15 on each
        panel, so smooth profiles are projected to near machine precision.
        """
        if not callable(f):
            raise ValueError("f must be a callable profile f(z)")
        z, w = _gauss_rule(self.pde.length)
        values = np.asarray(f(z), dtype=float)
        if values.shape != z.shape:
            raise ValueError(f"f(z) must return an array shaped like z, got {values.shape}")
        return (w * values) @ self.basis(z)

    def profile(self, x, z) -> np.ndarray:
        r"""Profile values :math:`\sum_n x_n \phi_n(z)`.

        ``x`` has shape (n,) or (n, T); the result has shape (len(z),) or (len(z), T).
        """
        x = np.asarray(x, dtype=float)
        if x.shape[0] != self.n_modes:
            raise ValueError(f"x must have {self.n_modes} modal coordinates, got shape {x.shape}")
        return self.basis(z) @ x


def modal_model(
    pde: ReactionDiffusion,
    n_modes: int,
    dt: float,
    actuator: str = "point",
    actuator_width: float = 0.0,
) -> ModalModel:
    """Build the ``n_modes``-mode Galerkin model of ``pde`` with ZOH sample time ``dt``.

    See :class:`ModalModel`. ``actuator`` selects the footprint of the actuator:
    ``"point"`` (the paper's Dirac delta), ``"box"`` or ``"bump"`` of ``actuator_width``.
    """
    if not isinstance(pde, ReactionDiffusion):
        raise ValueError(f"pde must be a ReactionDiffusion, got {type(pde).__name__}")
    return ModalModel(pde, n_modes, dt, actuator, actuator_width)


def dynamics_constraints(
    model: ModalModel, x: cp.Variable, u: cp.Variable, B: cp.Parameter
) -> list[cp.Constraint]:
    r"""The reduced dynamics (29a)–(29b) as CVXPY constraints.

    .. math::

        x_{i+1} = \tilde{A} x_i + \tilde{B}(q_i)\, u_i, \qquad i = 0, \dots, N-1,

    with :math:`\tilde{A} = \operatorname{diag}(e^{\lambda_n h})` constant and the per-step
    input vectors :math:`\tilde{B}(q_i)` held in the parameter ``B`` of shape (n, N), so
    that the actuator may move inside the horizon without recompiling. The product of a
    parameter and a variable keeps the problem DPP.

    Parameters
    ----------
    model : ModalModel
    x : cp.Variable, shape (n, N + 1)
    u : cp.Variable, shape (N,)
    B : cp.Parameter, shape (n, N)
    """
    n, N = model.n_modes, u.shape[0]
    if x.shape != (n, N + 1) or B.shape != (n, N):
        raise ValueError(
            f"expected x of shape {(n, N + 1)} and B of shape {(n, N)}, "
            f"got {x.shape} and {B.shape}"
        )
    A = np.diag(model.A)
    return [x[:, 1:] == A @ x[:, :-1] + cp.multiply(B, cp.reshape(u, (1, N), order="C"))]
