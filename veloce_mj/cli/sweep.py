"""``veloce sweep SPEC.toml``: run a campaign of scenario variations, one CSV row per run.

The spec format is documented in :mod:`veloce_mj.design.campaigns.sweep` (example:
``scenarios/sweeps/payload_sweep.toml``). Rows stream to ``OUT/runs.csv`` as runs finish;
running the same command again after an interruption skips the runs already there. The
default backend is a local process pool; ``--backend ray`` runs the same tasks on Ray
(``pip install 'veloce-mj[ray]'``; a local instance, or ``--ray-address`` a cluster).
Exit 0 once the campaign has run, whether or not every run completed (diverged and failed
runs are rows of the table, with their status and message: robustness data, not an error);
2 on a bad spec; 130 on Ctrl-C (what finished is in the table; run again to resume).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import TYPE_CHECKING, Any, TextIO

from veloce_mj.cli import numbers

if TYPE_CHECKING:
    from veloce_mj.cli.progress import Progress


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Add the ``sweep`` sub-command to the ``veloce`` parser."""
    p = sub.add_parser(
        "sweep",
        help="run a campaign (grid / random overrides) to a CSV",
        description="Run a scenario over a grid or random sample of overrides "
        "(payloads, parameter errors, noise, controller variants), "
        "streaming one CSV row of metrics per run.",
    )
    p.add_argument("spec", help="campaign spec TOML file")
    p.add_argument(
        "--backend",
        choices=("process", "ray"),
        default="process",
        help="process pool on this machine, or Ray [%(default)s]",
    )
    numbers.add_workers_option(p, "parallel runs [all cores]")
    p.add_argument("--out", default=None, help="output folder [runs/<campaign name>]")
    p.add_argument(
        "--ray-address",
        default=None,
        help="connect to this Ray cluster instead of starting a local instance",
    )
    p.add_argument(
        "--dry-run",
        action="store_true",
        help="validate the spec and print the number of runs, run nothing",
    )
    p.add_argument("--no-plots", action="store_true", help="skip summary.png")
    p.add_argument("--quiet", action="store_true", help="no progress line")
    p.add_argument(
        "--json", action="store_true", help="print what was run and written as JSON on stdout"
    )
    p.set_defaults(handler=sweep_command)


class RunProgress:
    """Sweep progress on the shared display: runs done/total and runs not completed."""

    def __init__(self, enabled: bool = True, stream: TextIO | None = None):
        self.enabled, self.stream = enabled, stream
        self.failed = 0
        self.progress: Progress | None = None

    def __call__(self, done: int, total: int, row: dict[str, Any]) -> None:
        from veloce_mj.cli.progress import Progress

        if row.get("status") != "completed":
            self.failed += 1
        if self.progress is None:  # the first report tells the total (and a resumed start)
            self.progress = Progress(
                "sweep",
                total,
                " runs",
                self.enabled,
                self.stream,
                every_percent=2.0,
                initial=done - 1,
            )
        self.progress.update(done, f"{self.failed} not completed")


def sweep_command(args: argparse.Namespace) -> int:
    """Run ``veloce sweep``; returns the exit code."""
    from veloce_mj.design.campaigns import sweep
    from veloce_mj.design.campaigns.backends import check_ray_address

    check_ray_address(args.ray_address)
    spec = sweep.load_spec(args.spec)
    if args.dry_run:
        runs = spec.runs()
        if args.json:
            doc = {"campaign": spec.name, "runs": len(runs), "swept": spec.swept_keys()}
            print(json.dumps(doc, indent=2))
            return 0
        print(
            f"{spec.name}: {len(runs)} runs ({len(spec.variants)} variants x "
            f"{max(1, len(runs) // max(1, len(spec.variants) * len(spec.seeds) * spec.samples))}"
            f" points x {spec.samples} samples x {len(spec.seeds)} seeds); swept: "
            f"{', '.join(spec.swept_keys()) or 'nothing'}"
        )
        return 0
    from veloce_mj.files import folder_lock

    out = Path(args.out) if args.out is not None else sweep.default_folder(spec)
    with folder_lock(out):  # one writer per folder: a second campaign into it is refused
        result = sweep.run_campaign(
            spec,
            out,
            backend=args.backend,
            workers=args.workers,
            progress=RunProgress(not args.quiet),
            ray_address=args.ray_address,
            plots=not args.no_plots,
        )
    counts = ", ".join(f"{v} {k}" for k, v in sorted(result.status_counts.items()))
    if args.json:
        doc = {
            "campaign": spec.name,
            "runs": result.n_runs,
            "already_done": result.n_skipped,
            "run_now": result.n_done,
            "wall_time_s": result.wall_time_s,
            "status_counts": dict(result.status_counts),
            "table": str(result.csv_path),
            "summary": str(result.summary_path),
            "plot": None if result.plot_path is None else str(result.plot_path),
        }
        print(json.dumps(doc, indent=2))
        return 0
    print(
        f"{spec.name}: {result.n_runs} runs ({result.n_skipped} already done, "
        f"{result.n_done} run now in {result.wall_time_s:.1f} s); {counts}\n"
        f"table: {result.csv_path}\nsummary: {result.summary_path}"
        + (f"\nplot: {result.plot_path}" if result.plot_path else "")
    )
    return 0
