"""The shipped scenarios give the numbers the landed code gave (before the one-source rewrite).

``tests/data/landed_results_t0.3.json`` holds, for every shipped scenario of that time, the
true joint angles (rad) and applied torques (N m) at t = 0.3 s of the full-length run of the
code as landed on 2026-12-13 (the numpy reference and its hand-written numba twins, equal
bit for bit). A run today must give the angles to 1e-12 relative and the torques to 1e-11 N m
(1e-13 of the actuator range). Every scenario matches bit for bit on this machine except the
two L1-FF cases with fractional adaptation: their law now forms the modal filter's output as
a plain sum, where the landed code called BLAS (``np.dot`` -> zgemv, with its own summation
order and fused multiply-adds); over the whole 10.5 s runs the torques differ by at most
7.5e-12 N m and the angles by 2.2e-15 rad (measured). The plain sum is the same in Python and
compiled code and on every CPU, which a BLAS kernel is not. The runs last 0.6 s: the
feed-forward is interpolated by a cubic spline whose end condition reaches a few samples into
the run's end, so the compared sample must lie well inside it.
"""

import json
from pathlib import Path

import numpy as np
import pytest
import veloce_mj_controllers  # noqa: F401

from veloce_mj import scenario as sc
from veloce_mj.simulation import simulate

ROOT = Path(__file__).resolve().parent.parent
LANDED = json.loads((ROOT / "tests/data/landed_results_t0.3.json").read_text())


@pytest.mark.parametrize("fast", [True, False], ids=["compiled", "interpreted"])
@pytest.mark.parametrize("name", sorted(LANDED))
def test_results_unchanged_since_the_landed_code(name, fast):
    ref = LANDED[name]
    s = sc.load(ROOT / "scenarios" / f"{name}.toml").with_overrides(
        {"duration": 2 * ref["t"], "simulation.fast_path": fast}
    )
    r = simulate(s)
    i = int(np.searchsorted(r.t, ref["t"] - 1e-9))
    assert r.t[i] == pytest.approx(ref["t"], abs=1e-12)
    np.testing.assert_allclose(r.q[i], ref["q"], rtol=1e-12, atol=0)
    np.testing.assert_allclose(r.torque[i], ref["torque"], rtol=0, atol=1e-11)
