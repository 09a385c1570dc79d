"""Holding Ctrl-C (SIGINT) and SIGTERM while code that must not be interrupted runs.

Numba's compiler and the MuJoCo callbacks it reaches run Python code where an exception
raised by a signal handler is swallowed ("Exception ignored") or turned into another error,
so the run would go on, or fail with a wrong message. :func:`signals_deferred` records the
signals instead and, after the block, hands each to the handler that was installed before
(Python's for SIGINT: ``KeyboardInterrupt``; the CLI's for SIGTERM: exit 143).

A block that makes many such calls in a loop (the engine's chunks) holds the signals once
and calls the checkpoint that the ``with`` statement gives at its safe points, which
delivers what arrived so far: installing and restoring the handlers around every chunk
would cost 18 us each time (4 ms of a 10.5 s PD-FF run, 1 % of its loop).
"""

from __future__ import annotations

import contextlib
import os
import signal
import threading
from collections.abc import Callable, Iterator
from typing import Any

DEFERRED = (signal.SIGINT, signal.SIGTERM)


@contextlib.contextmanager
def signals_deferred(
    signals: tuple[signal.Signals, ...] = DEFERRED,
) -> Iterator[Callable[[], None]]:
    """Hold ``signals`` during the ``with`` block; deliver them after it, in arrival order.

    The block gets a checkpoint: calling it delivers the signals held so far (raising, e.g.
    ``KeyboardInterrupt``, out of the block) and ends the hold; without any it does nothing.
    Only the main thread can install handlers; elsewhere the block runs unprotected.
    """
    hold = _Hold(signals)
    try:
        yield hold.checkpoint
    finally:
        hold.release()


class _Hold:
    """The handlers of ``signals`` replaced by a recorder until :meth:`release`."""

    def __init__(self, signals: tuple[signal.Signals, ...]) -> None:
        self.got: list[int] = []
        self.previous: dict[signal.Signals, Any] = {}
        if threading.current_thread() is not threading.main_thread():
            return
        try:
            for sig in signals:
                self.previous[sig] = signal.signal(sig, lambda s, f: self.got.append(s))
        except ValueError:  # not the main interpreter
            self._restore()

    def checkpoint(self) -> None:
        """Deliver the signals held so far (and end the hold), if any arrived."""
        if self.got:
            self.release()

    def _restore(self) -> dict[signal.Signals, Any]:
        previous, self.previous = self.previous, {}
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        return previous

    def release(self) -> None:
        """Restore the handlers, then hand each held signal to its own (once each, in
        arrival order); a second call does nothing."""
        previous = self._restore()
        got, self.got = self.got, []
        for number in dict.fromkeys(got):
            handler = previous.get(signal.Signals(number))
            if callable(handler):
                handler(number, None)  # raises (KeyboardInterrupt, Terminated, ...)
            elif handler == signal.SIG_DFL:
                os.kill(os.getpid(), number)  # the default action, now that it is restored
