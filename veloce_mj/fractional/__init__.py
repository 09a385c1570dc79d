"""Fractional-order toolkit (thesis chapter 4; used by eqs 5.6-5.7, 6.12-6.14).

Rational approximations of fractional operators, each an immutable
:class:`~veloce_mj.fractional.approximation.ZPKApproximation` with ``zeros``, ``poles`` (rad/s),
``gain``, ``n_sections``, ``frequency_response(omega)`` and ``exact_response(omega)``:

* :func:`charef_integrator` ``(beta, y_db, omega_min, omega_max)``: ``1/s^beta`` (eqs 4.3-4.9);
* :func:`charef_first_order` ``(beta, p_t, y_db, omega_max)``: ``1/(1 + s/p_t)^beta``
  (eqs 4.10-4.11, and the FO low-pass filter of eq 6.14);
* :func:`charef_second_order` ``(beta, omega_n, xi, y_db, omega_max)``: eq 4.12;
* :func:`oustaloup` ``(beta, omega_min, omega_max, order)``: an independent approximation of
  ``1/s^beta`` for cross-checks.

:class:`FractionalFilter` ``(approximation, dt, channels)`` discretizes any of them exactly
(zero-order hold, parallel form: :mod:`.discretize`) as a streaming multi-channel filter
(``step(u) -> y``, ``reset()``, ``state``) on the one kernel of :mod:`.modal`;
:func:`grunwald_letnikov` ``(signal, beta, dt)`` is the time-domain reference. Errors are
:class:`~veloce_mj.errors.FractionalError` subclasses (in :mod:`.validation`; the filter's
:class:`~.filter.ChannelError`, the discretization's :class:`~.discretize.RepeatedPoleError`).
The printed thesis formulas have errors; each module docstring says which corrected form is
implemented. Plotting lives in :mod:`.plots` (imports matplotlib lazily).

This package re-exports the names listed above; everything else is imported from its module.
"""

from veloce_mj.fractional.approximation import ZPKApproximation
from veloce_mj.fractional.charef import charef_first_order, charef_integrator, charef_second_order
from veloce_mj.fractional.filter import FractionalFilter
from veloce_mj.fractional.grunwald import grunwald_letnikov
from veloce_mj.fractional.oustaloup import oustaloup

__all__ = [
    "FractionalFilter",
    "ZPKApproximation",
    "charef_first_order",
    "charef_integrator",
    "charef_second_order",
    "grunwald_letnikov",
    "oustaloup",
]
