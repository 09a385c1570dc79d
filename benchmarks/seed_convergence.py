"""A scenario's physics-step convergence judged over seeds (``docs/convergence.md``).

For seeds 0..N-1 on a preset, RMSE_c at the scenario's physics step h and at h/2 (the
control period unchanged): each seed's change, their mean and standard deviation, and the
change of the seed mean. A figure whose single draws scatter (the encoder's rounding
re-draws the sequence at any change) but whose seed mean stays within the criterion has no
systematic step error.

Run: ``python benchmarks/seed_convergence.py mrac_pd_io_payload --seeds 6`` (hardware
preset by default; about ten seconds a run on 2 cores for the 10.5 s scenarios).
"""

from __future__ import annotations

import argparse

import numpy as np

from veloce_mj.engine import scenario as sc
from veloce_mj.engine.simulation import simulate
from veloce_mj.resources import scenario_file

#: The physics step a scenario runs at when it names none, s (the schema's default).
DEFAULT_TIMESTEP = 5e-4


def rmse_mm(scenario: sc.Scenario) -> float:
    """RMSE_c of one run, mm (NaN when it does not complete)."""
    result = simulate(scenario)
    return result.metrics()["rmse_cartesian_mm"] if result.status == "completed" else np.nan


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("scenario", help="a shipped scenario's name")
    p.add_argument("--seeds", type=int, default=6, help="seeds 0..N-1 (at least 2)")
    p.add_argument("--preset", default="hardware", choices=("ideal", "hardware"))
    args = p.parse_args()
    if args.seeds < 2:
        p.error("--seeds: at least 2 (a spread needs two draws)")
    base = sc.load(scenario_file(args.scenario))
    h = base["simulation"]["timestep"] or DEFAULT_TIMESTEP
    at_h, at_half = [], []
    for seed in range(args.seeds):
        runs = [
            rmse_mm(
                base.with_overrides(
                    {"seed": seed, "simulation.timestep": step, "plant.preset": args.preset}
                )
            )
            for step in (h, h / 2)
        ]
        at_h.append(runs[0])
        at_half.append(runs[1])
        moved = 100 * (runs[1] / runs[0] - 1)
        print(f"seed {seed}: {runs[0]:.4f} -> {runs[1]:.4f} mm ({moved:+.2f} %)")
    a, b = np.array(at_h), np.array(at_half)
    change = 100 * (b / a - 1)
    print(
        f"{args.scenario} ({args.preset}, h = {1e3 * h:g} ms): change at h/2 mean "
        f"{change.mean():+.2f} %, standard deviation {change.std(ddof=1):.2f} %; seed mean "
        f"{a.mean():.4f} -> {b.mean():.4f} mm ({100 * (b.mean() / a.mean() - 1):+.2f} %); "
        f"seed-to-seed spread {100 * a.std(ddof=1) / a.mean():.1f} %"
    )


if __name__ == "__main__":
    main()
