"""`veloce report [--quick] [--out DIR] [--jobs N]`: regenerate the thesis' result tables.

Runs every thesis scenario of chapters 5 and 6 at four control periods (in parallel worker
processes), and writes ``DIR/report.md`` with Tables 5.3, 5.4, 6.2 and 6.3 next to the
thesis' printed values, Figs 5.3 and 6.15 and the plots of every case (``veloce_mj/report.py``).
``--quick`` shortens every run (CI); the report says so.
"""

from __future__ import annotations

import os
import sys


def register(sub) -> None:
    p = sub.add_parser("report", help="regenerate the thesis' result tables (5.3, 5.4, 6.2, 6.3)")
    p.add_argument(
        "--quick",
        action="store_true",
        help="shortened runs for CI (the report says the numbers are not comparable)",
    )
    p.add_argument("--out", default="runs/report", help="output folder (default runs/report)")
    p.add_argument(
        "--jobs", type=int, default=None, help="worker processes (default: the number of cores)"
    )
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    p.set_defaults(handler=report_command)


def report_command(args) -> int:
    from pathlib import Path

    from veloce_mj import report
    from veloce_mj.cli.run import ensure_writable
    from veloce_mj.errors import ParameterError

    out = Path(args.out)
    ensure_writable(out)
    jobs = args.jobs if args.jobs is not None else (os.cpu_count() or 1)
    if jobs < 1:
        raise ParameterError(f"--jobs must be >= 1, got {jobs}")

    def progress(i: int, n: int, res: dict) -> None:
        if args.quiet:
            return
        st = res.get("status", "?")
        extra = f" ({res['message']})" if st not in ("completed",) and res.get("message") else ""
        print(
            f"[{i:3d}/{n}] {res.get('key', '?')}: {st}{extra} in {res.get('wall_s', 0):.1f} s",
            file=sys.stderr,
            flush=True,
        )

    path, results = report.run_report(out, quick=args.quick, jobs=jobs, progress=progress)
    print(f"wrote {path}")
    errors = sorted(k for k, r in results.items() if r.get("status") == "error")
    if errors:  # a run that could not be simulated is a bug, not a result
        print(
            f"veloce: error: {len(errors)} run(s) failed: {', '.join(errors[:5])}"
            f"{' ...' if len(errors) > 5 else ''}: "
            f"{results[errors[0]].get('message', '')}",
            file=sys.stderr,
        )
        return 1
    return 0
