"""`veloce bench [--quick] [--json]`: the speed benchmark suite (see veloce_mj/bench.py)."""

from __future__ import annotations

import json
import sys


def register(sub) -> None:
    p = sub.add_parser("bench", help="closed loop vs bare physics, per scenario, and more")
    p.add_argument("--quick", action="store_true", help="two scenarios, shortened (CI)")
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


def _bench(args) -> int:
    from veloce_mj.bench import markdown_table, run_suite

    say = (lambda msg: print(msg, file=sys.stderr)) if not args.json else None
    report = run_suite(
        quick=args.quick, repeats=args.repeats, progress=say, interpreted=args.interpreted
    )
    if args.json:
        print(json.dumps(report, indent=2, default=float))
        return 0
    print(markdown_table(report))
    for key, value in report["extra"].items():
        print(f"{key}: {json.dumps(value, default=float)}")
    return 0
