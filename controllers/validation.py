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
    """Whether a value is one real number: no string, no boolean (TOML's "600" and true are not
    gains).

    Parameters
    ----------
    value : object
        Any value.

    Returns
    -------
    bool
        True for an int or float (Python or numpy), not a bool.
    """
    return isinstance(value, int | float | np.integer | np.floating) and not isinstance(
        value, bool | np.bool_
    )


def numbers_only(value: object) -> bool:
    """Whether a value is a real number or a (nested) list of them.

    Parameters
    ----------
    value : object
        Any value.

    Returns
    -------
    bool
        True when every element is a real number (:func:`is_real_number`).
    """
    if isinstance(value, list | tuple | np.ndarray):
        return all(numbers_only(v) for v in np.asarray(value, dtype=object).ravel())
    return is_real_number(value)


def _vector(value: object, name: str, n: int) -> NDArray[np.float64]:
    """A (n,) float array from a scalar or n real numbers (not yet checked for finiteness)."""
    if not numbers_only(value):
        raise ParameterError(f"{name} must be a number or {n} numbers, got {value!r}")
    try:
        return np.broadcast_to(np.asarray(value, dtype=float), (n,)).copy()
    except (TypeError, ValueError):
        raise ParameterError(f"{name} must be a number or {n} numbers, got {value!r}") from None


def real_vector(value: object, name: str, n: int = 4) -> NDArray[np.float64]:
    """A vector of finite real numbers.

    Parameters
    ----------
    value : object
        A scalar (repeated) or n real numbers.
    name : str
        The parameter's name, for the message.
    n : int, optional
        The length.

    Returns
    -------
    ndarray
        float64 (n,).

    Raises
    ------
    ParameterError
        Not numbers (strings and booleans are not), not n of them, or not finite.
    """
    v = _vector(value, name, n)
    if not np.all(np.isfinite(v)):
        raise ParameterError(f"{name} must be finite, got {value!r}")
    return v


def nonnegative_vector(value: object, name: str, n: int = 4) -> NDArray[np.float64]:
    """A vector of finite real numbers >= 0.

    Parameters
    ----------
    value : object
        A scalar (repeated) or n real numbers.
    name : str
        The parameter's name, for the message.
    n : int, optional
        The length.

    Returns
    -------
    ndarray
        float64 (n,).

    Raises
    ------
    ParameterError
        Not numbers, not n of them, not finite, or negative.
    """
    g = _vector(value, name, n)
    if not np.all(np.isfinite(g)) or np.any(g < 0):
        raise ParameterError(f"{name} must be finite and >= 0, got {value!r}")
    return g


def gain_vector(value: object, name: str) -> NDArray[np.float64]:
    """A diagonal gain, one entry per joint.

    Parameters
    ----------
    value : object
        A scalar (repeated) or 4 real numbers.
    name : str
        The parameter's name, for the message.

    Returns
    -------
    ndarray
        float64 (4,), finite and >= 0.

    Raises
    ------
    ParameterError
        As :func:`nonnegative_vector`.
    """
    return nonnegative_vector(value, name, 4)


def positive(value: object, name: str) -> float:
    """A positive scalar.

    Parameters
    ----------
    value : object
        One real number (a list, tuple or array is refused).
    name : str
        The parameter's name, for the message.

    Returns
    -------
    float
        ``value``, finite and > 0.

    Raises
    ------
    ParameterError
        Not one real number, not finite, or <= 0.
    """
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
