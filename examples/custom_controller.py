"""Your own controller, without packaging it: the guide's plain PD on the Appendix 6 path.

Loads ``plain_pd.py`` (next to this file; docs/controllers.md writes it step by step) as a
plugin, as ``VELOCE_PLUGINS=examples/plain_pd.py`` does for the CLI, puts it in place of the
shipped ``pd_ff`` scenario's controller and runs it compiled in the stepping loop. Without a
feed-forward the PD must hold the robot's weight, so it tracks with a sub-millimetre error
that the feed-forward of ``pd_ff`` removes. Writes the run's plots.

Run: python examples/custom_controller.py [OUT_DIR]  (default: a new temporary folder)
"""

import sys
import tempfile
from pathlib import Path

from veloce_mj.control.controller import load_plugin, load_plugins
from veloce_mj.engine import scenario
from veloce_mj.engine.simulation import simulate
from veloce_mj.outputs.plots import save_run_plots
from veloce_mj.resources import scenario_file

PLUGIN = Path(__file__).resolve().parent / "plain_pd.py"


def main() -> None:
    out = Path(sys.argv[1] if len(sys.argv) > 1 else tempfile.mkdtemp(prefix="veloce_pd_"))
    out.mkdir(parents=True, exist_ok=True)
    load_plugins()
    load_plugin(str(PLUGIN))  # registers "plain_pd"
    base = scenario.load(scenario_file("pd_ff")).with_overrides({"duration": 1.5})
    rows = []
    for name in ("plain_pd", "pd_ff"):
        s = base.with_overrides({"controller.name": name, "name": name})
        result = simulate(s)
        m = result.metrics()
        rows.append(f"{name}: rmse_cartesian_mm = {m['rmse_cartesian_mm']:.6g}")
        print(f"{rows[-1]}, max torque {m['max_torque_nm']:.3f} N m, compiled {result.compiled}")
        save_run_plots(result, out / name, title=name)
    (out / "summary.txt").write_text("\n".join(rows) + "\n")
    print(f"wrote plots and summary.txt to {out}")


if __name__ == "__main__":
    main()
