"""``veloce identify RUN.mcap``: identify the robot's dynamics from a run's log.

``veloce identify RUN.mcap [--model MJCF] [--friction viscous,coulomb[,passive]] [--out DIR]
[--json] [--validate RUN2.mcap] [--cutoff HZ] [--positions measured|true] [--min-speed V]
[--ordinary]``: least-squares identification of the base inertial parameters of the closed
chain and, when asked, the friction (:mod:`veloce_mj.identification`; the method, filter and
tolerances in ``docs/identification.md``). Writes to DIR (default ``runs/identification``):

* ``identified_model.json``: the parameters file a scenario uses as
  ``[controller] feedforward_model = "identified"``, ``feedforward_params = "FILE"``;
* ``identification.json`` and ``identification.md``: every parameter with its standard
  deviation ``std`` (white residual assumed) and ``std_model_error`` (model error included)
  (and, for a simulated log, its true value and relative error), the torque residuals on
  this run and on the validation run, against the noise floor and the noise estimate, and
  the verdict: ``summary.model_adequate`` (the residual within 1.5x the noise estimate, and
  the validation run's not further above its own) and ``summary.warnings`` (what to try,
  e.g. the friction kind the model lacks). An inadequate model still exits 0: the verdict
  is in the report (:mod:`veloce_mj.identification.adequacy`).

``--json`` prints the JSON report on stdout; otherwise the Markdown. Bad input (a log
without the needed channels, too short, an excitation that leaves parameters
unidentifiable): one line on stderr, exit 2.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from veloce_mj.cli.numbers import nonnegative, positive

DEFAULT_OUT = "runs/identification"


def register(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Add ``identify`` to the ``veloce`` sub-commands."""
    p = subparsers.add_parser(
        "identify",
        help="identify base inertial parameters and friction from a run's log",
        description="Least-squares identification of the closed chain's base inertial "
        "parameters (and friction) from a run's MCAP log; writes the parameters file for "
        'feedforward_model = "identified" and the report.',
    )
    p.add_argument("log", metavar="RUN.mcap", help="the identification run's log")
    p.add_argument(
        "--model", default=None, metavar="MJCF", help="MJCF file [default: models/veloce.xml]"
    )
    p.add_argument(
        "--friction",
        default="",
        metavar="KINDS",
        help="friction to identify, comma-separated: viscous, coulomb (per actuated joint), "
        "passive (the passive hinges' damping, the hardware preset has it) [default: none]",
    )
    p.add_argument(
        "--out", default=DEFAULT_OUT, metavar="DIR", help="output folder [default %(default)s]"
    )
    p.add_argument("--json", action="store_true", help="print only the JSON report")
    p.add_argument("--validate", default=None, metavar="RUN2.mcap", help="a validation run's log")
    p.add_argument(
        "--cutoff",
        type=positive,
        default=None,
        metavar="HZ",
        help="cut-off of the zero-phase Butterworth filter, Hz [default 20]",
    )
    p.add_argument(
        "--positions",
        choices=("measured", "true"),
        default="measured",
        help="joint positions: the encoder's (q_meas) or the simulated state (q) "
        "[default %(default)s]",
    )
    p.add_argument(
        "--min-speed",
        type=nonnegative,
        default=None,
        metavar="RAD_S",
        help="leave out rows of joints slower than this, rad/s [default 0.3]",
    )
    p.add_argument(
        "--ordinary", action="store_true", help="ordinary least squares (default: weighted)"
    )
    p.set_defaults(handler=_identify)


def _options(args: argparse.Namespace) -> object:
    from dataclasses import replace

    from veloce_mj.identification import IdentificationOptions, SignalOptions, parse_kinds

    opts = IdentificationOptions(
        friction=parse_kinds(args.friction),
        weighted=not args.ordinary,
        positions=args.positions,
    )
    if args.cutoff is not None:
        opts = replace(opts, signals=SignalOptions(cutoff_hz=args.cutoff))
    if args.min_speed is not None:
        opts = replace(opts, min_speed=args.min_speed)
    return opts


def _identify(args: argparse.Namespace) -> int:
    from veloce_mj.dynamics import identified_parameters as parameters_file
    from veloce_mj.errors import OutputError
    from veloce_mj.identification import IdentificationOptions, identify_log
    from veloce_mj.outputs.manifest import warn_if_changed

    opts = _options(args)
    assert isinstance(opts, IdentificationOptions)
    warn_if_changed(args.log, args.validate)
    result = identify_log(args.log, opts, model_path=args.model, validation=args.validate)
    out = Path(args.out)
    try:
        out.mkdir(parents=True, exist_ok=True)
        params_path = parameters_file.write(out / parameters_file.FILE_NAME, result.parameters)
        result.report.parameters_file = str(params_path)
        report = result.report.to_json()
        (out / "identification.json").write_text(json.dumps(report, indent=1) + "\n")
        markdown = result.report.markdown()
        (out / "identification.md").write_text(markdown)
    except OSError as exc:
        raise OutputError(f"cannot write to output folder {out}: {exc.strerror or exc}") from None
    if args.json:
        print(json.dumps(report, indent=1))
    else:
        print(markdown, end="")
        print(f"\nwrote {params_path}, {out / 'identification.json'}, {out / 'identification.md'}")
    return 0
