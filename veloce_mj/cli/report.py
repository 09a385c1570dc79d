"""`veloce report [--plant P[,P...]] [--seeds N] [--margin M] [--robustness] [--numerical-error]
[--backend process|ray] [--quick] [--out DIR]`.

Regenerates the thesis' result tables (the package ``veloce_mj/report/``). Without
``--plant``, ``--seeds`` or ``--backend``: the single-plant report as always, every thesis
scenario of chapters 5 and 6 at four control periods on the ideal multibody plant, written to
``DIR/report.md`` with Tables 5.3, 5.4, 6.2 and 6.3 next to the thesis' printed values, Figs
5.3 and 6.15 and the plots of every case. With any of them: the Monte-Carlo comparison, every
case on each plant of ``--plant`` (``ideal``, ``hardware``, ``analytical``, ``reduced``;
comma-separated: side by side) for ``--seeds`` seeds, the conclusions with bootstrap
intervals and verdicts, the gap attribution and the sensitivity studies, in ``report.md`` and
``report.json``; the runs go through the process pool or Ray, as for ``veloce sweep``.
``--quick`` shortens every run (CI), ``--duration`` to any length (a smoke test); the report
says so. ``--margin M`` sets the verdicts' margin (ratios within ``1 +- M`` are "no
difference"); ``--robustness`` adds the robustness table (each verdict as each assumption of
the hardware preset moves over its range; needs ``hardware`` in ``--plant``) and the cells'
numerical error; ``--numerical-error`` the numerical error alone (every case also at half
the physics step). Every run is kept in ``DIR/cells`` as it ends: ``--resume`` takes those an
interrupted report finished (the same task and code) and runs only the others.

``--docs PATH`` (implies the comparison) also writes the documentation's results page
(``docs/results.md``) from the same findings: :func:`veloce_mj.report.generate.results_page`
between the page's two generated markers (:func:`write_docs_page`; the hand-written rest of
the page is kept). With ``--from DIR`` the findings are read back from an earlier
comparison's ``DIR/report.json`` instead of running it again.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
from typing import TYPE_CHECKING

from veloce_mj.cli import numbers

if TYPE_CHECKING:  # the report package is imported when the command runs
    from pathlib import Path

    from veloce_mj.report import TaskResult
    from veloce_mj.report.findings import Findings
    from veloce_mj.report.montecarlo import StudyOptions, StudyPlan


def positive_seconds(text: str) -> float:
    """argparse type of a run length.

    Parameters
    ----------
    text : str
        The argument.

    Returns
    -------
    float
        A finite number of seconds > 0.

    Raises
    ------
    argparse.ArgumentTypeError
        Anything else.
    """
    value = float(text)
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"expected a duration > 0 s, got {text}")
    return value


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Add ``veloce report`` to the sub-command parsers."""
    p = sub.add_parser("report", help="regenerate the thesis' result tables (5.3, 5.4, 6.2, 6.3)")
    p.add_argument(
        "--quick",
        action="store_true",
        help="shortened runs for CI (the report says the numbers are not comparable)",
    )
    p.add_argument(
        "--duration",
        type=positive_seconds,
        default=None,
        metavar="S",
        help="end every run (Fig 5.3's included) at S seconds: a smoke test of the whole "
        "report; the report says the numbers are not comparable (overrides --quick's length)",
    )
    p.add_argument(
        "--no-case-plots",
        dest="case_plots",
        action="store_false",
        help="skip the plots of every case (plots/<scenario>/); Figs 5.3 and 6.15 are drawn",
    )
    p.add_argument("--out", default="runs/report", help="output folder (default runs/report)")
    p.add_argument(
        "--jobs",
        type=numbers.workers,
        default=None,
        help="worker processes (default: the number of cores)",
    )
    p.add_argument(
        "--plant",
        default=None,
        metavar="P[,P...]",
        help="the Monte-Carlo comparison on these plants, side by side: ideal, hardware "
        "(plant.preset), analytical, reduced (plant.model) [single-plant report on ideal]",
    )
    p.add_argument(
        "--seeds",
        type=numbers.count(1, 100_000),
        default=None,
        metavar="N",
        help="seeds 0..N-1 per case where a plant draws from the seed (parameter error, "
        "noise); implies the Monte-Carlo comparison [1]",
    )
    p.add_argument(
        "--margin",
        type=float,
        default=None,
        metavar="M",
        help="margin of the verdicts: a ratio whose interval lies inside [1 - M, 1 + M] is "
        "'no difference'; implies the Monte-Carlo comparison [0.02]",
    )
    p.add_argument(
        "--resume",
        action="store_true",
        help="take the runs an interrupted report into --out finished (kept in its cells/ "
        "folder as each ends) and run only the others; without it the cells are cleared",
    )
    p.add_argument(
        "--robustness",
        action="store_true",
        help="the robustness table: every case on the hardware plant with each assumption "
        "(velocity estimator, torque loop, friction, delay, physics step) moved over its "
        "range, and each cell's numerical error; implies the Monte-Carlo comparison",
    )
    p.add_argument(
        "--numerical-error",
        action="store_true",
        help="every case also at half the physics step: each cell's numerical error "
        "(numerical_error_pct; marked above 2 %%); implies the Monte-Carlo comparison",
    )
    p.add_argument(
        "--cases",
        default=None,
        metavar="C[,C...]",
        help="only these cases (e.g. l1_ff_io,l1_ff_io+pd_ff; a ratio needs both of its "
        "cases): a small comparison, e.g. --robustness --quick on a few cases",
    )
    p.add_argument(
        "--parts",
        default=None,
        metavar="P[,P...]",
        help="which parts besides the thesis tables run: attribution, sensitivity, periods, "
        "physics, figures, or none [all]",
    )
    p.add_argument(
        "--backend",
        choices=("process", "ray"),
        default=None,
        help="where the runs execute: local process pool, or Ray (as veloce sweep) [process]",
    )
    p.add_argument(
        "--ray-address",
        default=None,
        help="with --backend ray: connect to this Ray cluster instead of starting Ray locally",
    )
    p.add_argument(
        "--docs",
        default=None,
        metavar="PATH",
        help="also write the documentation's results page (docs/results.md) from the "
        "comparison's findings; implies the Monte-Carlo comparison",
    )
    p.add_argument(
        "--from",
        dest="from_dir",
        default=None,
        metavar="DIR",
        help="with --docs: read the findings of an earlier comparison (DIR/report.json) "
        "instead of running one",
    )
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    p.add_argument(
        "--json",
        action="store_true",
        help="print what was written as JSON (the report, its runs, the failed ones, the "
        "comparison's headlines)",
    )
    p.set_defaults(handler=report_command)


