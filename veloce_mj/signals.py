"""Holding Ctrl-C (SIGINT) and SIGTERM while code that must not be interrupted runs.

Numba's compiler and the MuJoCo callbacks it reaches run Python code where an exception
raised by a signal handler is swallowed ("Exception ignored") or turned into another error,
so the run would go on, or fail with a wrong message. :func:`signals_deferred` records the
signals instead and, after the block, hands each to the handler that was installed before
(Python's for SIGINT: ``KeyboardInterrupt``; the CLI's for SIGTERM: exit 143).
"""

from __future__ import annotations

import contextlib
import os
import signal
import threading
from collections.abc import Iterator

DEFERRED = (signal.SIGINT, signal.SIGTERM)


@contextlib.contextmanager
def signals_deferred(signals: tuple[signal.Signals, ...] = DEFERRED) -> Iterator[None]:
    """Hold ``signals`` during the ``with`` block; deliver them after it, in arrival order.

    Only the main thread can install handlers; elsewhere the block runs unprotected.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    got: list[int] = []
    previous = {}
    try:
        for sig in signals:
            previous[sig] = signal.signal(sig, lambda s, f: got.append(s))
    except ValueError:  # not the main interpreter
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        yield
        return
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        for number in dict.fromkeys(got):  # each once, in arrival order
            handler = previous[signal.Signals(number)]
            if callable(handler):
                handler(number, None)  # raises (KeyboardInterrupt, Terminated, ...)
            elif handler == signal.SIG_DFL:
                os.kill(os.getpid(), number)  # the default action, now that it is restored
