"""Validation of controller parameters (one clear ParameterError per bad value).

The values come from a scenario's ``[controller] params`` (TOML) or a caller, so every
validator takes any object and returns the checked value as float or a float64 array.
"""

from __future__ import annotations

import math
from typing import Any, TypeGuard

import numpy as np
from numpy.typing import NDArray

from veloce_mj.errors import ParameterError


def is_real_number(value: object) -> TypeGuard[int | float | np.integer[Any] | np.floating[Any]]:
    """True for one real number: no string, no boolean (TOML's "600" and true are not gains)."""
    return isinstance(value, int | float | np.integer | np.floating) and not isinstance(
        value, bool | np.bool_
    )


def numbers_only(value: object) -> bool:
    """True for a real number or a (nested) list of them: no strings, no booleans (TOML's
    "600" and true are not gains)."""
    if isinstance(value, list | tuple | np.ndarray):
        return all(numbers_only(v) for v in np.asarray(value, dtype=object).ravel())
    return is_real_number(value)


def real_vector(value: object, name: str, n: int = 4) -> NDArray[np.float64]:
    """A (n,) array from a scalar or n real numbers, each finite."""
    if not numbers_only(value):
        raise ParameterError(f"{name} must be a number or {n} numbers, got {value!r}")
    try:
        v = np.broadcast_to(np.asarray(value, dtype=float), (n,)).copy()
    except (TypeError, ValueError):
        raise ParameterError(f"{name} must be a number or {n} numbers, got {value!r}") from None
    if not np.all(np.isfinite(v)):
        raise ParameterError(f"{name} must be finite, got {value!r}")
    return v


def nonnegative_vector(value: object, name: str, n: int = 4) -> NDArray[np.float64]:
    """A (n,) array from a scalar or n values; each finite and >= 0."""
    if not numbers_only(value):
        raise ParameterError(f"{name} must be a number or {n} numbers, got {value!r}")
    try:
        g = np.broadcast_to(np.asarray(value, dtype=float), (n,)).copy()
    except (TypeError, ValueError):
        raise ParameterError(f"{name} must be a number or {n} numbers, got {value!r}") from None
    if not np.all(np.isfinite(g)) or np.any(g < 0):
        raise ParameterError(f"{name} must be finite and >= 0, got {value!r}")
    return g


def gain_vector(value: object, name: str) -> NDArray[np.float64]:
    """A diagonal gain as a (4,) array from a scalar or 4 values; must be >= 0 and finite."""
    return nonnegative_vector(value, name, 4)


def positive(value: object, name: str) -> float:
    """A finite scalar > 0."""
    # one real number only: a list, tuple or array is refused
    if not is_real_number(value):
        raise ParameterError(f"{name} must be a number, got {value!r}")
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ParameterError(f"{name} must be a number, got {value!r}") from None
    if not (math.isfinite(v) and v > 0):
        raise ParameterError(f"{name} must be finite and > 0, got {value!r}")
    return v