#: The lines around the generated part of a documentation page (``--docs``): what lies
#: between them is rewritten, the rest of the page kept.
BEGIN_GENERATED = "<!-- generated: begin (rewritten by the command quoted below) -->"
END_GENERATED = "<!-- generated: end (hand-written text may follow) -->"


def write_docs_page(path: str | os.PathLike[str], lines: list[str]) -> None:
    """Write ``lines`` as the generated part of the page at ``path``.

    Parameters
    ----------
    path : str or path-like
        The page (created with its folder when missing).
    lines : list of str
        The generated Markdown. An existing page that holds :data:`BEGIN_GENERATED` and
        :data:`END_GENERATED` keeps what lies before and after them; any other page is
        replaced whole.
    """
    from pathlib import Path

    from veloce_mj.files import write_atomic

    page = Path(path)
    before, after = "", "\n"
    if page.is_file():
        text = page.read_text()
        if BEGIN_GENERATED in text and END_GENERATED in text:
            before = text.split(BEGIN_GENERATED, 1)[0]
            after = text.split(END_GENERATED, 1)[1]
    body = "\n".join([BEGIN_GENERATED, *lines, END_GENERATED])
    write_atomic(page, (before + body + after).encode(), "documentation page")


def _progress_line(i: int, n: int, res: TaskResult) -> str:
    st = res.get("status", "?")
    message = res.get("message")
    extra = f" ({message})" if st != "completed" and message else ""
    return f"[{i:3d}/{n}] {res.get('key', '?')}: {st}{extra} in {res.get('wall_s', 0):.1f} s"


