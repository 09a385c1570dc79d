"""Run a shipped scenario through the Python API: simulate, print its metrics, save plots.

The README's Python API example on any shipped scenario (``veloce scenarios`` lists them),
shortened to a few seconds of simulated time. Writes the run's plots (PNG) and its Cartesian
errors (``errors.csv``: t in s, then X_d - X for x, y, z, s in m) into OUT_DIR.

Run: python examples/run_scenario.py [OUT_DIR] [--scenario NAME] [--duration T]
(defaults: a new temporary folder, pd_ff, 2 s).
"""

import argparse
import tempfile
from pathlib import Path

import numpy as np

from veloce_mj.control.controller import load_plugins
from veloce_mj.engine import scenario
from veloce_mj.engine.simulation import simulate
from veloce_mj.outputs.plots import save_run_plots
from veloce_mj.resources import scenario_file

KEYS = ("rmse_cartesian_mm", "max_error_cartesian_mm", "rmse_joint_deg", "max_torque_nm")


def main() -> None:
    cli = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    cli.add_argument("out_dir", nargs="?", help="output folder (default: a temporary one)")
    cli.add_argument("--scenario", default="pd_ff", help="shipped name or TOML file")
    cli.add_argument("--duration", type=float, default=2.0, help="simulated time, s")
    args = cli.parse_args()
    out = Path(args.out_dir or tempfile.mkdtemp(prefix="veloce_run_"))
    out.mkdir(parents=True, exist_ok=True)

    load_plugins()  # the shipped controllers (and $VELOCE_PLUGINS)
    s = scenario.load(scenario_file(args.scenario)).with_overrides({"duration": args.duration})
    result = simulate(s)  # arrays in SI units: result.t, result.q, result.X, result.torque
    metrics = result.metrics()
    print(f"{s.name}: {result.status}, {len(result.t)} samples over {result.t[-1]:g} s")
    for key in KEYS:
        print(f"{key} = {metrics[key]:.6g}")

    errors = np.column_stack([result.t, result.X_d - result.X])
    np.savetxt(out / "errors.csv", errors, delimiter=",", header="t,ex,ey,ez,es", comments="")
    plots = save_run_plots(result, out, title=s.name)
    print(f"wrote errors.csv and {len(plots)} plots to {out}")


if __name__ == "__main__":
    main()
