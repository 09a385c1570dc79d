"""The `veloce` command line: the only place that parses argv and sets exit codes.

Exit codes: 0 success; 2 bad input (:class:`~veloce_mj.errors.VeloceError`); 3 the simulation
diverged (:class:`~veloce_mj.errors.DivergenceError`, outputs kept); 1 anything else (a bug:
the traceback is printed only with ``--debug``); 130 interrupted by Ctrl-C, 143 terminated by
SIGTERM (both keep the outputs).

Each sub-command group lives in its own module of this package exposing
``register(subparsers)``; handlers receive the parsed namespace and return an exit code.
Building the parser imports only those modules: each imports what its command needs (numpy,
MuJoCo, Pinocchio, numba, matplotlib) inside its handler, so ``veloce --help`` and light
commands do not pay for them (tests/test_plots.py checks it).
"""

from __future__ import annotations

import argparse
import errno
import functools
import importlib
import re
import signal
import sys
from collections.abc import Collection
from typing import Any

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
    "league",
    "l1",
    "workspace",
    "bench",
    "identify",
    "design",
    "render",
    "view",
]


class VersionAction(argparse.Action):
    """``--version``: print ``veloce X.Y.Z`` on stdout and exit 0, as argparse's
    ``action="version"`` does, but read the installed metadata
    (:func:`veloce_mj.resources.version`) only when the option is given, not each time the
    parser is built."""

    def __init__(
        self,
        option_strings: list[str],
        dest: str = argparse.SUPPRESS,
        default: str = argparse.SUPPRESS,
        help: str = "print the version and exit",
    ) -> None:
        super().__init__(option_strings, dest=dest, default=default, nargs=0, help=help)

    def __call__(
        self,
        parser: argparse.ArgumentParser,
        namespace: argparse.Namespace,
        values: object,
        option_string: str | None = None,
    ) -> None:
        from veloce_mj.resources import version

        print(f"{parser.prog} {version()}")
        parser.exit()


def build_parser() -> argparse.ArgumentParser:
    """The ``veloce`` parser: ``--debug``, ``--version`` and every sub-command of
    :data:`COMMAND_MODULES`.

    Returns
    -------
    argparse.ArgumentParser
        The parser; each sub-command's namespace carries its ``handler``.
    """
    parser = argparse.ArgumentParser(prog="veloce", description=__doc__.splitlines()[0])
    parser.add_argument("--debug", action="store_true", help="print tracebacks of internal errors")
    parser.add_argument("--version", action=VersionAction)
    sub = parser.add_subparsers(dest="command", required=True)
    for name in COMMAND_MODULES:
        importlib.import_module(f"veloce_mj.cli.{name}").register(sub)
    for p in [parser, *sub.choices.values()]:
        accept_negative_numbers(p)
    return parser


#: An argument starting with "-" and a digit (or ".digit") is a value, never an option:
#: argparse alone takes "-6.5e-1" or "-100:1000" for an unknown option.
NEGATIVE_VALUE = re.compile(r"^-\.?\d")


def accept_negative_numbers(parser: argparse.ArgumentParser) -> None:
    """Let a parser read ``-6.5e-1``, ``-1e3`` and ``-100:1000`` as values.

    Parameters
    ----------
    parser : argparse.ArgumentParser
        The parser; its sub-parsers too (no option of the CLI starts with a digit).
    """
    parser._negative_number_matcher = NEGATIVE_VALUE  # the matcher argparse consults
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for child in action.choices.values():
                accept_negative_numbers(child)


class Terminated(KeyboardInterrupt):
    """SIGTERM, delivered like Ctrl-C (the engine keeps its outputs), ending in exit 143."""


#: The signals the command received (SIGINT, SIGTERM), in arrival order. Kept where the
#: exception its handler raised was swallowed (Python ignores exceptions raised in a weakref
#: callback or a ``__del__``, and CPython's import machinery runs such callbacks), so that
#: no signal is lost: the command then still ends with 130 / 143.
_RECEIVED: list[int] = []


def _on_signal(signum: int, frame: object) -> None:
    _RECEIVED.append(signum)
    raise Terminated if signum == signal.SIGTERM else KeyboardInterrupt


def _terminated() -> bool:
    return signal.SIGTERM in _RECEIVED


def install_handlers() -> dict[int, Any]:
    """Install the command's handlers (:func:`_on_signal`).

    SIGTERM (``kill``, a scheduler's stop) ends the command like Ctrl-C, with exit 143;
    Ctrl-C raises KeyboardInterrupt, unless the parent made the process ignore it (a
    background job of a shell script), as Python does.

    Returns
    -------
    dict
        The handlers replaced, by signal (none off the main thread).
    """
    import threading

    if threading.current_thread() is not threading.main_thread():
        return {}
    wanted = [signal.SIGTERM]
    if signal.getsignal(signal.SIGINT) != signal.SIG_IGN:
        wanted.append(signal.SIGINT)
    return {sig: signal.signal(sig, _on_signal) for sig in wanted}


def deliver_early(early: Collection[int]) -> None:
    """Deliver the first of the signals recorded by :mod:`veloce_mj.launcher`.

    Parameters
    ----------
    early : collection of int
        The signals recorded, in order of arrival (nothing happens when empty).

    Raises
    ------
    Terminated
        The first was SIGTERM.
    KeyboardInterrupt
        The first was SIGINT.
    """
    for signum in early:
        _on_signal(signum, None)