def monte_carlo(args: argparse.Namespace) -> bool:
    """Whether the options ask for the Monte-Carlo comparison.

    Parameters
    ----------
    args : argparse.Namespace
        ``veloce report``'s options.

    Returns
    -------
    bool
        Any of ``--plant``, ``--seeds``, ``--margin``, ``--backend``, ``--ray-address``,
        ``--docs``, ``--cases``, ``--parts``, ``--robustness``, ``--numerical-error`` given.
    """
    flags = (
        args.plant,
        args.seeds,
        args.margin,
        args.backend,
        args.ray_address,
        args.docs,
        args.cases,
        args.parts,
    )
    return any(v is not None for v in flags) or args.robustness or args.numerical_error


def study_options(args: argparse.Namespace) -> StudyOptions:
    """The comparison's options from the command line.

    Parameters
    ----------
    args : argparse.Namespace
        ``veloce report``'s options.

    Returns
    -------
    StudyOptions
        Plants, seeds, run length, plots.

    Raises
    ------
    ParameterError
        A wrong value (one line, exit 2).
    """
    from veloce_mj.errors import ParameterError
    from veloce_mj.report.conditions import parse_cases, parse_parts, parse_plants
    from veloce_mj.report.montecarlo import StudyOptions
    from veloce_mj.report.statistics import MARGIN

    seeds = 1 if args.seeds is None else args.seeds
    if seeds < 1:
        raise ParameterError(f"--seeds must be >= 1, got {seeds}")
    from veloce_mj.design.campaigns.backends import check_ray_address

    check_ray_address(args.ray_address)
    if args.ray_address is not None and args.backend not in (None, "ray"):
        raise ParameterError("--ray-address needs --backend ray")
    default_plants = "hardware" if args.robustness else "ideal"
    extra = {}
    if args.cases is not None:
        extra["cases"] = parse_cases(args.cases)
    if args.parts is not None:
        extra["parts"] = parse_parts(args.parts)
    return StudyOptions(
        plants=parse_plants(default_plants if args.plant is None else args.plant),
        seeds=seeds,
        quick=args.quick,
        duration=args.duration,
        case_plots=args.case_plots,
        margin=MARGIN if args.margin is None else args.margin,
        robustness=args.robustness,
        numerical_error=args.numerical_error,
        **extra,
    )


def report_command(args: argparse.Namespace) -> int:
    """Run ``veloce report``.

    Parameters
    ----------
    args : argparse.Namespace
        Its options.

    Returns
    -------
    int
        0, or 1 when a run could not be simulated.
    """
    from pathlib import Path

    if args.from_dir is not None:
        return docs_from_comparison(args)
    out = Path(args.out)
    options = study_options(args) if monte_carlo(args) else None
    from veloce_mj.files import folder_lock

    with folder_lock(out):  # one writer per folder (made and probed): a second is refused
        return _report(args, out, options)


