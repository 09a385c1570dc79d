"""``veloce fractional``: Bode figures of thesis chapter 4 and the integrator step check.

Sub-commands:

* ``bode [--out DIR]``: thesis Figs 4.2-4.4 (Table 4.1) and Fig 6.8 as PNG files, exact fractional
  response (dashed) over the Charef approximation, magnitude and phase; prints each file with the
  worst magnitude/phase error of each curve over its design band.
* ``step [--out DIR] [--beta 0.8 --dt 1e-3 1e-4 ...]``: unit step through the ZOH-discretized
  Charef integrator against ``t^beta/Gamma(1+beta)``; PNG plus the max relative error.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import TYPE_CHECKING

from veloce_mj.errors import OutputError

if TYPE_CHECKING:
    from veloce_mj.fractional.approximation import ZPKApproximation

__all__ = ["register"]


def _out_dir(path: str) -> Path:
    out = Path(path)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"cannot create output directory {out}: {exc.strerror}") from None
    if not out.is_dir():
        raise OutputError(f"output path {out} is not a directory")
    return out


def _band_errors(approx: ZPKApproximation) -> tuple[float, float]:
    """Worst magnitude error (dB, vs the exact target) and phase error (deg, vs the fractional
    function the rational one fits: for the integrator K_I/(1 + s/omega_c)^beta) over band."""
    import numpy as np  # here, so that building the parser does not import numpy

    lo, hi = approx.band
    lo = lo if lo > 0 else hi * 1e-6
    w = np.logspace(np.log10(lo), np.log10(hi), 2000)
    fit = getattr(approx, "fractional_response", approx.exact_response)(w)
    phase = np.degrees(np.angle(approx.frequency_response(w) / fit))
    return float(np.max(np.abs(approx.error_db(w)))), float(np.max(np.abs(phase)))


def _cmd_bode(args: argparse.Namespace) -> int:
    from veloce_mj.fractional.plots import save_bode_case
    from veloce_mj.fractional.studies import thesis_bode_cases

    out = _out_dir(args.out)
    figures = []
    for case in thesis_bode_cases():
        path = save_bode_case(case, out)
        curves = []
        if not args.json:
            print(f"{path}  ({case.title})")
        for curve in case.curves:
            mag, phase = _band_errors(curve.approximation)
            lo, hi = curve.approximation.band
            n = curve.approximation.n_sections
            curves.append(
                {
                    "label": curve.label,
                    "poles": n,
                    "band_rad_s": [lo, hi],
                    "max_magnitude_error_db": mag,
                    "max_phase_error_deg": phase,
                }
            )
            if not args.json:
                print(
                    f"    {curve.label:32s} {n:3d} poles  band "
                    f"[{lo:g}, {hi:g}] rad/s: |error| <= {mag:.3f} dB, {phase:.2f} deg"
                )
        figures.append({"file": str(path), "title": case.title, "curves": curves})
    if args.json:
        print(json.dumps({"out": str(out), "figures": figures}, indent=2))
        return 0
    print(
        "integrator: magnitude error against omega^-beta (the corner's y dB at omega_min), "
        "phase error against K_I/(1+s/omega_c)^beta (add beta*atan(omega_c/omega) for 1/s^beta)"
    )
    return 0


def _cmd_step(args: argparse.Namespace) -> int:
    from veloce_mj.fractional.plots import save_step_figure
    from veloce_mj.fractional.studies import integrator_step_study

    out = _out_dir(args.out)
    studies = [
        integrator_step_study(
            args.beta,
            args.y_db,
            args.omega_min,
            args.omega_max,
            dt,
            t_end=args.t_end,
            t_min=args.t_min,
        )
        for dt in args.dt
    ]
    path = save_step_figure(studies, args.beta, out / f"integrator_step_beta{args.beta:g}.png")
    if args.json:
        doc = {
            "file": str(path),
            "beta": args.beta,
            "y_db": args.y_db,
            "band_rad_s": [args.omega_min, args.omega_max],
            "poles": studies[0].n_sections,
            "runs": [
                {
                    "dt_s": st.dt,
                    "max_relative_error_fraction": st.max_rel_error,
                    "t_at_max_s": st.t_at_max,
                    "window_s": [st.t_min, args.t_end],
                }
                for st in studies
            ],
        }
        print(json.dumps(doc, indent=2))
        return 0
    print(
        f"1/s^{args.beta:g}, y = {args.y_db:g} dB, band [{args.omega_min:g}, "
        f"{args.omega_max:g}] rad/s, {studies[0].n_sections} poles"
    )
    for st in studies:
        print(
            f"  dt = {st.dt:g} s: max relative error vs t^beta/Gamma(1+beta) over "
            f"[{st.t_min:g}, {args.t_end:g}] s = {100.0 * st.max_rel_error:.4f} % "
            f"(at t = {st.t_at_max:.4g} s)"
        )
    print(path)
    return 0


def register(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Add the ``fractional`` command group (``bode``, ``step``) to ``subparsers``."""
    parser = subparsers.add_parser(
        "fractional",
        help="fractional-order approximations: Bode figures, step check",
        description=__doc__.splitlines()[0],
    )
    sub = parser.add_subparsers(dest="fractional_command", required=True)

    bode = sub.add_parser("bode", help="thesis Figs 4.2-4.4 and 6.8 as PNG files")
    bode.add_argument(
        "--out",
        default="runs/fractional-bode",
        metavar="DIR",
        help="output directory (default: runs/fractional-bode)",
    )
    bode.add_argument("--json", action="store_true", help="print the figures and errors as JSON")
    bode.set_defaults(handler=_cmd_bode)

    step = sub.add_parser("step", help="discretized integrator step vs t^beta/Gamma(1+beta)")
    step.add_argument(
        "--out",
        default="runs/fractional-step",
        metavar="DIR",
        help="output directory (default: runs/fractional-step)",
    )
    step.add_argument("--beta", type=float, default=0.8, help="order (default 0.8)")
    step.add_argument("--y-db", type=float, default=1.0, help="Charef error y, dB (default 1)")
    step.add_argument(
        "--omega-min",
        type=float,
        default=1e-3,
        help="lower band edge, rad/s (default 1e-3: a 10 s run)",
    )
    step.add_argument(
        "--omega-max",
        type=float,
        default=3000.0,
        help="upper design frequency, rad/s, <= pi/dt (default 3000)",
    )
    step.add_argument(
        "--dt",
        type=float,
        nargs="+",
        default=[1e-3, 1e-4],
        help="sampling periods, s (default 1e-3 1e-4)",
    )
    step.add_argument("--t-end", type=float, default=10.0, help="run length, s (default 10)")
    step.add_argument(
        "--t-min", type=float, default=0.01, help="start of the error window, s (default 0.01)"
    )
    step.add_argument("--json", action="store_true", help="print the file and errors as JSON")
    step.set_defaults(handler=_cmd_step)
