r"""Galerkin modal reduction of the reaction-diffusion PDE (paper §II-B, §II-C).

The PDE (11), (13) on :math:`0 \le \zeta \le l`,

.. math::

    \frac{\partial x}{\partial t} = \kappa \frac{\partial^2 x}{\partial \zeta^2}
        + \eta x + \delta(\zeta - q(t))\, u(t),
    \qquad \frac{\partial x}{\partial \zeta}\Big|_{0} = 0
        = \frac{\partial x}{\partial \zeta}\Big|_{l},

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
cosine mode, which is unstable for the paper's :math:`\kappa, \eta`. More generally
:math:`\phi_n` vanishes at :math:`q = (2j + 1)\,l / (2n)` (Neumann) or :math:`q = j\,l/n`
(Dirichlet): at those positions the pair :math:`(\mathcal{A}, \mathcal{B}_q)` loses the
approximate controllability that Remark 1 assumes, and the unreachable modes evolve in
open loop. The paper's prespecified positions 0.1, 0.3, 0.7, 0.9 reach both unstable
modes; 0.5 reaches only :math:`\phi_0`.

On a domain (the plate of issue 25, ``ReactionDiffusion(..., domain=Rectangle(L1, L2))``)
the same :class:`ModalModel` holds the same decoupled system with the domain's
eigenpairs :math:`(\lambda_{jk}, \phi_{jk})` and input vectors
:math:`B_{jk}(q) = (\phi_{jk}, b_q)`, :math:`q \in \mathbb{R}^2`: only the eigenpairs,
the positions' checks, the footprints and the projection are the domain's
(:class:`~workbench.modal.pde.Domain`); the discretization, :meth:`ModalModel.step` and
:meth:`ModalModel.simulate` are the bar's code. A position is then a point of shape (2,)
and a sequence of them has shape (T, 2).

Units: :math:`\zeta, q, l` in length units, :math:`t, h` in time units, :math:`\kappa` in
length²/time, :math:`\eta, \lambda_n` in 1/time. With the point actuator, :math:`u` is a
source strength (state × length / time), since :math:`\delta` carries 1/length.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from workbench.core import validate as check
from workbench.core.errors import ArgumentTypeError
from workbench.modal.pde import ReactionDiffusion

#: Largest λ_n h for which e^{λ_n h} is safely representable (exp overflows near 709).
MAX_EXPONENT = 700.0
#: Bytes of one (quadrature points x modes) basis block of :meth:`ModalModel.project`:
#: 8 points per panel on max(128, n) panels, 8 bytes a value. Refused above the budget
#: :data:`workbench.core.validate.MEMORY_BUDGET_BYTES` (256 MiB: n_modes up to 2048).
PROJECT_BYTES_PER_VALUE = 8
ACTUATOR_SHAPES = ("point", "box", "bump")


def _frozen(a: np.ndarray) -> np.ndarray:
    """Mark a cached array read-only, so that no caller can change a model in place."""
    a.flags.writeable = False
    return a


#: Positions whose :meth:`ModalModel.B` a model keeps.
_B_CACHE_SIZE = 512


def check_project_budget(n_modes: int) -> int:
    """Refuse a projection onto ``n_modes`` whose basis exceeds the memory budget.

    :meth:`ModalModel.project` evaluates all ``n_modes`` eigenfunctions at the
    ``8 * max(128, n_modes)`` quadrature points: :math:`8 n^2` values, 8 bytes each,
    for large n. That is refused above :data:`workbench.core.validate.MEMORY_BUDGET_BYTES`
    (256 MiB, n_modes up to 2048). Returns the number of quadrature panels.
    """
    panels = max(128, n_modes)
    check.within_budget(
        "n_modes",
        8 * panels * n_modes * PROJECT_BYTES_PER_VALUE,
        f"projecting onto {n_modes} modes evaluates a ({8 * panels} points x "
        f"{n_modes} modes) basis, which",
    )
    return panels


def _gauss_rule(length: float, panels: int = 128, order: int = 8):
    """Composite Gauss–Legendre nodes and weights on [0, length]."""
    xi, wi = np.polynomial.legendre.leggauss(order)
    edges = np.linspace(0.0, length, panels + 1)
    half = 0.5 * np.diff(edges)
    mid = 0.5 * (edges[:-1] + edges[1:])
    nodes = (mid[:, None] + half[:, None] * xi[None, :]).ravel()
    weights = (half[:, None] * wi[None, :]).ravel()
    return nodes, weights


def _integral_of_cos(c, phase, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    r"""Exact :math:`\int_{lo}^{hi} \cos(c z + p)\,dz`, stable for every ``c`` including 0.

    .. math::

        \int_{a}^{b} \cos(c z + p)\,dz = (b - a)\cos\!\Big(c\,\frac{a + b}{2} + p\Big)
            \operatorname{sinc}\!\Big(c\,\frac{b - a}{2}\Big),
        \qquad \operatorname{sinc}(s) = \frac{\sin s}{s}.
    """
    width = hi - lo
    return width * np.cos(c * 0.5 * (lo + hi) + phase) * np.sinc(c * 0.5 * width / np.pi)


def zoh_factor(eigenvalues: np.ndarray, dt: float) -> np.ndarray:
    r"""Exact ZOH input factor :math:`\int_0^h e^{\lambda s}\,ds = (e^{\lambda h} - 1)/\lambda`.

    Uses ``expm1`` so that it is accurate for small :math:`|\lambda h|`, and equals
    :math:`h` exactly at :math:`\lambda = 0` (and whenever :math:`\lambda h` underflows
    to 0).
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

    Build it with :func:`modal_model`. All arrays are indexed by mode, slow modes first,
    and are read-only.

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
    actuator_width : float or (float, float)
        Width of a ``"box"`` or ``"bump"`` footprint, in length units. On the plate a
        float is a square patch and a pair :math:`(w_1, w_2)` a rectangular one (each
        in :math:`(0, L_i]`; ``(w, L_2)`` is a strip uniform in :math:`\zeta_2`).
    """

    pde: ReactionDiffusion
    n_modes: int
    dt: float
    actuator: str = "point"
    actuator_width: float = 0.0

    def __post_init__(self) -> None:
        if not isinstance(self.pde, ReactionDiffusion):
            raise ArgumentTypeError(
                f"pde must be a ReactionDiffusion, got {type(self.pde).__name__}"
            )
        check.integer_at_least("n_modes", self.n_modes, 1)
        object.__setattr__(self, "dt", check.positive("dt", self.dt))
        growth = float(np.max(self.pde.eigenvalues(self.n_modes))) * self.dt
        if growth > MAX_EXPONENT:  # (fast stable modes only underflow to e^{λh} = 0: fine)
            raise ValueError(
                f"dt = {self.dt:g} with eta = {self.pde.eta:g} gives lambda_0 dt = "
                f"{growth:.3g} > {MAX_EXPONENT:g}, where exp(lambda dt) overflows; "
                "lower dt or eta"
            )
        check.one_of("actuator", self.actuator, ACTUATOR_SHAPES)
        if self.pde.domain is not None:
            self._check_domain_width()
            return
        check.real("actuator_width", self.actuator_width)
        if self.actuator == "point":
            if self.actuator_width != 0.0:
                raise ValueError(
                    f"actuator_width must be 0 for a point actuator, got {self.actuator_width!r}"
                )
        else:
            check.in_interval("actuator_width", self.actuator_width, 0.0, self.pde.length)
            if self.actuator_width <= 0.0:
                raise ValueError(
                    f"actuator_width must be > 0 for a {self.actuator!r} actuator, "
                    f"got {self.actuator_width!r}"
                )

    def _check_domain_width(self) -> None:
        """The domain's check of the footprint; a pair of widths is kept as a tuple."""
        w = self.actuator_width
        pair = not isinstance(w, str | bytes) and np.ndim(w) == 1
        try:
            widths = self.pde.domain.check_width(self.actuator, w)
        except ValueError as err:  # name the model's field, keep the domain's reason
            raise type(err)(f"actuator_width: {err}") from None
        if pair:
            object.__setattr__(self, "actuator_width", tuple(float(v) for v in widths))

    @cached_property
    def _single_ndim(self) -> int:
        """The number of dimensions of one position: 0 on the bar, 1 on a domain."""
        return 0 if self.pde.domain is None else 1

    # -- continuous-time model ------------------------------------------------------
    @cached_property
    def eigenvalues(self) -> np.ndarray:
        r"""Continuous-time eigenvalues :math:`\lambda_n`, shape (n,), in decreasing order."""
        return _frozen(self.pde.eigenvalues(self.n_modes))

    @cached_property
    def n_unstable(self) -> int:
        r"""Number of slow modes, those with :math:`\lambda_n \ge 0` (the :math:`x_s` of (23)).

        A mode with :math:`\lambda_n = 0` exactly is counted as slow: it does not decay, so
        it needs the terminal equality of (29f) rather than a finite Lyapunov tail cost.
        """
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
        r"""Eigenfunction values :math:`\phi_n(z)`, shape (len(z), n); ``z`` in [0, l].

        On the plate ``z`` are points, (m, 2) (or one (2,)), and the result is (m, n).
        """
        return self.pde.eigenfunctions(self.n_modes, z)

    def point_functional(self, zeta) -> np.ndarray:
        r"""Row vector :math:`S_n = \phi_n(\zeta_c)` of the point functional
        :math:`x(\zeta_c) = \int \delta(\zeta_c - \zeta) x\, d\zeta` in (5) and (15).

        Also serves a point sensor :math:`c_d = \delta(\zeta - \zeta_d)` of (12).
        Shape (n,) for a scalar ``zeta`` (on the plate: one point (2,)),
        (len(zeta), n) otherwise.
        """
        z = self.pde.check_position("zeta", zeta)
        S = self.basis(z)
        return S[0] if z.ndim == self._single_ndim else S

    def input_vector(self, q) -> np.ndarray:
        r"""Modal input vector :math:`B_n(q) = (\phi_n, b_q)` for the actuator at ``q``.

        .. math::

            B_n(q) = \int_0^l \phi_n(\zeta)\, b_q(\zeta)\, d\zeta
                = \phi_n(q) \quad\text{for } b_q = \delta(\zeta - q).

        A ``"box"`` footprint is :math:`1/w` on :math:`[q - w/2, q + w/2]`; a ``"bump"`` is
        :math:`\frac{2}{w}\cos^2(\pi(\zeta - q)/w)` on the same support. Both have unit
        integral; where the support sticks out of :math:`[0, l]` it is clipped and the
        footprint renormalized to unit integral, so the injected amount is always
        :math:`u`. Both integrals are evaluated in closed form (no quadrature), and both
        tend to :math:`\phi_n(q)` as :math:`w \to 0`.

        Remark 1: the actuator cannot reach mode :math:`n` where :math:`B_n(q) = 0`; for
        the point actuator under Neumann conditions :math:`B_1(l/2) = \phi_1(l/2) = 0`.

        Shape (n,) for a scalar ``q``, (len(q), n) otherwise.

        On the plate ``q`` is a point (2,) (result (n,)) or points (m, 2) (result
        (m, n)), and the footprints are the plate's
        (:meth:`~workbench.modal.rectangle.Rectangle.input_vector`: products of these).
        """
        if self.pde.domain is not None:
            return self.pde.domain.input_vector(
                self.n_modes, q, self.actuator, self.actuator_width
            )
        q = self.pde.check_position("position", q)
        scalar = q.ndim == 0
        q = np.atleast_1d(q)
        if self.actuator == "point":
            B = self.basis(q)
        else:
            B = self._footprint_vectors(q)
        return B[0] if scalar else B

    def _footprint_vectors(self, q: np.ndarray) -> np.ndarray:
        r"""Exact :math:`(\phi_n, b_q)` for the box or bump footprints, shape (len(q), n).

        With :math:`\phi_n(z) = s_n \cos(k_n z + p)` (:math:`p = -\pi/2` turns the cosine
        into the Dirichlet sine) and the clipped support :math:`[a, b]`:

        .. math::

            \text{box:}\quad B_n = \frac{s_n}{b - a}\int_a^b \cos(k_n z + p)\,dz,

            \text{bump:}\quad B_n = \frac{s_n}{N}\int_a^b \tfrac12\big(1 + \cos(2c(z - q))\big)
                \cos(k_n z + p)\,dz, \quad c = \pi/w,

        where :math:`N = \int_a^b \cos^2(c(z - q))\,dz` and the product is split into
        single cosines of wavenumbers :math:`k_n \pm 2c`.
        """
        w, l = self.actuator_width, self.pde.length
        lo = np.maximum(0.0, q - w / 2)[:, None]
        hi = np.minimum(l, q + w / 2)[:, None]
        n = self.pde.wavenumbers(self.n_modes)
        k = (n * np.pi / l)[None, :]
        scale = np.where(n == 0, 1.0 / np.sqrt(l), np.sqrt(2.0 / l))[None, :]
        p = -0.5 * np.pi if self.pde.boundary == "dirichlet" else 0.0
        if self.actuator == "box":
            return scale * _integral_of_cos(k, p, lo, hi) / (hi - lo)
        c = np.pi / w
        qc = q[:, None]
        # cos^2(c(z - q)) = 1/2 + 1/2 cos(2cz - 2cq); cos(A)cos(B) = [cos(A+B) + cos(A-B)]/2
        norm = 0.5 * (hi - lo) + 0.5 * _integral_of_cos(2 * c, -2 * c * qc, lo, hi)
        plain = 0.5 * _integral_of_cos(k, p, lo, hi)
        mixed = 0.25 * (
            _integral_of_cos(k + 2 * c, p - 2 * c * qc, lo, hi)
            + _integral_of_cos(k - 2 * c, p + 2 * c * qc, lo, hi)
        )
        return scale * (plain + mixed) / norm

    # -- discrete-time model ----------------------------------------------------------
    @cached_property
    def A(self) -> np.ndarray:
        r"""Diagonal of the exact discrete dynamics :math:`\tilde{A} = e^{\lambda_n h}`, (n,)."""
        return _frozen(np.exp(self.eigenvalues * self.dt))

    @cached_property
    def input_gain(self) -> np.ndarray:
        r"""ZOH input factor :math:`(e^{\lambda_n h} - 1)/\lambda_n` (h at 0), shape (n,)."""
        return _frozen(zoh_factor(self.eigenvalues, self.dt))

    def B(self, q) -> np.ndarray:
        r"""Discrete input vectors :math:`\tilde{B}(q) = \frac{e^{\lambda h}-1}{\lambda} B(q)`.

        Shape (n,) for a scalar ``q``; (n, len(q)) for a sequence, one column per step.
        A scalar's vector is kept (read-only) for the next call at the same position:
        a closed loop asks for the same few positions at every step. On the plate: (n,)
        for one point (2,), kept likewise, and (n, m) for points (m, 2).
        """
        if type(q) is float or type(q) is np.float64:
            cache = self._B_of_position
            B = cache.get(q)
            if B is None:
                B = _frozen((self.input_vector(q) * self.input_gain).T)
                if len(cache) >= _B_CACHE_SIZE:
                    cache.pop(next(iter(cache)))  # the oldest
                cache[q] = B
            return B
        if self._single_ndim and np.shape(q) == (2,):
            return self._point_B(q)
        Bq = self.input_vector(q)
        return (Bq * self.input_gain).T

    def _point_B(self, q) -> np.ndarray:
        """:meth:`B` of one point of a domain, kept as a scalar's is (see there)."""
        p = self.pde.check_position("q", q)
        key = (float(p[0]), float(p[1]))
        cache = self._B_of_position
        B = cache.get(key)
        if B is None:
            B = _frozen(self.input_vector(p) * self.input_gain)
            if len(cache) >= _B_CACHE_SIZE:
                cache.pop(next(iter(cache)))
            cache[key] = B
        return B

    @cached_property
    def _B_of_position(self) -> dict:
        """The cache of :meth:`B` for single positions (see there)."""
        return {}

    def step(self, x: np.ndarray, u: float, q: float) -> np.ndarray:
        r"""One exact ZOH step :math:`x^+ = \tilde{A} x + \tilde{B}(q)\,u` from ``x`` (n,).

        ``x`` must hold ``n_modes`` finite values, ``u`` be a finite number and ``q`` a
        single position in :math:`[0, l]` (on the plate: one point (2,) in the plate).
        """
        x = check.array("x", x, (self.n_modes,))
        u = check.finite("u", u)
        q = self.pde.check_position("q", q)
        if q.ndim != self._single_ndim:
            raise ValueError(f"q must be a single position, got shape {q.shape}")
        if self._single_ndim:
            return self.A * x + self._point_B(q) * u
        return self.A * x + self.B(float(q)) * u

    def simulate(self, x0: np.ndarray, u, positions) -> np.ndarray:
        r"""Modal states for a piecewise-constant input, shape (n, len(u) + 1).

        .. math::

            x(i+1) = \tilde{A} x(i) + \tilde{B}(q_i)\, u_i, \qquad x(0) = x_0,

        ``positions[i]`` is the actuator position held during step i (a float holds it
        fixed). On the plate ``positions`` is one point (2,) (held fixed) or one point
        per step, shape (len(u), 2).
        """
        u = np.atleast_1d(check.array("u", u, np.shape(u)))
        if u.ndim != 1:
            raise ValueError(f"u must be a 1-D sequence of finite inputs, got shape {u.shape}")
        x0 = check.array("x0", x0, (self.n_modes,))
        positions = self.pde.check_position("positions", positions)
        if self._single_ndim:
            if positions.ndim == 2 and positions.shape != (u.size, 2):
                raise ValueError(
                    f"positions must be one point (2,) or have shape ({u.size}, 2), "
                    f"got {positions.shape}"
                )
            Bd = self.B(np.broadcast_to(positions, (u.size, 2))) * u
        elif positions.ndim > 0 and positions.shape != u.shape:
            raise ValueError(
                f"positions must be a float or have the shape of u {u.shape}, "
                f"got {positions.shape}"
            )
        else:
            Bd = self.B(np.broadcast_to(positions, u.shape)) * u
        X = np.empty((self.n_modes, u.size + 1))
        X[:, 0] = x0
        for i in range(u.size):
            X[:, i + 1] = self.A * X[:, i] + Bd[:, i]
        return X

    # -- projection and reconstruction ---------------------------------------------
    def project(self, f) -> np.ndarray:
        r"""Modal coordinates of a profile, :math:`x_n = \int_0^l f(\zeta)\phi_n(\zeta)\,d\zeta`.

        ``f`` is a callable of the position (a constant return value is broadcast). The
        integral uses composite Gauss–Legendre quadrature with 8 points on each of
        ``max(128, n_modes)`` panels: exact for polynomials of degree 15 on each panel,
        and at most half a period of the highest :math:`\phi_n` per panel, so smooth
        profiles are projected to near machine precision for any number of modes.

        On the plate ``f`` is a profile ``f(zeta_1, zeta_2)``, integrated by the tensor
        product of the same rule (:meth:`~workbench.modal.rectangle.Rectangle.project`).
        """
        if self.pde.domain is not None:
            return self.pde.domain.project(self.n_modes, f)
        if not callable(f):
            raise ArgumentTypeError("f must be a callable profile f(z)")
        panels = check_project_budget(self.n_modes)
        z, w = _gauss_rule(self.pde.length, panels=panels)
        values = check.array("f(z)", f(z), z.shape, allow_scalar=True)
        wf = w * values
        chunk = 4096  # bounds the memory of the (points, modes) basis block
        return sum(
            wf[i : i + chunk] @ self.basis(z[i : i + chunk]) for i in range(0, z.size, chunk)
        )

    def profile(self, x, z) -> np.ndarray:
        r"""Profile values :math:`x(z) = \sum_n x_n \phi_n(z)`.

        ``x`` has shape (n,) or (n, T); the result has shape (len(z),) or (len(z), T).
        On the plate ``z`` are points (m, 2) (or one (2,), then m = 1).
        """
        x = check.array("x", x, np.shape(x))
        if x.ndim not in (1, 2) or x.shape[0] != self.n_modes:
            raise ValueError(f"x must have {self.n_modes} modal coordinates, got shape {x.shape}")
        return self.basis(z) @ x