def _report(args: argparse.Namespace, out: Path, options: StudyOptions | None) -> int:
    """The report into ``out`` (held), after its inputs were checked."""
    from veloce_mj import report
    from veloce_mj.errors import ParameterError

    jobs = args.jobs if args.jobs is not None else (os.cpu_count() or 1)
    if jobs < 1:
        raise ParameterError(f"--jobs must be >= 1, got {jobs}")

    def progress(i: int, n: int, res: TaskResult) -> None:
        if not args.quiet:
            print(_progress_line(i, n, res), file=sys.stderr, flush=True)

    if options is None:
        path, results = report.run_report(
            out,
            quick=args.quick,
            jobs=jobs,
            progress=progress,
            duration=args.duration,
            case_plots=args.case_plots,
            resume=args.resume,
        )
    else:
        import time

        from veloce_mj.report.montecarlo import StudyPlan
        from veloce_mj.report.montecarlo_document import command_line

        backend = args.backend or ("ray" if args.ray_address else "process")
        t0 = time.perf_counter()
        path, results, found = report.run_comparison(
            out,
            options,
            jobs,
            progress,
            backend=backend,
            ray_address=args.ray_address,
            resume=args.resume,
        )
        if args.docs is not None:
            command = command_line(options, backend)
            _write_results_page(
                args.docs,
                StudyPlan(options),
                found,
                command,
                len(results),
                time.perf_counter() - t0,
                _utc_now(),
            )
    errors = sorted(k for k, r in results.items() if r.get("status") == "error")
    if getattr(args, "json", False):
        _print_summary(out, path, results, errors)
    else:
        print(f"wrote {path}")
    if errors:  # a run that could not be simulated is a bug, not a result
        print(
            f"veloce: error: {len(errors)} run(s) failed: {', '.join(errors[:5])}"
            f"{' ...' if len(errors) > 5 else ''}: "
            f"{results[errors[0]].get('message', '')}",
            file=sys.stderr,
        )
        return 1
    return 0


def _print_summary(
    out: Path, path: Path, results: dict[str, TaskResult], errors: list[str]
) -> None:
    """``--json``: the report's files, its runs' count, the failed ones and (a comparison)
    its headlines, one JSON document on stdout."""
    import json

    comparison = out / "report.json"
    headlines = (
        json.loads(comparison.read_text()).get("headlines", []) if comparison.exists() else []
    )
    document = {
        "out": str(out),
        "report": str(path),
        "report_json": str(comparison) if comparison.exists() else None,
        "runs": len(results),
        "failed_runs": errors,
        "headlines": headlines,
    }
    print(json.dumps(document, indent=2))


def _utc_now(timestamp: float | None = None) -> str:
    """``YYYY-MM-DD HH:MM UTC`` of a POSIX ``timestamp`` (default: now)."""
    from datetime import UTC, datetime

    when = datetime.now(UTC) if timestamp is None else datetime.fromtimestamp(timestamp, UTC)
    return when.strftime("%Y-%m-%d %H:%M UTC")


def _write_results_page(
    path: str,
    plan: StudyPlan,
    found: Findings,
    command: str,
    n_runs: int,
    wall_s: float,
    when: str,
) -> None:
    """``docs/results.md`` (:func:`veloce_mj.report.generate.results_page`) at ``path``."""
    from veloce_mj.report.generate import results_page

    lines = results_page(
        plan,
        found,
        command=f"{command} --docs {path}",
        n_runs=n_runs,
        wall_s=wall_s,
        generated=f"{when}, {os.cpu_count()} cores",
    )
    write_docs_page(path, lines)
    print(f"wrote {path}")


def docs_from_comparison(args: argparse.Namespace) -> int:
    """``veloce report --from DIR --docs PATH``: the results page from a written comparison.

    Parameters
    ----------
    args : argparse.Namespace
        ``veloce report``'s options.

    Returns
    -------
    int
        0.

    Raises
    ------
    ParameterError
        No ``--docs``, or no ``report.json`` in ``DIR``.
    """
    from pathlib import Path

    from veloce_mj.errors import ParameterError
    from veloce_mj.report.generate import load_comparison

    if args.docs is None:
        raise ParameterError("--from needs --docs PATH (the page to write)")
    saved = Path(args.from_dir) / "report.json"
    if not saved.is_file():
        raise ParameterError(f"--from {args.from_dir}: no report.json there (run the comparison)")
    plan, results, found, doc = load_comparison(args.from_dir)
    when = _utc_now(saved.stat().st_mtime)
    wall_s = float(doc["wall_s"])
    _write_results_page(args.docs, plan, found, doc["command"], len(results), wall_s, when)
    return 0
