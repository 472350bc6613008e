r"""The nondimensional units in which the DMOC QP (10a)–(10d) is solved.

In physical units the numbers of the DMOC transfer span many decades (the Fig. 2
transfer costs 3.75e6; a heavy arm or a short step pushes the cost past 1e18). With the
distance :math:`D`, duration :math:`T` and force :math:`F` of :class:`Scales` the
transfer is O(1), and the equations (10a)–(10c) keep their form with every symbol
hatted. :func:`transfer_scales` picks the units of one transfer;
:func:`~workbench.dmoc.build_dmoc` builds the scaled twin of the QP with them.

A matrix arm (:class:`~workbench.dmoc.arm.Arm` with d axes) gets one set of units for
all its axes: :math:`D` from the Euclidean lengths of the boundary vectors and
:math:`F` from the spectral norms (largest eigenvalues) of :math:`M, C, K`. Both are
invariant under a rotation of the coordinates, and for d = 1 they are the scalar
formulas. The scaled matrices then have norms summing to 1, so the scaled QP is as well
conditioned as the arm's own anisotropy allows (the condition number of :math:`\hat M`
is that of :math:`M`); a diagonal gantry whose axes differ by many decades is better
solved axis by axis.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from workbench.dmoc.arm import Arm


@dataclass(frozen=True)
class Scales:
    r"""The units in which :func:`~workbench.dmoc.build_dmoc` solves the QP: O(1) for the transfer.

    With the distance :math:`D`, the duration :math:`T = N_d h` and the force
    :math:`F = D\,(M/T^2 + C/T + K)` (the force that accelerates, damps or holds the arm
    over the distance :math:`D` in the time :math:`T`), the dimensionless quantities are

    .. math::

        \hat q = q / D, \quad \hat u = u / F, \quad \hat h = h / T = 1/N_d, \quad
        \hat v = v\,T / D, \quad
        \hat M = \frac{M D}{T^2 F}, \quad \hat C = \frac{C D}{T F}, \quad
        \hat K = \frac{K D}{F},

    so that :math:`\hat M + \hat C + \hat K = 1`. For a matrix arm :math:`M, C, K` in
    :math:`F` are their spectral norms :math:`\|M\|_2` (largest eigenvalues), the
    hatted matrices are the matrices times the same factors, and
    :math:`\|\hat M\|_2 + \|\hat C\|_2 + \|\hat K\|_2 = 1`. Dividing (10a)–(10c) by :math:`F`
    gives the *same* equations with every symbol hatted, and the cost is
    :math:`J = T F^2 \hat J`.

    Attributes
    ----------
    distance, time, force : float
        :math:`D` (length), :math:`T` (time) and :math:`F` (force).
    """

    distance: float
    time: float
    force: float

    @property
    def velocity(self) -> float:
        """:math:`D/T`, the unit of the dimensionless velocity."""
        return self.distance / self.time

    @property
    def cost(self) -> float:
        r""":math:`T F^2`, the unit of the dimensionless cost :math:`\hat J`."""
        return self.time * self.force**2


def _length(x) -> float:
    """:math:`|x|` of a number, the Euclidean length of a vector (exact for d = 1)."""
    return math.hypot(*np.ravel(np.asarray(x, dtype=float)))


def _size(A) -> float:
    """:math:`|A|` of a number, the spectral norm of a symmetric matrix."""
    if isinstance(A, np.ndarray):
        return float(np.max(np.abs(np.linalg.eigvalsh(A))))
    return abs(float(A))


def transfer_scales(arm: Arm, start, end, v_start, v_end, duration: float) -> Scales:
    r"""The :class:`Scales` of a transfer: :math:`D` is the distance to cover,

    .. math::

        D = \max\big(\|q(T) - q(0)\|,\; \|\dot q(0)\|\,T,\; \|\dot q(T)\|\,T\big),

    or :math:`\max(\|q(0)\|, \|q(T)\|, 1)` for a transfer that covers no distance at
    all, with the Euclidean length :math:`\|\cdot\|` (the absolute value for one axis);
    :math:`F = D\,(\|M\|_2/T^2 + \|C\|_2/T + \|K\|_2)`.
    """
    with np.errstate(over="ignore"):  # an overflow to inf is caught below
        distance = _length(np.subtract(end, start, dtype=float))
    D = max(distance, _length(v_start) * duration, _length(v_end) * duration)
    if not D > 0 or not math.isfinite(D):
        D = max(_length(start), _length(end), 1.0)
    T = duration
    F = D * (_size(arm.mass) / T**2 + _size(arm.damping) / T + _size(arm.stiffness))
    return Scales(distance=D, time=T, force=F)


def _value(x):
    """A float arm's field as a float, a matrix arm's as its array."""
    return x if isinstance(x, np.ndarray) else float(x)


def scaled_arm(arm: Arm, scales: Scales) -> tuple:
    r"""The arm's :math:`\hat M = M D / (T^2 F)`, :math:`\hat C = C D / (T F)` and
    :math:`\hat K = K D / F` in the units of ``scales``: floats for the float arm,
    (d, d) arrays for a matrix arm."""
    D, T, F = scales.distance, scales.time, scales.force
    M, C, K = (_value(x) for x in (arm.mass, arm.damping, arm.stiffness))
    return M * D / (T**2 * F), C * D / (T * F), K * D / F


def scaled_pair(pair: tuple[float, float] | None, unit: float) -> tuple[float, float] | None:
    """The bound ``pair`` (or None) in units of ``unit``."""
    return None if pair is None else (pair[0] / unit, pair[1] / unit)
