"""`veloce bench [--quick] [--duration S] [--skip-extra NAME] [--json]`: the speed suite.

Closed loop against bare physics per scenario, and the extra benchmarks of ``benchmarks/``
(see ``veloce_mj/bench.py``). Prints a Markdown table, or the whole result as JSON.
"""

from __future__ import annotations

import argparse
import json
import sys

from veloce_mj.cli.report import positive_seconds

#: Names accepted by ``--skip-extra`` (the keys of ``veloce_mj.bench.EXTRA_BENCHMARKS``; kept
#: here so that building the parser does not import the suite).
EXTRA_NAMES = ("fractional_filter", "feedforward_precompute", "pso_throughput")


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Add ``veloce bench`` to the sub-command parsers."""
    p = sub.add_parser("bench", help="closed loop vs bare physics, per scenario, and more")
    p.add_argument("--quick", action="store_true", help="two scenarios, shortened (CI)")
    p.add_argument(
        "--duration",
        type=positive_seconds,
        default=None,
        metavar="S",
        help="run every benched scenario for S seconds (a smoke test of the suite; "
        "overrides --quick's 1 s)",
    )
    p.add_argument(
        "--skip-extra",
        action="append",
        default=[],
        choices=EXTRA_NAMES,
        metavar="NAME",
        help=f"do not run this extra benchmark (repeatable; one of {', '.join(EXTRA_NAMES)})",
    )
    p.add_argument("--json", action="store_true", help="print the results as JSON")
    p.add_argument(
        "--repeats",
        type=int,
        default=None,
        help="interleaved pairs per row, median reported (default 3, quick 1)",
    )
    p.add_argument(
        "--interpreted",
        action="store_true",
        help="also time the interpreted law (the reference path)",
    )
    p.set_defaults(handler=_bench)


def _say(msg: str) -> None:
    print(msg, file=sys.stderr)


def _bench(args: argparse.Namespace) -> int:
    from veloce_mj.bench import markdown_table, run_suite

    report = run_suite(
        quick=args.quick,
        repeats=args.repeats,
        progress=None if args.json else _say,
        interpreted=args.interpreted,
        duration=args.duration,
        skip_extra=args.skip_extra,
    )
    if args.json:
        print(json.dumps(report, indent=2, default=float))
        return 0
    print(markdown_table(report))
    for key, value in report["extra"].items():
        print(f"{key}: {json.dumps(value, default=float)}")
    return 0
