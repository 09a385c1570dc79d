"""Errors and argument checks of the fractional-order toolkit.

Every invalid setting raises a subclass of :class:`~veloce_mj.errors.FractionalError` (itself a
:class:`~veloce_mj.errors.VeloceError`, so the CLI reports it in one line with exit code 2). The
message names the offending value and the valid range.

Ranges (thesis chapter 4):

* order ``beta`` of the approximations: the open interval (0, 1) (eqs 4.3, 4.10, 4.12, 6.14);
* approximation error ``y_db``: strictly positive, in dB (eq 4.7);
* frequencies (band edges, corners, ``omega_n``) in rad/s: finite and strictly positive, and a
  band needs ``omega_max > omega_min``;
* sampling period ``dt``: finite, strictly positive, in s; see
  :func:`check_sampling` for the rule that rejects a ``dt`` too coarse for the band.
"""

from __future__ import annotations

import math
import operator
from typing import Any

from veloce_mj.errors import FractionalError

__all__ = [
    "BandError",
    "FractionalOrderError",
    "SystemParameterError",
    "SamplingError",
    "ToleranceError",
    "check_band",
    "check_count",
    "check_order",
    "check_positive",
    "check_real",
    "check_sampling",
    "check_tolerance",
]


class FractionalOrderError(FractionalError):
    """A fractional order ``beta`` outside (0, 1), or an invalid approximation order."""


class ToleranceError(FractionalError):
    """An approximation error ``y_db`` that is not a finite, strictly positive number of dB."""


class BandError(FractionalError):
    """A frequency that is not finite and positive, or a band with ``omega_max <= omega_min``."""


class SystemParameterError(FractionalError):
    """A parameter of the approximated system (e.g. the damping ratio xi) out of its range."""


class SamplingError(FractionalError):
    """A sampling period ``dt`` that is not positive, or too coarse for the approximation band."""


def check_real(value: Any, name: str, error: type[FractionalError]) -> float:
    """A finite real number.

    Parameters
    ----------
    value : Any
        What the caller was given.
    name : str
        Its name, for the message.
    error : type
        The :class:`~veloce_mj.errors.FractionalError` subclass to raise.

    Returns
    -------
    float
        ``value`` as a finite float.

    Raises
    ------
    FractionalError
        ``error``: not a real number, or not finite.
    """
    try:
        out = float(value)
    except (TypeError, ValueError):
        raise error(f"{name} must be a real number, got {value!r}") from None
    if not math.isfinite(out):
        raise error(f"{name} must be finite, got {out!r}")
    return out


def check_count(value: Any, name: str, error: type[FractionalError]) -> int:
    """A count (an order, a channel count).

    Parameters
    ----------
    value : Any
        What the caller was given.
    name : str
        Its name, for the message.
    error : type
        The :class:`~veloce_mj.errors.FractionalError` subclass to raise.

    Returns
    -------
    int
        ``value`` as an int >= 1.

    Raises
    ------
    FractionalError
        ``error``: not an integer, or < 1.
    """
    try:
        n = operator.index(value)
    except TypeError:
        raise error(f"{name} must be an integer >= 1, got {value!r}") from None
    if n < 1:
        raise error(f"{name} must be an integer >= 1, got {n}")
    return n


def check_order(beta: Any) -> float:
    """A fractional order.

    Parameters
    ----------
    beta : Any
        What the caller was given.

    Returns
    -------
    float
        ``beta`` as a float.

    Raises
    ------
    FractionalOrderError
        Not a finite real number in the open interval (0, 1).
    """
    b = check_real(beta, "beta", FractionalOrderError)
    if not 0.0 < b < 1.0:
        raise FractionalOrderError(
            f"fractional order beta = {b!r} is outside the open interval (0, 1)"
        )
    return b


def check_tolerance(y_db: Any) -> float:
    """An approximation error.

    Parameters
    ----------
    y_db : Any
        What the caller was given, dB.

    Returns
    -------
    float
        ``y_db`` as a float.

    Raises
    ------
    ToleranceError
        Not a finite real number > 0.
    """
    y = check_real(y_db, "y_db", ToleranceError)
    if y <= 0.0:
        raise ToleranceError(f"approximation error y_db = {y!r} dB must be > 0")
    return y


def check_positive(value: Any, name: str, error: type[FractionalError] = BandError) -> float:
    """A frequency (rad/s) or other positive quantity.

    Parameters
    ----------
    value : Any
        What the caller was given.
    name : str
        Its name, for the message.
    error : type, optional
        The :class:`~veloce_mj.errors.FractionalError` subclass to raise (:class:`BandError`).

    Returns
    -------
    float
        ``value`` as a float.

    Raises
    ------
    FractionalError
        ``error``: not a finite real number > 0.
    """
    v = check_real(value, name, error)
    if v <= 0.0:
        raise error(f"{name} = {v!r} must be > 0")
    return v


def check_band(
    omega_min: Any, omega_max: Any, *, low_name: str = "omega_min", high_name: str = "omega_max"
) -> tuple[float, float]:
    """A frequency band.

    Parameters
    ----------
    omega_min, omega_max : Any
        What the caller was given, rad/s.
    low_name, high_name : str, optional
        Their names, for the messages.

    Returns
    -------
    tuple of float
        ``(omega_min, omega_max)``, rad/s.

    Raises
    ------
    BandError
        Not 0 < omega_min < omega_max.
    """
    lo = check_positive(omega_min, low_name)
    hi = check_positive(omega_max, high_name)
    if hi <= lo:
        raise BandError(
            f"band is empty: {high_name} = {hi!r} rad/s must be > {low_name} = {lo!r} rad/s"
        )
    return lo, hi


def check_sampling(dt: Any, omega_max: float) -> float:
    """Check a sampling period against the approximation band.

    The rule: the band's upper design frequency ``omega_max`` (rad/s) must not exceed the
    Nyquist frequency ``pi / dt``. The zero-order-hold discretization itself stays exact and
    stable for any ``dt`` (a section with ``p dt >> 1`` becomes ``exp(p dt) ~ 0``: a static gain
    delayed by one sample), but a sampled signal carries no frequency above ``pi / dt``: the
    sections the approximation placed there to shape the fractional slope collapse to delayed
    static gains, so the designed fractional behaviour between ``pi / dt`` and ``omega_max`` is
    lost, and in a feedback loop these delayed gains destabilize (engine notes: FO adaptation
    at dt = 1e-3 with poles above Nyquist). Only the closing pole, which the singularity method
    always puts just above ``omega_max``, may lie above Nyquist.

    Parameters
    ----------
    dt : float
        Sampling period, s (any object: anything but a finite positive number is refused).
    omega_max : float
        Upper design frequency of the approximation, rad/s.

    Returns
    -------
    float
        ``dt`` as a float.

    Raises
    ------
    SamplingError
        ``dt`` not finite and positive, or ``omega_max > pi / dt``.
    """
    h = check_real(dt, "dt", SamplingError)
    if h <= 0.0:
        raise SamplingError(f"sampling period dt = {h!r} s must be > 0")
    nyquist = math.pi / h
    if omega_max > nyquist:
        raise SamplingError(
            f"dt = {h:g} s is too coarse for the band: omega_max = {omega_max:g} rad/s exceeds "
            f"the Nyquist frequency pi/dt = {nyquist:g} rad/s; use dt <= pi/omega_max = "
            f"{math.pi / omega_max:g} s or an approximation with omega_max <= {nyquist:g} rad/s"
        )
    return h
