"""Tests of veloce_mj.fractional (issue 4): approximations, streaming filter, references.

Every accuracy test compares against an independent reference with a stated tolerance:
the exact fractional response (closed form), scipy's ``freqs_zpk`` and ``lsim`` (a cascade
state space built here, not the package's parallel form), ``t^beta / Gamma(1 + beta)``, the
regularized incomplete gamma function (step of ``1/(1 + s/p)^beta``), Grünwald-Letnikov, and
Oustaloup's approximation.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import os
import subprocess
import sys
import textwrap

import modal_oracle
import numpy as np
import pytest
from scipy import signal
from scipy.special import gammainc

from veloce_mj.errors import FractionalError, VeloceError
from veloce_mj.fractional import (
    FractionalFilter,
    charef_first_order,
    charef_integrator,
    charef_second_order,
    grunwald_letnikov,
    oustaloup,
)
from veloce_mj.fractional import modal as kernels
from veloce_mj.fractional.charef import charef_pairs
from veloce_mj.fractional.discretize import RepeatedPoleError, parallel_form, zoh_modal
from veloce_mj.fractional.filter import ChannelError
from veloce_mj.fractional.validation import (
    BandError,
    FractionalOrderError,
    SamplingError,
    SystemParameterError,
    ToleranceError,
)

BETAS = (0.25, 0.5, 0.55, 0.75, 0.8)
Y_DB = 1.0
#: Stated phase bounds for y = 1 dB (degrees): over ``band`` (up to omega_max/10) and over the
#: thesis' band of interest (up to omega_max/100), against the fractional target.
PHASE_BAND_DEG = 5.0
PHASE_INNER_DEG = 1.5

needs_numba = pytest.mark.skipif(not kernels.HAVE_NUMBA, reason="numba not importable")


def _grid(lo, hi, n=3000):
    return np.logspace(math.log10(lo), math.log10(hi), n)


def _band_grid(approx, n=3000):
    lo, hi = approx.band
    w = _grid(lo if lo > 0 else hi * 1e-6, hi, n)
    return np.concatenate([[0.0], w]) if lo == 0 else w


def _table41(kind, beta, y=Y_DB, omega_max=None):
    if kind == "first":
        return charef_first_order(beta, 100.0, y, omega_max or 1e5)
    if kind == "second":
        return charef_second_order(beta, 100.0, 0.9, y, omega_max or 1e6)
    return charef_integrator(beta, y, 1e-2, omega_max or 1e6)


def _phase_vs_target(approx, w):
    """Phase error (deg) against the fractional function the rational one fits."""
    target = (
        approx.fractional_response(w)
        if hasattr(approx, "fractional_response")
        else approx.exact_response(w)
    )
    return np.degrees(np.angle(approx.frequency_response(w) / target))


# --------------------------------------------------------------------------------------------
# frequency domain
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("beta", BETAS)
@pytest.mark.parametrize("kind", ["first", "second", "integrator"])
def test_table41_magnitude_within_y_and_phase_bound(kind, beta):
    a = _table41(kind, beta)
    w = _band_grid(a)
    w = w[w > 0] if kind == "integrator" else w
    assert np.max(np.abs(a.error_db(w))) <= Y_DB
    assert np.max(np.abs(_phase_vs_target(a, w))) <= PHASE_BAND_DEG
    inner = w[w <= a.omega_max / 100]
    assert np.max(np.abs(_phase_vs_target(a, inner))) <= PHASE_INNER_DEG


@pytest.mark.parametrize("beta", BETAS)
@pytest.mark.parametrize("kind", ["first", "second", "integrator"])
@pytest.mark.parametrize("y", [0.5, 2.0])
def test_magnitude_within_y_over_band_for_many_omega_max(kind, beta, y):
    # omega_max at 13 positions over three decades: the end of the pole sequence falls at
    # every phase of the (ab) spacing
    for wm in np.logspace(3, 6, 13):
        a = _table41(kind, beta, y=y, omega_max=wm)
        w = _band_grid(a, 1500)
        w = w[w > 0]
        assert np.max(np.abs(a.error_db(w))) <= y, (kind, beta, y, wm)


@pytest.mark.parametrize("beta", BETAS)
def test_integrator_phase_within_corner_plus_ripple(beta):
    # against 1/s^beta the corner omega_c contributes exactly beta*atan(omega_c/omega)
    a = charef_integrator(beta, Y_DB, 1e-3, 1e5)
    w = _band_grid(a)
    corner = np.degrees(beta * np.arctan(a.omega_c / w))
    assert np.all(np.abs(a.error_deg(w)) <= corner + PHASE_BAND_DEG)
    # and it does approach -beta*90 deg: inside [100 omega_min, omega_max/100] within 1.5 deg
    inner = w[(w >= 100 * a.omega_min) & (w <= a.omega_max / 100)]
    assert np.max(np.abs(a.error_deg(inner))) <= PHASE_INNER_DEG


@pytest.mark.parametrize("beta", BETAS)
def test_corrected_corner_gives_exactly_y_at_omega_min(beta):
    # thesis formula corrected: omega_c = omega_min sqrt(10^(y/(10 beta)) - 1)
    a = charef_integrator(beta, Y_DB, 1e-3, 1e5)
    w = np.array([a.omega_min])
    err = 20 * np.log10(np.abs(a.fractional_response(w) / a.exact_response(w)))
    assert err[0] == pytest.approx(-Y_DB, abs=1e-12)
    # the printed sqrt(10^(y/10) - 1) has no frequency in it: with omega_min = 1e-3 it would
    # put the corner at 0.5 rad/s, far inside the band
    assert a.omega_c < 1e-3 * 1.3


def test_charef_pairs_hand_computed_and_n_rules():
    # beta = 0.5, y = 1 dB, p_T = 100, omega_max = 1e5: a = b = 10^0.2, p0 = 100 * 10^0.1,
    # ln(1e5/p0)/ln(ab) = 7.25 -> Charef N = floor(7.25) + 1 = 8, thesis ceil(8.25) = 9
    a = b = 10**0.2
    p0 = 100 * math.sqrt(b)
    k = math.log(1e5 / p0) / math.log(a * b)
    assert k == pytest.approx(7.25, abs=0.01)
    poles, zeros = charef_pairs(0.5, 100.0, 1.0, 1e5)
    assert poles.size == 9 and zeros.size == 8
    np.testing.assert_allclose(poles, p0 * (a * b) ** np.arange(9), rtol=1e-13)
    np.testing.assert_allclose(zeros, a * p0 * (a * b) ** np.arange(8), rtol=1e-13)
    assert poles[-1] > 1e5 > poles[-2]
    poles_t, zeros_t = charef_pairs(0.5, 100.0, 1.0, 1e5, n_rule="thesis")
    assert poles_t.size == 10 and zeros_t.size == 9
    app = charef_first_order(0.5, 100.0, 1.0, 1e5)
    assert app.n_sections == 9 and app.n_pairs == 8
    assert charef_first_order(0.5, 100.0, 1.0, 1e5, n_rule="thesis").n_sections == 10


def test_gain_conventions():
    fo = charef_first_order(0.55, 37.0, 1.0, 3000.0)
    assert fo.dc_gain == pytest.approx(1.0, rel=1e-12)
    so = charef_second_order(0.75, 100.0, 0.9, 1.0, 1e6)
    assert so.dc_gain == pytest.approx(1.0, rel=1e-12)
    it = charef_integrator(0.8, 1.0, 1e-3, 3000.0)
    assert it.dc_gain == pytest.approx(it.omega_c**-0.8, rel=1e-12)
    # inside the band |H| follows omega^-beta: at 1 rad/s within the ripple (0.15 dB)
    assert abs(it.error_db(np.array([1.0]))[0]) < 0.15


def test_frequency_response_matches_scipy_freqs_zpk():
    w = _grid(1e-3, 1e6, 400)
    for a in (
        charef_integrator(0.8, 1.0, 1e-2, 1e5),
        charef_second_order(0.25, 100, 0.9, 1, 1e6),
        charef_second_order(0.8, 100, 0.3, 1, 1e6),
        oustaloup(0.5, 1e-2, 1e4, 10),
    ):
        _, h = signal.freqs_zpk(a.zeros, a.poles, a.gain, w)
        np.testing.assert_allclose(a.frequency_response(w), h, rtol=1e-10)


def test_frequency_response_does_not_overflow_with_many_sections():
    a = charef_integrator(0.5, 0.25, 1e-3, 1e7)
    assert a.n_sections > 60
    h = a.frequency_response(_grid(1e-3, 1e8, 200))
    assert np.all(np.isfinite(h))
    w = _band_grid(a)
    assert np.max(np.abs(a.error_db(w))) <= 0.25


def test_second_order_cases_and_beta_half():
    assert charef_second_order(0.25, 100, 0.9, 1, 1e6).case == 1
    assert charef_second_order(0.75, 100, 0.9, 1, 1e6).case == 2
    half = charef_second_order(0.5, 100, 0.9, 1, 1e6)
    assert half.case == 0 and half.eta == 0.0 and half.n_pairs == 0
    # beta = 0.5: exactly (1 + s/wn) / (s^2/wn^2 + 2 sqrt(xi) s/wn + 1)
    w = _grid(1e-1, 1e5, 50)
    s = 1j * w / 100
    np.testing.assert_allclose(
        half.frequency_response(w), (1 + s) / (s**2 + 2 * math.sqrt(0.9) * s + 1), rtol=1e-12
    )
    # continuity: just below and above 0.5 the approximation tends to the beta = 0.5 one
    for b in (0.4999, 0.5001):
        near = charef_second_order(b, 100, 0.9, 1, 1e6)
        assert near.n_pairs == 0
        assert (
            np.max(
                np.abs(
                    20 * np.log10(np.abs(near.frequency_response(w) / half.frequency_response(w)))
                )
            )
            < 0.01
        )
    # xi = 1: the double root cancels the (1 + s/wn) zero; beta = 0.5 is then exact 1/(1+s/wn)
    one = charef_second_order(0.5, 100, 1.0, 1, 1e6)
    assert one.n_sections == 1 and one.n_zeros == 0
    np.testing.assert_allclose(one.frequency_response(w), one.exact_response(w), rtol=1e-12)


@pytest.mark.parametrize("xi", [0.3, 0.5, 2.0])
@pytest.mark.parametrize("beta", BETAS)
def test_second_order_away_from_xi_one_within_y_plus_split_error(beta, xi):
    a = charef_second_order(beta, 100.0, xi, Y_DB, 1e6)
    w = _band_grid(a)
    assert 0.1 < a.split_error_db < 1.0
    assert np.max(np.abs(a.error_db(w))) <= Y_DB + a.split_error_db


def test_second_order_split_error_is_the_limit_for_light_damping():
    # xi = 0.1: the thesis' split alone is 2.4 dB off near omega_n (beta = 0.5, no sections)
    a = charef_second_order(0.5, 100.0, 0.1, Y_DB, 1e6)
    assert a.n_pairs == 0 and a.split_error_db == pytest.approx(2.40, abs=0.01)
    assert np.max(np.abs(a.error_db(_band_grid(a)))) == pytest.approx(a.split_error_db, abs=0.01)


@pytest.mark.parametrize("beta", BETAS)
def test_oustaloup_accuracy_and_agreement_with_charef(beta):
    ous = oustaloup(beta, 1e-3, 1e5, 12)
    w = _band_grid(ous)
    # Oustaloup itself (1.5 pairs per decade): 0.05 dB, 5 deg over its inner band
    assert np.max(np.abs(ous.error_db(w))) <= 0.05
    assert np.max(np.abs(ous.error_deg(w))) <= 5.0
    assert ous.dc_gain == pytest.approx(1e-3**-beta, rel=1e-10)
    cha = charef_integrator(beta, Y_DB, 1e-3, 1e5)
    # the two independent approximations agree within the sum of their ripples
    for lo, hi, deg in ((1e-1, 1e3, 1.0), (1e-2, 1e4, 5.0)):
        ww = _grid(lo, hi)
        r = cha.frequency_response(ww) / ous.frequency_response(ww)
        assert np.max(np.abs(20 * np.log10(np.abs(r)))) <= 0.15
        assert np.max(np.abs(np.degrees(np.angle(r)))) <= deg


def test_beta_to_one_tends_to_integer_integrator():
    w = _grid(1e-1, 1e3, 500)
    # Oustaloup: for beta -> 1 its corners cancel pairwise, leaving (1 + s/wh)/(s + wb), i.e.
    # 1/s within wb/w + w/wh
    ous = oustaloup(1 - 1e-9, 1e-3, 1e5, 12)
    dev = np.abs(ous.frequency_response(w) * 1j * w - 1.0)
    assert np.all(dev <= 1e-3 / w + w / 1e5 + 1e-6)
    errs, phases = [], []
    for beta in (0.9, 0.99, 0.999, 0.99999):
        a = charef_integrator(beta, Y_DB, 1e-3, 1e4)
        # fractional target K_I/(1+s/wc)^beta -> 1/(s + wc): within 1e-3 dB of 1/s on
        # [0.1, 1e3] for 1 - beta = 1e-5 (|w^(1-beta)| and the corner contribute 6e-4 dB)
        tgt = a.fractional_response(w) * 1j * w
        errs.append(np.max(np.abs(20 * np.log10(np.abs(tgt)))))
        # phase of H * s, on [1, 1e3] rad/s (the first pole p_0 ~ 6e-4 rad/s adds atan(p_0/w))
        w1 = w[w >= 1.0]
        phases.append(np.max(np.abs(np.degrees(np.angle(a.frequency_response(w1) * 1j * w1)))))
        assert np.max(np.abs(a.error_db(w))) <= Y_DB
    assert errs[-1] < 1e-3 and errs[-1] < errs[0] / 1000
    assert phases[-1] < 0.05 and phases[-1] < phases[0] / 50  # phase -> -90 deg
    # Charef's rational function tends to an integer integrator *with gain 10^(y/20)*: its first
    # pole sits y dB above the asymptote and for beta -> 1 no zero follows inside the band
    lim = charef_integrator(0.99999, Y_DB, 1e-3, 1e4)
    assert lim.n_sections == 1
    np.testing.assert_allclose(
        np.abs(lim.frequency_response(w) * 1j * w), 10 ** (Y_DB / 20), rtol=1e-3
    )


def test_approximations_are_immutable():
    a = charef_integrator(0.8, 1.0, 1e-3, 1e4)
    with pytest.raises(dataclasses.FrozenInstanceError):
        a.gain = 2.0
    with pytest.raises(ValueError):
        a.poles[0] = 0.0
    assert np.all(a.poles.real < 0) and np.all(a.zeros.real < 0)


# --------------------------------------------------------------------------------------------
# validation
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("beta", [0.0, 1.0, -0.2, 1.5, float("nan"), "x"])
def test_beta_outside_open_unit_interval_raises(beta):
    for make in (
        lambda: charef_integrator(beta, 1, 1e-3, 1e3),
        lambda: charef_first_order(beta, 10, 1, 1e3),
        lambda: charef_second_order(beta, 10, 0.9, 1, 1e3),
        lambda: oustaloup(beta, 1e-3, 1e3, 5),
    ):
        with pytest.raises(FractionalOrderError, match="beta"):
            make()


def test_invalid_settings_raise_veloce_errors_naming_values():
    cases = [
        (lambda: charef_integrator(0.5, 1, 10.0, 10.0), BandError, "omega_max = 10"),
        (lambda: charef_integrator(0.5, 1, 10.0, 5.0), BandError, "omega_max"),
        (lambda: charef_integrator(0.5, 1, 10.0, 50.0), BandError, "10 omega_min"),
        (lambda: charef_integrator(0.5, 1, -1.0, 50.0), BandError, "omega_min = -1"),
        (lambda: charef_first_order(0.5, 100.0, 1, 50.0), BandError, "p_t"),
        (lambda: charef_second_order(0.5, 100.0, 0.9, 1, 100.0), BandError, "omega_n"),
        (lambda: charef_second_order(0.5, 100.0, 0.0, 1, 1e4), SystemParameterError, "xi"),
        (lambda: charef_integrator(0.5, 0.0, 1e-3, 1e3), ToleranceError, "y_db = 0"),
        (lambda: charef_first_order(0.5, 1.0, -1.0, 1e3), ToleranceError, "y_db = -1"),
        (lambda: oustaloup(0.5, 1.0, 50.0, 4), BandError, "100 omega_min"),
        (lambda: oustaloup(0.5, 1.0, 1e4, 0), FractionalOrderError, "order"),
        (lambda: oustaloup(0.5, 1.0, 1e4, 2.5), FractionalOrderError, "order"),
    ]
    for make, err, text in cases:
        with pytest.raises(err, match=text) as info:
            make()
        assert isinstance(info.value, FractionalError)
        assert isinstance(info.value, VeloceError)


def test_dt_rule_nyquist_and_nonpositive_dt():
    a = charef_integrator(0.8, 1.0, 1e-3, 3000.0)
    FractionalFilter(a, 1e-3, 1)  # 3000 <= pi/1e-3 = 3141.6
    FractionalFilter(a, math.pi / 3000.0, 1)  # the boundary is allowed
    with pytest.raises(SamplingError, match=r"omega_max = 3000 rad/s exceeds .* pi/dt = 314\.159"):
        FractionalFilter(a, 1e-2, 1)
    for dt in (0.0, -1e-3, float("inf")):
        with pytest.raises(SamplingError, match="dt"):
            FractionalFilter(a, dt, 1)
    with pytest.raises(ChannelError):
        FractionalFilter(a, 1e-3, 0)
    with pytest.raises(SamplingError):
        grunwald_letnikov(np.ones(4), 0.5, 0.0)
    for beta in ("x", float("nan")):  # any real order is allowed there, but not these
        with pytest.raises(FractionalOrderError, match="beta"):
            grunwald_letnikov(np.ones(4), beta, 1e-3)


def test_repeated_poles_are_rejected_by_the_parallel_form():
    with pytest.raises(RepeatedPoleError):
        parallel_form([], [-1.0, -1.0], 1.0)


# --------------------------------------------------------------------------------------------
# time domain
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("dt", [1e-3, 1e-4])
def test_integrator_step_within_half_percent_of_t_beta(dt):
    # band for a 10 s run: omega_min = 1e-3 rad/s (omega_c = 5.8e-4), omega_max = 3000 rad/s
    # (<= pi/dt for both periods)
    beta = 0.8
    a = charef_integrator(beta, Y_DB, 1e-3, 3000.0)
    f = FractionalFilter(a, dt, 1)
    n = int(round(10.0 / dt)) + 1
    t = np.arange(n) * dt
    y = f.run(np.ones(n))
    ref = t**beta / math.gamma(1 + beta)
    m = t >= 0.01 - 1e-12
    assert np.max(np.abs(y[m] / ref[m] - 1)) < 0.005


def test_integrator_step_test_detects_a_band_too_high_for_the_run():
    # the same check fails when omega_min is too high for a 10 s run (the "integrator" levels
    # off): it is not a check that cannot fail
    a = charef_integrator(0.8, Y_DB, 1e-1, 3000.0)
    f = FractionalFilter(a, 1e-3, 1)
    t = np.arange(10001) * 1e-3
    y = f.run(np.ones(t.size))
    ref = t**0.8 / math.gamma(1.8)
    assert np.max(np.abs(y[t >= 0.01] / ref[t >= 0.01] - 1)) > 0.05


@pytest.mark.parametrize("beta", BETAS)
def test_fo_lowpass_step_matches_incomplete_gamma(beta):
    # step of 1/(1+s/p)^beta is P(beta, p t) (regularized lower incomplete gamma); Fig 6.8's
    # filter design p = 37 rad/s, y = 1 dB, omega_max = 3000 rad/s at dt = 1 ms: within 1 % of
    # the unit DC gain
    a = charef_first_order(beta, 37.0, Y_DB, 3000.0)
    f = FractionalFilter(a, 1e-3, 1)
    t = np.arange(2001) * 1e-3
    y = f.run(np.ones(t.size))
    assert np.max(np.abs(y - gammainc(beta, 37.0 * t))) < 0.01


def _cascade_state_space(approx):
    """Real state space of the ZPK as a series of first/second-order sections (independent
    of the package's parallel form)."""
    zeros = list(approx.zeros)
    poles = list(approx.poles)
    sections = []
    while poles:
        p = poles.pop(0)
        if p.imag != 0:
            pc = next(q for q in poles if np.isclose(q, np.conj(p)))
            poles.remove(pc)
            num = [1.0]
            for _ in range(2):
                if zeros:
                    num = np.polymul(num, [1.0, -zeros.pop(0).real])
            den = np.real(np.poly([p, pc]))
        else:
            num = [1.0, -zeros.pop(0).real] if zeros else [1.0]
            den = [1.0, -p.real]
        sections.append(signal.tf2ss(num, den))
    A, B, C, D = sections[0]
    for A2, B2, C2, D2 in sections[1:]:  # series: u -> first -> second
        n1, n2 = A.shape[0], A2.shape[0]
        A = np.block([[A, np.zeros((n1, n2))], [B2 @ C, A2]])
        B = np.vstack([B, B2 @ D])
        C = np.hstack([D2 @ C, C2])
        D = D2 @ D
    return signal.StateSpace(A, B, approx.gain * C, approx.gain * D)


@pytest.mark.parametrize(
    "approx",
    [
        charef_integrator(0.8, 1.0, 1e-1, 1e3),
        charef_first_order(0.55, 37.0, 1.0, 3000.0),
        charef_second_order(0.25, 100.0, 0.9, 1.0, 3000.0),
        charef_second_order(0.75, 100.0, 0.3, 1.0, 3000.0),
        oustaloup(0.5, 1e-1, 1e3, 8),
    ],
    ids=["integrator", "first", "second-case1", "second-case2", "oustaloup"],
)
def test_streaming_filter_equals_scipy_lsim(approx):
    dt = 1e-3
    rng = np.random.default_rng(4)
    u = np.repeat(rng.standard_normal(60), 10)  # piecewise constant, 600 samples
    t = np.arange(u.size) * dt
    _, y_ref, _ = signal.lsim(_cascade_state_space(approx), u, t, interp=False)
    f = FractionalFilter(approx, dt, 1, backend="numpy")
    y = np.array([f.step(np.array([v]))[0] for v in u])
    scale = np.max(np.abs(y_ref))
    assert np.max(np.abs(y - y_ref)) <= 1e-9 * scale


def test_filter_vs_grunwald_letnikov_on_a_smooth_signal():
    # D^-0.8 of two sines: Charef filter at dt = 1e-4 vs Grünwald-Letnikov at dt = 1e-5
    # (first-order accurate, 0.07 % at 50 ms); within 0.5 % of the peak over [0.05, 2] s
    beta, dt, fine = 0.8, 1e-4, 10
    a = charef_integrator(beta, 1.0, 1e-3, 3000.0)
    t = np.arange(20001) * dt
    tf = np.arange(200001) * dt / fine

    def sig(x):
        return np.sin(2 * np.pi * x) + 0.5 * np.sin(2 * np.pi * 7 * x)

    y = FractionalFilter(a, dt, 1).run(sig(t))
    g = grunwald_letnikov(sig(tf), -beta, dt / fine)[::fine]
    m = t >= 0.05
    assert np.max(np.abs(y[m] - g[m])) <= 0.005 * np.max(np.abs(g))


def test_grunwald_letnikov_against_closed_forms():
    h = 1e-4
    t = np.arange(10001) * h
    # D^-0.8 of a unit step: t^0.8/Gamma(1.8), first-order error 0.72 dt/t
    s = grunwald_letnikov(np.ones(t.size), -0.8, h)
    ref = t[1:] ** 0.8 / math.gamma(1.8)
    rel = np.abs(s[1:] / ref - 1)
    assert np.all(rel <= 0.8 * 1.8 / 2 * h / t[1:] * 1.05)
    # D^0.5 of t: t^0.5/Gamma(1.5)
    d = grunwald_letnikov(t, 0.5, h)
    np.testing.assert_allclose(d[100:], t[100:] ** 0.5 / math.gamma(1.5), rtol=5e-3)
    # order 0 is the identity; order 1 is the backward difference
    np.testing.assert_allclose(grunwald_letnikov(t**2, 0.0, h), t**2, atol=1e-12)
    # (the FFT convolution's rounding is absolute: 1e-12 of the peak)
    np.testing.assert_allclose(
        grunwald_letnikov(t**2, 1.0, h)[1:], np.diff(t**2) / h, rtol=1e-9, atol=1e-12 * 2.0
    )
    # 2-D input: time along axis 0, channels independent
    two = grunwald_letnikov(np.stack([np.ones(t.size), t], axis=1), -0.8, h)
    np.testing.assert_allclose(two[:, 0], s, rtol=1e-12, atol=1e-15)


# --------------------------------------------------------------------------------------------
# streaming filter
# --------------------------------------------------------------------------------------------
def _inputs(n_steps, channels, seed=0):
    return np.random.default_rng(seed).standard_normal((n_steps, channels))


@pytest.mark.parametrize("backend", ["numpy", pytest.param("numba", marks=needs_numba)])
def test_multichannel_equals_channel_by_channel(backend):
    a = charef_integrator(0.8, 1.0, 1e-3, 3000.0)
    u = _inputs(300, 8)
    multi = FractionalFilter(a, 1e-3, 8, backend=backend)
    y = np.array([multi.step(row).copy() for row in u])
    for ch in range(8):
        single = FractionalFilter(a, 1e-3, 1, backend=backend)
        ys = np.array([single.step(u[k, ch : ch + 1])[0] for k in range(u.shape[0])])
        np.testing.assert_allclose(y[:, ch], ys, rtol=1e-14, atol=1e-14)


@needs_numba
def test_compiled_and_interpreted_filters_agree_bit_for_bit():
    """One kernel: numba's step and sequence runner give the interpreted loops' numbers."""
    a = charef_second_order(0.75, 100.0, 0.9, 1.0, 3000.0)  # complex pair included
    u = _inputs(500, 8, seed=1)
    f_py = FractionalFilter(a, 1e-3, 8, backend="numpy")
    f_nb = FractionalFilter(a, 1e-3, 8, backend="numba")
    y_py = np.array([f_py.step(r).copy() for r in u])
    y_nb = np.array([f_nb.step(r).copy() for r in u])
    np.testing.assert_array_equal(y_nb, y_py)
    np.testing.assert_array_equal(f_nb.state, f_py.state)
    # the sequence runner is the step, row by row
    f_py.reset()
    f_nb.reset()
    np.testing.assert_array_equal(f_py.run(u), y_py)
    np.testing.assert_array_equal(f_nb.run(u), y_py)
    np.testing.assert_array_equal(f_nb.state, f_py.state)


@pytest.mark.parametrize("backend", ["numpy", pytest.param("numba", marks=needs_numba)])
def test_filter_equals_the_numpy_oracles(backend):
    """The kernel against the recursion written with numpy arrays (a step) and with
    lfilter per mode (a sequence): tests/modal_oracle.py."""
    a = charef_second_order(0.75, 100.0, 0.9, 1.0, 3000.0)
    u = _inputs(500, 8, seed=1)
    f = FractionalFilter(a, 1e-3, 8, backend=backend)
    dz = f.discrete
    x = np.zeros((8, dz.n_modes), complex)
    y_or = np.zeros(u.shape)
    for k in range(u.shape[0]):
        modal_oracle.step_numpy(x, dz.ad, dz.bd, dz.c, dz.d, u[k], y_or[k])
    y = np.array([f.step(r).copy() for r in u])
    scale = np.max(np.abs(y_or))
    assert np.max(np.abs(y - y_or)) <= 1e-13 * scale
    np.testing.assert_allclose(f.state, x, rtol=1e-12, atol=1e-13 * scale)
    x[...] = 0.0
    y_lf = np.zeros(u.shape)
    modal_oracle.run_numpy(x, dz.ad, dz.bd, dz.c, dz.d, u, y_lf)
    f.reset()
    assert np.max(np.abs(f.run(u) - y_lf)) <= 1e-12 * scale
    np.testing.assert_allclose(f.state, x, rtol=1e-12, atol=1e-12 * scale)


@needs_numba
def test_step_kernel_is_callable_from_a_controllers_njit_code():
    import numba

    @numba.njit
    def controller(x, ad, bd, c, d, u, y, n):  # e.g. an adaptation law stepping its filter
        for _ in range(n):
            kernels.step_kernel(x, ad, bd, c, d, u, y)
        return y[0]

    a = charef_integrator(0.8, 1.0, 1e-3, 3000.0)
    f = FractionalFilter(a, 1e-3, 2)
    ref = FractionalFilter(a, 1e-3, 2, backend="numpy")
    u = np.array([1.0, -0.5])
    y = np.zeros(2)
    controller(*f.kernel_args(), u, y, 25)
    for _ in range(25):
        y_ref = ref.step(u)
    np.testing.assert_allclose(y, y_ref, rtol=1e-13)
    np.testing.assert_allclose(f.state, ref.state, rtol=1e-13)


def test_numpy_default_when_numba_is_not_importable():
    code = textwrap.dedent("""
        import sys
        sys.modules["numba"] = None  # make "import numba" fail
        import numpy as np
        from veloce_mj.fractional import FractionalFilter, charef_integrator
        from veloce_mj.fractional.modal import HAVE_NUMBA
        f = FractionalFilter(charef_integrator(0.8, 1.0, 1e-3, 3000.0), 1e-3, 2)
        y = [f.step(np.array([1.0, -2.0])).copy() for _ in range(50)][-1]
        print(HAVE_NUMBA, f.backend, repr(float(y[0])), repr(float(y[1])))
    """)
    env = dict(os.environ)
    env.pop("VELOCE_NO_NUMBA", None)
    out = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        env=env,
        check=True,
        timeout=60,
    ).stdout.split()
    assert out[:2] == ["False", "numpy"]
    f = FractionalFilter(charef_integrator(0.8, 1.0, 1e-3, 3000.0), 1e-3, 2, backend="numpy")
    y = [f.step(np.array([1.0, -2.0])).copy() for _ in range(50)][-1]
    assert float(out[2]) == pytest.approx(y[0], rel=1e-14)
    assert float(out[3]) == pytest.approx(y[1], rel=1e-14)


