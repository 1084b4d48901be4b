"""Small validators shared by the parameter dataclasses (messages: key, value, expectation).

The physical bounds below keep every derived quantity of a run finite (squared distances,
turn radii, nominal commands, the number of steps) while staying far beyond any real vehicle:
they are what "finite but absurd" inputs such as ``1e308`` are refused against.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .errors import ParameterError

#: Largest coordinate, length or distance, m (|x| <= 1e7 m: beyond the Earth's radius).
LENGTH_MAX = 1e7
#: Largest speed or climb rate, m/s (about 30 times the speed of sound).
SPEED_MAX = 1e4
#: Largest turn rate, rad/s (about 160 turns per second).
TURN_RATE_MAX = 1e3


def is_number(value: Any) -> bool:
    """Whether ``value`` is a real number (``bool`` is not)."""
    return not isinstance(value, bool) and isinstance(value, (int, float, np.integer, np.floating))


def is_finite_number(value: Any) -> bool:
    """Whether ``value`` is a real number that converts to a finite float (``10**400`` does not)."""
    if not is_number(value):
        return False
    try:
        return math.isfinite(float(value))
    except OverflowError:
        return False


def show(value: Any) -> str:
    """``repr(value)`` for a message, an integer too long to read shortened to its digit count."""
    if isinstance(value, (int, np.integer)) and not isinstance(value, bool) and abs(int(value)) >= 10**30:
        digits = str(abs(int(value)))
        return f"{'-' if value < 0 else ''}{digits[:6]}... ({len(digits)} digits)"
    return repr(value)


def finite(name: str, value: Any, error: type[Exception] = ParameterError) -> float:
    """Return ``value`` as a float, or raise ``error`` if it is not a finite real number."""
    if not is_finite_number(value):
        raise error(f"{name}: expected a finite number, got {show(value)}")
    return float(value)


def positive(name: str, value: Any, error: type[Exception] = ParameterError) -> float:
    """Return ``value`` as a float, or raise ``error`` if it is not finite and > 0."""
    number = finite(name, value, error)
    if number <= 0.0:
        raise error(f"{name}: expected a number > 0, got {show(value)}")
    return number


def positive_or_inf(name: str, value: Any) -> float:
    """Return ``value`` as a float, or raise if it is not > 0 (``inf`` allowed)."""
    if not (is_finite_number(value) or (isinstance(value, (float, np.floating)) and math.isinf(value))):
        raise ParameterError(f"{name}: expected a number > 0 or inf, got {show(value)}")
    value = float(value)
    if not value > 0.0:
        raise ParameterError(f"{name}: expected a number > 0 or inf, got {show(value)}")
    return value


def nonnegative(name: str, value: Any, error: type[Exception] = ParameterError) -> float:
    """Return ``value`` as a float, or raise ``error`` if it is not finite and >= 0."""
    number = finite(name, value, error)
    if number < 0.0:
        raise error(f"{name}: expected a number >= 0, got {show(value)}")
    return number


def at_most(name: str, value: float, high: float, unit: str = "", error: type[Exception] = ParameterError) -> float:
    """Return ``value``, or raise ``error`` if it exceeds ``high`` (the message gives ``unit``)."""
    if value > high:
        raise error(f"{name}: expected a number <= {high:g}{' ' + unit if unit else ''}, got {show(value)}")
    return value


def in_open_interval(name: str, value: Any, low: float, high: float) -> float:
    """Return ``value`` as a float, or raise if it is not in (low, high)."""
    value = finite(name, value)
    if not low < value < high:
        raise ParameterError(f"{name}: expected a number in ({low}, {high}), got {show(value)}")
    return value


def state_array(name: str, value: Any, width: int) -> np.ndarray:
    """Return ``value`` as a float array of shape (..., width) with no NaN, or raise.

    Only real numbers are taken: booleans, complex numbers and strings are refused, not cast.
    """
    real_numbers(name, value, f"an array of numbers of shape (..., {width})")
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(
            f"{name}: expected an array of numbers of shape (..., {width}), got {show(value)}"
        ) from None
    if array.ndim < 1 or array.shape[-1] != width:
        raise ParameterError(f"{name}: expected an array of shape (..., {width}), got shape {array.shape}")
    bad = ~np.isfinite(array)
    if bad.any():
        index = tuple(int(i) for i in np.argwhere(bad)[0])
        raise ParameterError(f"{name}: expected finite values, got {float(array[index])!r} at index {index}")
    return array


# --------------------------------------------------------------------------- typed inputs
# Numbers and flags that enter from a file or a library call are taken only in their own type:
# a bool, a complex number or a string is never cast to a float, nor a word to a flag.

_REAL_KINDS = "iuf"  # numpy dtype kinds of real numbers (bool is "b", complex "c")


def real_numbers(name: str, value: Any, expected: str) -> None:
    """Raise ``ParameterError`` unless ``value`` holds only real numbers (no bool, complex or str).

    An array is checked by its dtype (cheap on the hot path); nested lists item by item.
    """
    if isinstance(value, np.ndarray):
        if value.dtype.kind in _REAL_KINDS:
            return
        if value.dtype.kind != "O":
            raise ParameterError(f"{name}: expected {expected}, got an array of dtype {value.dtype}")
        items: Any = value.ravel().tolist()
    else:
        items = [value]
    stack = list(items)
    while stack:
        item = stack.pop()
        if isinstance(item, (list, tuple)):
            stack.extend(item)
        elif isinstance(item, np.ndarray):
            real_numbers(name, item, expected)
        elif not is_number(item):
            raise ParameterError(f"{name}: expected {expected}, got {type(item).__name__} {show(item)}")


def flags(name: str, value: Any, count: int) -> np.ndarray:
    """Return ``value`` as a bool array of shape ``(count,)``; only true/false (Python or numpy
    booleans), never words such as ``"no"`` (a non-empty string is true) or numbers."""
    array = np.asarray(value, dtype=object) if not isinstance(value, np.ndarray) else value
    if array.dtype.kind != "b" and not (
        array.dtype.kind == "O" and all(isinstance(item, (bool, np.bool_)) for item in array.ravel().tolist())
    ):
        raise ParameterError(f"{name}: expected {count} booleans (true or false), got {show(value)}")
    if array.shape != (count,):
        raise ParameterError(f"{name}: expected {count} flags (one per aircraft), got shape {array.shape}")
    return array.astype(bool)
