"""L1 norm (appendix 2, eq 18) and the L1-norm condition (eq 3.30, section 6.5)."""

from __future__ import annotations

import json
import math
import sys
import types

import numpy as np
import pytest
from scipy import signal

from veloce_mj import cli
from veloce_mj.design import l1_norm as l1
from veloce_mj.errors import ParameterError


def closed_form_l1(K: float, a: float, c: float) -> float:
    """||K s/((s + a)(s + c))||_L1, 0 < a < c, by hand.

    g(t) = K (c e^{-ct} - a e^{-at})/(c - a): g(0) = K > 0, one zero crossing at
    t* = ln(c/a)/(c - a), negative afterwards. The step response
    y(t) = K (e^{-at} - e^{-ct})/(c - a)
    is the primitive of g with y(0) = y(inf) = 0, so
    int |g| = y(t*) - y(0) + y(t*) - y(inf) = 2 y(t*).
    """
    ts = math.log(c / a) / (c - a)
    return 2.0 * K * (math.exp(-a * ts) - math.exp(-c * ts)) / (c - a)


def test_eq_6_16_closed_form():
    # G = 160/(s + 320) (1 - 1/(0.02 s + 1)) = 3.2 s/(0.02 s^2 + 7.4 s + 320)
    #   = 160 s/((s + 50)(s + 320))
    # g(t) = 160 (-50 e^{-50t} + 320 e^{-320t})/270
    exact = closed_form_l1(160.0, 50.0, 320.0)
    assert exact == pytest.approx(0.7091, abs=5e-5)
    as_printed = l1.l1_norm(([3.2, 0.0], [0.02, 7.4, 320.0]))
    assert abs(as_printed - exact) < 1e-4  # the requirement
    assert as_printed == pytest.approx(exact, rel=1e-12)  # what the routine actually achieves
    via_condition = l1.l1_condition(-320.0, 160.0, l1.first_order_filter(50.0), L=1.0)
    assert via_condition.l1_norm == pytest.approx(exact, rel=1e-12)
    # with L = theta_max = 30 (Table 6.1) the product is 21.3: the condition fails (errata)
    r30 = l1.l1_condition(-320.0, 160.0, signal.lti([1.0], [0.02, 1.0]), L=30.0)
    assert r30.product == pytest.approx(30 * exact, rel=1e-12)
    assert r30.product == pytest.approx(21.27, abs=0.01)
    assert not r30.satisfied


def test_table_6_1_parameters():
    # A_m = -8, b = 160, C = 50/(s + 50): G = 160 s/((s + 8)(s + 50)), not eq 6.16's G
    exact = closed_form_l1(160.0, 8.0, 50.0)
    r = l1.l1_condition(-8.0, 160.0, l1.first_order_filter(50.0), L=30.0)
    assert r.l1_norm == pytest.approx(exact, rel=1e-12)
    assert r.l1_norm == pytest.approx(4.514, abs=1e-3)
    assert r.product == pytest.approx(135.4, abs=0.1)
    assert r.satisfied is False
    # the 4 decoupled joints (A_m = diag(-8,...)): norm = max over rows = the same value
    r4 = l1.l1_condition(np.diag([-8.0] * 4), [160.0] * 4, ([50.0], [1.0, 50.0]), L=30.0)
    assert r4.l1_norm == pytest.approx(exact, rel=1e-12)


def test_first_order_positive_response_equals_dc_gain():
    # g = K e^{-a t} > 0: ||G||_L1 = int g = G(0) = K/a
    assert l1.l1_norm(signal.lti([3.0], [1.0, 2.0])) == pytest.approx(1.5, rel=1e-12)
    assert l1.l1_norm(([], [-0.01], 5.0)) == pytest.approx(500.0, rel=1e-12)


def test_feedthrough_adds_its_magnitude():
    # G = (s + 3)/(s + 1) = 1 + 2/(s + 1): |D| + int 2 e^{-t} = 1 + 2
    assert l1.l1_norm(([1.0, 3.0], [1.0, 1.0])) == pytest.approx(3.0, rel=1e-12)
    assert l1.l1_norm(([2.5], [1.0])) == pytest.approx(2.5)


