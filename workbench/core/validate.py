"""The one validation layer of the workbench: argument checks shared by every module.

Every public constructor and ``solve`` checks each argument here *before* any work
starts: its type, its finiteness, its range and its shape. Each check raises with a
message that names the argument and says what is allowed, so that a student who
mistypes a slider value learns what went wrong:

* a value of the wrong *type* (a bool or a string where a number is meant, a list where
  a pair is meant) raises :class:`~workbench.core.errors.ArgumentTypeError`, which is both a
  :class:`TypeError` and a :class:`ValueError`;
* a value of the right type but outside the allowed set (negative, NaN, infinite,
  wrong shape) raises :class:`ValueError`.

Booleans are refused wherever a number is meant (``True`` is an ``int`` to Python, but
``mass=True`` is a mistake, not a mass of 1), and so are numeric strings (``'1000'``):
converting them silently would hide the mistake until numpy fails somewhere else.

Infinite bounds
    :func:`bounds` accepts an infinite side only where the caller documents that a side
    may be open, and never a pair with both sides infinite: "no bounds" is spelled
    ``None``, so that ``(inf, inf)`` cannot silently switch a constraint off.

Memory budget
    :data:`MEMORY_BUDGET_BYTES` (256 MiB) bounds the largest dense array a single call
    may need; :func:`within_budget` refuses, with the figure, work that would exceed it.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Sequence

import numpy as np

from workbench.core.errors import ArgumentTypeError

#: The largest dense work array one call may allocate, in bytes (256 MiB).
MEMORY_BUDGET_BYTES = 256 * 2**20


def _describe(value) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def real(name: str, value) -> float:
    """Return ``value`` as a float if it is a real number (not a bool, str or array).

    NaN and infinities pass; use :func:`finite` to refuse them.
    """
    if isinstance(value, np.ndarray) and value.ndim == 0:
        value = value[()]
    if isinstance(value, bool | np.bool_):
        raise ArgumentTypeError(f"{name} must be a real number, not a bool, got {value!r}")
    if isinstance(value, str | bytes):
        raise ArgumentTypeError(
            f"{name} must be a real number, not a string, got {_describe(value)}"
        )
    if not isinstance(value, numbers.Real):
        raise ArgumentTypeError(
            f"{name} must be a real number, got {type(value).__name__} {_describe(value)}"
        )
    return float(value)


def finite(name: str, value: float) -> float:
    """Return ``value`` as a float, or raise if it is not a finite real number."""
    v = real(name, value)
    if not math.isfinite(v):
        raise ValueError(f"{name} must be a finite real number, got {value!r}")
    return v


def positive(name: str, value: float) -> float:
    """Return ``value`` if it is finite and > 0."""
    v = finite(name, value)
    if v <= 0:
        raise ValueError(f"{name} must be > 0, got {value!r}")
    return v


def positive_or_inf(name: str, value: float, meaning: str = "no limit") -> float:
    """Return ``value`` if it is > 0 and not NaN; ``inf`` is allowed and means ``meaning``."""
    v = real(name, value)
    if math.isnan(v) or v <= 0:
        raise ValueError(f"{name} must be > 0 (inf for {meaning}), got {value!r}")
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
    """Return ``value`` if it is an integer >= ``minimum`` (a bool or float is refused)."""
    if isinstance(value, bool | np.bool_) or not isinstance(value, int | np.integer):
        raise ArgumentTypeError(f"{name} must be an integer >= {minimum}, got {_describe(value)}")
    if value < minimum:
        raise ValueError(f"{name} must be an integer >= {minimum}, got {value!r}")
    return int(value)


def integer_in_range(name: str, value: int, minimum: int, maximum: int) -> int:
    """Return ``value`` if it is an integer in [minimum, maximum]."""
    if isinstance(value, bool | np.bool_) or not isinstance(value, int | np.integer):
        raise ArgumentTypeError(
            f"{name} must be an integer in [{minimum}, {maximum}], got {_describe(value)}"
        )
    if not minimum <= value <= maximum:
        raise ValueError(f"{name} must be an integer in [{minimum}, {maximum}], got {value!r}")
    return int(value)


def one_of(name: str, value: str, choices: Sequence[str]) -> str:
    """Return ``value`` if it is one of the strings ``choices``."""
    if not isinstance(value, str):
        raise ArgumentTypeError(
            f"{name} must be one of {tuple(choices)}, got {type(value).__name__} "
            f"{_describe(value)}"
        )
    if value not in choices:
        raise ValueError(f"{name} must be one of {tuple(choices)}, got {value!r}")
    return value


def bounds(
    name: str,
    value: Sequence[float] | None,
    allow_none: bool = True,
    allow_open: bool = True,
):
    """Return ``(low, high)`` as floats with low <= high, or None.

    With ``allow_open`` one side may be infinite (``-inf`` below, ``inf`` above); both
    sides infinite is always refused, since "no bound" is ``None``. Without it both
    sides must be finite.
    """
    if value is None:
        if allow_none:
            return None
        raise ValueError(f"{name} must be a pair (low, high), got None")
    if isinstance(value, str | bytes) or not isinstance(value, Sequence | np.ndarray):
        raise ArgumentTypeError(f"{name} must be a pair (low, high), got {_describe(value)}")
    if len(value) != 2 or (isinstance(value, np.ndarray) and value.ndim != 1):
        raise ValueError(f"{name} must be a pair (low, high), got {_describe(value)}")
    low, high = (real(name, v) for v in value)
    if math.isnan(low) or math.isnan(high):
        raise ValueError(f"{name} must not contain NaN, got {value!r}")
    if low > high:
        raise ValueError(f"{name}: the lower bound {low:g} is above the upper bound {high:g}")
    if not allow_open and not (math.isfinite(low) and math.isfinite(high)):
        raise ValueError(f"{name} must be two finite numbers (low, high), got {value!r}")
    if low == math.inf or high == -math.inf or (math.isinf(low) and math.isinf(high)):
        raise ValueError(
            f"{name} = {value!r} bounds nothing; give at least one finite side"
            + (" (or None for no bounds)" if allow_none else "")
        )
    return low, high


def array(name: str, value, shape: tuple[int, ...], allow_scalar: bool = False) -> np.ndarray:
    """Return ``value`` as a finite float array of exactly ``shape``.

    Booleans and strings are refused; with ``allow_scalar`` a single number is broadcast
    to ``shape``.
    """
    arr = np.asarray(value) if not isinstance(value, str | bytes) else None
    if arr is None or arr.dtype == object or arr.dtype.kind not in "iuf":
        want = "x".join(str(s) for s in shape) if shape else "scalar"
        kind = "strings" if arr is not None and arr.dtype.kind in "USO" else None
        if arr is not None and arr.dtype.kind == "b":
            kind = "booleans"
        raise ArgumentTypeError(
            f"{name} must be real numbers of shape ({want}), got "
            f"{kind or type(value).__name__} {_describe(value)}"
        )
    arr = arr.astype(float)
    if allow_scalar and arr.ndim == 0:
        arr = np.full(shape, float(arr))
    if arr.shape != tuple(shape):
        raise ValueError(f"{name} must have shape {tuple(shape)}, got shape {arr.shape}")
    if not np.isfinite(arr).all():
        raise ValueError(f"{name} must be finite, got non-finite entries")
    return arr


def within_budget(name: str, nbytes: float, what: str, budget: float = MEMORY_BUDGET_BYTES):
    """Refuse work whose dense arrays would need more than ``budget`` bytes.

    ``what`` says what would be allocated, e.g. ``"the (points x modes) basis"``.
    """
    if nbytes > budget:
        raise ValueError(
            f"{name}: {what} would need {_bytes(nbytes)}, over the memory budget of "
            f"{_bytes(budget)}; choose a smaller {name}"
        )


def _bytes(n: float) -> str:
    for unit, size in (("GiB", 2**30), ("MiB", 2**20), ("KiB", 2**10)):
        if n >= size:
            return f"{n / size:.3g} {unit}"
    return f"{n:.0f} bytes"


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
