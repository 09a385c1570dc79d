"""Holding Ctrl-C (SIGINT) while a log file is finalized, and delivering it afterwards.

A Ctrl-C that lands while the MCAP summary is written would leave a file without its index;
:func:`sigint_deferred` records the signal instead and raises :class:`KeyboardInterrupt`
once the block is done.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator


@contextlib.contextmanager
def sigint_deferred() -> Iterator[None]:
    """Hold Ctrl-C during the ``with`` block; re-raise it as ``KeyboardInterrupt`` after.

    Only the main thread of the main interpreter can install signal handlers; elsewhere the
    block runs unprotected (a Ctrl-C there reaches the main thread anyway).

    Raises
    ------
    KeyboardInterrupt
        After the block, if a SIGINT arrived during it.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    got: list[int] = []
    try:
        previous = signal.signal(signal.SIGINT, lambda s, f: got.append(s))
    except ValueError:  # not the main interpreter
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
        if got:
            raise KeyboardInterrupt
