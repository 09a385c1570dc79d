"""Tunable declarations (``TUNABLE``, ``VARIANTS``) and the log-scale search of ``veloce tune``.

Tolerances: the value <-> search-variable maps are exact up to one rounding of log10 and
10**u (1e-12 relative); the log-scale sampling check compares medians of 40 draws whose
expected values differ by a factor of 50 (log-uniform on [1, 1e4]: 100; uniform: 5000), so
its bound (a factor 10 either side of 100) cannot be met by a linear-scale draw.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np
import pytest

from veloce_mj.cli.tune import parse_bounds
from veloce_mj.control import controller as ctl
from veloce_mj.control.layout import Layout, vector
from veloce_mj.control.tunable import Tunable, check_declarations, from_search, to_search
from veloce_mj.design.tuning.cost import ScenarioCost
from veloce_mj.errors import ControllerDefinitionError, ParameterError

ctl.load_plugins()


@pytest.mark.parametrize(
    ("lo", "hi", "scale", "match"),
    [
        (1.0, 1.0, "linear", "lo < hi"),
        (2.0, 1.0, "log", "lo < hi"),
        (math.nan, 1.0, "linear", "lo < hi"),
        (0.0, 1.0, "log", "lo > 0"),
        (-1.0, 1.0, "log", "lo > 0"),
        (1.0, 2.0, "cubic", "scale"),
    ],
)
def test_a_bad_range_is_refused_by_its_declaration(lo, hi, scale, match):
    with pytest.raises(ControllerDefinitionError, match=match):
        Tunable(lo, hi, scale)


@pytest.mark.parametrize("value", [1e-3, 0.7, 1.0, 42.0, 3.3e6])
def test_value_and_search_variable_round_trip(value):
    assert from_search(to_search(value, "log"), "log") == pytest.approx(value, rel=1e-12)
    assert to_search(value, "log") == pytest.approx(math.log10(value), rel=1e-12)
    assert from_search(to_search(value, "linear"), "linear") == value


def test_declarations_that_do_not_fit_the_parameters_are_refused():
    params = {"kp": 600.0, "kd": 4.0, "gains": (1.0, 2.0)}
    ok = {"kp": Tunable(10.0, 1e4, "log")}
    check_declarations("x", params, ok, {"a": {"kd": 5.0}})  # fits
    cases = [
        ({"ki": Tunable(1.0, 2.0)}, {}, "not one of its parameters"),
        ({"kp": Tunable(1.0, 100.0)}, {}, r"must be a number in \[1, 100\]"),
        ({"gains": Tunable(1.0, 100.0)}, {}, "must be a number"),
        ({"kp": (10.0, 1e4)}, {}, "must be a Tunable"),
        (ok, {"a": {}}, "sets no parameter"),
        (ok, {"a": {"zeta": 1.0}}, "zeta, not among its parameters"),
    ]
    for tunable, variants, match in cases:
        with pytest.raises(ControllerDefinitionError, match=match):
            check_declarations("x", params, tunable, variants)


def _law(k, t, q, q_dot, tau, p, s, tab, sig):  # pragma: no cover - never run
    for j in range(4):
        tau[j] = -p.kp[j] * q[j]


def test_register_refuses_a_range_end_or_variant_the_constructor_rejects():
    def make(tunable, variants):
        class C(ctl.Controller):
            TUNABLE = tunable
            VARIANTS = variants
            layout = Layout(params=(vector("kp", "N m/rad"),))
            law = staticmethod(_law)

            def __init__(self, kp: float = 10.0) -> None:
                if kp > 100.0:
                    raise ParameterError(f"kp must be <= 100, got {kp}")
                self.kp = kp

        return C

    try:
        with pytest.raises(ControllerDefinitionError, match="end 1000 is refused"):
            ctl.register("tunable_probe_a")(make({"kp": Tunable(1.0, 1000.0, "log")}, {}))
        with pytest.raises(ControllerDefinitionError, match="variant 'big' is refused"):
            ctl.register("tunable_probe_b")(make({}, {"big": {"kp": 500.0}}))
        ctl.register("tunable_probe_c")(make({"kp": Tunable(1.0, 100.0, "log")}, {}))
    finally:
        for name in ("tunable_probe_a", "tunable_probe_b", "tunable_probe_c"):
            ctl.REGISTRY.pop(name, None)


@pytest.mark.parametrize("name", sorted(ctl.REGISTRY))
def test_every_shipped_declaration_starts_inside_its_range(name):
    """Registration checked the declarations; here, what the league relies on: each
    variant's values build the controller, and a default sits inside each range."""
    cls = ctl.REGISTRY[name]
    for key, spec in cls.TUNABLE.items():
        assert spec.lo <= float(cls.PARAMETERS[key]) <= spec.hi, key
    for values in cls.VARIANTS.values():
        ctl.create(name, dict(values))