def main(argv: list[str] | None = None, early: Collection[int] | None = None) -> int:
    """Run one command line.

    The SIGTERM and SIGINT handlers are installed for the command only (a caller embedding
    ``main``, a test for instance, gets its own handlers back).

    Parameters
    ----------
    argv : list of str, optional
        The arguments (default ``sys.argv[1:]``).
    early : collection of int, optional
        Signals recorded before (the ``veloce`` program's, :mod:`veloce_mj.launcher`),
        delivered first; read once the handlers are in place, so a signal recorded until
        then is not missed.

    Returns
    -------
    int
        The exit code (module docstring).
    """
    _RECEIVED.clear()
    previous = install_handlers()
    previous_hook = sys.unraisablehook
    sys.unraisablehook = functools.partial(_quiet_signal_exceptions, previous_hook)
    try:
        code = _main(argv, () if early is None else early)  # not `or`: an empty dict fills later
        if _RECEIVED and code == 0:  # its exception was swallowed: the command ran on
            print(_interruption_message(), file=sys.stderr)
    except KeyboardInterrupt:  # between the command's end and here
        code = 130
    finally:
        sys.unraisablehook = previous_hook
        for sig, handler in previous.items():
            if handler is not None:  # None: set outside Python, nothing to restore to
                signal.signal(sig, handler)
    if _RECEIVED and code in (0, 130):
        return 143 if _terminated() else 130
    return code


def _quiet_signal_exceptions(hook: Any, unraisable: Any) -> None:
    """``sys.unraisablehook`` while the command runs: a signal's exception that Python
    swallowed (:data:`_RECEIVED`) is not printed, since the command honours the signal when
    it ends; anything else goes to ``hook``."""
    if isinstance(unraisable.exc_value, KeyboardInterrupt) and _RECEIVED:
        return
    hook(unraisable)


def _interruption_message() -> str:
    return "veloce: terminated" if _terminated() else "veloce: interrupted"


def entry(early: Collection[int] | None = None) -> None:
    """The ``veloce`` program: :func:`main`, then exit with its code.

    After an interruption (130, 143) the process leaves at once (``os._exit``, streams
    flushed): every output is closed by then and the worker pools are stopped, and the
    interpreter's own shutdown could otherwise still meet the interrupt (a sweep interrupted
    while starting its workers then died by SIGINT, exit -2).

    Parameters
    ----------
    early : collection of int, optional
        The signals the launcher recorded (:func:`main`).
    """
    import os

    from veloce_mj.cli import garbage

    garbage.own_process()
    try:
        code = main(early=early)
    except KeyboardInterrupt:  # a signal while main restored the handlers
        code = 143 if _terminated() else 130
    finally:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
    if code in (130, 143):
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)
    garbage.freeze_for_exit()  # the interpreter's last collections would find nothing
    sys.exit(code)


def _main(argv: list[str] | None, early: Collection[int]) -> int:
    debug = "--debug" in (sys.argv[1:] if argv is None else argv)
    try:
        deliver_early(early)
        parser = build_parser()
        args = parser.parse_args(argv)
        debug = bool(args.debug)
        return int(args.handler(args) or 0)
    except BrokenPipeError:  # the reader left (``veloce scenarios | head``): as Unix tools do
        _drop_stdout()
        return 0
    except DivergenceError as exc:
        print(f"veloce: error: {exc}", file=sys.stderr)
        return 3
    except VeloceError as exc:
        print(f"veloce: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(_interruption_message(), file=sys.stderr)
        return 130
    except OSError as exc:
        if exc.errno not in _STORAGE_ERRORS | _PATH_ERRORS:
            return _internal_error(exc, debug)
        # the machine's storage refused an output (a full disk, a quota, a read-only
        # filesystem), or a path given cannot name a file there (too long, through a file,
        # not allowed): the user's environment, not a bug; the file is named
        where = f" {exc.filename}" if exc.filename else ""
        verb = "write" if exc.errno in _STORAGE_ERRORS else "use"
        print(f"veloce: error: cannot {verb}{where}: {exc.strerror or exc}", file=sys.stderr)
        return 2
    except Exception as exc:
        return _internal_error(exc, debug)


#: ``errno`` values of a storage that refuses to be written (full disk, quota, read-only).
_STORAGE_ERRORS = frozenset({errno.ENOSPC, errno.EDQUOT, errno.EROFS})
#: ``errno`` values of a path that cannot name a usable file (too long for the system,
#: through a file, a loop of links, permissions).
_PATH_ERRORS = frozenset(
    {errno.ENAMETOOLONG, errno.ENOTDIR, errno.EISDIR, errno.ELOOP, errno.EACCES, errno.EPERM}
)


def _internal_error(exc: BaseException, debug: bool) -> int:
    """A bug: one line unless ``--debug`` (then the traceback); exit 1. Unless a signal came:
    then its KeyboardInterrupt was turned into this error by a library (a C extension's
    import interrupted ends in ``ImportError: initialization failed``), and the command
    ends as interrupted (130; 143 for SIGTERM, :func:`main`)."""
    if _RECEIVED:
        print(_interruption_message(), file=sys.stderr)
        return 130
    if debug:
        import traceback

        traceback.print_exception(exc)
    else:
        print(
            f"veloce: internal error: {type(exc).__name__}: {exc} (rerun with --debug)",
            file=sys.stderr,
        )
    return 1


def _drop_stdout() -> None:
    """Point stdout at the null device, so that the interpreter's final flush of a closed
    pipe raises nothing (Python's documented recipe for SIGPIPE)."""
    import os

    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):  # no file descriptor behind stdout (tests): nothing to do
        pass


if __name__ == "__main__":
    entry()