def test_stiff_interlaced_network_equals_dc_gain():
    # Charef-like interlaced real poles/zeros over 10 decades (1e-3 .. 1e7 rad/s): an RC
    # (Foster) network, whose impulse response is positive, so the L1 norm is the DC gain.
    ratio = 10**0.25
    poles = -1e-3 * ratio ** np.arange(0, 41, 2)
    zeros = -1e-3 * ratio ** np.arange(1, 40, 2)
    gain = np.prod(-poles) / np.prod(-zeros)  # unit DC gain
    assert l1.l1_norm((zeros, poles, gain)) == pytest.approx(1.0, rel=1e-9)


def test_oscillatory_against_modal_closed_form():
    # lightly damped 1/(s^2 + 2 zeta s + 1): int |e^{-zeta t} sin(w t)|/w, w = sqrt(1 - zeta^2),
    # per half period k: e^{-zeta k pi/w} (1 + e^{-zeta pi/w}) / (w (zeta^2 + w^2)) * w
    zeta = 0.05
    w = math.sqrt(1 - zeta**2)
    q = math.exp(-zeta * math.pi / w)
    # int_0^{pi/w} e^{-zeta t} sin(w t) dt = w (1 + q) / (zeta^2 + w^2); geometric sum over k
    exact = (1.0 / w) * (w * (1 + q) / (zeta**2 + w**2)) / (1 - q)
    assert l1.l1_norm(([1.0], [1.0, 2 * zeta, 1.0])) == pytest.approx(exact, rel=1e-10)


def test_ss_and_zpk_forms_agree_and_mimo_row_max():
    A = np.array([[-1.0, 0.0], [0.0, -4.0]])
    B = np.array([[1.0], [2.0]])
    C = np.eye(2)
    D = np.zeros((2, 1))
    # rows: 1/(s + 1) -> 1, 2/(s + 4) -> 0.5; row max = 1
    assert l1.l1_norm(signal.StateSpace(A, B, C, D)) == pytest.approx(1.0, rel=1e-12)
    assert l1.l1_norm((A, B, C, D)) == pytest.approx(1.0, rel=1e-12)


class _FakeFractional:
    """Any object with zeros, poles, gain (the API of veloce_mj.fractional approximations)."""

    def __init__(self, zeros, poles, gain):
        self.zeros, self.poles, self.gain = zeros, poles, gain


def test_object_with_zpk_attributes_accepted():
    f = _FakeFractional([], [-50.0], 50.0)
    a = l1.l1_condition(-8.0, 160.0, f, 30.0)
    b = l1.l1_condition(-8.0, 160.0, signal.ZerosPolesGain([], [-50.0], 50.0), 30.0)
    assert a == b


def test_satisfied_flag_and_to_dict():
    # fast filter: 1 - C small at the reference model's bandwidth
    r = l1.l1_condition(-8.0, 1.0, l1.first_order_filter(1e4), L=1.0)
    assert r.satisfied and r.product < 1.0
    d = r.to_dict()
    assert list(d) == ["l1_norm", "L", "product", "satisfied"]
    assert d["satisfied"] is True and isinstance(d["l1_norm"], float)
    json.dumps(d)
    assert not l1.l1_condition(-8.0, 160.0, l1.first_order_filter(50.0), 30.0).satisfied


@pytest.mark.parametrize(
    "call",
    [
        lambda: l1.l1_norm(([1.0], [1.0, -1.0])),  # unstable
        lambda: l1.l1_norm(([1.0], [1.0, 0.0])),  # integrator: marginal
        lambda: l1.l1_norm(([1.0, 0.0, 0.0], [1.0, 1.0])),  # improper
        lambda: l1.l1_condition(8.0, 160.0, l1.first_order_filter(50.0), 30.0),  # A_m unstable
        lambda: l1.l1_condition(-8.0, 160.0, l1.first_order_filter(50.0), -1.0),  # L < 0
        lambda: l1.first_order_filter(-50.0),
        lambda: l1.l1_norm("not a system"),
    ],
)
def test_bad_input_raises(call):
    with pytest.raises(ParameterError):
        call()


# --------------------------------------------------------------------------- CLI


@pytest.fixture
def veloce(monkeypatch):
    monkeypatch.setattr(cli, "COMMAND_MODULES", ["l1"])

    def run(*argv):
        return cli.main(list(argv))

    return run


