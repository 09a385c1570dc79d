"""PD-FF, MRAC-PD and L1-FF on the same trajectory: one table of tracking errors.

Each shipped scenario (``pd_ff``, ``mrac_pd_io``, ``l1_ff_io``) keeps its controller and
gains but runs on one common setting: Appendix 6 at T = 0.5 s per move, 2 s, control every
1 ms on the 0.5 ms physics step. MRAC-PD is also scored against its reference model's output
q_m (the thesis' tables are): against q_d its ~5 ms lag dominates. Writes ``table.md``.

Run: python examples/compare_controllers.py [OUT_DIR]  (default: a new temporary folder)
"""

import sys
import tempfile
from pathlib import Path

from veloce_mj.control.controller import load_plugins
from veloce_mj.engine import scenario
from veloce_mj.engine.simulation import simulate
from veloce_mj.resources import scenario_file

SCENARIOS = ("pd_ff", "mrac_pd_io", "l1_ff_io")
COMMON = {
    "trajectory.name": "appendix6",
    "trajectory.period": 0.5,
    "duration": 2.0,
    "simulation.timestep": 5e-4,
    "simulation.control_period": 1e-3,
    "simulation.record_every": 1,
}


def main() -> None:
    out = Path(sys.argv[1] if len(sys.argv) > 1 else tempfile.mkdtemp(prefix="veloce_cmp_"))
    out.mkdir(parents=True, exist_ok=True)
    load_plugins()
    lines = [
        "| controller | RMSE mm | max error mm | RMSE vs q_m mm | max torque N m |",
        "| --- | --- | --- | --- | --- |",
    ]
    for name in SCENARIOS:
        s = scenario.load(scenario_file(name)).with_overrides(COMMON)
        m = simulate(s).metrics()
        vs_qm = m.get("rmse_cartesian_vs_qm_mm")
        cells = (
            s["controller"]["name"],
            f"{m['rmse_cartesian_mm']:.4f}",
            f"{m['max_error_cartesian_mm']:.4f}",
            "-" if vs_qm is None else f"{vs_qm:.4f}",
            f"{m['max_torque_nm']:.3f}",
        )
        lines.append("| " + " | ".join(cells) + " |")
    table = "\n".join(lines)
    print(table)
    (out / "table.md").write_text(table + "\n")
    print(f"wrote {out / 'table.md'}")


if __name__ == "__main__":
    main()
