"""`veloce bench [--quick] [--duration S] [--skip-extra NAME] [--no-process-table] [--json]
[--docs PATH] [--from-json FILE]`.

The speed suite: closed loop against bare physics per scenario (the per-step table), whole
``veloce run`` processes against a bare process (the whole-process table), and the extra
benchmarks of ``benchmarks/`` (see :mod:`veloce_mj.bench.runner`). Prints the load average
before and after, the Markdown tables and the extras, or the whole result as JSON.

``--docs PATH`` also writes the documentation's performance page (``docs/performance.md``,
:func:`veloce_mj.bench.runner.performance_page`) between the page's generated markers
(:func:`veloce_mj.cli.report.write_docs_page`). ``--from-json FILE`` measures nothing: it
reads a result saved by ``veloce bench --json`` (with ``--docs``: the page again from it).
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from veloce_mj.cli.report import positive_seconds, write_docs_page

#: Names accepted by ``--skip-extra`` (the keys of ``veloce_mj.bench.runner.EXTRA_BENCHMARKS``; kept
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
        help="interleaved pairs per row, median reported (default 7, quick 3)",
    )
    p.add_argument(
        "--no-process-table",
        dest="process_table",
        action="store_false",
        help="skip the whole-process table (fresh `veloce run` processes vs a bare process)",
    )
    p.add_argument(
        "--process-pairs",
        type=_positive_int,
        default=None,
        metavar="N",
        help="pairs per variant of the whole-process table, medians reported (default 5, quick 1)",
    )
    p.add_argument(
        "--interpreted",
        action="store_true",
        help="also time the interpreted law (the reference path)",
    )
    p.add_argument(
        "--docs",
        default=None,
        metavar="PATH",
        help="also write the documentation's performance page (docs/performance.md)",
    )
    p.add_argument(
        "--from-json",
        default=None,
        metavar="FILE",
        help="measure nothing: read the result of an earlier `veloce bench --json` (with "
        "--docs: write the page from it)",
    )
    p.set_defaults(handler=_bench)


def _positive_int(text: str) -> int:
    """argparse type of an integer >= 1.

    Parameters
    ----------
    text : str
        The argument.

    Returns
    -------
    int
        Its value.

    Raises
    ------
    argparse.ArgumentTypeError
        Not an integer, or below 1.
    """
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1, got {value}")
    return value


def _say(msg: str) -> None:
    """A progress line, on stderr."""
    print(msg, file=sys.stderr)


def command_line(args: argparse.Namespace) -> str:
    """The ``veloce bench`` command that measures again with these options.

    Parameters
    ----------
    args : argparse.Namespace
        ``veloce bench``'s options.

    Returns
    -------
    str
        The command (``--docs`` last; ``--json`` and ``--from-json`` left out).
    """
    flags = " --quick" if args.quick else ""
    flags += f" --duration {args.duration:g}" if args.duration is not None else ""
    flags += "".join(f" --skip-extra {name}" for name in args.skip_extra)
    flags += f" --repeats {args.repeats}" if args.repeats is not None else ""
    flags += "" if args.process_table else " --no-process-table"
    flags += f" --process-pairs {args.process_pairs}" if args.process_pairs else ""
    flags += " --interpreted" if args.interpreted else ""
    flags += f" --docs {args.docs}" if args.docs else ""
    return f"veloce bench{flags}"


def _read_result(path: str) -> dict[str, Any]:
    """A result saved by ``veloce bench --json``.

    Parameters
    ----------
    path : str
        The file.

    Returns
    -------
    dict
        The result, as :func:`veloce_mj.bench.runner.run_suite` returned it.

    Raises
    ------
    ParameterError
        The file cannot be read or is not such a result (one line, exit 2).
    """
    from veloce_mj.errors import ParameterError

    try:
        with open(path) as f:
            report = json.load(f)
    except (OSError, ValueError) as exc:
        raise ParameterError(f"--from-json {path}: cannot read it ({exc})") from None
    if not isinstance(report, dict) or "scenarios" not in report:
        raise ParameterError(f"--from-json {path}: not a result of `veloce bench --json`")
    return report


def _bench(args: argparse.Namespace) -> int:
    """Run ``veloce bench`` (module docstring); returns 0."""
    from veloce_mj.bench.goals import goals_markdown_table
    from veloce_mj.bench.runner import (
        FAULT_LEGEND,
        floor_markdown_table,
        markdown_table,
        performance_page,
        process_markdown_table,
        run_suite,
        shortened,
    )

    if args.from_json is not None:
        report = _read_result(args.from_json)
        command = f"veloce bench --from-json {args.from_json} --docs {args.docs}"
    else:
        report = run_suite(
            quick=args.quick,
            repeats=args.repeats,
            progress=None if args.json else _say,
            interpreted=args.interpreted,
            duration=args.duration,
            skip_extra=args.skip_extra,
            process=args.process_table,
            process_pairs=args.process_pairs,
        )
        command = command_line(args)
    if args.docs is not None:
        write_docs_page(args.docs, performance_page(report, command, args.from_json))
        _say(f"wrote {args.docs}")
    if args.json:
        print(json.dumps(report, indent=2, default=float))
        return 0
    before = ", ".join(f"{x:.2f}" for x in report["load_average_before"])
    after = ", ".join(f"{x:.2f}" for x in report["load_average_after"])
    print(f"load average (1, 5, 15 min): before {before}; after {after}\n")
    print(markdown_table(report))
    proc = report["process_table"]
    if "rows" in proc:
        pairs, cold = proc["pairs"], proc["cold_method"]
        print(f"\nwhole processes ({pairs} pair(s) per variant; cold: {cold}):\n")
        print(process_markdown_table(proc))
        print("\nthe same processes, CPU time (user + system):\n")
        print(process_markdown_table(proc, "cpu"))
        print(
            "\nthe numba floor: a bare process that also imports numba and loads one cached"
            " function (the least a process running a compiled loop pays):\n"
        )
        print(floor_markdown_table(proc))
    if report["measurement_faults"]:
        print("\n" + FAULT_LEGEND.format(ratio=report["fault_ratio"]))
        print("flagged: " + ", ".join(report["measurement_faults"]))
    goals = goals_markdown_table(report)
    if goals:
        short = " (shortened runs: a smoke test)" if shortened(report) else ""
        print(f"\nthe speed goals{short}:\n")
        print(goals)
    print()
    for key, value in report["extra"].items():
        print(f"{key}: {json.dumps(value, default=float)}")
    return 0
