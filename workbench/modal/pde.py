r"""The reaction-diffusion PDE of the paper (§II-B), its parameters and its eigenpairs.

:class:`ReactionDiffusion` holds :math:`\kappa`, :math:`\eta`, the domain and the
boundary conditions, and gives the eigenvalues :math:`\lambda_n` and the orthonormal
eigenfunctions :math:`\phi_n` of :math:`\mathcal{A} = \kappa\,\Delta + \eta`.
The Galerkin modal model built on them is :mod:`workbench.modal.galerkin`; both are
exported by :mod:`workbench.modal`.

One PDE, two domains
    ``domain=None`` (the default) is the paper's bar :math:`[0, l]`, ``l = length``,
    with ``boundary`` at both ends: every formula here is the bar's. Any other domain
    is an object with the methods of :class:`Domain` (the plate
    :class:`~workbench.modal.rectangle.Rectangle`, issue 25), and the PDE hands its
    eigenpairs, positions and input vectors to it; ``length`` and ``boundary`` then
    describe no bar and must be left at their defaults (the domain holds its own
    sides and boundary conditions). The domain is reached only through its methods,
    so this module does not import it (it lies above this one, on the bar's code).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from workbench.core import validate as check
from workbench.core.errors import ArgumentTypeError

BOUNDARIES = ("neumann", "dirichlet")
#: |φ_n(z)| below this fraction of its amplitude is round-off at a node and is set to 0.
NODE_TOLERANCE = 1e-13


@runtime_checkable
class Domain(Protocol):
    r"""What a domain other than the bar gives the PDE (the plate
    :class:`~workbench.modal.rectangle.Rectangle` is one).

    Its positions are points of shape ``(dimension,)``, and stacks of them
    ``(m, dimension)``; its modes are orthonormal in :math:`L^2` of the domain and
    sorted by decreasing eigenvalue.
    """

    dimension: int

    def mode_indices(self, n_modes: int) -> np.ndarray:
        """The multi-indices of the ``n_modes`` modes, shape (n, dimension)."""

    def eigenvalues(self, n_modes: int, kappa: float, eta: float) -> np.ndarray:
        r"""The ``n_modes`` largest eigenvalues of :math:`\kappa\Delta + \eta`, (n,)."""

    def eigenfunctions(self, n_modes: int, points) -> np.ndarray:
        """The orthonormal eigenfunctions at ``points``, shape (m, n)."""

    def check_position(self, name: str, q) -> np.ndarray:
        """``q`` as a float point or points, or a ValueError naming ``name``."""

    def check_width(self, actuator: str, width) -> tuple[float, ...]:
        """The footprint's widths, one per axis, or a ValueError naming ``width``."""

    def input_vector(self, n_modes: int, q, actuator: str, width) -> np.ndarray:
        r"""The modal input vectors :math:`(\phi_n, b_q)`, (n,) or (m, n)."""

    def project(self, n_modes: int, f) -> np.ndarray:
        r"""The modal coordinates :math:`\int f \phi_n` of a profile ``f``, (n,)."""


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
        Boundary conditions. ``"neumann"`` is the paper's (13), zero flux at both ends;
        ``"dirichlet"`` holds :math:`x = 0` at both ends.
    domain : Domain or None
        ``None`` (the default): the bar :math:`[0, l]` above. Otherwise the domain of
        the PDE, for example the plate ``Rectangle(1.0, 0.6)`` (issue 25):
        :math:`\partial_t x = \kappa\Delta x + \eta x + b_q u` on it, with the
        boundary conditions the domain holds. ``length`` and ``boundary`` must then be
        left at their defaults (1 and ``"neumann"``); they describe no bar.

    Examples
    --------
    >>> from workbench.modal import Rectangle
    >>> bar = ReactionDiffusion(kappa=0.15, eta=1.6631)
    >>> plate = ReactionDiffusion(kappa=0.15, eta=1.6631, domain=Rectangle(1.0, 0.6))
    """

    kappa: float
    eta: float
    length: float = 1.0
    boundary: str = "neumann"
    domain: Domain | None = None

    def __post_init__(self) -> None:
        check.positive("kappa", self.kappa)
        check.finite("eta", self.eta)
        check.positive("length", self.length)
        check.one_of("boundary", self.boundary, BOUNDARIES)
        if self.domain is not None:
            if not isinstance(self.domain, Domain) or isinstance(self.domain, type):
                raise ArgumentTypeError(
                    "domain must be None (the bar [0, length]) or a domain such as "
                    f"Rectangle(length_1, length_2), got {self.domain!r}"
                )
            if self.length != 1.0:
                raise ValueError(
                    "length must be left at its default 1 with a domain (the domain holds "
                    f"its own sides), got length={self.length!r} with domain={self.domain!r}"
                )
            if self.boundary != "neumann":
                raise ValueError(
                    "boundary must be left at its default 'neumann' with a domain (the "
                    f"domain holds its own boundary conditions), got boundary="
                    f"{self.boundary!r} with domain={self.domain!r}"
                )

    def __repr__(self) -> str:
        head = f"ReactionDiffusion(kappa={self.kappa!r}, eta={self.eta!r}"
        if self.domain is not None:
            return f"{head}, domain={self.domain!r})"
        return f"{head}, length={self.length!r}, boundary={self.boundary!r})"

    @property
    def dimension(self) -> int:
        """1 for the bar; the domain's dimension otherwise (2 for the plate)."""
        return 1 if self.domain is None else int(self.domain.dimension)

    def wavenumbers(self, n_modes: int) -> np.ndarray:
        """Mode indices n of the first ``n_modes`` eigenfunctions (0, 1, … or 1, 2, …).

        On a domain: its multi-indices, shape (n, dimension) (the plate's
        :math:`(j, k)`, :meth:`~workbench.modal.rectangle.Rectangle.mode_indices`).
        """
        if self.domain is not None:
            return self.domain.mode_indices(n_modes)
        check.integer_at_least("n_modes", n_modes, 1)
        first = 0 if self.boundary == "neumann" else 1
        return np.arange(first, first + n_modes)

    def eigenvalues(self, n_modes: int) -> np.ndarray:
        r"""The first ``n_modes`` eigenvalues, in decreasing order.

        .. math::

            \lambda_n = \eta - \kappa \left(\frac{n\pi}{l}\right)^2 .

        On a domain, its own (the plate's :math:`\lambda_{jk}`,
        :meth:`~workbench.modal.rectangle.Rectangle.eigenvalues`).
        """
        if self.domain is not None:
            return self.domain.eigenvalues(n_modes, self.kappa, self.eta)
        n = self.wavenumbers(n_modes)
        return self.eta - self.kappa * (n * np.pi / self.length) ** 2

    def eigenfunctions(self, n_modes: int, z) -> np.ndarray:
        r"""Values of the first ``n_modes`` orthonormal eigenfunctions, shape (len(z), n).

        .. math::

            \phi_n(z) = \sqrt{2/l}\,\cos(n\pi z/l) \;(\phi_0 = 1/\sqrt{l})
            \quad\text{or}\quad \phi_n(z) = \sqrt{2/l}\,\sin(n\pi z/l).

        ``z`` must lie in :math:`[0, l]`. Values within round-off of zero (a point on a
        node of :math:`\phi_n`, such as :math:`\cos(\pi/2)` evaluating to 6e-17) are set
        to exactly 0, so that an actuator on a node is exactly blind to that mode
        (Remark 1) and the terminal equality (29f) fails structurally, not within a
        solver's tolerance.

        On a domain, ``z`` are its points, (m, dimension) or one (dimension,), and the
        values are the domain's (the plate's products :math:`\phi_{jk}`).
        """
        if self.domain is not None:
            return self.domain.eigenfunctions(n_modes, z)
        z = np.atleast_1d(self.check_position("z", z))
        n = self.wavenumbers(n_modes)
        arg = np.outer(z, n * np.pi / self.length)
        scale = np.sqrt(2.0 / self.length)
        if self.boundary == "dirichlet":
            phi = scale * np.sin(arg)
            phi[np.abs(phi) < NODE_TOLERANCE * scale] = 0.0
            return phi
        phi = scale * np.cos(arg)
        phi[np.abs(phi) < NODE_TOLERANCE * scale] = 0.0
        phi[:, n == 0] = 1.0 / np.sqrt(self.length)
        return phi

    def check_position(self, name: str, q) -> np.ndarray:
        """Return positions as a float array, or raise if any lies outside [0, l].

        Booleans and strings are refused (:class:`~workbench.core.errors.ArgumentTypeError`).
        On a domain, its own check: a point (dimension,) or points (m, dimension) inside.
        """
        if self.domain is not None:
            return self.domain.check_position(name, q)
        if type(q) is float or type(q) is np.float64:  # the common case, checked cheaply
            if 0.0 <= q <= self.length:  # False for NaN and for infinities
                return np.array(q, dtype=float)
        arr = None if isinstance(q, str | bytes) else np.asarray(q)
        if arr is None or arr.dtype.kind not in "iuf":
            raise ArgumentTypeError(
                f"{name} must be real numbers in [0, {self.length:g}], got {q!r}"
            )
        arr = arr.astype(float)
        if not np.isfinite(arr).all():
            raise ValueError(f"{name} must be finite, got {q!r}")
        if (arr < 0.0).any() or (arr > self.length).any():
            raise ValueError(f"{name} must lie in the domain [0, {self.length:g}], got {q!r}")
        return arr
