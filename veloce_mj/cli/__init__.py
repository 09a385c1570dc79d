"""The `veloce` command line: the only place that parses argv and sets exit codes.

Exit codes: 0 success; 2 bad input (:class:`~veloce_mj.errors.VeloceError`); 3 the simulation
diverged (:class:`~veloce_mj.errors.DivergenceError`, outputs kept); 1 anything else (a bug:
the traceback is printed only with ``--debug``); 130 interrupted by Ctrl-C.

Each sub-command group lives in its own module of this package exposing
``register(subparsers)``; handlers receive the parsed namespace and return an exit code.
Building the parser imports only those modules: each imports what its command needs (numpy,
MuJoCo, Pinocchio, numba, matplotlib) inside its handler, so ``veloce --help`` and light
commands do not pay for them (tests/test_plots.py checks it).
"""

from __future__ import annotations

import argparse
import importlib
import sys

from veloce_mj.errors import DivergenceError, VeloceError

#: Sub-command modules, in help order.
COMMAND_MODULES = [
    "kinematics",
    "dynamics",
    "fractional",
    "run",
    "scenarios",
    "replay",
    "report",
    "tune",
    "sweep",
    "l1",
    "workspace",
    "bench",
]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="veloce", description=__doc__.splitlines()[0])
    parser.add_argument("--debug", action="store_true", help="print tracebacks of internal errors")
    sub = parser.add_subparsers(dest="command", required=True)
    for name in COMMAND_MODULES:
        importlib.import_module(f"veloce_mj.cli.{name}").register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.handler(args) or 0)
    except DivergenceError as exc:
        print(f"veloce: error: {exc}", file=sys.stderr)
        return 3
    except VeloceError as exc:
        print(f"veloce: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("veloce: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # a bug: one line unless --debug
        if args.debug:
            import traceback

            traceback.print_exc()
        else:
            print(
                f"veloce: internal error: {type(exc).__name__}: {exc} (rerun with --debug)",
                file=sys.stderr,
            )
        return 1


if __name__ == "__main__":
    sys.exit(main())