def test_cli_json_defaults_are_table_6_1(veloce, capsys):
    assert veloce("l1", "check", "--json") == 0
    out = json.loads(capsys.readouterr().out)
    assert list(out) == ["l1_norm", "L", "product", "satisfied"]
    assert out["l1_norm"] == pytest.approx(closed_form_l1(160.0, 8.0, 50.0), rel=1e-12)
    assert out["L"] == 30.0 and out["satisfied"] is False


def test_cli_eq_6_16_and_options(veloce, capsys):
    assert veloce("l1", "check", "--thesis-eq616", "--L", "1", "--json") == 0
    out = json.loads(capsys.readouterr().out)
    assert out["l1_norm"] == pytest.approx(0.7091, abs=1e-4)
    assert (
        veloce(
            "l1", "check", "--am", "-8", "--b", "1", "--filter-pole", "1e4", "--L", "1", "--json"
        )
        == 0
    )
    assert json.loads(capsys.readouterr().out)["satisfied"] is True
    assert veloce("l1", "check") == 0
    text = capsys.readouterr().out
    assert "NOT satisfied" in text and "4.514" in text


def test_cli_bad_input_exit_2(veloce, capsys):
    assert veloce("l1", "check", "--am", "8") == 2
    assert "Hurwitz" in capsys.readouterr().err
    assert veloce("l1", "check", "--fo-omega", "37") == 2
    assert veloce("l1", "check", "--thesis-eq616", "--am", "-8") == 2


@pytest.mark.parametrize("option, value", [("--b", "1e300"), ("--filter-pole", "1e-300")])
def test_a_norm_that_overflows_is_one_line_exit_2(veloce, capsys, recwarn, option, value):
    """Values no double can carry through the impulse response (found by the CLI fuzz): once
    a NaN norm with a RuntimeWarning and exit 0, now a one-line refusal and no warning."""
    assert veloce("l1", "check", option, value) == 2
    err = capsys.readouterr().err
    assert "overflows in double precision" in err and len(err.strip().splitlines()) == 1
    assert not [w for w in recwarn if issubclass(w.category, RuntimeWarning)]


def test_cli_fractional_filter(veloce, capsys):
    assert veloce("l1", "check", "--fo-omega", "37", "--fo-beta", "0.55", "--json") == 0
    out = json.loads(capsys.readouterr().out)
    assert 3.0 < out["l1_norm"] < 3.5  # 3.243 with y = 1 dB, omega_max = 1e4 rad/s
    assert out["satisfied"] is False


def test_cli_fractional_wiring_with_a_stub(veloce, capsys, monkeypatch):
    # Independent of veloce_mj.fractional: a stub with its API checks the handler's wiring.
    calls = []

    def charef_first_order(beta, p_t, y_db, omega_max):
        calls.append((beta, p_t, y_db, omega_max))
        return _FakeFractional([], [-p_t], p_t)  # stands in for the rational approximation

    stub = types.ModuleType("veloce_mj.fractional")
    stub.charef_first_order = charef_first_order
    monkeypatch.setitem(sys.modules, "veloce_mj.fractional", stub)
    assert veloce("l1", "check", "--fo-omega", "37", "--fo-beta", "0.55", "--json") == 0
    assert calls == [(0.55, 37.0, 1.0, 1.0e4)]
    out = json.loads(capsys.readouterr().out)
    expected = l1.l1_condition(-8.0, 160.0, l1.first_order_filter(37.0), 30.0)
    assert out == expected.to_dict()
    assert veloce("l1", "check", "--fo-omega", "37", "--fo-beta", "1.5") == 2


def test_a_failing_check_says_why_and_points_at_the_errata(capsys):
    """The default design fails eq 3.30 (135 vs < 1): the output says the condition is
    sufficient only and where the thesis' own numbers are discussed; a design that meets it
    prints no such note."""
    from veloce_mj.cli import main

    assert main(["l1", "check"]) == 0
    out = capsys.readouterr().out
    assert "NOT satisfied" in out and "docs/errata.md" in out and "sufficient" in out
    args = ["l1", "check", "--am", "-8", "--b", "1", "--filter-pole", "1e4", "--L", "1"]
    assert main(args) == 0
    out = capsys.readouterr().out
    assert "satisfied" in out and "NOT" not in out and "note:" not in out
