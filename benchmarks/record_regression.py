"""Record the regression references of ``tests/test_regression.py``.

For every shipped scenario named in ``tests/data/landed_results_t0.3.json``, the true joint
angles q (rad) and applied torques (N m) at t = 0.3 s of a 0.6 s run (compiled path, the
shipped physics), written back to that file. Run it only when the physics changes on
purpose (a new integrator, a new drive model), and say so in the test's docstring and the
changelog: the test exists to catch every change that is not on purpose.

Usage: ``python benchmarks/record_regression.py [--check]`` (``--check``: print each
scenario's deviation from the stored references, write nothing).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

import veloce_mj_controllers  # noqa: F401  (registers the shipped controllers)
from veloce_mj.engine import scenario as sc
from veloce_mj.engine.simulation import simulate

ROOT = Path(__file__).resolve().parent.parent
REFERENCES = ROOT / "tests/data/landed_results_t0.3.json"
T_REF = 0.3  # s, well inside the run (the feed-forward spline's end condition)


def record(name: str) -> dict[str, object]:
    """q (4,) rad and torque (4,) N m at :data:`T_REF` of scenario ``name``."""
    s = sc.load(ROOT / "scenarios" / f"{name}.toml").with_overrides({"duration": 2 * T_REF})
    r = simulate(s)
    if r.status != "completed":
        raise SystemExit(f"{name}: {r.status}: {r.message}")
    i = int(np.searchsorted(r.t, T_REF - 1e-9))
    return {"t": T_REF, "q": r.q[i].tolist(), "torque": r.torque[i].tolist()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="compare, write nothing")
    args = parser.parse_args()
    stored = json.loads(REFERENCES.read_text())
    fresh = {name: record(name) for name in sorted(stored)}
    for name, ref in fresh.items():
        dq = np.max(np.abs(np.subtract(ref["q"], stored[name]["q"])))
        dt = np.max(np.abs(np.subtract(ref["torque"], stored[name]["torque"])))
        print(f"{name:32s} |dq| {dq:.3e} rad  |dtau| {dt:.3e} N m")
    if not args.check:
        REFERENCES.write_text(json.dumps(fresh, indent=1) + "\n")
        print(f"wrote {REFERENCES}")


if __name__ == "__main__":
    main()
