"""``veloce dynamics compare`` and ``veloce dynamics bound``.

* ``compare [--trajectory NAME] [--period T] [--duration S] [--no-forward] [--out DIR]
  [--json] [--quiet]``: thesis vs corrected vs Pinocchio vs MuJoCo dynamics along a trajectory
  (:mod:`veloce_mj.dynamics.compare`), with the feed-forward + PD forward check; writes
  ``comparison.md``, ``comparison.json``, ``torque.png``, ``torque_difference.png`` to DIR.
  Its progress (one stage per model evaluated, per forward run and for the report) goes to
  stderr on the shared display (:mod:`veloce_mj.cli.progress`); ``--quiet`` hides it.
* ``bound [--grid N] [--out DIR] [--json]``: b = max ||M^-1||_inf over the workspace grid per
  model (:mod:`veloce_mj.dynamics.bound`, thesis section 6.5 / Fig 6.2); writes ``bound.md``,
  ``bound.json``, ``bound.png``.

``--json`` prints only the JSON summary (for machines) on stdout; otherwise the Markdown tables.
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Callable, Mapping
from typing import TYPE_CHECKING, Any, TextIO

if TYPE_CHECKING:
    from veloce_mj.cli.progress import Progress

DEFAULT_COMPARE_OUT = "runs/dynamics-compare"
DEFAULT_BOUND_OUT = "runs/dynamics-bound"


def _model_out_json(parser: argparse.ArgumentParser, out_default: str) -> None:
    """The options both subcommands share: the model file, the output folder, JSON only."""
    parser.add_argument(
        "--model", default=None, metavar="PATH", help="MJCF file [default: models/veloce.xml]"
    )
    parser.add_argument(
        "--out", default=out_default, metavar="DIR", help="output directory [default %(default)s]"
    )
    parser.add_argument("--json", action="store_true", help="print only the JSON summary")


def register(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Add the ``dynamics`` command group (``compare``, ``bound``) to ``subparsers``."""
    parser = subparsers.add_parser(
        "dynamics",
        help="dynamic models: thesis vs multibody comparison, input-gain bound",
        description="Dynamic models of VELOCE (thesis eqs 2.12-2.21, Pinocchio, MuJoCo).",
    )
    sub = parser.add_subparsers(dest="dynamics_command", required=True)

    c = sub.add_parser(
        "compare",
        help="compare M, G and inverse-dynamics torque along a trajectory",
        description="Compare the thesis model (as printed and corrected) with the Pinocchio and "
        "MuJoCo multibody models along a trajectory, and run the feed-forward + PD "
        "(Kp 600, Kd 4) forward check in MuJoCo.",
    )
    c.add_argument(
        "--trajectory",
        default="appendix6",
        metavar="NAME",
        help="shipped trajectory name [default %(default)s]",
    )
    c.add_argument(
        "--period",
        type=float,
        default=0.5,
        metavar="T",
        help="time per move, s [default %(default)s]",
    )
    c.add_argument(
        "--duration",
        type=float,
        default=None,
        metavar="S",
        help="total duration, s [default: the whole sequence]",
    )
    c.add_argument("--no-forward", action="store_true", help="skip the MuJoCo forward check")
    _model_out_json(c, DEFAULT_COMPARE_OUT)
    c.add_argument("--quiet", action="store_true", help="no progress lines")
    c.set_defaults(handler=_compare)

    b = sub.add_parser(
        "bound",
        help="b = max ||M(q)^-1||_inf over the workspace (thesis section 6.5)",
        description="Maximum of ||M(q)^-1||_inf over a grid of the workspace for each model "
        "(thesis b = 160, Fig 6.2).",
    )
    b.add_argument(
        "--grid",
        type=int,
        default=13,
        metavar="N",
        help="grid points along x and y (z and s: 5 each) [default %(default)s]",
    )
    _model_out_json(b, DEFAULT_BOUND_OUT)
    b.set_defaults(handler=_bound)


class StageProgress:
    """A study's progress on the shared display: stages done/total and the last one done.

    The study calls it as ``progress(done, total, stage)`` when it starts (done = 0) and
    after each of its stages; the first call tells the total, to which ``extra`` stages of the
    command itself (writing the report) are added, each marked done by :meth:`finish`.

    Parameters
    ----------
    label : str
        The command ("dynamics compare").
    extra : int, optional
        Stages the command runs after the study's.
    enabled : bool, optional
        False shows nothing (``--quiet``).
    stream : TextIO, optional
        Where to write (default stderr).
    """

    def __init__(
        self, label: str, extra: int = 0, enabled: bool = True, stream: TextIO | None = None
    ) -> None:
        self.label, self.extra, self.enabled, self.stream = label, extra, enabled, stream
        self.done = 0
        self.progress: Progress | None = None

    def __call__(self, done: int, total: int, stage: str) -> None:
        from veloce_mj.cli.progress import Progress

        if self.progress is None:  # the first report (done = 0) tells the total
            n = total + self.extra
            self.progress = Progress(
                self.label, n, " stage", self.enabled, self.stream, every_percent=100.0 / n
            )
        self.done = done
        self.progress.update(done, stage)

    def finish(self, stage: str) -> None:
        """One more of the command's own stages is done."""
        if self.progress is not None:
            self.done += 1
            self.progress.update(self.done, stage)

    def close(self) -> None:
        """End the display (a terminal bar stays on screen as it is)."""
        if self.progress is not None:
            self.progress.close()


def _compare(args: argparse.Namespace) -> int:
    from veloce_mj.dynamics import compare as cmp
    from veloce_mj.errors import ParameterError

    if not args.period > 0:
        raise ParameterError(f"--period must be > 0, got {args.period}")
    progress = StageProgress("dynamics compare", extra=1, enabled=not args.quiet)
    try:
        result = cmp.compare(
            args.trajectory,
            args.period,
            args.duration,
            forward=not args.no_forward,
            model_path=args.model,
            progress=progress,
        )
        files = cmp.write_report(result, args.out)
        progress.finish("report written")
    finally:
        progress.close()
    return _emit(args, result.summary, files, cmp.markdown)


def _bound(args: argparse.Namespace) -> int:
    from veloce_mj.dynamics import bound as bnd
    from veloce_mj.errors import ParameterError

    if args.grid < 2:
        raise ParameterError(f"--grid must be >= 2, got {args.grid}")
    result = bnd.bound(n_xy=args.grid, model_path=args.model)
    files = bnd.write_report(result, args.out)
    return _emit(args, result.summary, files, bnd.markdown)


def _emit(
    args: argparse.Namespace,
    summary: Mapping[str, Any],
    files: Mapping[str, str],
    markdown: Callable[[Mapping[str, Any]], str],
) -> int:
    """Print a study's summary (JSON, or Markdown and the files written)."""
    if args.json:
        print(json.dumps(dict(summary, files=files), indent=2))
    else:
        print(markdown(summary), end="")
        print(f"\nwrote {', '.join(files.values())}")
    return 0
