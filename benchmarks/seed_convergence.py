"""A scenario's physics-step convergence judged over seeds (``docs/convergence.md``).

For seeds 0..N-1 on a preset, RMSE_c at the scenario's physics step h and at h/2 (the
control period unchanged): each seed's change, their mean and standard deviation, and the
change of the seed mean. A figure whose single draws scatter (the encoder's rounding
re-draws the sequence at any change) but whose seed mean stays within the criterion has no
systematic step error. The statistics are ``veloce_mj.engine.convergence.seed_judgement``'s,
as ``veloce run --convergence --convergence-seeds N`` gives them; here every seed runs,
whatever the run-by-run verdict.

Run: ``python benchmarks/seed_convergence.py mrac_pd_io_payload --seeds 6`` (hardware
preset by default; about ten seconds a run on 2 cores for the 10.5 s scenarios).
"""

from __future__ import annotations

import argparse

from veloce_mj.engine import convergence as cv
from veloce_mj.engine import scenario as sc
from veloce_mj.engine.simulation import simulate
from veloce_mj.resources import scenario_file


def rmse_mm(scenario: sc.Scenario) -> tuple[float, bool]:
    """RMSE_c of one run, mm, and whether it completed."""
    result = simulate(scenario)
    return result.metrics()[cv.PRIMARY_METRIC], result.status == "completed"


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("scenario", help="a shipped scenario's name")
    p.add_argument("--seeds", type=int, default=6, help="seeds 0..N-1 (at least 2)")
    p.add_argument("--preset", default="hardware", choices=("ideal", "hardware"))
    args = p.parse_args()
    if args.seeds < 2:
        p.error("--seeds: at least 2 (a spread needs two draws)")
    base = sc.load(scenario_file(args.scenario))
    h = cv.physics_step(base, cv.model_timestep())
    at_h, at_half, completed = [], [], True
    for seed in range(args.seeds):
        (a, done_a), (b, done_b) = (
            rmse_mm(
                base.with_overrides(
                    {"seed": seed, "simulation.timestep": step, "plant.preset": args.preset}
                )
            )
            for step in (h, h / 2)
        )
        at_h.append(a)
        at_half.append(b)
        completed = completed and done_a and done_b
        print(f"seed {seed}: {a:.4f} -> {b:.4f} mm ({100 * cv.relative_change(a, b):+.2f} %)")
    judged = cv.seed_judgement(range(args.seeds), at_h, at_half, completed)
    print(
        f"{args.scenario} ({args.preset}, h = {1e3 * h:g} ms): change at h/2 mean "
        f"{100 * judged['mean_relative_change_fraction']:+.2f} %, standard deviation "
        f"{100 * judged['sd_relative_change_fraction']:.2f} %; seed mean "
        f"{judged['seed_mean_at_h']:.4f} -> {judged['seed_mean_at_half_h']:.4f} mm "
        f"({100 * judged['seed_mean_relative_change_fraction']:+.2f} %, standard error "
        f"{100 * judged['seed_mean_standard_error_fraction']:.1f} %): "
        + ("converged over seeds" if judged["converged_over_seeds"] else "NOT converged")
    )


if __name__ == "__main__":
    main()
