"""``veloce dynamics compare`` and ``veloce dynamics bound``.

* ``compare [--trajectory NAME] [--period T] [--duration S] [--no-forward] [--out DIR]
  [--json]``: thesis vs corrected vs Pinocchio vs MuJoCo dynamics along a trajectory
  (:mod:`veloce_mj.dynamics.compare`), with the feed-forward + PD forward check; writes
  ``comparison.md``, ``comparison.json``, ``torque.png``, ``torque_difference.png`` to DIR.
* ``bound [--grid N] [--out DIR] [--json]``: b = max ||M^-1||_inf over the workspace grid per
  model (:mod:`veloce_mj.dynamics.bound`, thesis section 6.5 / Fig 6.2); writes ``bound.md``,
  ``bound.json``, ``bound.png``.

``--json`` prints only the JSON summary (for machines); otherwise the Markdown tables.
"""

from __future__ import annotations

import json

DEFAULT_COMPARE_OUT = "out/dynamics-compare"
DEFAULT_BOUND_OUT = "out/dynamics-bound"


def _model_out_json(parser, out_default: str) -> None:
    """The options both subcommands share: the model file, the output folder, JSON only."""
    parser.add_argument(
        "--model", default=None, metavar="PATH", help="MJCF file [default: models/veloce.xml]"
    )
    parser.add_argument(
        "--out", default=out_default, metavar="DIR", help="output directory [default %(default)s]"
    )
    parser.add_argument("--json", action="store_true", help="print only the JSON summary")


def register(subparsers) -> None:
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


def _compare(args) -> int:
    from veloce_mj.dynamics import compare as cmp
    from veloce_mj.errors import ParameterError

    if not args.period > 0:
        raise ParameterError(f"--period must be > 0, got {args.period}")
    result = cmp.compare(
        args.trajectory,
        args.period,
        args.duration,
        forward=not args.no_forward,
        model_path=args.model,
    )
    files = cmp.write_report(result, args.out)
    return _emit(args, result.summary, files, cmp.markdown)


def _bound(args) -> int:
    from veloce_mj.dynamics import bound as bnd
    from veloce_mj.errors import ParameterError

    if args.grid < 2:
        raise ParameterError(f"--grid must be >= 2, got {args.grid}")
    result = bnd.bound(n_xy=args.grid, model_path=args.model)
    files = bnd.write_report(result, args.out)
    return _emit(args, result.summary, files, bnd.markdown)


def _emit(args, summary: dict, files: dict, markdown) -> int:
    """Print a study's summary (JSON, or Markdown and the files written)."""
    if args.json:
        print(json.dumps(dict(summary, files=files), indent=2))
    else:
        print(markdown(summary), end="")
        print(f"\nwrote {', '.join(files.values())}")
    return 0
