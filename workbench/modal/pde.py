r"""The reaction-diffusion PDE of the paper (§II-B), its parameters and its eigenpairs.

:class:`ReactionDiffusion` holds :math:`\kappa`, :math:`\eta`, the length and the
boundary conditions, and gives the eigenvalues :math:`\lambda_n` and the orthonormal
eigenfunctions :math:`\phi_n` of :math:`\mathcal{A} = \kappa\,\partial_\zeta^2 + \eta`.
The Galerkin modal model built on them is :mod:`workbench.modal.galerkin`; both are
exported by :mod:`workbench.modal`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from workbench.core import validate as check
from workbench.core.errors import ArgumentTypeError

BOUNDARIES = ("neumann", "dirichlet")
#: |φ_n(z)| below this fraction of its amplitude is round-off at a node and is set to 0.
NODE_TOLERANCE = 1e-13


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
    """

    kappa: float
    eta: float
    length: float = 1.0
    boundary: str = "neumann"

    def __post_init__(self) -> None:
        check.positive("kappa", self.kappa)
        check.finite("eta", self.eta)
        check.positive("length", self.length)
        check.one_of("boundary", self.boundary, BOUNDARIES)

    def wavenumbers(self, n_modes: int) -> np.ndarray:
        """Mode indices n of the first ``n_modes`` eigenfunctions (0, 1, … or 1, 2, …)."""
        check.integer_at_least("n_modes", n_modes, 1)
        first = 0 if self.boundary == "neumann" else 1
        return np.arange(first, first + n_modes)

    def eigenvalues(self, n_modes: int) -> np.ndarray:
        r"""The first ``n_modes`` eigenvalues, in decreasing order.

        .. math::

            \lambda_n = \eta - \kappa \left(\frac{n\pi}{l}\right)^2 .
        """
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
        """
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
        """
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
