"""The robust and fractional baselines (sliding mode with a boundary layer, super-twisting,
the fractional-order PID) in the loop: their shipped scenarios compiled equal interpreted,
and they reject the payload the feed-forward does not know better than PD-FF (their laws
against closed forms and limiting cases: tests/test_laws.py)."""

from __future__ import annotations

import pytest
from helpers import assert_same_results

import veloce_mj_controllers  # noqa: F401
from veloce_mj.engine import scenario as sc
from veloce_mj.engine.simulation import simulate

BASELINES = ("sliding_mode", "super_twisting", "fopid")


@pytest.mark.parametrize("name", BASELINES)
def test_shipped_scenario_compiled_equals_interpreted(name):
    s = sc.load(name).with_overrides({"duration": 0.2})
    assert_same_results(simulate(s.with_overrides({"simulation.fast_path": False})), simulate(s))


def test_each_rejects_the_payload_better_than_pd_ff():
    """The 2 kg payload on from t = 2 s (ideal plant, metrics over [2, 4] s): RMSE_c of
    PD-FF 1.90 mm, sliding mode 1.32 mm (0.69 of it), super-twisting 0.94 mm (0.50), FO-PID
    1.09 mm (0.57) (measured); bound: at most 0.8 of PD-FF's. Without their switching or
    integral terms each is PD-FF (tests/test_laws.py), with them of the wrong sign worse."""
    rmse = {
        name: simulate(sc.load(name).with_overrides({"duration": 4.0})).metrics([2.0, 4.0])[
            "rmse_cartesian_mm"
        ]
        for name in ("pd_ff_payload", *BASELINES)
    }
    for name in BASELINES:
        assert rmse[name] < 0.8 * rmse["pd_ff_payload"], rmse
