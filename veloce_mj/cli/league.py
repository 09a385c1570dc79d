"""``veloce league``: every registered controller tuned on equal terms and ranked.

Example (the quick league, 2 cores)::

    veloce league --quick --workers 2
    VELOCE_PLUGINS=my_ctrl.py veloce league --quick --controllers my_ctrl,pd_ff

Each entry (a registered controller, or each variant it declares) is tuned by the same PSO
with the same budget on the tuning task, then evaluated on every task at the seeds 1..N on
the hardware plant; the ranking ties entries whose scores differ within the margin. Writes,
in ``--out`` (default ``runs/league``): ``league.json``, ``leaderboard.md``, ``tasks.png``,
``error_vs_effort.png``, and the stored tunings and runs a later league over the same
folder reuses (``--fresh`` forgets them). ``--docs PATH`` also writes the leaderboard page
(with ``league.json`` beside it and the figures in ``images/``), ``--readme PATH`` the
leaderboard block of a README; with ``--from DIR`` both come from an earlier league's
``league.json`` (a league folder, or the docs folder) without running anything. The rules:
docs/league.md.
"""

from __future__ import annotations

import argparse
import json
import os
import shlex
import sys
from pathlib import Path
from typing import Any

from veloce_mj.cli import numbers
from veloce_mj.errors import ParameterError


def _names(text: str) -> tuple[str, ...]:
    names = tuple(n.strip() for n in text.split(",") if n.strip())
    if not names:
        raise argparse.ArgumentTypeError(f"expected comma-separated names, got {text!r}")
    return names


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Add ``veloce league`` to the sub-command parsers."""
    p = sub.add_parser(
        "league",
        help="every controller tuned on equal terms and ranked on the hardware plant",
        description="Tune every registered controller (or those named) by the same PSO with "
        "the same budget on the tuning task, evaluate each on the league's tasks at seeds "
        "1..N on the hardware plant, and rank them (docs/league.md).",
    )
    p.add_argument(
        "--controllers",
        type=_names,
        default=None,
        metavar="A,B,...",
        help="entries or registered controllers (a registered name enters all its "
        "variants) [every entry]",
    )
    p.add_argument(
        "--tasks", type=_names, default=None, metavar="T,...", help="tasks evaluated [all]"
    )
    p.add_argument(
        "--seeds",
        type=numbers.count(1, 10_000),
        default=None,
        metavar="N",
        help="evaluation seeds 1..N [5; --quick: 2]",
    )
    p.add_argument(
        "--budget",
        type=numbers.count(4, 1_000_000),
        default=None,
        metavar="EVALS",
        help="evaluations of each entry's search [96; --quick: 24]",
    )
    p.add_argument(
        "--quick",
        action="store_true",
        help="short tasks, a small budget and 2 seeds (the figures are not the league's)",
    )
    numbers.add_workers_option(p, "worker processes, or Ray CPUs [all cores]")
    p.add_argument(
        "--backend",
        choices=("process", "ray"),
        default="process",
        help="where the evaluation runs: a local process pool or Ray [%(default)s]",
    )
    p.add_argument(
        "--ray-address",
        default=None,
        help="with --backend ray: connect to this Ray cluster instead of starting Ray locally",
    )
    p.add_argument("--out", default="runs/league", help="output folder [%(default)s]")
    p.add_argument(
        "--fresh", action="store_true", help="forget the stored tunings and runs of --out"
    )
    p.add_argument(
        "--search-seed",
        type=numbers.count(0, 2**63 - 1),
        default=0,
        help="seed of every entry's search [%(default)s]",
    )
    p.add_argument(
        "--task-file",
        type=numbers.file_path,
        default=None,
        help="a league task file instead of the shipped one (its format: docs/league.md)",
    )
    p.add_argument(
        "--docs",
        default=None,
        metavar="PATH",
        help="also write the leaderboard page here, with league.json beside it and its "
        "figures in images/ beside it (docs/leaderboard.md)",
    )
    p.add_argument(
        "--readme",
        default=None,
        metavar="PATH",
        help="also write the leaderboard block of this Markdown file",
    )
    p.add_argument(
        "--from",
        dest="from_dir",
        default=None,
        metavar="DIR",
        help="with --docs/--readme: read DIR/league.json instead of running a league",
    )
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    p.add_argument("--json", action="store_true", help="print league.json on stdout")
    p.set_defaults(handler=league_command)


def _progress(enabled: bool) -> Any:
    def line(stage: str, message: str) -> None:
        if enabled:
            print(f"league {stage}: {message}", file=sys.stderr, flush=True)

    return line


def _from(folder: str) -> dict[str, Any]:
    path = Path(folder) / "league.json"
    try:
        document = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise ParameterError(f"--from: cannot read a league from {path}: {exc}") from None
    if not (isinstance(document, dict) and "entries" in document):
        raise ParameterError(f"--from: cannot read a league from {path}: no entries")
    return document


def _options(args: argparse.Namespace) -> Any:
    from veloce_mj.league.league import FULL, QUICK, LeagueOptions

    defaults = QUICK if args.quick else FULL
    return LeagueOptions(
        controllers=args.controllers,
        tasks=args.tasks,
        seeds=args.seeds if args.seeds is not None else defaults["seeds"],
        budget=args.budget if args.budget is not None else defaults["budget"],
        quick=args.quick,
        workers=args.workers if args.workers is not None else (os.cpu_count() or 1),
        backend=args.backend,
        ray_address=args.ray_address,
        out=Path(args.out),
        fresh=args.fresh,
        task_file=Path(args.task_file) if args.task_file else None,
        search_seed=args.search_seed,
        command="veloce league " + shlex.join(sys.argv[2:]) if len(sys.argv) > 1 else "",
    )


def league_command(args: argparse.Namespace) -> int:
    """Run ``veloce league``; returns the exit code."""
    from veloce_mj.league import leaderboard

    if args.from_dir is not None:
        if not (args.docs or args.readme):
            raise ParameterError("--from needs --docs or --readme (it only rewrites pages)")
        document = _from(args.from_dir)
    else:
        from veloce_mj.files import folder_lock
        from veloce_mj.league.league import run_league

        with folder_lock(Path(args.out)):  # one writer per folder: a second one is refused
            document = run_league(_options(args), _progress(not args.quiet))
    if args.docs:
        leaderboard.write_docs(document, Path(args.docs))
    if args.readme:
        leaderboard.update_readme(document, Path(args.readme))
    if args.json:
        print(json.dumps(document, indent=2))
        return 0
    print(leaderboard.leaderboard_table(document), end="")
    if args.from_dir is None:
        print(f"league: {Path(args.out) / 'league.json'}, {Path(args.out) / 'leaderboard.md'}")
    return 0
