r"""The actuator arm (2) of the paper (§II-A): :math:`M\ddot q + C\dot q + Kq = u`.

:class:`Arm` holds the arm's physical constants. Its Lagrangian and non-conservative force

.. math::

    L(q, v) = \tfrac12 v^\top M v - \tfrac12 q^\top K q, \qquad f = u - C v

are what DMOC (:mod:`workbench.dmoc`) discretizes and what the variational integrator
(:mod:`workbench.dmoc.integrator`) steps forward.

One axis or several
    The paper's arm moves along one axis: :math:`M, C, K` are numbers and
    :math:`q \in \mathbb{R}`. A gantry, or any arm with :math:`d` coupled axes, has
    :math:`q \in \mathbb{R}^d` and :math:`d \times d` matrices: a symmetric positive
    definite mass :math:`M` and symmetric positive semidefinite :math:`C` and :math:`K`
    (diagonal for a gantry whose axes are independent). The one-axis arm is the case
    :math:`d = 1`; every formula of :mod:`workbench.dmoc` is written once, in the
    matrix form, and reads as the scalar one for :math:`d = 1`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from workbench.core import validate as check
from workbench.core.errors import ArgumentTypeError

#: Relative tolerance of the symmetry check: :math:`\|A - A^\top\|_F \le` this
#: :math:`\cdot\,\|A\|_F`.
SYMMETRY_RTOL = 1e-10
#: The mass matrix is positive definite when its smallest eigenvalue exceeds this times
#: its largest (a larger condition number cannot be solved for in double precision);
#: damping and stiffness are semidefinite when their smallest eigenvalue is at least
#: minus this times their largest absolute one (round-off of a rank-deficient matrix).
DEFINITE_RTOL = 1e-12

_FIELDS = ("mass", "damping", "stiffness")


def _short(value) -> str:
    text = " ".join(repr(value).split())
    return text if len(text) <= 60 else text[:57] + "..."


def _is_matrix_input(value) -> bool:
    """A list, tuple or array of one or more dimensions: the matrix form of a field."""
    return isinstance(value, list | tuple) or (isinstance(value, np.ndarray) and value.ndim >= 1)


def _matrix(name: str, value, size: int | None) -> np.ndarray:
    """``value`` as a finite symmetric float (d, d) array."""
    try:
        arr = np.asarray(value)
    except ValueError:  # a ragged list
        arr = None
    if arr is None or arr.dtype == object or arr.dtype.kind not in "iuf":
        raise ArgumentTypeError(
            f"{name} must be a real number or a real (d, d) matrix, got {_short(value)}"
        )
    arr = arr.astype(float)
    if arr.ndim == 1:
        raise ValueError(
            f"{name} must be a number or a square (d, d) matrix, got a 1-D array of shape "
            f"{arr.shape}; for a diagonal matrix use Arm.gantry or np.diag"
        )
    if arr.ndim != 2 or arr.shape[0] != arr.shape[1] or arr.shape[0] == 0:
        raise ValueError(
            f"{name} must be a number or a square (d, d) matrix, got shape {arr.shape}"
        )
    if size is not None and arr.shape[0] != size:
        raise ValueError(
            f"{name} must be {size}x{size} like the other matrices of the arm, got shape "
            f"{arr.shape}"
        )
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got non-finite entries")
    scale = np.linalg.norm(arr)
    if np.linalg.norm(arr - arr.T) > SYMMETRY_RTOL * scale:
        raise ValueError(
            f"{name} must be a symmetric matrix (to a relative {SYMMETRY_RTOL:g}), got "
            f"{_short(value)}"
        )
    return 0.5 * (arr + arr.T)


def _definite(name: str, A: np.ndarray, strict: bool) -> None:
    """Refuse ``A`` unless it is positive definite (``strict``) or semidefinite."""
    eig = np.linalg.eigvalsh(A)
    top = float(np.max(np.abs(eig)))
    if strict and not eig[0] > DEFINITE_RTOL * top:
        raise ValueError(
            f"{name} must be a symmetric positive definite matrix, got eigenvalues "
            f"from {eig[0]:.6g} to {eig[-1]:.6g}"
        )
    if not strict and eig[0] < -DEFINITE_RTOL * top:
        raise ValueError(
            f"{name} must be a symmetric positive semidefinite matrix, got smallest "
            f"eigenvalue {eig[0]:.6g}"
        )


@dataclass(frozen=True)
class Arm:
    r"""The linear actuator arm (2), :math:`M\ddot q + C\dot q + Kq = u`.

    The paper writes the motor force of (2) as f; its DMOC example calls it u and
    keeps f = u − C v for the whole non-conservative force. This module follows the
    example.

    Parameters
    ----------
    mass : float or array_like
        Inertia :math:`M` > 0, in kg; or a symmetric positive definite (d, d) mass
        matrix.
    damping : float or array_like
        Viscous damping :math:`C` ≥ 0, in N·s/m; or a symmetric positive semidefinite
        (d, d) matrix.
    stiffness : float or array_like
        Spring constant :math:`K` ≥ 0, in N/m; or a symmetric positive semidefinite
        (d, d) matrix.

    Any consistent set of units works; positions are then in the length unit of the
    PDE domain (the paper's bar has length 1) and forces in mass·length/time².

    One axis or a matrix arm
        With three numbers the arm has one axis and its fields stay plain floats, as in
        the paper. As soon as one field is a list or an array the arm is a *matrix arm*
        with :math:`d` axes, and every field is stored as a read-only (d, d) float
        array:

        * a (d, d) array is the matrix itself; it must be symmetric to a relative
          :data:`SYMMETRY_RTOL` and is stored exactly symmetrized;
        * a number c is :math:`c I` (the defaults 0 give zero matrices);
        * a 1-D array is refused: it could be a diagonal or a mistake. A gantry, whose
          matrices are diagonal, is :meth:`Arm.gantry` with one number per axis.

        The mass must be positive definite (smallest eigenvalue above
        :data:`DEFINITE_RTOL` times the largest), damping and stiffness positive
        semidefinite. A matrix arm with d = 1 (``Arm(mass=[[2.0]])``) is the same arm
        as ``Arm(2.0)`` but keeps the matrix shapes: its DMOC transfer has positions of
        shape (N + 1, 1), where the float arm's have shape (N + 1,).

    Equality and hashing
        Two arms are equal when they are of the same kind (floats or matrices) and
        their fields are equal entry by entry; equal arms hash alike, so an arm can be a
        cache key.

    Raises
    ------
    ValueError
        Naming the field (``mass``, ``damping`` or ``stiffness``): a value that is not
        finite, a negative number, a non-square, non-symmetric or indefinite matrix, or
        matrices of different sizes. A bool or a string raises
        :class:`~workbench.core.errors.ArgumentTypeError`.
    """

    mass: float | np.ndarray
    damping: float | np.ndarray = 0.0
    stiffness: float | np.ndarray = 0.0

    def __post_init__(self) -> None:
        values = {name: getattr(self, name) for name in _FIELDS}
        if not any(_is_matrix_input(v) for v in values.values()):
            # Store plain floats: a numpy scalar or an int is a number, a bool or str is not.
            object.__setattr__(self, "mass", check.positive("mass", self.mass))
            object.__setattr__(self, "damping", check.nonnegative("damping", self.damping))
            object.__setattr__(self, "stiffness", check.nonnegative("stiffness", self.stiffness))
            return
        size = None
        matrices = {}
        for name, value in values.items():  # the matrices first: they fix d
            if _is_matrix_input(value):
                matrices[name] = _matrix(name, value, size)
                size = matrices[name].shape[0]
        for name, value in values.items():
            if name not in matrices:
                c = check.finite(name, value)
                matrices[name] = c * np.eye(size)
        for name in _FIELDS:
            _definite(name, matrices[name], strict=name == "mass")
            matrices[name].setflags(write=False)
            object.__setattr__(self, name, matrices[name])

    def _key(self) -> tuple:
        """The fields as hashable values: floats, or (shape, bytes) of the matrices."""
        out = []
        for f in fields(self):
            x = getattr(self, f.name)
            if isinstance(x, np.ndarray):
                out.append((x.shape, (x + 0.0).tobytes()))  # + 0.0 turns -0.0 into 0.0
            else:
                out.append(x)
        return tuple(out)

    def __eq__(self, other: object) -> bool:
        if other.__class__ is not self.__class__:
            return NotImplemented
        return self._key() == other._key()

    def __hash__(self) -> int:
        return hash(self._key())

    def __reduce__(self):
        # A pickled or deep-copied arm is built and checked afresh: its matrices are
        # read-only again (a plain copy of the state would make them writable).
        return (self.__class__, (self.mass, self.damping, self.stiffness))

    @classmethod
    def gantry(cls, mass, damping=0.0, stiffness=0.0) -> Arm:
        r"""A gantry: d independent axes, with diagonal :math:`M`, :math:`C` and :math:`K`.

        Each argument gives one number per axis (d of them), or one number for every
        axis; at least one must give d numbers.

        .. math::

            M = \operatorname{diag}(m_1, \dots, m_d), \quad
            C = \operatorname{diag}(c_1, \dots, c_d), \quad
            K = \operatorname{diag}(k_1, \dots, k_d)

        Examples
        --------
        >>> Arm.gantry(mass=[2.0, 5.0], stiffness=[4.0, 1.0]).axes
        2
        """
        values = {"mass": mass, "damping": damping, "stiffness": stiffness}
        sizes = {}
        for name, value in values.items():
            if isinstance(value, list | tuple | np.ndarray):
                try:
                    sizes[name] = np.size(value)
                except ValueError:  # a ragged list
                    raise ArgumentTypeError(
                        f"{name} must be one number per axis, got {_short(value)}"
                    ) from None
        if not sizes:
            raise ValueError(
                "mass, damping or stiffness must give one number per axis of the gantry, "
                f"got only numbers {mass!r}, {damping!r}, {stiffness!r}"
            )
        d = next(iter(sizes.values()))
        diagonals = {}
        for name, value in values.items():
            diagonal = check.array(name, value, (d,), allow_scalar=True)
            diagonals[name] = np.diag(diagonal)
        return cls(**diagonals)

    @classmethod
    def scaled(cls, L: float = 10.0) -> Arm:
        r"""The scaled arm of Fig. 2: :math:`M = 10L^2`, :math:`C = 10^{-3}L`, :math:`K = 2L`."""
        L = check.positive("L", L)
        return cls(mass=10.0 * L**2, damping=1e-3 * L, stiffness=2.0 * L)

    @property
    def is_matrix(self) -> bool:
        """True for a matrix arm (fields are (d, d) arrays), False for the float arm."""
        return isinstance(self.mass, np.ndarray)

    @property
    def axes(self) -> int:
        """The number d of axes: 1 for the float arm."""
        return self.mass.shape[0] if self.is_matrix else 1

    @property
    def matrices(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:math:`(M, C, K)` as (d, d) float arrays, also for the float arm (1 x 1)."""
        return tuple(np.atleast_2d(np.asarray(getattr(self, n), dtype=float)) for n in _FIELDS)

    @property
    def natural_frequency(self) -> float | np.ndarray:
        r"""Undamped natural frequency :math:`\omega = \sqrt{K/M}`, in rad/s.

        For a matrix arm, the d natural frequencies in ascending order: the square
        roots of the generalized eigenvalues :math:`K\phi = \omega^2 M\phi`.
        """
        if not self.is_matrix:
            return math.sqrt(self.stiffness / self.mass)
        L = np.linalg.cholesky(self.mass)
        Linv = np.linalg.inv(L)
        eig = np.linalg.eigvalsh(Linv @ self.stiffness @ Linv.T)
        return np.sqrt(np.clip(eig, 0.0, None))
