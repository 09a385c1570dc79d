"""Physics-step convergence study behind ``models/veloce.xml``'s integrator (issue 26 item 1).

For each option (MJCF integrator, constraint settings, how the loop steps MuJoCo) and each
scenario x preset, the scenario is run at its physics step h and at h / 2 (and h / 4 with
``--levels 3``), the control period unchanged, and the study records RMSE_c, the worst loop
gap, the loop's wall time per physics step and the whole run's wall time. The criterion
(issue 26): halving the physics step moves RMSE_c by less than 2 %. Results and the choice:
``docs/convergence.md``.

Options (``--variants``):

- ``implicitfast``, ``Euler``, ``implicit``: MuJoCo's integrators under the loop's
  ``mj_step1``/``mj_step2`` split (the loop before this study);
- ``RK4-split``: ``integrator="RK4"`` in the MJCF under the same split (``mj_step2`` has no
  RK4 and integrates with Euler: the same numbers as ``Euler``);
- ``RK4``, ``implicitfast-mj_step``: the loop's second half is a whole ``mj_step`` (the
  torque set at the control tick held over the step, RK4's four stages included): the
  study swaps the compiled loop's step functions for ``mj_step1`` (kinematics and the
  measured q, q_dot at the tick; it integrates nothing) and ``mj_step``;
- ``solref-negative``: the equality constraints' solref in MuJoCo's (-stiffness, -damping)
  form (step-independent: no 2 h clamp), the same time constant as the shipped one;
- ``timeconst-2h``: timeconst = 2 h (the smallest MuJoCo accepts: the loop closure's spring
  follows the step);
- ``solimp-0.99999``: impedance 0.99999 instead of 0.9999;
- ``jacobian-dense``, ``jacobian-sparse``: the constraint Jacobian's storage;
- ``noslip-10``: 10 noslip iterations;
- ``o_solref``: ``<flag override="enable"/>`` with o_solref = the equality's solref.

Run: ``python benchmarks/convergence_study.py`` (the full grid: an hour on 2 busy cores);
``--scenarios``, ``--presets``, ``--variants``, ``--levels`` select; ``--bare`` times bare
``mj_step`` per integrator. Results are merged into ``--out`` (default
``benchmarks/results/convergence_2026-12-23.json``), keyed by variant, scenario and preset.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import re
import tempfile
import time
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from veloce_mj.control.controller import load_plugins
from veloce_mj.engine import scenario as sc
from veloce_mj.engine.convergence import metric_changes, model_timestep, richardson
from veloce_mj.engine.simulation import simulate
from veloce_mj.plant import mujoco_steps
from veloce_mj.resources import scenario_file
from veloce_mj.robot import builder

RESULTS = Path(__file__).parent / "results" / "convergence_2026-12-23.json"

SCENARIOS = (
    "pd_ff",
    "pd_ff_payload",
    "mrac_pd_io",
    "mrac_pd_io_payload",
    "mrac_pd_fo",
    "mrac_pd_fo_payload",
    "l1_ff_io",
    "l1_ff_io_payload",
    "l1_ff_fo_filter",
    "l1_ff_fo_filter_payload",
    "l1_ff_fo_adaptation",
    "l1_ff_fo_adaptation_payload",
    "slotine_li",
    "single_move_mrac",
)

#: option name -> (ModelSettings fields, MJCF text edits, stepper)
VARIANTS: dict[str, tuple[dict[str, Any], dict[str, str], str]] = {
    "implicitfast": ({"integrator": "implicitfast"}, {}, "split"),
    "Euler": ({"integrator": "Euler"}, {}, "split"),
    "implicit": ({"integrator": "implicit"}, {}, "split"),
    "RK4-split": ({"integrator": "RK4"}, {}, "split"),
    "RK4": ({"integrator": "RK4"}, {}, "mj_step"),
    "implicitfast-mj_step": ({"integrator": "implicitfast"}, {}, "mj_step"),
    "solref-negative": ({}, {"solref": "-1000000 -2000"}, "split"),
    "RK4-solref-negative": ({"integrator": "RK4"}, {"solref": "-1000000 -2000"}, "mj_step"),
    "timeconst-2h": ({}, {"timeconst-2h": ""}, "split"),
    "solimp-0.99999": ({"impedance": 0.99999}, {}, "split"),
    "jacobian-dense": ({}, {"option": 'jacobian="dense"'}, "split"),
    "jacobian-sparse": ({}, {"option": 'jacobian="sparse"'}, "split"),
    "noslip-10": ({}, {"option": 'noslip_iterations="10"'}, "split"),
    "o_solref": ({}, {"override": ""}, "split"),
}


def model_text(variant: str, h: float) -> str:
    """MJCF text of an option (``timeconst-2h`` depends on the step ``h``, s)."""
    fields, edits, _ = VARIANTS[variant]
    xml = builder.generate(settings=builder.ModelSettings(**fields))
    solref_now = re.search(r'<equality solref="([^"]+)"', xml)
    assert solref_now is not None
    solref = edits.get("solref", solref_now.group(1))
    if "timeconst-2h" in edits:
        solref = f"{2 * h:.12g} 1"
    xml = xml.replace(f'<equality solref="{solref_now.group(1)}"', f'<equality solref="{solref}"')
    if "option" in edits:
        xml = xml.replace("<option ", f"<option {edits['option']} ", 1)
    if "override" in edits:
        xml = xml.replace("<option ", f'<option o_solref="{solref}" ', 1)
        xml = xml.replace(
            '<flag contact="disable"/>', '<flag contact="disable" override="enable"/>'
        )
    return xml


def steppers() -> dict[str, tuple[object, object]]:
    """The compiled loop's (step1, step2) pairs: MuJoCo's split, and mj_step1 + mj_step."""
    split = mujoco_steps.compiled_steps()
    return {"split": split, "mj_step": mujoco_steps.compiled_steps(("mj_step1", "mj_step"))}


def run_one(
    name: str, preset: str, variant: str, h: float, pairs: dict, control: float | None = None
) -> dict[str, Any]:
    """One run: RMSE_c, loop gap and costs (``control``: the control period, s, if not the
    scenario's)."""
    overrides: dict[str, Any] = {"simulation.timestep": h, "plant.preset": preset}
    if control is not None:
        overrides["simulation.control_period"] = control
    s = sc.load(scenario_file(name)).with_overrides(overrides)
    with tempfile.NamedTemporaryFile("w", suffix=".xml", delete=False) as f:
        f.write(model_text(variant, h))
    try:
        mujoco_steps.STEP_FUNCTIONS_ = pairs[VARIANTS[variant][2]]
        r = simulate(s, model_path=f.name)
    finally:
        mujoco_steps.STEP_FUNCTIONS_ = pairs["split"]
        os.unlink(f.name)
    m = r.metrics()
    return {
        "timestep_s": h,
        "status": r.status,
        "rmse_cartesian_mm": m["rmse_cartesian_mm"],
        "max_torque_nm": m["max_torque_nm"],
        "max_loop_gap_m": float(np.max(np.abs(r.loop_gap))) if len(r.loop_gap) else None,
        "physics_steps": r.physics_steps,
        "loop_time_s": r.loop_time_s,
        "run_time_s": r.wall_time_s,
        "loop_us_per_step": 1e6 * r.loop_time_s / max(r.physics_steps, 1),
        "metrics": {k: v for k, v in m.items() if isinstance(v, float)},
    }


def study(
    name: str,
    preset: str,
    variant: str,
    levels: int,
    pairs: dict,
    base: str | None = None,
    control: float | None = None,
) -> dict[str, Any]:
    """A scenario x preset x option at h, h / 2 (, h / 4 ...); ``base``: h itself (a number,
    s, or ``"control"``: the control period; default the scenario's, else the model's)."""
    s = sc.load(scenario_file(name))
    h = s["simulation"]["timestep"] or model_timestep()
    if base == "control":
        h = control or s["simulation"]["control_period"]
    elif base is not None:
        h = float(base)
    runs = [run_one(name, preset, variant, h / 2**i, pairs, control) for i in range(levels)]
    rm = [r["rmse_cartesian_mm"] for r in runs]
    changes = [
        metric_changes({"rmse_cartesian_mm": a}, {"rmse_cartesian_mm": b})["rmse_cartesian_mm"]
        for a, b in zip(rm, rm[1:], strict=False)
    ]
    return {
        "scenario": name,
        "preset": preset,
        "variant": variant,
        "control_period_s": control or s["simulation"]["control_period"],
        "runs": runs,
        "rmse_c_relative_change_at_half_step": changes,
        "rmse_c_richardson_mm": [richardson(a, b) for a, b in zip(rm, rm[1:], strict=False)],
    }


def bare_steps(n: int = 4000) -> dict[str, Any]:
    """Bare mj_step wall time per step (us) per integrator at the shipped 0.5 ms."""
    out: dict[str, Any] = {}
    for integ in ("implicitfast", "Euler", "implicit", "RK4"):
        m = mujoco.MjModel.from_xml_string(model_text(integ if integ != "RK4" else "RK4", 5e-4))
        d = mujoco.MjData(m)
        mujoco.mj_resetDataKeyframe(m, d, 0)
        best = []
        for _ in range(5):
            t0 = time.perf_counter()
            for _ in range(n):
                mujoco.mj_step(m, d)
            best.append((time.perf_counter() - t0) / n * 1e6)
        step1_2 = []
        for _ in range(5):
            t0 = time.perf_counter()
            for _ in range(n):
                mujoco.mj_step1(m, d)
                mujoco.mj_step2(m, d)
            step1_2.append((time.perf_counter() - t0) / n * 1e6)
        out[integ] = {"mj_step_us": min(best), "mj_step1_plus_step2_us": min(step1_2)}
    return out


def markdown(data: dict[str, Any], variants: list[str]) -> str:
    """Per scenario x preset: RMSE_c at h and h / 2 and its change, one column pair per
    option (the tables of ``docs/convergence.md``; the main grid only, keys
    ``variant/scenario/preset``)."""
    rows: dict[tuple[str, str], dict[str, Any]] = {}
    for key, rec in data["studies"].items():
        if key.count("/") != 2:  # a side study (options/, h_control/, extra/, h=, control=)
            continue
        if rec["variant"] in variants and len(rec["runs"]) >= 2:
            rows.setdefault((rec["scenario"], rec["preset"]), {})[rec["variant"]] = rec
    head = "| scenario | preset | h (ms) |"
    rule = "|---|---|---|"
    for v in variants:
        head += f" {v}: RMSE_c at h (mm) | change at h/2 | us/step |"
        rule += "---|---|---|"
    lines = [head, rule]
    for (name, preset), by in rows.items():
        first = next(iter(by.values()))
        line = f"| {name} | {preset} | {1e3 * first['runs'][0]['timestep_s']:g} |"
        for v in variants:
            rec = by.get(v)
            if rec is None:
                line += " | | |"
                continue
            r0, r1 = rec["runs"][0], rec["runs"][1]
            bad = {r["status"] for r in (r0, r1)} - {"completed"}
            change = rec["rmse_c_relative_change_at_half_step"][0]
            note = f" ({', '.join(sorted(bad))})" if bad else ""
            line += (
                f" {r0['rmse_cartesian_mm']:.4g} | {100 * change:+.2f} %{note} |"
                f" {r0['loop_us_per_step']:.0f} |"
            )
        lines.append(line)
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenarios", default=",".join(SCENARIOS))
    ap.add_argument("--presets", default="ideal,hardware")
    ap.add_argument("--variants", default="implicitfast,RK4")
    ap.add_argument("--levels", type=int, default=2, help="h, h/2, ... (number of steps)")
    ap.add_argument("--timestep", default=None, help="h (s), or 'control' (the control period)")
    ap.add_argument("--control-period", type=float, default=None, help="override (s)")
    ap.add_argument("--bare", action="store_true", help="also time bare mj_step")
    ap.add_argument("--out", type=Path, default=RESULTS)
    ap.add_argument(
        "--markdown", action="store_true", help="print the tables of --out (runs nothing)"
    )
    args = ap.parse_args()
    if args.markdown:
        print(markdown(json.loads(args.out.read_text()), args.variants.split(",")))
        return
    load_plugins()
    pairs = steppers()
    data: dict[str, Any] = json.loads(args.out.read_text()) if args.out.exists() else {}
    data.setdefault("machine", {})
    data["machine"] = {
        "cpu": platform.processor() or platform.machine(),
        "cores": os.cpu_count(),
        "load_average_at_write": os.getloadavg(),
        "mujoco": mujoco.__version__,
    }
    data.setdefault("studies", {})
    if args.bare:
        data["bare_mj_step"] = bare_steps()
        print(json.dumps(data["bare_mj_step"], indent=1), flush=True)
    for variant in args.variants.split(","):
        for name in args.scenarios.split(","):
            for preset in args.presets.split(","):
                rec = study(
                    name, preset, variant, args.levels, pairs, args.timestep, args.control_period
                )
                key = f"{variant}/{name}/{preset}"
                if args.timestep is not None:
                    key += f"/h={args.timestep}"
                if args.control_period is not None:
                    key += f"/control={args.control_period:g}"
                data["studies"][key] = rec
                rm = [f"{r['rmse_cartesian_mm']:.6g}" for r in rec["runs"]]
                us = [f"{r['loop_us_per_step']:.1f}" for r in rec["runs"]]
                ch = [f"{100 * c:+.3f}%" for c in rec["rmse_c_relative_change_at_half_step"]]
                print(
                    f"{variant:22s} {name:28s} {preset:8s} RMSE_c {rm} mm change {ch} "
                    f"us/step {us} gap {rec['runs'][0]['max_loop_gap_m']:.2e} "
                    f"{rec['runs'][0]['status']}",
                    flush=True,
                )
                args.out.write_text(json.dumps(data, indent=1) + "\n")


if __name__ == "__main__":
    main()
