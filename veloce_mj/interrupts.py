"""Holding Ctrl-C (SIGINT) and SIGTERM while code that must not be interrupted runs.

Numba's compiler and the MuJoCo callbacks it reaches run Python code where an exception
raised by a signal handler is swallowed ("Exception ignored") or turned into another error,
so the run would go on, or fail with a wrong message. :func:`signals_deferred` records the
signals instead and, after the block, hands each to the handler that was installed before
(Python's for SIGINT: ``KeyboardInterrupt``; the CLI's for SIGTERM: exit 143).

A block that makes such calls in a loop (the engine's chunks) holds the signals only inside
them: ``with signals_deferred(holding=False) as hold`` installs the handlers once (installing
and restoring them around every chunk would add system calls to each one), delivers a signal at
once while ``hold.holding`` is false (a Ctrl-C still interrupts a live run's pacing sleep),
and ``with hold.held():`` around each call holds the signals that arrive in it until it
returns.

A child process starts with its parent's handlers (a forked worker: the CLI's SIGTERM
handler, Python's KeyboardInterrupt) and runs Python code before it can set its own (fork
hooks, CPython's start-up), where a signal would raise into that code and print its
traceback. :func:`blocked_for_children` blocks the signals in the thread that starts
children; a child inherits the mask, sets its dispositions, then calls :func:`unblock`
(what arrived meanwhile is then handled by the child's own choice; the parent gets its
signals when the block ends).
"""

from __future__ import annotations

import contextlib
import os
import signal
import threading
from collections.abc import Iterator
from typing import Any

DEFERRED = (signal.SIGINT, signal.SIGTERM)


@contextlib.contextmanager
def blocked_for_children(signals: tuple[signal.Signals, ...] = DEFERRED) -> Iterator[None]:
    """Block ``signals`` in this thread while the block starts child processes (module
    docstring); restore the mask after it (pending signals are then delivered here)."""
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, signals)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)


def unblock(signals: tuple[signal.Signals, ...] = DEFERRED) -> None:
    """In a child started under :func:`blocked_for_children`, once its handlers are set."""
    signal.pthread_sigmask(signal.SIG_UNBLOCK, signals)


@contextlib.contextmanager
def signals_deferred(
    signals: tuple[signal.Signals, ...] = DEFERRED, *, holding: bool = True
) -> Iterator[Hold]:
    """Hold ``signals`` during the ``with`` block (``holding``; else only within the
    block's ``hold.held()`` blocks); deliver them after it, in arrival order.

    Only the main thread can install handlers; elsewhere the block runs unprotected.
    """
    hold = Hold(signals, holding)
    try:
        yield hold
    finally:
        hold.release()


class Hold:
    """The handlers of ``signals`` replaced by :meth:`_on_signal` until :meth:`release`:
    a signal is kept while :attr:`holding`, else handed at once to the handler it replaced."""

    def __init__(self, signals: tuple[signal.Signals, ...], holding: bool = True) -> None:
        self.holding = holding
        self.got: list[int] = []
        self.previous: dict[signal.Signals, Any] = {}  # the handlers replaced
        self.installed = False
        if threading.current_thread() is not threading.main_thread():
            return
        self.installed = True
        try:
            for sig in signals:
                self.previous[sig] = signal.signal(sig, self._on_signal)
        except ValueError:  # not the main interpreter
            self._restore()

    def _on_signal(self, number: int, frame: object) -> None:
        self.got.append(number)
        if not self.holding:
            self.deliver()

    @contextlib.contextmanager
    def held(self) -> Iterator[None]:
        """Hold the signals within the block, deliver them when it ends."""
        outer, self.holding = self.holding, True
        try:
            yield
        finally:
            self.holding = outer
            if not outer:
                self.deliver()

    def deliver(self) -> None:
        """Hand each signal kept so far to the handler it replaced (once each, in arrival
        order): Python's for SIGINT raises KeyboardInterrupt; for a default action every
        handler is restored first."""
        got, self.got = self.got, []
        for number in dict.fromkeys(got):
            handler = self.previous.get(signal.Signals(number), signal.SIG_DFL)
            if callable(handler):
                handler(number, None)  # raises (KeyboardInterrupt, Terminated, ...)
            elif handler == signal.SIG_DFL:
                self._restore()
                os.kill(os.getpid(), number)  # the default action, now that it is restored

    def _restore(self) -> None:
        if self.installed:
            self.installed = False
            for sig, handler in self.previous.items():
                signal.signal(sig, handler)

    def release(self) -> None:
        """Restore the handlers, then deliver what is still kept (a second call does
        nothing more)."""
        self._restore()
        self.deliver()
