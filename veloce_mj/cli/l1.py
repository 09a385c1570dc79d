"""``veloce l1 check``: the L1-norm condition ``||H (1 - C)||_L1 L < 1`` (thesis eq 3.30).

Defaults are the thesis' Table 6.1 (one joint): ``A_m = -8``, ``b = 160``,
``C(s) = 50/(s + 50)``, ``L = theta_max = 30``. ``--thesis-eq616`` evaluates eq 6.16 as printed
(``H = 160/(s + 320)``, i.e. ``A_m = -320``). A fractional filter
``C(s) = 1/(1 + s/omega)^beta`` (eq 6.14) enters through its Charef approximation
(``--fo-omega 37 --fo-beta 0.55``, Case 1.3). The exit code is 0 whether or not the
condition holds (the output says which); bad input exits 2.
"""

from __future__ import annotations

import argparse
import json
from typing import TYPE_CHECKING

from veloce_mj.errors import FractionalError, ParameterError

if TYPE_CHECKING:
    from veloce_mj.design.l1_norm import System

#: Table 6.1 of the thesis (per joint).
TABLE_6_1 = {"am": -8.0, "b": 160.0, "filter_pole": 50.0, "L": 30.0}
#: Eq 6.16 as printed: H(s) = 160/(s + 320), C(s) = 1/(0.02 s + 1).
EQ_6_16 = {"am": -320.0, "b": 160.0, "filter_pole": 50.0}
#: Charef approximation settings for a fractional filter: the thesis gives none for the
#: filter; assumptions: 1 dB maximal slope error, band up to 1e4 rad/s (>= 100 x the
#: 37-50 rad/s corner; chapter 4 asks omega_max to be 100 times the band of interest).
FO_Y_DB = 1.0
FO_OMEGA_MAX = 1.0e4


def register(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Add the ``l1`` sub-command group to the ``veloce`` parser."""
    parser = subparsers.add_parser(
        "l1",
        help="L1 adaptive control design checks",
        description="L1 adaptive control design checks (thesis eq 3.30, section 6.5).",
    )
    sub = parser.add_subparsers(dest="l1_command", required=True)
    check = sub.add_parser(
        "check",
        help="check ||H (1 - C)||_L1 L < 1",
        description="Check the L1-norm condition ||H (1 - C)||_L1 L < 1 (thesis eq 3.30); "
        "defaults: Table 6.1 (A_m = -8, b = 160, C = 50/(s + 50), L = 30).",
    )
    check.add_argument(
        "--am",
        type=float,
        default=None,
        help=f"reference model A_m (scalar, per joint) [default {TABLE_6_1['am']}]",
    )
    check.add_argument(
        "--b", type=float, default=None, help=f"input gain b [default {TABLE_6_1['b']}]"
    )
    filt = check.add_mutually_exclusive_group()
    filt.add_argument(
        "--filter-pole",
        type=float,
        default=None,
        help="first-order filter C(s) = w/(s + w), w in rad/s "
        f"[default {TABLE_6_1['filter_pole']}]",
    )
    filt.add_argument(
        "--fo-omega",
        type=float,
        default=None,
        help="fractional filter C(s) = 1/(1 + s/w)^beta: cut-off w, rad/s",
    )
    check.add_argument(
        "--fo-beta",
        type=float,
        default=None,
        help="fractional filter order beta, 0 < beta < 1 (with --fo-omega)",
    )
    check.add_argument(
        "--fo-y-db",
        type=float,
        default=FO_Y_DB,
        help="Charef approximation: maximal slope error y, dB [default %(default)s]",
    )
    check.add_argument(
        "--fo-omega-max",
        type=float,
        default=FO_OMEGA_MAX,
        help="Charef approximation: upper band limit, rad/s [default %(default)s]",
    )
    check.add_argument(
        "--L",
        dest="L",
        type=float,
        default=TABLE_6_1["L"],
        help="L = max ||theta||_1 [default %(default)s = theta_max of Table 6.1]",
    )
    check.add_argument(
        "--thesis-eq616",
        action="store_true",
        help="evaluate eq 6.16 as printed: H = 160/(s + 320), C = 1/(0.02 s + 1)",
    )
    check.add_argument(
        "--json",
        action="store_true",
        help="print only a JSON object: l1_norm, L, product, satisfied",
    )
    check.set_defaults(handler=_check)


def _filter(args: argparse.Namespace) -> tuple[System, str]:
    """(filter object, description) from the parsed options."""
    if (args.fo_omega is None) != (args.fo_beta is None):
        raise ParameterError("--fo-omega and --fo-beta go together")
    if args.fo_omega is not None:
        if not 0.0 < args.fo_beta < 1.0:
            raise FractionalError(f"--fo-beta must lie in (0, 1), got {args.fo_beta}")
        try:
            from veloce_mj.fractional import charef_first_order
        except ImportError as exc:
            raise FractionalError(
                f"fractional filters need veloce_mj.fractional.charef_first_order ({exc})"
            ) from exc
        approx = charef_first_order(args.fo_beta, args.fo_omega, args.fo_y_db, args.fo_omega_max)
        desc = (
            f"1/(1 + s/{args.fo_omega:g})^{args.fo_beta:g} (Charef, y = {args.fo_y_db:g} dB, "
            f"omega_max = {args.fo_omega_max:g} rad/s, {len(approx.poles)} poles)"
        )
        return approx, desc
    from veloce_mj.design.l1_norm import first_order_filter

    pole = args.filter_pole
    if pole is None:
        pole = EQ_6_16["filter_pole"] if args.thesis_eq616 else TABLE_6_1["filter_pole"]
    return first_order_filter(pole), f"{pole:g}/(s + {pole:g})"


def _check(args: argparse.Namespace) -> int:
    """Run ``veloce l1 check``; returns the exit code."""
    from veloce_mj.design.l1_norm import l1_condition

    base = EQ_6_16 if args.thesis_eq616 else TABLE_6_1
    am = base["am"] if args.am is None else args.am
    b = base["b"] if args.b is None else args.b
    if args.thesis_eq616 and (
        args.am is not None or args.filter_pole is not None or args.fo_omega is not None
    ):
        raise ParameterError(
            "--thesis-eq616 fixes A_m and the filter; drop --am / --filter-pole / --fo-*"
        )
    C, desc = _filter(args)
    result = l1_condition(am, b, C, args.L)
    if args.json:
        print(json.dumps(result.to_dict()))
        return 0
    verdict = "satisfied" if result.satisfied else "NOT satisfied"
    print(f"G(s) = H(s) (1 - C(s)),  H(s) = {b:g}/(s - ({am:g})),  C(s) = {desc}")
    print(f"||G||_L1         = {result.l1_norm:.6f}")
    print(f"L                = {result.L:g}")
    print(f"||G||_L1 * L     = {result.product:.6g}  -> condition {verdict} (needs < 1)")
    if not result.satisfied:  # the thesis' own design fails it: say why, not just that
        print(
            "note: eq 3.30 is sufficient, not necessary (a design that fails it may still track:"
            " the shipped L1-FF scenarios do); the thesis' design fails it with L = theta_max ="
            " 30, its eq 6.16 holds only for L ~ 1 (docs/errata.md, chapter 6)"
        )
    return 0