def test_state_reset_and_step_conventions():
    a = charef_integrator(0.8, 1.0, 1e-3, 3000.0)
    f = FractionalFilter(a, 1e-3, 3)
    assert f.state.shape == (3, a.n_sections) and f.n_modes == a.n_sections
    assert not f.state.flags.writeable
    u = np.array([1.0, 0.0, -1.0])
    y0 = f.step(u).copy()
    np.testing.assert_array_equal(y0, 0.0)  # strictly proper: y(t_0) = 0
    for _ in range(9):
        y = f.step(u)
    # the state predicts the next output (zero feedthrough)
    pred = f.output()
    y_next = f.step(u).copy()
    np.testing.assert_allclose(y_next, pred, rtol=1e-15)
    assert y_next[1] == 0.0 and y_next[0] == -y_next[2] > 0
    with pytest.raises(ValueError):
        y[0] = 1.0  # the returned buffer is read-only
    f.reset()
    np.testing.assert_array_equal(f.state, 0.0)
    np.testing.assert_array_equal(f.step(u), 0.0)
    out = np.empty(3)
    assert f.step(u, out=out) is out
    with pytest.raises(ChannelError):
        f.step(np.ones(2))
    with pytest.raises(ChannelError):
        f.step(1.0)
    with pytest.raises(ChannelError):
        f.step(u, out=np.empty(3, dtype=np.float32))
    one = FractionalFilter(a, 1e-3)
    assert one.step(2.0).shape == (1,)


