"""Performance indices of the thesis (appendix 7, eqs 22-25) and the PSO cost (eq 5.8).

Pure numpy. Inputs are SI arrays as the simulation records them (time in s, joint angles in rad,
Cartesian pose X = [x, y, z, s] in m, torques in N m); the unit conversion to the thesis'
reporting units (deg for joints, mm for Cartesian coordinates, section 5.6.1: "The indices for
the joints are evaluated in deg and for the Cartesian coordinates in mm") happens only in
:func:`tracking_metrics`, the reporting edge, whose keys carry the units.

Definitions (thesis appendix 7; where the thesis is ambiguous, the choice made here):

* Error vector. ``e`` has shape ``(n, k)``: ``n`` samples of ``k`` components (4 joints, or
  the 4 Cartesian coordinates x, y, z, s). A 1-D array is one component.
* ``|e(t)|`` (eqs 22, 23, 25). The thesis writes ``|e(t)|`` for a 4-vector without saying
  which norm. **Chosen: the Euclidean norm of the component vector**,
  ``|e(t)| = sqrt(sum_i e_i(t)^2)``; the same for the torque vector ``|Gamma(t)|`` in IAU.
  (The alternative, the sum of absolute components, is up to 2x larger for 4 components.)
  For the Cartesian error the 4th component s is a length (m, reported in mm), so the
  norm mixes the plate-position error with the screw-coordinate error; the per-axis RMSEs
  separate them.
* IAE (eq 22) = ``int_{t1}^{t2} |e(t)| dt``.
* ITAE (eq 23) = ``int_{t1}^{t2} t |e(t)| dt`` with **t the absolute simulation time**
  (not the time since t1): eq 23 integrates over the same variable t from t1 to t2, so the
  weight is the integration variable itself. Consequence: ITAE over a window [2, 6] s weighs
  the start of the window by 2 s, not 0.
* RMSE (eq 24) = ``sqrt((1/N) sum_{samples} sum_{i=1}^{4} e_i^2)``: N is read as the number
  of samples in the window, and the sum over the 4 components inside the root makes it the
  RMS of the Euclidean error norm. Per-component values ``sqrt(mean(e_i^2))`` are reported
  too (their root-sum-square equals the combined value). It is a sample mean: with uniform
  sampling (control ticks) it equals the time average up to end effects.
* IAU (eq 25) = ``int_{t1}^{t2} |Gamma(t)| dt`` (the thesis' tables call it IUE).
* Integration: trapezoidal rule on the samples. When a window boundary falls between
  samples, the integrand (``|e|``, ``t |e|``, ...) is linearly interpolated there, so the
  integral covers exactly [t1, t2]. RMSE and maxima use the samples inside [t1, t2]
  (inclusive). Trapezoidal error: for a smooth integrand f it is
  ``(t2 - t1) h^2 max|f''| / 12`` (exact for piecewise-linear signals).
* PSO cost (eq 5.8) ``J = int_0^T (alpha1 |e(t)| + alpha2 |Gamma(t)|) dt``, alpha1 = 1,
  alpha2 = 0.02, with the same Euclidean norms, see :func:`pso_cost`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

from veloce_mj.errors import ParameterError

#: A float64 array (shapes and units in each docstring).
FloatArray = npt.NDArray[np.float64]
#: An integration window (t1, t2), s; None for the whole record.
Window = Sequence[float] | None

RAD_TO_DEG = 180.0 / math.pi
M_TO_MM = 1000.0
CARTESIAN_AXES = ("x", "y", "z", "s")


# --------------------------------------------------------------------------- validation


def _as_time(time: npt.ArrayLike) -> FloatArray:
    t = np.asarray(time, dtype=float)
    if t.ndim != 1 or t.size < 2:
        raise ParameterError(f"time must be a 1-D array of at least 2 samples, got shape {t.shape}")
    if not np.all(np.isfinite(t)):
        raise ParameterError("time contains non-finite values")
    if np.any(np.diff(t) <= 0.0):
        raise ParameterError("time must be strictly increasing")
    return t


def _as_signal(x: npt.ArrayLike, n: int, name: str) -> FloatArray:
    a = np.asarray(x, dtype=float)
    if a.ndim == 1:
        a = a[:, None]
    if a.ndim != 2 or a.shape[0] != n:
        raise ParameterError(f"{name} must have shape (n,) or (n, k) with n = {n}, got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ParameterError(f"{name} contains non-finite values")
    return a


def _window(t: FloatArray, window: Window) -> tuple[float, float]:
    if window is None:
        return float(t[0]), float(t[-1])
    try:
        t1, t2 = (float(w) for w in window)
    except (TypeError, ValueError) as exc:
        raise ParameterError(f"window must be a pair (t1, t2) in s, got {window!r}") from exc
    if not (math.isfinite(t1) and math.isfinite(t2)) or t1 >= t2:
        raise ParameterError(f"window must satisfy t1 < t2, got ({t1}, {t2})")
    tol = 1e-9 * max(1.0, abs(t[-1]))
    if t1 < t[0] - tol or t2 > t[-1] + tol:
        raise ParameterError(
            f"window ({t1}, {t2}) s lies outside the recorded time [{t[0]}, {t[-1]}] s"
        )
    return max(t1, float(t[0])), min(t2, float(t[-1]))


def _inside(t: FloatArray, t1: float, t2: float) -> npt.NDArray[np.bool_]:
    mask = (t >= t1) & (t <= t2)
    if not np.any(mask):
        raise ParameterError(f"no sample inside the window ({t1}, {t2}) s")
    return mask


def _integrate(t: FloatArray, f: FloatArray, t1: float, t2: float) -> float:
    """Trapezoidal integral of the 1-D integrand ``f(t)`` over exactly [t1, t2]."""
    inner = (t > t1) & (t < t2)
    tw = np.concatenate(([t1], t[inner], [t2]))
    fw = np.concatenate(([np.interp(t1, t, f)], f[inner], [np.interp(t2, t, f)]))
    return float(np.sum((fw[1:] + fw[:-1]) * np.diff(tw)) / 2.0)  # trapezoidal rule


def _norm(a: FloatArray) -> FloatArray:
    """Euclidean norm of each row of ``a`` (n, k): (n,)."""
    norm: FloatArray = np.sqrt(np.sum(a * a, axis=1))
    return norm


# --------------------------------------------------------------------------- indices


def iae(time: npt.ArrayLike, e: npt.ArrayLike, window: Window = None) -> float:
    """Integral absolute error, eq 22: ``int_{t1}^{t2} |e(t)| dt`` (Euclidean ``|e|``).

    Parameters
    ----------
    time : array_like
        Sample times, shape (n,), s, strictly increasing.
    e : array_like
        Error samples, shape (n,) or (n, k), any unit u.
    window : Window, optional
        (t1, t2) in s, or None for the whole record.

    Returns
    -------
    float
        IAE in u s.
    """
    t = _as_time(time)
    a = _as_signal(e, t.size, "e")
    t1, t2 = _window(t, window)
    return _integrate(t, _norm(a), t1, t2)


def itae(time: npt.ArrayLike, e: npt.ArrayLike, window: Window = None) -> float:
    """Integral of time-weighted absolute error, eq 23: ``int_{t1}^{t2} t |e(t)| dt``.

    ``t`` is the absolute simulation time (see the module docstring). Returns u s^2.
    """
    t = _as_time(time)
    a = _as_signal(e, t.size, "e")
    t1, t2 = _window(t, window)
    return _integrate(t, t * _norm(a), t1, t2)


def rmse(time: npt.ArrayLike, e: npt.ArrayLike, window: Window = None) -> float:
    """Root mean squared error, eq 24: ``sqrt(mean_samples(sum_i e_i^2))`` (unit of e)."""
    t = _as_time(time)
    a = _as_signal(e, t.size, "e")
    t1, t2 = _window(t, window)
    m = _inside(t, t1, t2)
    return float(np.sqrt(np.mean(np.sum(a[m] ** 2, axis=1))))


def rmse_per_component(time: npt.ArrayLike, e: npt.ArrayLike, window: Window = None) -> FloatArray:
    """Per-component RMSE ``sqrt(mean_samples(e_i^2))``, shape (k,) (unit of e)."""
    t = _as_time(time)
    a = _as_signal(e, t.size, "e")
    t1, t2 = _window(t, window)
    m = _inside(t, t1, t2)
    out: FloatArray = np.sqrt(np.mean(a[m] ** 2, axis=0))
    return out


def max_error(time: npt.ArrayLike, e: npt.ArrayLike, window: Window = None) -> float:
    """Largest Euclidean error norm over the samples in the window (unit of e)."""
    t = _as_time(time)
    a = _as_signal(e, t.size, "e")
    t1, t2 = _window(t, window)
    m = _inside(t, t1, t2)
    return float(np.max(_norm(a[m])))


def iau(time: npt.ArrayLike, torque: npt.ArrayLike, window: Window = None) -> float:
    """Integral of absolute torque, eq 25: ``int_{t1}^{t2} |Gamma(t)| dt`` (Euclidean), N m s."""
    return iae(time, torque, window)


def max_torque(time: npt.ArrayLike, torque: npt.ArrayLike, window: Window = None) -> float:
    """Largest absolute torque of any single joint over the samples in the window, N m.

    (The actuator limit, 127 N m, applies per joint, hence the max-abs component, not the
    Euclidean norm.)
    """
    t = _as_time(time)
    a = _as_signal(torque, t.size, "torque")
    t1, t2 = _window(t, window)
    m = _inside(t, t1, t2)
    return float(np.max(np.abs(a[m])))


def saturation_time(
    time: npt.ArrayLike,
    torque: npt.ArrayLike,
    limit: float,
    window: Window = None,
    rtol: float = 1e-9,
) -> float:
    """Time, in s, during which at least one joint has ``|torque| >= limit``.

    The torque is applied with a zero-order hold between control ticks, so sample k counts
    for the interval [t_k, t_{k+1}) (clipped to the window); the last sample has no
    interval after it and counts for nothing. ``rtol`` treats values within
    ``limit (1 - rtol)`` of the limit (a saturated value rounded on its way) as saturated.

    Parameters
    ----------
    time : array_like
        Sample times, shape (n,), s.
    torque : array_like
        Torques, shape (n,) or (n, k), N m.
    limit : float
        Saturation level, N m, > 0 (127 N m for VELOCE's motors; inf: none).
    window : Window, optional
        (t1, t2) in s, or None.
    """
    t = _as_time(time)
    a = _as_signal(torque, t.size, "torque")
    limit = float(limit)
    if not limit > 0.0:  # also rejects NaN
        raise ParameterError(f"torque limit must be a positive number, got {limit}")
    t1, t2 = _window(t, window)
    if math.isinf(limit):  # no limit: never saturated
        return 0.0
    sat = np.any(np.abs(a) >= limit * (1.0 - rtol), axis=1)[:-1]
    lo = np.clip(t[:-1], t1, t2)
    hi = np.clip(t[1:], t1, t2)
    return float(np.sum((hi - lo)[sat]))


def pso_cost(
    time: npt.ArrayLike,
    e: npt.ArrayLike,
    torque: npt.ArrayLike,
    alpha1: float = 1.0,
    alpha2: float = 0.02,
    window: Window = None,
) -> float:
    """PSO cost of thesis eq 5.8: ``J = int_0^T (alpha1 |e(t)| + alpha2 |Gamma(t)|) dt``.

    ``|e|`` and ``|Gamma|`` are Euclidean norms over the joints (see the module docstring).
    Units: pass the joint tracking errors ``e = q_d - q`` in rad and the torques in N m, as
    the simulation records them (SI); J is then a sum of rad s and N m s terms weighted by
    alpha1 = 1 (1/(rad s) implied) and alpha2 = 0.02 (the thesis' values). The thesis does not
    state its units; with rad the torque term usually dominates, which is the thesis'
    weighting taken literally. Integrated by the trapezoidal rule over the whole record
    (``window=None``, i.e. [0, T] for a record starting at 0) or over ``window``.
    """
    t = _as_time(time)
    ea = _as_signal(e, t.size, "e")
    ta = _as_signal(torque, t.size, "torque")
    t1, t2 = _window(t, window)
    f = float(alpha1) * _norm(ea) + float(alpha2) * _norm(ta)
    return _integrate(t, f, t1, t2)


# --------------------------------------------------------------------------- report


def tracking_metrics(
    time: npt.ArrayLike,
    q: npt.ArrayLike,
    q_d: npt.ArrayLike,
    X: npt.ArrayLike,
    X_d: npt.ArrayLike,
    torque: npt.ArrayLike,
    window: Window = None,
) -> dict[str, float]:
    """All indices of one run, in the thesis' reporting units, as a flat dict of floats.

    Errors are ``q_d - q`` (joints, rad -> deg) and ``X_d - X`` (Cartesian
    X = [x, y, z, s], m -> mm for all four coordinates, s being a length); the sign does not
    matter to any index.

    Parameters
    ----------
    time : array_like
        Shape (n,), s.
    q, q_d : array_like
        Actual and desired actuated joint positions, shape (n, 4) (or (n, k)), rad.
    X, X_d : array_like
        Actual and desired pose [x, y, z, s], shape (n, 4), m.
    torque : array_like
        Applied joint torques, shape (n, 4), N m.
    window : Window, optional
        (t1, t2) in s, or None for the whole record (the thesis focuses on [2, 6] s).

    Returns
    -------
    dict[str, float]
        Keys (units in the name): ``iae_joint_deg_s``, ``itae_joint_deg_s2``, ``rmse_joint_deg``,
        ``max_error_joint_deg``, ``iae_cartesian_mm_s``, ``itae_cartesian_mm_s2``,
        ``rmse_cartesian_mm``, ``max_error_cartesian_mm``, ``iau_nm_s``, ``max_torque_nm``,
        ``rmse_x_mm``, ``rmse_y_mm``, ``rmse_z_mm``, ``rmse_s_mm``, ``rmse_q1_deg`` ...
        ``rmse_qk_deg``, ``t1_s``, ``t2_s``.
    """
    t = _as_time(time)
    n = t.size
    qa, qda = _as_signal(q, n, "q"), _as_signal(q_d, n, "q_d")
    Xa, Xda = _as_signal(X, n, "X"), _as_signal(X_d, n, "X_d")
    tau = _as_signal(torque, n, "torque")
    if qa.shape != qda.shape:
        raise ParameterError(f"q and q_d shapes differ: {qa.shape} vs {qda.shape}")
    if Xa.shape != Xda.shape or Xa.shape[1] != len(CARTESIAN_AXES):
        raise ParameterError(f"X and X_d must both have shape (n, 4), got {Xa.shape}, {Xda.shape}")
    t1, t2 = _window(t, window)
    ej = (qda - qa) * RAD_TO_DEG
    ec = (Xda - Xa) * M_TO_MM
    w = (t1, t2)
    out: dict[str, float] = {
        "iae_joint_deg_s": iae(t, ej, w),
        "itae_joint_deg_s2": itae(t, ej, w),
        "rmse_joint_deg": rmse(t, ej, w),
        "max_error_joint_deg": max_error(t, ej, w),
        "iae_cartesian_mm_s": iae(t, ec, w),
        "itae_cartesian_mm_s2": itae(t, ec, w),
        "rmse_cartesian_mm": rmse(t, ec, w),
        "max_error_cartesian_mm": max_error(t, ec, w),
        "iau_nm_s": iau(t, tau, w),
        "max_torque_nm": max_torque(t, tau, w),
    }
    for axis, value in zip(CARTESIAN_AXES, rmse_per_component(t, ec, w), strict=True):
        out[f"rmse_{axis}_mm"] = float(value)
    for i, value in enumerate(rmse_per_component(t, ej, w), start=1):
        out[f"rmse_q{i}_deg"] = float(value)
    out["t1_s"] = t1
    out["t2_s"] = t2
    return out
