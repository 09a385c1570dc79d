"""The table "Every shipped scenario, as shipped" of ``docs/convergence.md``, measured again.

Each shipped scenario (on the presets given) goes through ``veloce run SCENARIO [--preset
P] --convergence --json`` in a fresh process (``--jobs`` at a time): RMSE_c at its physics
step h and at h/2, the change, the verdict (with the 1e-9 sensitivity, the h/4 run's
change where the probe does not explain it, and the change of the mean over
:data:`SEEDS` seeds where the figure is not converged run by run) and the largest loop gap
at h (from the run's ``results.npz``). The rows are printed in the page's format;
``--docs docs/convergence.md`` replaces the rows of the presets measured in the page's
table.

Run: ``python benchmarks/convergence_table.py --presets hardware --docs docs/convergence.md``
(the hardware rows: about five minutes on 2 cores).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

from veloce_mj.resources import shipped_scenarios

HEADER = "| scenario | preset | h (ms) | RMSE_c at h (mm) |"
#: Seeds a figure not converged run by run is judged over (``--convergence-seeds``).
SEEDS = 6


def measure(name: str, preset: str, folder: Path) -> str:
    """One row of the table."""
    out = folder / f"{name}-{preset}"
    cmd = [sys.executable, "-m", "veloce_mj.cli", "run", name, "--convergence", "--json"]
    cmd += ["--no-plots", "--no-mcap", "--quiet", "--out", str(out)]
    cmd += ["--convergence-seeds", str(SEEDS)]  # only a figure not converged run by run
    cmd += [] if preset == "ideal" else ["--preset", preset]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    h_ms = None
    if proc.returncode == 0:
        doc = json.loads(proc.stdout)
        rep = doc["convergence"]
        h_ms = rep["timestep_s"] * 1e3
        a, b = (rep["metrics"]["rmse_cartesian_mm"][k] for k in ("at_h", "at_half_h"))
        change = 100 * rep["primary_relative_change_fraction"]
        verdict = rep["verdict"]
        sens = rep.get("sensitivity_relative_change_fraction")
        quarter = rep.get("quarter_step_relative_change_fraction")
        if verdict == "sensitive" and quarter is not None:
            verdict = f"sensitive (h/4 scatters: {100 * quarter:+.2f} % from h/2)"
        elif verdict == "sensitive" and sens is not None:
            verdict = f"sensitive (a 1e-9 perturbation: {100 * abs(sens):.1f} %)"
        elif verdict == "not converged" and rep.get("converged_at_half_h"):
            verdict = f"not converged at h; h/2 converged ({100 * quarter:+.2f} % at h/4)"
        if rep.get("over_seeds"):
            seeds = rep["over_seeds"]
            said = "converged" if seeds["converged_over_seeds"] else "NOT converged"
            verdict += (
                f"; over {len(seeds['seeds'])} seeds the mean moves "
                f"{100 * seeds['seed_mean_relative_change_fraction']:+.2f} %: {said}"
            )
        gap = float(np.max(np.load(out / "results.npz")["loop_gap"]))
        return (
            f"| {name} | {preset} | {h_ms:g} | {a:.4g} | {b:.4g} | {change:+.2f} % | "
            f"{verdict} | {gap:.1e} |"
        )
    last = (proc.stderr.strip().splitlines() or ["failed"])[-1]
    return f"| {name} | {preset} | | {last.removeprefix('veloce: error: ')} | | | diverged | |"


def rewrite(page: Path, rows: dict[tuple[str, str], str]) -> None:
    """Replace the measured rows of ``page``'s table (the prose around it is the author's)."""
    lines = page.read_text().splitlines()
    start = next(i for i, ln in enumerate(lines) if ln.startswith(HEADER))
    for i in range(start + 2, len(lines)):
        if not lines[i].startswith("|"):
            break
        cells = [c.strip() for c in lines[i].strip("|").split("|")]
        if (cells[0], cells[1]) in rows:
            lines[i] = rows[(cells[0], cells[1])]
    page.write_text("\n".join(lines) + "\n")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--presets", default="ideal,hardware")
    p.add_argument("--jobs", type=int, default=2)
    p.add_argument("--docs", type=Path, default=None)
    args = p.parse_args()
    presets = args.presets.split(",")
    cases = [(n, pr) for n in shipped_scenarios() if n != "identification" for pr in presets]
    with tempfile.TemporaryDirectory() as tmp, ThreadPoolExecutor(args.jobs) as pool:
        found = list(pool.map(lambda c: measure(c[0], c[1], Path(tmp)), cases))
    rows = dict(zip(cases, found, strict=True))
    print("\n".join(found))
    if args.docs is not None:
        rewrite(args.docs, rows)


if __name__ == "__main__":
    main()
