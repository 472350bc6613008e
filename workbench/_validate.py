"""Small argument checks shared by every module.

Each check raises :class:`ValueError` with a message that names the argument and the
allowed range, so that a student who mistypes a slider value learns what went wrong.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np


def finite(name: str, value: float) -> float:
    """Return ``value`` as a float, or raise if it is not a finite real number."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a finite real number, got {value!r}") from None
    if not math.isfinite(v):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return v


def positive(name: str, value: float) -> float:
    """Return ``value`` if it is finite and > 0."""
    v = finite(name, value)
    if v <= 0:
        raise ValueError(f"{name} must be > 0, got {value!r}")
    return v


def nonnegative(name: str, value: float) -> float:
    """Return ``value`` if it is finite and >= 0."""
    v = finite(name, value)
    if v < 0:
        raise ValueError(f"{name} must be >= 0, got {value!r}")
    return v


def in_interval(name: str, value: float, low: float, high: float) -> float:
    """Return ``value`` if it is finite and in the closed interval [low, high]."""
    v = finite(name, value)
    if not low <= v <= high:
        raise ValueError(f"{name} must lie in [{low:g}, {high:g}], got {value!r}")
    return v


def integer_at_least(name: str, value: int, minimum: int) -> int:
    """Return ``value`` if it is an integer >= ``minimum``."""
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise ValueError(f"{name} must be an integer >= {minimum}, got {value!r}")
    if value < minimum:
        raise ValueError(f"{name} must be an integer >= {minimum}, got {value!r}")
    return int(value)


def bounds(name: str, value: Sequence[float] | None, allow_none: bool = True):
    """Return ``(low, high)`` as floats with low <= high (±inf allowed), or None."""
    if value is None:
        if allow_none:
            return None
        raise ValueError(f"{name} must be a pair (low, high), got None")
    try:
        low, high = value
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a pair (low, high), got {value!r}") from None
    try:
        low, high = float(low), float(high)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must hold two real numbers, got {value!r}") from None
    if math.isnan(low) or math.isnan(high):
        raise ValueError(f"{name} must not contain NaN, got {value!r}")
    if low > high:
        raise ValueError(f"{name}: the lower bound {low:g} is above the upper bound {high:g}")
    return low, high


def real_number(name: str, value) -> float:
    """Return ``value`` as a float (±inf and NaN pass; later checks judge them).

    Raises :class:`TypeError` naming ``name`` for a bool, a string, an array or anything
    else that is not one real number: ``Q=True`` is a mistake, not the weight 1.
    """
    if isinstance(value, bool | np.bool_) or not isinstance(value, int | float | np.number):
        if not (isinstance(value, np.ndarray) and value.ndim == 0 and value.dtype.kind in "iuf"):
            raise TypeError(f"{name} must be a real number, got {value!r}")
    if isinstance(value, complex | np.complexfloating):
        raise TypeError(f"{name} must be a real number, got {value!r}")
    return float(value)


def open_bounds(name: str, pair):
    """Return ``pair`` (or None) if each side is finite or open in its own direction.

    ``(-inf, 9)`` and ``(-9, inf)`` have one open side, ``(-inf, inf)`` none closed;
    ``(inf, inf)`` or ``(-inf, -inf)`` admit no value and are refused.
    """
    if pair is None:
        return None
    low, high = pair
    if low == math.inf or high == -math.inf:
        raise ValueError(
            f"{name} must have a finite lower bound or -inf, and a finite upper bound or "
            f"+inf, got {pair!r}"
        )
    return pair
