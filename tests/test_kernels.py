"""The compiled law equals the interpreted one (the same source, two executions).

Every shipped MRAC and L1 scenario, shortened to 0.6 s, with plant effects (sensor noise,
encoder rounding, a payload step; as shipped, without them, in tests/test_regression.py), run
interpreted (``fast_path = false``: the law and
the stepping loop as plain Python, the reference) and compiled (numba), must give the same
recorded arrays and signals to rtol 1e-12. Where the law calls ``np.dot`` numba calls BLAS
through scipy and the interpreter through numpy; on this machine the two agree bit for bit,
the tolerance only leaves room for a BLAS that rounds its tiny products differently.
"""

import json
from pathlib import Path

import numpy as np
import pytest
from helpers import assert_same_results

import veloce_mj_controllers  # noqa: F401
from veloce_mj.engine import scenario as sc
from veloce_mj.engine.simulation import simulate
from veloce_mj.jit import HAVE_NUMBA

pytestmark = pytest.mark.skipif(not HAVE_NUMBA, reason="numba disabled (VELOCE_NO_NUMBA)")

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"
#: The scenarios tests/test_regression.py runs compiled and interpreted, as shipped.
LANDED = json.loads((Path(__file__).parent / "data/landed_results_t0.3.json").read_text())
# plant effects; the payload table is replaced whole (the payload scenarios' own mass/toggle
# settings cannot be combined with a schedule), i.e. "plant.payload.schedule" = [[0.4, 2.0]]
PLANT = {
    "plant.position_noise": 2e-5,
    "plant.velocity_noise": 1e-3,
    "plant.encoder_ppr": 5000,
    "plant.payload": {"schedule": [[0.4, 2.0]]},
    "seed": 3,
}


def _adaptive_scenarios():
    out = []
    for path in sorted(SCENARIOS.glob("*.toml")):
        if sc.load(path)["controller"]["name"] in ("mrac_pd", "l1_ff"):
            out.append(path)
    return out


ADAPTIVE = _adaptive_scenarios()
#: The payload scenarios run the laws of their twins, and ``PLANT`` replaces their payload
#: table: their runs here add nothing the twins do not check, so they run in the slow step.
EFFECT_CASES = [
    pytest.param(p, marks=pytest.mark.slow) if p.stem.endswith("_payload") else p for p in ADAPTIVE
]


def assert_same_run(s):
    ref = simulate(s.with_overrides({"simulation.fast_path": False}))
    fast = simulate(s.with_overrides({"simulation.fast_path": True}))
    assert_same_results(ref, fast)
    return ref, fast


def test_every_adaptive_scenario_is_covered():
    names = {p.stem for p in ADAPTIVE}
    assert {
        "mrac_pd_io",
        "mrac_pd_fo",
        "l1_ff_io",
        "l1_ff_fo_adaptation",
        "l1_ff_fo_filter",
    } <= names
    assert len(ADAPTIVE) >= 11
    # as shipped (no plant effects), each is compared compiled against interpreted by
    # tests/test_regression.py (every array, the same 0.6 s): here with the effects on
    assert {p.stem for p in ADAPTIVE} <= set(LANDED)


@pytest.mark.parametrize("path", EFFECT_CASES, ids=lambda p: p.stem)
def test_compiled_equals_interpreted_with_plant_effects(path):
    assert_same_run(
        sc.load(path).with_overrides({"duration": 0.6, **PLANT})
    )  # the payload from 0.4 s


@pytest.mark.parametrize(
    "overrides",
    [
        # MRAC at another control period, with a model-matching reading (k_c, theta_0 != 0)
        {
            "simulation.control_period": 5e-4,
            "controller.params.command_gain": 2.0,
            "controller.params.theta1_0": 0.5,
            "controller.params.theta2_0": 3.0,
        },
        {
            "simulation.control_period": 5e-4,
            "controller.params.order": 0.6,
            "controller.params.epsilon": [2e-4, 5e-5],
        },
    ],
    ids=["io-0.5ms", "fo-0.5ms"],
)
def test_mrac_kernel_other_settings(overrides):
    s = sc.load(SCENARIOS / "mrac_pd_io.toml")
    assert_same_run(s.with_overrides({"duration": 0.6, **PLANT, **overrides}))


@pytest.mark.parametrize(
    "overrides",
    [
        # a general rational C(s) (second order, unit DC gain); a loop of its own (law
        # constants): its cold compilation runs in the slow step
        pytest.param(
            {
                "controller.params.filter_num": [2500.0],
                "controller.params.filter_den": [1.0, 70.0, 2500.0],
            },
            marks=pytest.mark.slow,
            id="rational",
        ),
        pytest.param({"controller.params.norm": "instantaneous"}, id="instantaneous"),
        # FO adaptation and FO filter together, tight projection bounds (projection active):
        # a loop of its own too (each FO element alone is checked, in the default suite, by
        # test_compiled_equals_interpreted_with_plant_effects)
        pytest.param(
            {
                "controller.params.adaptation_order": 0.8,
                "controller.params.filter_order": 0.6,
                "controller.params.theta_max": 0.05,
                "controller.params.sigma_max": 0.5,
            },
            marks=pytest.mark.slow,
            id="fo-both-projected",
        ),
        pytest.param(
            {"controller.params.theta_max": 0.05, "controller.params.sigma_max": 0.5},
            id="io-projected",
        ),
    ],
)
def test_l1_kernel_other_settings(overrides):
    s = sc.load(SCENARIOS / "l1_ff_io.toml")
    ref, _ = assert_same_run(s.with_overrides({"duration": 0.4, **PLANT, **overrides}))
    if "controller.params.theta_max" in overrides:  # the bounds were reached
        radius = 0.05 * np.sqrt(1.1)
        norms = np.linalg.norm(ref.signals["theta_hat"], axis=1)
        assert norms.max() > 0.9 * radius