def test_biproper_and_stiff_discretization():
    # Oustaloup is biproper: feedthrough d = gain; the first output equals gain * u
    o = oustaloup(0.5, 1e-1, 1e3, 6)
    f = FractionalFilter(o, 1e-3, 1)
    assert f.step(np.array([2.0]))[0] == pytest.approx(2.0 * o.gain, rel=1e-14)
    # a pole at 1e7 rad/s with dt = 1e-3 (p dt = 1e4): exp underflows to 0, no overflow/NaN
    stiff = charef_first_order(0.5, 10.0, 1.0, 1e6)
    d = zoh_modal(stiff, 1e-3, check=False)
    assert np.all(np.isfinite(d.ad)) and np.all(np.isfinite(d.bd))
    assert np.all(np.abs(d.ad) <= 1.0)
    # the slowest mode keeps (exp(p dt) - 1)/p accurate for |p dt| = 1e-9
    slow = charef_integrator(0.8, 1.0, 1e-5, 3000.0)
    d = zoh_modal(slow, 1e-4)
    p = d.poles[0].real
    assert d.bd[0].real == pytest.approx(math.expm1(p * 1e-4) / p, rel=1e-15)


# --------------------------------------------------------------------------------------------
# CLI
# --------------------------------------------------------------------------------------------
def _parser():
    from veloce_mj.cli import fractional as cli

    parser = argparse.ArgumentParser(prog="veloce")
    sub = parser.add_subparsers(dest="command", required=True)
    cli.register(sub)
    return parser


