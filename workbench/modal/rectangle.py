r"""The heated plate: the rectangle :math:`[0, L_1] \times [0, L_2]` and its eigenpairs.

The PDE on the plate (issue 25),

.. math::

    \frac{\partial x}{\partial t} = \kappa \Delta x + \eta x + b(\zeta; q)\, u,
    \qquad \zeta = (\zeta_1, \zeta_2) \in [0, L_1] \times [0, L_2],

with Neumann or Dirichlet conditions on each pair of opposite sides, is separable: its
operator :math:`\kappa \Delta + \eta` has the orthonormal eigenfunctions

.. math::

    \phi_{jk}(\zeta_1, \zeta_2) = \phi^{(1)}_j(\zeta_1)\, \phi^{(2)}_k(\zeta_2),
    \qquad \lambda_{jk} = \eta - \kappa \pi^2 \left(\frac{j^2}{L_1^2}
        + \frac{k^2}{L_2^2}\right),

where :math:`\phi^{(i)}_n` are the bar's eigenfunctions on :math:`[0, L_i]`
(:meth:`~workbench.modal.pde.ReactionDiffusion.eigenfunctions`): cosines for a
Neumann pair of sides (:math:`n \ge 0`), sines for a Dirichlet pair (:math:`n \ge 1`).
:class:`Rectangle` does not copy the bar's formulas: every 1-D factor is computed by the
bar's own code (:meth:`Rectangle.axis`), so the bar is the one-axis case of the plate.

Which modes a model keeps
    The ``n`` modes with the largest :math:`\lambda_{jk}`. Their order does not depend on
    :math:`\kappa` or :math:`\eta`, only on the key :math:`j^2 + r k^2`,
    :math:`r = (L_1/L_2)^2` (:meth:`Rectangle.mode_indices`). On a square
    :math:`r = 1` and the keys are integers, so repeated eigenvalues (the pair
    :math:`(1, 0), (0, 1)`, or :math:`(1, 7), (5, 5), (7, 1)`) are exact ties; they are
    broken by :math:`(j, k)` in lexicographic order.

Remark 1 on the plate
    A point actuator at :math:`q` cannot steer mode :math:`(j, k)` where
    :math:`\phi_{jk}(q) = 0`, that is on the mode's nodal lines :math:`\zeta_1 = c` (the
    zeros of :math:`\phi^{(1)}_j`) and :math:`\zeta_2 = c` (the zeros of
    :math:`\phi^{(2)}_k`): :meth:`Rectangle.nodal_lines`.

Units as in :mod:`workbench.modal.galerkin`: lengths and positions in length units.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import lru_cache
from typing import ClassVar, NamedTuple

import numpy as np

from workbench.core import validate as check
from workbench.core.errors import ArgumentTypeError
from workbench.modal.galerkin import check_project_budget, modal_model
from workbench.modal.pde import BOUNDARIES, ReactionDiffusion

#: Actuator footprints of :meth:`Rectangle.input_vector`.
PLATE_ACTUATORS = ("point", "box", "bump")
#: Keys :math:`j^2 + r k^2` closer than this (relative) are one tie (see mode_indices).
TIE_TOLERANCE = 1e-12


class NodalLine(NamedTuple):
    r"""A line of the plate on which a mode vanishes.

    Attributes
    ----------
    axis : int
        1 for the line :math:`\zeta_1 = \text{position}` (parallel to the
        :math:`\zeta_2`-axis), 2 for the line :math:`\zeta_2 = \text{position}`.
    position : float
        Where the line crosses its axis, in length units, strictly inside the side.
    """

    axis: int
    position: float


def _ordered(ratio: float, first_1: int, first_2: int, n_modes: int):
    """The candidate pairs (j, k), their order (by tie group, then (j, k)) and groups."""
    # The n smallest keys lie among j < first_1 + n and k < first_2 + n: the n modes
    # (j, first_2), j < first_1 + n, all have smaller keys than any j >= first_1 + n.
    j, k = np.meshgrid(
        np.arange(first_1, first_1 + n_modes),
        np.arange(first_2, first_2 + n_modes),
        indexing="ij",
    )
    j, k = j.ravel(), k.ravel()
    key = j.astype(float) ** 2 + ratio * k.astype(float) ** 2
    order = np.lexsort((k, j, key))  # by key, then (j, k)
    key_sorted = key[order]
    # consecutive keys within TIE_TOLERANCE are one group; within a group, (j, k) decides
    new_group = np.diff(key_sorted) > TIE_TOLERANCE * key_sorted[1:]
    group = np.concatenate([[0], np.cumsum(new_group)])
    order = order[np.lexsort((k[order], j[order], group))]
    return j, k, order, group  # the reordering stays within groups: group is per place


@lru_cache(maxsize=64)
def _sorted_modes(ratio: float, first_1: int, first_2: int, n_modes: int) -> np.ndarray:
    """The ``n_modes`` index pairs of smallest key j² + ratio k², ties by (j, k)."""
    j, k, order, _ = _ordered(ratio, first_1, first_2, n_modes)
    out = np.stack([j[order[:n_modes]], k[order[:n_modes]]], axis=1)
    out.flags.writeable = False
    return out


@lru_cache(maxsize=64)
def _tie_groups(ratio: float, first_1: int, first_2: int, n_modes: int) -> np.ndarray:
    """The tie group (repeated eigenvalue) of each of the ``n_modes`` first modes."""
    group = _ordered(ratio, first_1, first_2, n_modes)[3][:n_modes]
    group.flags.writeable = False
    return group


@dataclass(frozen=True)
class Rectangle:
    r"""The plate :math:`[0, L_1] \times [0, L_2]` and the boundary conditions on its sides.

    Parameters
    ----------
    length_1, length_2 : float
        Side lengths :math:`L_1, L_2` > 0 along :math:`\zeta_1` and :math:`\zeta_2`, in
        length units. Default 1 (the unit square).
    boundary_1, boundary_2 : {"neumann", "dirichlet"}
        The condition on the pair of sides :math:`\zeta_1 \in \{0, L_1\}` (resp.
        :math:`\zeta_2 \in \{0, L_2\}`): zero flux, or :math:`x = 0`.
    """

    #: Points of the plate have two coordinates (the :class:`~workbench.modal.pde.Domain`
    #: protocol: a plate is the ``domain`` of a
    #: :class:`~workbench.modal.pde.ReactionDiffusion`).
    dimension: ClassVar[int] = 2

    length_1: float = 1.0
    length_2: float = 1.0
    boundary_1: str = "neumann"
    boundary_2: str = "neumann"

    def __post_init__(self) -> None:
        object.__setattr__(self, "length_1", check.positive("length_1", self.length_1))
        object.__setattr__(self, "length_2", check.positive("length_2", self.length_2))
        check.one_of("boundary_1", self.boundary_1, BOUNDARIES)
        check.one_of("boundary_2", self.boundary_2, BOUNDARIES)

    @property
    def lengths(self) -> tuple[float, float]:
        r"""The side lengths :math:`(L_1, L_2)`."""
        return (self.length_1, self.length_2)

    @property
    def area(self) -> float:
        r"""The area :math:`L_1 L_2`."""
        return self.length_1 * self.length_2

    def axis(self, axis: int) -> ReactionDiffusion:
        r"""The bar along ``axis`` (1 or 2): the 1-D Laplacian on :math:`[0, L_i]`.

        A :class:`~workbench.modal.pde.ReactionDiffusion` with :math:`\kappa = 1`,
        :math:`\eta = 0` (its eigenfunctions do not depend on them, and its eigenvalues
        are then :math:`-(n\pi/L_i)^2`), the length and the boundary of that pair of
        sides. Every 1-D factor of the plate's modes is computed by it.
        """
        if axis not in (1, 2) or isinstance(axis, bool):
            raise ValueError(f"axis must be 1 or 2, got {axis!r}")
        if axis == 1:
            return ReactionDiffusion(1.0, 0.0, self.length_1, self.boundary_1)
        return ReactionDiffusion(1.0, 0.0, self.length_2, self.boundary_2)

    # -- the modes ------------------------------------------------------------------
    def mode_indices(self, n_modes: int) -> np.ndarray:
        r"""The index pairs :math:`(j, k)` of the ``n_modes`` largest eigenvalues, (n, 2).

        In decreasing order of :math:`\lambda_{jk}`, that is increasing order of

        .. math::

            j^2 + r\,k^2, \qquad r = (L_1 / L_2)^2,

        which does not depend on :math:`\kappa` or :math:`\eta`. Ties are broken by
        :math:`(j, k)` in lexicographic order: on a square :math:`(0, 1)` comes before
        :math:`(1, 0)`. Keys closer than :data:`TIE_TOLERANCE` (relative 1e-12) count as
        tied, so that a ratio not representable in binary (:math:`L_2 = 1/3`) ties as
        its exact value would; on a square, :math:`r = 1` exactly and the keys are
        exact integers, so there a tie is exact. When ``n_modes`` ends inside a
        repeated eigenvalue, the model keeps part of its eigenspace: the lexicographic
        rule says which part, always the same one. Read-only integer array.
        """
        n = check.integer_at_least("n_modes", n_modes, 1)
        check.within_budget("n_modes", 24.0 * n * n, f"sorting the {n}x{n} candidate index pairs")
        first_1 = int(self.boundary_1 == "dirichlet")
        first_2 = int(self.boundary_2 == "dirichlet")
        return _sorted_modes((self.length_1 / self.length_2) ** 2, first_1, first_2, n)

    def eigenspace_cut(self, n_modes: int) -> tuple[int, int] | None:
        r"""Where the first ``n_modes`` modes end inside a repeated eigenvalue.

        ``None`` when they hold whole eigenspaces: mode ``n_modes - 1`` (the last kept)
        and mode ``n_modes`` (the first left out) have keys :math:`j^2 + r k^2` that
        are not tied within :data:`TIE_TOLERANCE`, the tolerance of
        :meth:`mode_indices`. Otherwise ``(below, above)``: the largest count of modes
        below ``n_modes`` and the smallest above it that keep whole eigenspaces (the
        eigenspace cut is modes ``below`` to ``above - 1``). On a square, ``n_modes =
        2`` keeps :math:`(0, 0), (0, 1)` but not :math:`(1, 0)`: ``(1, 3)``.
        """
        n = check.integer_at_least("n_modes", n_modes, 1)
        self.mode_indices(n)  # the same budget check
        args = (
            (self.length_1 / self.length_2) ** 2,
            int(self.boundary_1 == "dirichlet"),
            int(self.boundary_2 == "dirichlet"),
        )
        extra = 8
        while True:
            group = _tie_groups(*args, n + extra)
            if group[n - 1] != group[n]:
                return None
            if group[-1] > group[n - 1]:  # the cut group ends inside these modes
                below = int(np.argmax(group == group[n - 1]))
                return below, int(np.count_nonzero(group <= group[n - 1]))
            extra *= 2

    def eigenvalues(self, n_modes: int, kappa: float, eta: float) -> np.ndarray:
        r"""The ``n_modes`` largest eigenvalues, in non-increasing order, shape (n,).

        .. math::

            \lambda_{jk} = \eta - \kappa \left(\frac{\pi}{L_1}\right)^2
                \left(j^2 + r\,k^2\right), \qquad r = (L_1/L_2)^2,

        the same key as :meth:`mode_indices`, so that the eigenvalues of a tie on a
        square are equal to the last bit. Where a tie is one only within
        :data:`TIE_TOLERANCE` (a ratio not representable in binary, :math:`L_2 = 1/3`),
        its eigenvalues may differ in the last bits and then follow the tie's
        lexicographic order rather than their rounding.
        """
        kappa = check.positive("kappa", kappa)
        eta = check.finite("eta", eta)
        jk = self.mode_indices(n_modes).astype(float)
        key = jk[:, 0] ** 2 + (self.length_1 / self.length_2) ** 2 * jk[:, 1] ** 2
        return eta - kappa * (np.pi / self.length_1) ** 2 * key

    def eigenfunctions(self, n_modes: int, points) -> np.ndarray:
        r"""Values of the ``n_modes`` orthonormal eigenfunctions at ``points``, (m, n).

        .. math::

            \phi_{jk}(\zeta_1, \zeta_2) = \phi^{(1)}_j(\zeta_1)\,\phi^{(2)}_k(\zeta_2),

        each factor from the bar :meth:`axis` (so :math:`\phi_{j0} = \phi^{(1)}_j / \sqrt{L_2}`
        under Neumann conditions on the sides :math:`\zeta_2 \in \{0, L_2\}`). ``points``
        has shape (m, 2), or (2,) for one point (then m = 1). A factor within round-off
        of zero at a node is exactly 0 (the bar's
        :data:`~workbench.modal.pde.NODE_TOLERANCE`), so a point on a nodal line is
        exactly blind to that mode.
        """
        jk = self.mode_indices(n_modes)
        p = self.check_position("points", points).reshape(-1, 2)
        return self._factor(1, jk[:, 0], p[:, 0]) * self._factor(2, jk[:, 1], p[:, 1])

    def _factor(self, axis: int, index: np.ndarray, z: np.ndarray) -> np.ndarray:
        """The bar's eigenfunctions of ``index`` along ``axis`` at ``z``, (len(z), len(index))."""
        bar = self.axis(axis)
        first = int(bar.boundary == "dirichlet")
        values = bar.eigenfunctions(int(index.max()) - first + 1, z)
        return values[:, index - first]

    def check_position(self, name: str, q) -> np.ndarray:
        r"""Return a point (2,) or points (m, 2) as floats, or raise if one lies outside.

        Raises :class:`ValueError` naming ``name`` for another shape, a non-finite value
        or a point outside :math:`[0, L_1] \times [0, L_2]` (the boundary belongs to the
        plate); :class:`~workbench.core.errors.ArgumentTypeError` for booleans or strings.
        """
        arr = None if isinstance(q, str | bytes) else np.asarray(q)
        if arr is None or arr.dtype.kind not in "iuf":
            raise ArgumentTypeError(f"{name} must be real coordinates (zeta_1, zeta_2), got {q!r}")
        arr = arr.astype(float)
        if arr.shape[-1:] != (2,) or arr.ndim not in (1, 2):
            raise ValueError(f"{name} must have shape (2,) or (m, 2), got shape {arr.shape}")
        if not np.isfinite(arr).all():
            raise ValueError(f"{name} must be finite, got {q!r}")
        p = arr.reshape(-1, 2)
        outside = (p < 0.0).any(axis=1) | (p[:, 0] > self.length_1) | (p[:, 1] > self.length_2)
        if outside.any():
            raise ValueError(
                f"{name} must lie in the plate [0, {self.length_1:g}] x "
                f"[0, {self.length_2:g}], got {p[outside][0].tolist()!r}"
            )
        return arr

    def nodal_lines(self, n_modes: int) -> tuple[tuple[NodalLine, ...], ...]:
        r"""For each of the ``n_modes`` modes, the lines inside the plate where it vanishes.

        Mode :math:`(j, k)` vanishes on :math:`\zeta_1 = c` for each interior zero
        :math:`c` of :math:`\phi^{(1)}_j` and on :math:`\zeta_2 = c` for each of
        :math:`\phi^{(2)}_k`:

        .. math::

            \cos(n\pi z/L) = 0 \iff z = \frac{(2i + 1) L}{2n}, \; i = 0, \dots, n - 1;
            \qquad \sin(n\pi z/L) = 0,\ 0 < z < L \iff z = \frac{i L}{n},
            \; i = 1, \dots, n - 1.

        The Dirichlet sides themselves, where every mode vanishes, are not listed.
        A point actuator on one of a mode's lines cannot steer that mode (Remark 1):
        there :meth:`eigenfunctions` and the point :meth:`input_vector` are exactly 0.
        Returns one tuple of :class:`NodalLine` per mode, in the order of
        :meth:`mode_indices`; the constant mode :math:`(0, 0)` has none.
        """
        out = []
        for j, k in self.mode_indices(n_modes).tolist():
            lines = [NodalLine(1, c) for c in self._zeros(1, j)]
            lines += [NodalLine(2, c) for c in self._zeros(2, k)]
            out.append(tuple(lines))
        return tuple(out)

    def _zeros(self, axis: int, n: int) -> list[float]:
        length = self.lengths[axis - 1]
        if self.axis(axis).boundary == "neumann":
            return [(2 * i + 1) * length / (2 * n) for i in range(n)]
        return [i * length / n for i in range(1, n)]

    # -- the actuator -------------------------------------------------------------------
    def input_vector(
        self, n_modes: int, q, actuator: str = "point", width: float | tuple = 0.0
    ) -> np.ndarray:
        r"""Modal input vector :math:`B_{jk}(q) = (\phi_{jk}, b_q)` of the actuator at ``q``.

        .. math::

            B_{jk}(q) = \int_0^{L_1}\!\!\int_0^{L_2} \phi_{jk}(\zeta)\, b_q(\zeta)\,d\zeta
                = \phi_{jk}(q) \quad\text{for } b_q = \delta(\zeta - q).

        A ``"box"`` footprint is uniform on the patch
        :math:`[q_1 - w_1/2, q_1 + w_1/2] \times [q_2 - w_2/2, q_2 + w_2/2]`,
        :math:`b_q = 1/(w_1 w_2)`; a ``"bump"`` is the product of the bar's
        :math:`\frac{2}{w_i}\cos^2(\pi(\zeta_i - q_i)/w_i)`. Both are products
        :math:`b_q = b^{(1)}_{q_1}(\zeta_1)\, b^{(2)}_{q_2}(\zeta_2)` of the bar's
        footprints, so

        .. math::

            B_{jk}(q) = B^{(1)}_j(q_1)\, B^{(2)}_k(q_2),

        each factor in closed form by the bar's
        :meth:`~workbench.modal.galerkin.ModalModel.input_vector`. As on the bar, a patch
        that sticks out of the plate is clipped to it and renormalized to unit integral
        (so the injected amount is always :math:`u`): the box becomes uniform on the
        clipped patch.

        Parameters
        ----------
        n_modes : int
            Number of modes n.
        q : array_like, shape (2,) or (m, 2)
            The actuator's centre, inside the plate.
        actuator : {"point", "box", "bump"}
            The footprint.
        width : float or (float, float)
            The footprint's widths :math:`(w_1, w_2)` (one float for a square patch),
            each in :math:`(0, L_i]`; 0 for the point actuator.

        Returns
        -------
        ndarray
            Shape (n,) for one position, (m, n) for m positions.
        """
        check.one_of("actuator", actuator, PLATE_ACTUATORS)
        widths = self._check_width(actuator, width)
        p = self.check_position("q", q)
        single = p.ndim == 1
        p = p.reshape(-1, 2)
        jk = self.mode_indices(n_modes)
        if actuator == "point":
            B = self.eigenfunctions(n_modes, p)
        else:
            B = np.ones((p.shape[0], jk.shape[0]))
            for axis in (1, 2):
                bar = self.axis(axis)
                first = int(bar.boundary == "dirichlet")
                index = jk[:, axis - 1]
                model = modal_model(
                    bar, int(index.max()) - first + 1, 1.0, actuator, widths[axis - 1]
                )
                B = B * model.input_vector(p[:, axis - 1])[:, index - first]
        return B[0] if single else B

    def check_width(self, actuator: str, width) -> tuple[float, float]:
        r"""The footprint's widths :math:`(w_1, w_2)`, or a ValueError naming ``width``.

        ``width`` is one float (a square patch) or a pair; it must be 0 for the point
        actuator and in :math:`(0, L_i]` along each axis otherwise (an actuator wider
        than the plate is refused, naming the side).
        """
        check.one_of("actuator", actuator, PLATE_ACTUATORS)
        return self._check_width(actuator, width)

    def project(self, n_modes: int, f: Callable) -> np.ndarray:
        r"""Modal coordinates :math:`x_{jk} = \int f\,\phi_{jk}\,d\zeta` of a profile, (n,).

        By the tensor product of the bar's composite Gauss–Legendre rule (8 points on each
        of :math:`P_i` panels along axis :math:`i`), evaluated separably: with
        :math:`F_{ab} = f(z^{(1)}_a, z^{(2)}_b)` and the bar's factors
        :math:`\Phi^{(i)}_{an} = w^{(i)}_a \phi^{(i)}_n(z^{(i)}_a)`,

        .. math::

            x_{jk} = \big(\Phi^{(1)T} F\, \Phi^{(2)}\big)_{jk}.

        :math:`P_i = \max(128, m_i)`, :math:`m_i` the number of 1-D factors along axis
        :math:`i` (the bar's rule: at most half a period of the highest factor per
        panel). ``f`` is called once as ``f(zeta_1, zeta_2)`` with ``zeta_1`` of shape
        (p_1, 1) and ``zeta_2`` of shape (1, p_2), as
        :meth:`~workbench.plant.plate.PlateFiniteElementPlant.initial_state` calls it, and
        must return values broadcastable to (p_1, p_2) (a constant is fine).
        """
        if not callable(f):
            raise ArgumentTypeError("f must be a callable profile f(zeta_1, zeta_2)")
        jk = self.mode_indices(n_modes)
        rules = []
        for axis in (1, 2):
            bar = self.axis(axis)
            first = int(bar.boundary == "dirichlet")
            m = int(jk[:, axis - 1].max()) - first + 1
            panels = check_project_budget(m)
            xi, wi = np.polynomial.legendre.leggauss(8)
            edges = np.linspace(0.0, bar.length, panels + 1)
            half, mid = 0.5 * np.diff(edges), 0.5 * (edges[:-1] + edges[1:])
            z = (mid[:, None] + half[:, None] * xi[None, :]).ravel()
            w = (half[:, None] * wi[None, :]).ravel()
            rules.append((z, w[:, None] * bar.eigenfunctions(m, z), first))
        (z1, W1, f1), (z2, W2, f2) = rules
        check.within_budget(
            "n_modes", 8.0 * z1.size * z2.size, f"a ({z1.size} x {z2.size}) tensor rule"
        )
        values = np.asarray(f(z1[:, None], z2[None, :]))
        shape = (z1.size, z2.size)
        F = check.array("f(zeta)", np.broadcast_to(values, shape), shape)
        G = W1.T @ F @ W2
        return G[jk[:, 0] - f1, jk[:, 1] - f2]

    def _check_width(self, actuator: str, width) -> tuple[float, float]:
        pair = np.shape(width) == (2,) and not isinstance(width, str | bytes)
        widths = tuple(check.real("width", w) for w in width) if pair else None
        if widths is None:
            w = check.real("width", width)
            widths = (w, w)
        if actuator == "point":
            if widths != (0.0, 0.0):
                raise ValueError(f"width must be 0 for a point actuator, got {width!r}")
            return widths
        for w, length, side in zip(widths, self.lengths, ("length_1", "length_2"), strict=True):
            if not np.isfinite(w) or w <= 0.0:
                raise ValueError(
                    f"width must be > 0 and finite for a {actuator!r} actuator, got {width!r}"
                )
            if w > length:
                raise ValueError(
                    f"width {w:g} is wider than the plate ({side} = {length:g}); "
                    f"the actuator must fit on the plate, got width={width!r}"
                )
        return widths


__all__ = ["PLATE_ACTUATORS", "TIE_TOLERANCE", "NodalLine", "Rectangle"]