def test_the_thesis_variants_are_declared_as_their_scenarios_set_them():
    from veloce_mj.engine.scenario import load
    from veloce_mj.resources import scenario_file

    for registered in ("mrac_pd", "l1_ff"):
        for entry, values in ctl.REGISTRY[registered].VARIANTS.items():
            params = load(scenario_file(entry))["controller"]["params"]
            for key, value in values.items():
                assert float(params[key]) == value, (entry, key)


def test_parse_bounds_reads_an_optional_scale():
    assert parse_bounds("100:2000:log,1:40") == ([(100.0, 2000.0), (1.0, 40.0)], ["log", "linear"])
    for bad in ("0:10:log", "1:10:cubic", "1:2:3:4", "a:b"):
        with pytest.raises(ParameterError, match="--bounds"):
            parse_bounds(bad)


def test_the_cost_maps_a_log_position_to_its_value():
    cost = ScenarioCost("pd_ff", ["kp", "kd"], scales=["log", "linear"])
    assert cost.values(np.array([2.0, 4.0])) == {"kp": pytest.approx(100.0, rel=1e-12), "kd": 4.0}
    np.testing.assert_allclose(cost.position({"kp": 1000.0, "kd": 3.0}), [3.0, 3.0], rtol=1e-12)
    with pytest.raises(ParameterError, match="unknown scale"):
        ScenarioCost("pd_ff", ["kp"], scales=["exp"])


def test_tune_searches_a_log_scale_and_logs_values(tmp_path: Path):
    """40 particles, one iteration, 10 ms runs: the first swarm is uniform on the search
    scale, so its kp median lies near 100 on [1, 1e4]:log (5000 on a linear scale); the CSV
    holds values inside the bounds, not their logarithms."""
    from veloce_mj.design.tuning import pso
    from veloce_mj.design.tuning.tune import tune

    res = tune(
        "pd_ff",
        ["kp"],
        [(1.0, 1e4)],
        scales=["log"],
        config=pso.PSOConfig(n_particles=40, n_iterations=1),
        seed=3,
        workers=1,
        out=tmp_path,
        duration=0.01,
    )
    with (tmp_path / "evaluations.csv").open() as f:
        kp = np.array([float(r["kp"]) for r in csv.DictReader(f)])
    assert kp.size == 40 and np.all((kp >= 1.0) & (kp <= 1e4))
    assert 10.0 < float(np.median(kp)) < 1000.0
    assert 1.0 <= res.best["kp"] <= 1e4
    import json

    assert json.loads((tmp_path / "tune.json").read_text())["scales"] == ["log"]


def test_tune_without_params_takes_the_declared_ones(tmp_path: Path):
    from veloce_mj.design.tuning import pso
    from veloce_mj.design.tuning.tune import tune

    res = tune(
        "pd_ff",
        config=pso.PSOConfig(n_particles=2, n_iterations=1),
        seed=0,
        workers=1,
        out=tmp_path,
        duration=0.01,
    )
    declared = ctl.REGISTRY["pd_ff"].TUNABLE
    assert list(res.best) == list(declared)
    for key, value in res.best.items():
        assert declared[key].lo <= value <= declared[key].hi