def test_cli_bode_writes_the_thesis_figures(tmp_path, capsys):
    args = _parser().parse_args(["fractional", "bode", "--out", str(tmp_path)])
    assert args.handler(args) == 0
    names = sorted(p.name for p in tmp_path.glob("*.png"))
    assert names == sorted(
        [
            "fig4_2_omega_max.png",
            "fig4_3_y.png",
            "fig4_4a_first_order.png",
            "fig4_4b_second_order.png",
            "fig4_4c_integrator.png",
            "fig6_8_fo_filter.png",
        ]
    )
    assert all((tmp_path / n).stat().st_size > 10_000 for n in names)
    assert "Fig 6.8" in capsys.readouterr().out


def test_cli_step_prints_error_and_rejects_coarse_dt(tmp_path, capsys):
    parser = _parser()
    args = parser.parse_args(["fractional", "step", "--out", str(tmp_path), "--t-end", "2"])
    assert args.handler(args) == 0
    text = capsys.readouterr().out
    assert (tmp_path / "integrator_step_beta0.8.png").exists()
    errors = [
        float(line.split("=")[-2].split("%")[0])
        for line in text.splitlines()
        if "max relative error" in line
    ]
    assert len(errors) == 2 and all(e < 0.5 for e in errors)
    bad = parser.parse_args(["fractional", "step", "--out", str(tmp_path), "--dt", "1e-2"])
    with pytest.raises(SamplingError):
        bad.handler(bad)


