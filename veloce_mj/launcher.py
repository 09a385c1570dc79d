"""The ``veloce`` program's first lines: Ctrl-C and SIGTERM held from the first instant.

The console script imports this module before anything else of veloce-mj (the package's own
``__init__`` runs nothing), so its handlers are in place before the command line's imports
(argparse, numpy, MuJoCo and numba take a while to import). Until :func:`veloce_mj.cli.main` has
installed its own handlers inside its error handling, a SIGINT or SIGTERM is only recorded;
``main`` then delivers it there, and the program ends with 130 or 143 and one line on
stderr, never a traceback (``docs/promises.md``). A signal that arrives before this
module's first line falls to the interpreter: SIGTERM's default action ends the process
before any output exists; a SIGINT is CPython's own (death by SIGINT before CPython has
installed its handler; after that, during its ``site`` import or the console script's first
import, CPython's ``KeyboardInterrupt``, with its traceback: no Python program can take the
signal over before its own first line).

Importing this module installs the handlers: only the ``veloce`` program imports it.
"""

from __future__ import annotations

# The C module: ``import signal`` first builds its enums (milliseconds of Python code, during
# which CPython's own handler would raise KeyboardInterrupt into the import).
import _signal

#: The signals recorded before the command line took them over (signal -> frame, in order
#: of first arrival). Its ``__setitem__`` is the handler: C code, called as
#: ``handler(signum, frame)``, installed in the fewest steps after the process's first line.
EARLY: dict[int, object] = {}
_PREVIOUS_SIGINT = _signal.signal(_signal.SIGINT, EARLY.__setitem__)
_signal.signal(_signal.SIGTERM, EARLY.__setitem__)
if _PREVIOUS_SIGINT == _signal.SIG_IGN:  # ignored by the parent: it stays ignored
    _signal.signal(_signal.SIGINT, _signal.SIG_IGN)


def entry() -> None:
    """The ``veloce`` program (:func:`veloce_mj.cli.entry`, with the signals recorded so far)."""
    from veloce_mj.cli import entry as cli_entry

    cli_entry(early=EARLY)  # the dict itself: read once the command's handlers are in place
