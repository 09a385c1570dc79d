"""The identification loop on the hardware-like plant (issue 19, item 4): run, identify,
feed forward, compare.

1. The excitation (``scenarios/identification.toml``: 20 s, hardware preset, seed 0: 10 %
   parameter error on every body, viscous 0.1 N m s/rad and Coulomb 0.2 N m friction,
   passive damping 0.002, 5000-ppr encoder x4, filtered velocity, 1-period delay, 500 Hz
   torque loop) is run with PD-FF and logged; a validation run (Appendix 6, T = 0.5 s, same
   plant) too.
2. ``identify_log`` with viscous, Coulomb and passive friction (and, for the record, without
   the passive kind), timed (the 20 s log at 1 kHz, the issue's < 10 s).
3. PD-FF (Table 2.2), MRAC-PD (IO, Table 5.3) and L1-FF (IO, Table 6.2) on the same plant
   with the feed-forward of the nominal model (Pinocchio on the MJCF, no friction), the
   identified model, and the plant's true model (its perturbed parameters and friction,
   written as a parameters file). MRAC-PD uses no feed-forward: one row, the same for all.
   The L1 input-gain bound b of the three models too (a 7 x 7 x 5 x 5 workspace grid).

Run: ``python benchmarks/study_identification.py [--out DIR]`` (about 2 minutes on the
2-core machine). Prints the Markdown tables and writes ``study.json``, the logs and the
parameters files to DIR (default ``out/study-identification``).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

#: Controllers of the comparison: shipped scenario -> label.
CASES = {"pd_ff": "PD-FF", "mrac_pd_io": "MRAC-PD", "l1_ff_io": "L1-FF"}
#: Feed-forward variants: label -> scenario overrides (paths filled in at run time).
FEEDFORWARDS = ("nominal", "identified", "true")
KINDS = ("viscous", "coulomb", "passive")


def _log(scenario: Any, path: Path) -> Path:
    from veloce_mj.engine.simulation import simulate
    from veloce_mj.outputs.mcap import write_mcap

    result = simulate(scenario, cache=False)
    if result.status != "completed":
        raise RuntimeError(f"{scenario.name}: {result.status} ({result.message})")
    return write_mcap(result, path)


def _metrics(result: Any) -> dict[str, float]:
    m = result.metrics()
    keys = ("rmse_cartesian_mm", "rmse_joint_deg", "max_abs_torque_nm", "rmse_cartesian_vs_qm_mm")
    return {k: float(m[k]) for k in keys if k in m} | {"status": result.status}


def identification_step(out: Path) -> dict[str, Any]:
    """Steps 1 and 2: logs, identification, the parameters files of the identified and the
    true model."""
    from veloce_mj.dynamics import identified_parameters as parameters_file
    from veloce_mj.engine import scenario as sc
    from veloce_mj.identification import IdentificationOptions, Identifier, identify_log
    from veloce_mj.identification.truth import plant_truth, truth_parameters
    from veloce_mj.resources import shipped_scenarios

    shipped = shipped_scenarios()
    t = time.perf_counter()
    run = _log(sc.load(shipped["identification"]), out / "identification.mcap")
    val_s = sc.load(shipped["pd_ff"]).with_overrides({"plant.preset": "hardware"})
    val = _log(val_s, out / "validation.mcap")
    sims = time.perf_counter() - t
    t = time.perf_counter()
    fresh = identify_log(run, IdentificationOptions(friction=KINDS))  # the CLI's cost
    cold = time.perf_counter() - t
    ident = Identifier()
    full = identify_log(
        run, IdentificationOptions(friction=KINDS), validation=val, identifier=ident
    )
    without = identify_log(
        run,
        IdentificationOptions(friction=("viscous", "coulomb")),
        validation=val,
        identifier=ident,
    )
    parameters_file.write(out / "identified.json", full.parameters)
    truth = plant_truth(ident.regressor, sc.load(shipped["identification"]).data)
    assert truth is not None
    parameters_file.write(
        out / "true.json", truth_parameters(ident.regressor, ident.base, truth, KINDS)
    )
    (out / "identification.md").write_text(full.report.markdown())
    return {
        "simulations_s": sims,
        "identify_20s_log_s": cold,
        "identify_timing_s": fresh.report.timing_s,
        "report": full.report.to_json(),
        "without_passive": without.report.summary()
        | {
            "validation_ratio": without.report.validation.ratio
            if without.report.validation
            else None,
            "friction": {
                p.name: p.relative_error
                for p in without.report.parameters
                if p.group in ("viscous", "coulomb")
            },
        },
    }


def comparison_step(out: Path) -> dict[str, dict[str, dict[str, float]]]:
    """Step 3: each controller with each feed-forward on the hardware-like plant."""
    from veloce_mj.engine import scenario as sc
    from veloce_mj.engine.simulation import simulate
    from veloce_mj.resources import shipped_scenarios

    shipped = shipped_scenarios()
    files = {"identified": out / "identified.json", "true": out / "true.json"}
    table: dict[str, dict[str, dict[str, float]]] = {}
    for case, label in CASES.items():
        base = sc.load(shipped[case]).with_overrides({"plant.preset": "hardware"})
        table[label] = {}
        for ff in FEEDFORWARDS:
            if case.startswith("mrac") and ff != "nominal":
                table[label][ff] = table[label]["nominal"]  # no feed-forward in MRAC-PD
                continue
            overrides: dict[str, Any] = {}
            if ff != "nominal":
                overrides = {
                    "controller.feedforward_model": "identified",
                    "controller.feedforward_params": str(files[ff]),
                }
            t = time.perf_counter()
            result = simulate(base.with_overrides(overrides), cache=False)
            table[label][ff] = _metrics(result) | {"wall_s": time.perf_counter() - t}
    return table


def bound_step(out: Path, n_xy: int = 7) -> dict[str, float]:
    """The L1 input-gain bound b = max ||M(q)^-1||_inf over the workspace grid
    (:mod:`veloce_mj.dynamics.bound`) of the nominal, identified and true models."""
    from veloce_mj.dynamics import PinocchioDynamics
    from veloce_mj.dynamics.bound import bound
    from veloce_mj.identification import IdentifiedDynamics

    models = {
        "nominal": PinocchioDynamics(),
        "identified": IdentifiedDynamics.from_file(out / "identified.json"),
        "true": IdentifiedDynamics.from_file(out / "true.json"),
    }
    result = bound(models, n_xy=n_xy)
    return {name: float(v["b"]) for name, v in result.summary["models"].items()}


def _row(label: str, run: dict[str, Any]) -> str:
    return f"| {label} | {run['rmse_nm']:.4g} ({run['noise_floor_nm']:.4g}) |"


def markdown(study: dict[str, Any]) -> str:
    rep = study["identification"]["report"]
    s = rep["summary"]
    fric = [p for p in rep["parameters"] if p["group"] in KINDS]
    lines = [
        "Identification of the hardware-like plant (20 s excitation, hardware preset, seed 0):",
        "",
        "| quantity | value |",
        "| --- | --- |",
        f"| base parameters (well excited) | {rep['base_parameters']} ({s['well_excited']}) |",
        f"| largest relative error, well-excited base parameters | "
        f"{s['max_relative_error_well_excited']:.3g} |",
        f"| largest relative error, friction ({len(fric)} parameters) | "
        f"{s['max_relative_error_friction']:.3g} |",
        _row("torque RMSE identification run (noise floor), N m", rep["identification_run"]),
        _row("torque RMSE validation run (noise floor), N m", rep["validation_run"]),
        f"| identify a 20 s log at 1 kHz, s | {study['identification']['identify_20s_log_s']:.2f} "
        "|",
        "| L1 input-gain bound b (max inf-norm of M^-1), nominal / identified / true | "
        + " / ".join(f"{study['bound'][k]:.4g}" for k in FEEDFORWARDS)
        + " |",
        "",
        "Tracking on the hardware-like plant, RMSE Cartesian mm (joint deg):",
        "",
        "| controller | nominal FF | identified FF | true FF |",
        "| --- | --- | --- | --- |",
    ]
    for label, row in study["comparison"].items():
        cells = []
        for ff in FEEDFORWARDS:
            m = row[ff]
            cells.append(f"{m['rmse_cartesian_mm']:.4f} ({m['rmse_joint_deg']:.4f})")
        note = " (no feed-forward)" if label == "MRAC-PD" else ""
        lines.append(f"| {label}{note} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="out/study-identification")
    args = parser.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    study = {"identification": identification_step(out)}
    study["bound"] = bound_step(out)
    study["comparison"] = comparison_step(out)
    (out / "study.json").write_text(json.dumps(study, indent=1, default=str) + "\n")
    print(markdown(study), end="")
    print(f"\nwrote {out / 'study.json'}")


if __name__ == "__main__":
    main()
