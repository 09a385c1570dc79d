r"""Grünwald-Letnikov fractional differintegral, a time-domain reference.

For a signal sampled at ``t_n = n dt`` (n = 0, 1, ...; s) with zero history before ``t_0``, the
Grünwald-Letnikov definition of the differintegral of order ``beta`` (thesis eq 4.1's
``D^beta``; ``beta > 0`` differentiates, ``beta < 0`` integrates, e.g. the fractional adaptation
law's ``D^-alpha`` is ``beta = -alpha``) truncated at the step ``dt`` is

    D^beta f(t_n) ~ dt^-beta sum_{j=0}^{n} w_j f(t_{n-j}),
    w_0 = 1,  w_j = w_{j-1} (1 - (beta + 1) / j)  (= (-1)^j binom(beta, j)).

The approximation is first order in ``dt``: for a unit step it gives
``dt^-beta Gamma(n + 1 - beta) / (Gamma(1 - beta) Gamma(n + 1))``, whose relative error against
``t^-beta / Gamma(1 - beta)`` is about ``|beta (beta - 1)| dt / (2 t)`` (0.72 % at t = 100 dt
for beta = -0.8); use a step 100-1000 times smaller than the times of interest. It uses no
rational approximation, so it is an independent check of the Charef and Oustaloup filters.
The convolution is done with :func:`scipy.signal.fftconvolve` (O(n log n); its rounding error
is absolute, about 1e-15 of the signal's peak times the weights' sum); only the weight
recursion is written here.
Units: if ``f`` has unit U, the result has unit U s^-beta.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from veloce_mj.fractional.validation import FractionalOrderError, check_real, check_sampling

__all__ = ["grunwald_letnikov", "gl_weights"]


def gl_weights(beta: float, n: int) -> npt.NDArray[np.float64]:
    """The first Grünwald-Letnikov weights.

    Parameters
    ----------
    beta : float
        Order of the differintegral.
    n : int
        Number of weights.

    Returns
    -------
    ndarray
        ``(-1)^j binom(beta, j)`` for j = 0 .. n-1, float (n,).
    """
    j = np.arange(1, n, dtype=float)
    w = np.empty(n)
    if n:
        w[0] = 1.0
        w[1:] = np.cumprod(1.0 - (beta + 1.0) / j)
    return w


def grunwald_letnikov(signal: npt.ArrayLike, beta: float, dt: float) -> npt.NDArray[np.float64]:
    """Grünwald-Letnikov differintegral of order ``beta`` of sampled signals.

    Parameters
    ----------
    signal : array_like
        Samples ``f(t_n)``, ``t_n = n dt``, shape (n_steps,) or (n_steps, channels)
        (time along axis 0).
    beta : float
        Order (real, finite): > 0 derivative, < 0 integral, 0 identity.
    dt : float
        Sampling period, s (> 0).

    Returns
    -------
    ndarray
        ``D^beta f`` at the same instants, float, shape of ``signal``.

    Raises
    ------
    FractionalOrderError
        Beta not a finite real number.
    SamplingError
        dt not positive.
    """
    b = check_real(beta, "beta", FractionalOrderError)
    h = check_sampling(dt, 0.0)
    f = np.asarray(signal, dtype=float)
    if f.ndim not in (1, 2):
        raise FractionalOrderError(f"signal must be 1-D or 2-D (time first), got shape {f.shape}")
    from scipy.signal import fftconvolve  # here: scipy.signal is heavy to import

    n = f.shape[0]
    w = gl_weights(b, n)
    if f.ndim == 2:
        w = w[:, None]
    out = fftconvolve(f, w, axes=0)[:n] if n else f.copy()
    result: npt.NDArray[np.float64] = out * h ** (-b)
    return result
