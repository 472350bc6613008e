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