def test_an_order_whose_first_corner_lies_beyond_the_band_is_refused():
    """The first corner omega_min sqrt(10^(y / (10 beta)) - 1) grows without bound as beta
    -> 0 (``veloce fractional step --beta 1e-6`` overflowed: an internal error; 1e-3 put it
    at 1e47 rad/s and "worked"). An order just above the bound of the refusal designs,
    just below it is a BandError naming beta."""
    import math

    from veloce_mj.fractional.charef import charef_integrator
    from veloce_mj.fractional.validation import BandError

    y, lo, hi = 1.0, 1e-3, 3e3
    bound = y * math.log(10.0) / (10.0 * (2.0 * math.log(hi / lo) + 1.0))
    charef_integrator(1.1 * bound, y, lo, hi)
    for beta in (0.9 * bound, 1e-6, 1e-300):
        with pytest.raises(BandError, match="too small"):
            charef_integrator(beta, y, lo, hi)


def test_a_tolerance_needing_more_than_a_thousand_pairs_is_refused_before_allocating():
    """y -> 0 needs ln(range) / ln(ab) -> inf pole-zero pairs (``--y-db 1e-9`` asked for
    134 GiB, 1e-300 overflowed): counted first, a ToleranceError naming the count; a y
    whose count is within the bound designs."""
    from veloce_mj.fractional.charef import MAX_PAIRS, charef_integrator, charef_pairs
    from veloce_mj.fractional.validation import ToleranceError

    for y in (1e-300, 1e-9, 1e-4):
        with pytest.raises(ToleranceError, match="pole-zero pairs over the band"):
            charef_integrator(0.5, y, 1e-3, 3e3)
    poles, _ = charef_pairs(0.5, 1.0, 0.05, 3e3)
    assert 0 < len(poles) <= MAX_PAIRS + 1
