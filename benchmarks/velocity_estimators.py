"""The velocity estimators' noise on PD-FF's path, at 1 kHz and 10 kHz control (docs/sensing.md).

Two measurements per estimator and control rate:

* open loop: the desired joint trajectory of ``scenarios/pd_ff.toml`` (Appendix 6 points,
  T = 0.5 s) is the true motion (q_d, q_dot_d at every control tick), read through the drive's
  sensing kernel (:func:`veloce_mj.plant.drive.measure`, compiled) with the robot's encoder
  (5000 ppr, quadrature: 2 pi / 20000 rad), or with a sin/cos encoder of 5000 periods per
  revolution interpolated 1024 times (2 pi / 5.12e6 rad). Reported, in rad/s over every joint
  and tick: ``rms_error`` (estimate - true rate), ``lag_rms`` (the same estimator on the
  unquantized position: its own dynamic error; for ``period``, the 1/T estimator on a
  2 pi / 8.2e7 rad grid with exact edge times, its limit) and ``noise_rms`` (estimate -
  that lag reference: what the quantization adds), and ``max_error``;
* closed loop: ``pd_ff`` and ``mrac_pd_io`` at both rates and ``l1_ff_io`` at 10 kHz (its
  only stable rate on the hardware plant) on the hardware preset (seed 0), physics step
  0.1 ms, with the preset's estimator replaced: Cartesian RMSE (mm) against the desired
  trajectory, the status (a diverged run's RMSE is up to its end).

Run: ``.venv/bin/python benchmarks/velocity_estimators.py`` (writes
``benchmarks/results/velocity_estimators_2026-12-23.json``; ``--no-closed-loop`` skips the 30
closed-loop runs, ``--out PATH`` writes elsewhere; ``--tables`` prints the stored results'
tables, as ``docs/sensing.md`` holds them, and runs nothing).
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import time
from pathlib import Path
from typing import Any

import numpy as np

import veloce_mj_controllers  # noqa: F401
from veloce_mj.engine import scenario as sc
from veloce_mj.engine.simulation import build_trajectory, simulate
from veloce_mj.jit import compiled
from veloce_mj.metrics import tracking_metrics
from veloce_mj.plant import drive
from veloce_mj.plant.effects import PlantOptions

ROOT = Path(__file__).resolve().parent.parent
OUT = ROOT / "benchmarks" / "results" / "velocity_estimators_2026-12-23.json"
RATES_HZ = (1000.0, 10000.0)
QUADRATURE = {"encoder_ppr": 5000, "encoder_quadrature": True}
SINCOS = {"encoder_ppr": 5000, "encoder_quadrature": False, "encoder_interpolation": 1024}
#: name -> [plant] settings (the encoder's included).
ESTIMATORS: dict[str, dict[str, Any]] = {
    "difference": {"velocity_estimator": "difference", **QUADRATURE},
    "filtered 200 Hz (preset)": {
        "velocity_estimator": "filtered",
        "velocity_filter_hz": 200.0,
        **QUADRATURE,
    },
    "tracking 100 Hz": {"velocity_estimator": "tracking", "velocity_observer_hz": 100.0},
    "tracking 200 Hz": {"velocity_estimator": "tracking", "velocity_observer_hz": 200.0},
    "tracking 400 Hz": {"velocity_estimator": "tracking", "velocity_observer_hz": 400.0},
    "period, 10 MHz clock": {"velocity_estimator": "period", "encoder_clock_hz": 1e7},
    "sin/cos x1024, difference": {"velocity_estimator": "difference", **SINCOS},
    "sin/cos x1024, tracking 200 Hz": {
        "velocity_estimator": "tracking",
        "velocity_observer_hz": 200.0,
        **SINCOS,
    },
}
for _settings in ESTIMATORS.values():
    for _k, _v in QUADRATURE.items():
        _settings.setdefault(_k, _v)
#: Estimators run in the closed loop (the open-loop table's first six).
CLOSED_LOOP = tuple(list(ESTIMATORS)[:6])
#: Closed-loop scenarios and their control rates, Hz.
CLOSED_LOOP_SCENARIOS = (("pd_ff", RATES_HZ), ("mrac_pd_io", RATES_HZ), ("l1_ff_io", (1e4,)))


def read_through(settings: dict[str, Any], q: np.ndarray, q_dot: np.ndarray, dt: float):
    """The measured rates (n, 4) rad/s of the true motion (q, q_dot) (n, 4)."""
    options = PlantOptions(**settings)
    cfg = drive.drive_settings(options, dt=dt, h=dt)
    measure = compiled(drive.measure)
    st = drive.drive_state(0)
    n = len(q)
    noise = np.zeros((n, 8))
    q_meas, q_dot_meas, out = np.zeros(4), np.zeros(4), np.zeros((n, 4))
    for k in range(n):
        measure(k, dt, noise, q[k], q_dot[k], q_meas, q_dot_meas, cfg, st)
        out[k] = q_dot_meas
    return out


def lag_reference(settings: dict[str, Any]) -> dict[str, Any]:
    """The estimator on the unquantized position (``period``: on a far finer grid)."""
    if settings["velocity_estimator"] == "period":
        return {**settings, "encoder_quadrature": True, "encoder_interpolation": 4096,
                "encoder_clock_hz": 0.0}  # fmt: skip
    return {**settings, "encoder_ppr": 0}


def rms(a: np.ndarray) -> float:
    return float(np.sqrt(np.mean(a**2)))


def open_loop(scenario: sc.Scenario) -> list[dict[str, Any]]:
    rows = []
    for rate in RATES_HZ:
        dt = 1.0 / rate
        traj = build_trajectory(scenario, dt)
        q, q_dot = np.ascontiguousarray(traj.q), np.ascontiguousarray(traj.q_dot)
        for name, settings in ESTIMATORS.items():
            est = read_through(settings, q, q_dot, dt)
            lag = read_through(lag_reference(settings), q, q_dot, dt)
            res = drive.encoder_resolution(PlantOptions(**settings))
            rows.append(
                {
                    "estimator": name,
                    "settings": settings,
                    "control_hz": rate,
                    "resolution_rad": res,
                    "count_over_period_rad_s": res * rate,
                    "rms_error_rad_s": rms(est - q_dot),
                    "lag_rms_rad_s": rms(lag - q_dot),
                    "noise_rms_rad_s": rms(est - lag),
                    "max_error_rad_s": float(np.abs(est - q_dot).max()),
                }
            )
            print(f"{rate:7.0f} Hz  {name:32s} " + " ".join(
                f"{rows[-1][k]:.4g}" for k in ("rms_error_rad_s", "lag_rms_rad_s",
                                               "noise_rms_rad_s")))  # fmt: skip
    return rows


def closed_loop() -> list[dict[str, Any]]:
    rows = []
    for stem, rates in CLOSED_LOOP_SCENARIOS:
        scenario = sc.load(ROOT / "scenarios" / f"{stem}.toml")
        for rate in rates:
            rows += closed_loop_rows(scenario, rate)
    return rows


def closed_loop_rows(scenario: sc.Scenario, rate: float) -> list[dict[str, Any]]:
    rows = []
    for name in CLOSED_LOOP:
        over: dict[str, Any] = {
            "plant.preset": "hardware",
            "simulation.control_period": 1.0 / rate,
            "simulation.timestep": 1e-4,
        }
        over |= {f"plant.{k}": v for k, v in ESTIMATORS[name].items()}
        r = simulate(scenario.with_overrides(over))
        m = tracking_metrics(r.t, r.q, r.q_d, r.X, r.X_d, r.torque)
        rows.append(
            {
                "scenario": scenario["name"],
                "estimator": name,
                "control_hz": rate,
                "status": r.status,
                "rmse_cartesian_mm": m["rmse_cartesian_mm"],
                "max_error_cartesian_mm": m["max_error_cartesian_mm"],
            }
        )
        mm = m["rmse_cartesian_mm"]
        print(f"{scenario['name']:10s} {rate:7.0f} Hz  {name:32s} {r.status} {mm:.5g} mm")
    return rows


def tables(result: dict[str, Any]) -> str:
    """The open-loop and closed-loop tables of ``docs/sensing.md`` (markdown)."""
    rows = result["open_loop"]
    keys = ("rms_error_rad_s", "lag_rms_rad_s", "noise_rms_rad_s", "max_error_rad_s")
    lines = [
        "| estimator | 1 kHz: rms error | lag | noise | max | 10 kHz: rms error | lag | noise "
        "| max |",
        "| --- |" + " ---: |" * 8,
    ]
    for name in dict.fromkeys(r["estimator"] for r in rows):
        cells = []
        for rate in RATES_HZ:
            r = next(r for r in rows if r["estimator"] == name and r["control_hz"] == rate)
            cells += [f"{r[k]:.3g}" for k in keys]
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    loop = result.get("closed_loop_hardware", [])
    if loop:
        cols = list(dict.fromkeys((r["scenario"], r["control_hz"]) for r in loop))
        lines += ["", "| estimator | " + " | ".join(f"{s} {h / 1000:g} kHz" for s, h in cols)]
        lines[-1] += " |"
        lines.append("| --- |" + " ---: |" * len(cols))
        for name in dict.fromkeys(r["estimator"] for r in loop):
            cells = []
            for s, h in cols:
                r = next(
                    r
                    for r in loop
                    if r["estimator"] == name and r["scenario"] == s and r["control_hz"] == h
                )
                status = "" if r["status"] == "completed" else f" ({r['status']})"
                cells.append(f"{r['rmse_cartesian_mm']:.4g}{status}")
            lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=OUT)
    ap.add_argument("--no-closed-loop", action="store_true")
    ap.add_argument("--tables", action="store_true")
    args = ap.parse_args()
    if args.tables:
        print(tables(json.loads(args.out.read_text())), end="")
        return
    scenario = sc.load(ROOT / "scenarios" / "pd_ff.toml")
    start = time.time()
    result: dict[str, Any] = {
        "what": "velocity estimators' error on pd_ff's path (benchmarks/velocity_estimators.py)",
        "command": "python benchmarks/velocity_estimators.py",
        "date": time.strftime("%Y-%m-%d", time.gmtime()),
        "host": platform.machine() + " " + platform.processor(),
        "trajectory": "scenarios/pd_ff.toml (appendix6, period 0.5 s)",
        "units": "rad/s (open loop, over every joint and tick); mm (closed loop)",
        "quadrature_resolution_rad": 2 * math.pi / 20000,
        "open_loop": open_loop(scenario),
    }
    if not args.no_closed_loop:
        result["closed_loop_hardware"] = closed_loop()
    result["wall_s"] = round(time.time() - start, 1)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=1) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