def modal_model(
    pde: ReactionDiffusion,
    n_modes: int,
    dt: float,
    actuator: str = "point",
    actuator_width: float | tuple[float, float] = 0.0,
) -> ModalModel:
    """Build the ``n_modes``-mode Galerkin model of ``pde`` with ZOH sample time ``dt``.

    See :class:`ModalModel`. ``actuator`` selects the footprint of the actuator:
    ``"point"`` (the paper's Dirac delta), ``"box"`` or ``"bump"`` of ``actuator_width``.
    On the plate (``pde.domain`` a :class:`~workbench.modal.rectangle.Rectangle`) the
    width may be a pair :math:`(w_1, w_2)`, and positions are points of the plate.
    """
    if not isinstance(pde, ReactionDiffusion):
        raise ArgumentTypeError(f"pde must be a ReactionDiffusion, got {type(pde).__name__}")
    model = ModalModel(pde, n_modes, dt, actuator, actuator_width)
    warn_eigenspace_cut(pde, model.n_modes, stacklevel=3)
    return model


class EigenspaceCutWarning(UserWarning):
    """``n_modes`` ends inside a repeated eigenvalue: the model keeps part of its eigenspace."""


def warn_eigenspace_cut(pde: ReactionDiffusion, n_modes: int, stacklevel: int = 2) -> str:
    r"""Warn (:class:`EigenspaceCutWarning`) where ``n_modes`` cuts a repeated eigenvalue.

    On a domain with an ``eigenspace_cut(n_modes)`` (the plate's
    :meth:`~workbench.modal.rectangle.Rectangle.eigenspace_cut`, ties within its
    :data:`~workbench.modal.rectangle.TIE_TOLERANCE`), for example a square with
    ``n_modes = 2``: it keeps :math:`(0, 1)` without :math:`(1, 0)`. The text names
    ``n_modes``, the eigenvalue, the modes kept and left out, and the nearest counts
    below and above that keep whole eigenspaces: the model then depends on the
    tie-break of :meth:`~workbench.modal.rectangle.Rectangle.mode_indices`, not on the
    PDE alone.
    Returns the text, "" on the bar or without a cut.
    """
    cut = getattr(pde.domain, "eigenspace_cut", None)
    split = None if cut is None else cut(n_modes)
    if split is None:
        return ""
    below, above = split
    lam = float(pde.eigenvalues(above)[n_modes - 1])
    jk = pde.wavenumbers(above)

    def names(rows):
        return ", ".join(f"({int(j)}, {int(k)})" for j, k in rows)

    text = (
        f"n_modes = {n_modes} ends inside the repeated eigenvalue lambda = {lam:.6g} of "
        f"modes {names(jk[below:above])}: the model keeps {names(jk[below:n_modes])} but "
        f"not {names(jk[n_modes:above])} (ties broken by (j, k)): the model then depends "
        f"on the tie-break, not on the PDE alone; n_modes = {below} (below) or {above} "
        "(above) keeps whole eigenspaces"
    )
    warnings.warn(text, EigenspaceCutWarning, stacklevel=stacklevel)
    return text
