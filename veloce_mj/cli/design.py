"""``veloce design excitation``: design the excitation trajectory for identification.

``veloce design excitation [--out FILE] [--moves N] [--period T] [--iterations K]
[--candidates C] [--seed S] [--preset ideal|hardware] [--json]``: waypoints of quintic
rest-to-rest moves chosen for the condition number of the observation matrix, within the
workspace, a singularity margin and the torque and speed limits
(:mod:`veloce_mj.identification.excitation`); writes the scenario file (default
``runs/design-excitation/identification.toml``; the shipped ``scenarios/identification.toml`` is
``--out scenarios/identification.toml`` with the defaults) and prints the condition number
reached.
"""

from __future__ import annotations

import argparse
import json
import os
import shlex
from pathlib import Path

from veloce_mj.cli import numbers
from veloce_mj.cli.numbers import positive


def register(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Add the ``design`` command group (``excitation``) to ``subparsers``."""
    parser = subparsers.add_parser(
        "design",
        help="design experiments: the excitation trajectory for identification",
        description="Experiment design for VELOCE.",
    )
    sub = parser.add_subparsers(dest="design_command", required=True)
    e = sub.add_parser(
        "excitation",
        help="write an excitation scenario optimized for identification",
        description="Point-to-point excitation for veloce identify: waypoints optimized for "
        "the condition number of the observation matrix within the workspace and the torque "
        "and speed limits; writes the scenario and prints the condition number.",
    )
    e.add_argument(
        "--out",
        default="runs/design-excitation/identification.toml",
        metavar="FILE",
        help="scenario file to write [default %(default)s]",
    )
    e.add_argument(
        "--moves", type=numbers.count(2, 10_000), default=40, metavar="N", help="moves [default 40]"
    )
    e.add_argument(
        "--period", type=positive, default=0.5, metavar="T", help="s per move [default 0.5]"
    )
    e.add_argument(
        "--iterations",
        type=numbers.count(0, 1_000_000),
        default=300,
        metavar="K",
        help="local-search steps [300]",
    )
    e.add_argument(
        "--candidates",
        type=numbers.count(1, 10_000),
        default=8,
        metavar="C",
        help="random starts [default 8]",
    )
    e.add_argument("--seed", type=int, default=0, metavar="S", help="random seed [default 0]")
    e.add_argument(
        "--preset",
        choices=("ideal", "hardware"),
        default="hardware",
        help="[plant] preset of the scenario [default %(default)s]",
    )
    e.add_argument("--json", action="store_true", help="print the design as JSON")
    e.add_argument(
        "--jobs",
        type=numbers.workers,
        default=None,
        metavar="N",
        help="worker processes for the random starts [all cores, at most 8]; the design is "
        "the same",
    )
    e.add_argument("--quiet", action="store_true", help="no progress line")
    e.set_defaults(handler=_excitation)


def _excitation(args: argparse.Namespace) -> int:
    from veloce_mj.errors import ParameterError
    from veloce_mj.identification.excitation import (
        ExcitationOptions,
        design_excitation,
        scenario_toml,
    )

    if not 0 <= args.seed < 2**63:
        raise ParameterError(f"--seed must be in [0, 2^63), got {args.seed}")
    options = ExcitationOptions(
        moves=args.moves,
        period=args.period,
        iterations=args.iterations,
        candidates=args.candidates,
        seed=args.seed,
    )
    jobs = args.jobs if args.jobs is not None else max(1, min(os.cpu_count() or 1, 8))
    if jobs < 1:
        raise ParameterError(f"--jobs must be >= 1, got {jobs}")
    from veloce_mj.cli.progress import Progress

    bar = Progress(
        "design excitation",
        args.candidates + args.iterations,
        " steps",
        enabled=not (args.quiet or args.json),
    )
    design = design_excitation(options, jobs=jobs, progress=lambda done, _: bar.update(done))
    bar.close()
    out = Path(args.out)
    command = (
        f"veloce design excitation --moves {args.moves} --period {args.period:g} "
        f"--iterations {args.iterations} --candidates {args.candidates} --seed {args.seed} "
        f"--preset {args.preset} --out {shlex.quote(str(out))}"
    )
    text = scenario_toml(design, command, args.preset)
    from veloce_mj.files import write_atomic

    write_atomic(out, text.encode(), "scenario")  # a full disk: one line, exit 2
    if args.json:
        print(json.dumps(dict(design.to_json(), file=str(out)), indent=1))
    else:
        print(
            f"condition number {design.condition:.4g} (best random start "
            f"{design.initial_condition:.4g}); {len(design.points) - 1} moves of "
            f"{design.period:g} s; peak |torque| {design.peak_torque:.3g} N m, peak |q_dot| "
            f"{design.peak_speed:.3g} rad/s; wrote {out}"
        )
    return 0
