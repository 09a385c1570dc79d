"""The shipped scenarios give the numbers the landed code gave (before the one-source rewrite).

``tests/data/landed_results_t0.3.json`` holds, for every shipped scenario of that time, the
true joint angles (rad) and applied torques (N m) at t = 0.3 s of the full-length run of the
code as landed on 2026-12-13 (the numpy reference and its hand-written numba twins, equal
bit for bit). A run today must give them to 1e-12 relative (in fact bit for bit on this
machine: where the landed law called BLAS, the law still does, through
``veloce_mj.kernel.blas_dot``); the tolerance leaves room for another BLAS build only.
The runs last 0.6 s: the feed-forward is interpolated by a cubic spline whose end condition
reaches a few samples into the run's end, so the compared sample must lie well inside it.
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
    np.testing.assert_allclose(r.torque[i], ref["torque"], rtol=1e-12, atol=1e-15)
