"""Checks of user input shared by the Python classes and builders.

Each check returns the value converted (float, int, a float array) or raises
:class:`pynet.InputError` whose message names the owner (``rhombic_net``,
``scene``, ``mesh``, ...), the parameter and what it may be: a clear error at
the call that made the mistake, instead of a TypeError, a numpy broadcast
error or a silently truncated value further down.
"""

from __future__ import annotations

import math
import numbers

import numpy as np

from .exceptions import InputError

__all__ = ["real", "integer", "vector", "real_array", "integer_array", "interval_text"]


def interval_text(low: float, high: float, open_low: bool, open_high: bool) -> str:
    """'(0, inf)', '[0, 90)': the allowed range as a message shows it."""
    def bound(value):
        return "inf" if value == math.inf else "-inf" if value == -math.inf else f"{value:g}"

    return f"{'(' if open_low or low == -math.inf else '['}{bound(low)}, {bound(high)}" \
           f"{')' if open_high or high == math.inf else ']'}"


def _within(low: float, high: float, open_low: bool = False, open_high: bool = False) -> str:
    """' in [0, 90)' for a bounded range, '' for the whole real line."""
    if low == -math.inf and high == math.inf:
        return ""
    return f" in {interval_text(low, high, open_low, open_high)}"


def _unit(unit: str) -> str:
    return f" [{unit}]" if unit else ""


def _scalar(value):
    """The single number in ``value`` (a Python or numpy number, or a size-1 array), else None."""
    if isinstance(value, (bool, np.bool_, str, bytes)) or value is None:
        return None
    if isinstance(value, np.ndarray):
        if value.size != 1 or value.dtype.kind not in "iufc":
            return None
        value = value.reshape(()).item()
    return value if isinstance(value, numbers.Number) else None


def real(owner: str, name: str, value, low: float = -math.inf, high: float = math.inf, *,
         open_low: bool = False, open_high: bool = False, unit: str = "") -> float:
    """A finite real number in the interval, as float."""
    number = _scalar(value)
    within = _within(low, high, open_low, open_high)
    if number is None or isinstance(number, complex) or not math.isfinite(number):
        raise InputError(f"{owner}: {name} must be a finite real number{within}{_unit(unit)}, got {value!r}")
    number = float(number)
    if number < low or number > high or (open_low and number == low) or (open_high and number == high):
        raise InputError(f"{owner}: {name} must be{within}{_unit(unit)}, got {value!r}")
    return number


def integer(owner: str, name: str, value, low: float = -math.inf, high: float = math.inf) -> int:
    """An integer in [low, high]; a real of integral value (2.0) counts, 1.5 does not."""
    number = _scalar(value)
    within = _within(low, high)
    if number is None or isinstance(number, complex) or not math.isfinite(number) or number != int(number):
        raise InputError(f"{owner}: {name} must be an integer{within}, got {value!r}")
    number = int(number)
    if not low <= number <= high:
        raise InputError(f"{owner}: {name} must be{within}, got {value!r}")
    return number


def _numbers(owner, name, value, shape, what):
    """``value`` as a numpy array of numbers of ``shape`` (a scalar broadcast to it when
    ``broadcast``), else InputError naming the shape."""
    try:
        array = np.asarray(value)
    except (TypeError, ValueError) as exc:  # ragged nested lists
        raise InputError(f"{owner}: {name} must be an array of {what}: {exc}") from None
    if array.dtype.kind not in "iufc":
        raise InputError(f"{owner}: {name} must be an array of {what}, got {value!r:.200}")
    if array.dtype.kind == "c":
        if np.any(array.imag != 0):
            raise InputError(f"{owner}: {name} must be real, got a complex value")
        array = array.real
    if shape is not None and array.shape != tuple(shape):
        raise InputError(f"{owner}: {name} has shape {array.shape}, expected {tuple(shape)}")
    return array


def real_array(owner: str, name: str, value, shape=None, *, broadcast: bool = False) -> np.ndarray:
    """A float64 array of ``shape``; with ``broadcast`` a single number fills it."""
    array = _numbers(owner, name, value, None, "real numbers")
    if broadcast and shape is not None and array.ndim == 0:
        array = np.full(shape, array, dtype=float)
    return _numbers(owner, name, array, shape, "real numbers").astype(float, copy=True)


def integer_array(owner: str, name: str, value, shape=None) -> np.ndarray:
    """An int64 array of ``shape``, refusing values that are not integers (0.5, 1.7)."""
    array = _numbers(owner, name, value, shape, "integers")
    if array.dtype.kind == "f":
        bad = ~np.isfinite(array) | (array != np.round(array))
        if np.any(bad):
            flat = int(np.flatnonzero(bad.ravel())[0])
            raise InputError(f"{owner}: {name} must hold integers, got {float(array.ravel()[flat])!r} "
                             f"(flat entry {flat})")
    return array.astype(np.int64)


def vector(owner: str, name: str, value, length: int = 3, unit: str = "") -> tuple[float, ...]:
    """A tuple of exactly ``length`` finite reals: a short vector is refused, never padded."""
    if isinstance(value, (str, bytes)) or _scalar(value) is not None and np.ndim(value) == 0:
        raise InputError(f"{owner}: {name} must be {length} real numbers{_unit(unit)}, got {value!r}")
    array = _numbers(owner, name, value, None, "real numbers")
    if array.ndim != 1 or array.size != length:
        raise InputError(f"{owner}: {name} must be {length} real numbers{_unit(unit)}, "
                         f"got {array.size} ({np.asarray(value).tolist()!r})")
    if not np.all(np.isfinite(array)):
        raise InputError(f"{owner}: {name} must be finite{_unit(unit)}, got {array.tolist()!r}")
    return tuple(float(v) for v in array)
