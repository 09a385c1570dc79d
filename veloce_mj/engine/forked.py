"""A result computed in a forked copy of this process while this one goes on.

A run whose feed-forward is not cached has two independent pieces of single-threaded work
before its first tick: the feed-forward (the nominal model along the whole trajectory) and
the compilation of its loop (numba holds the interpreter's lock while it compiles, so a
thread would share one core with it). :class:`ForkedArray` computes the first in a copy of
the process forked at the call, which sends the array back through a pipe in
``numpy.save``'s format; the caller compiles meanwhile and collects it with
:meth:`ForkedArray.result`. :class:`ForkedValue` sends any picklable value (compiled
kernels, :mod:`veloce_mj.engine.split_compile`; a queue of tasks,
:mod:`veloce_mj.engine.shared_queue`).

The copy runs the same code on the same data as the caller would, so the array is the
same, bit for bit. Whatever goes wrong in it (an exception, a signal, a platform without
``fork``), :meth:`ForkedArray.result` computes the array in the caller: an error is raised
where it always was, with its own message and traceback. The copy leaves with
``os._exit`` (never the parent's exit handlers or buffered output), takes the default
action on SIGINT and SIGTERM unless asked to keep the caller's (it holds nothing to save),
and on Linux is killed when its parent dies (``PR_SET_PDEATHSIG``), so no copy outlives a
killed run.
"""

from __future__ import annotations

import io
import os
import signal
import sys
import warnings
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ["ForkedArray", "ForkedValue", "can_fork"]


def can_fork() -> bool:
    """Whether this platform forks a copy of a process safely for :class:`ForkedArray`
    (Linux: macOS's system libraries are not safe in a forked copy of a process that
    has used them).

    Returns
    -------
    bool
        True on Linux.
    """
    return sys.platform.startswith("linux") and hasattr(os, "fork")


def _die_with_parent(parent: int) -> None:
    """Have the kernel kill this process when its parent dies (Linux), and leave now if
    the parent already has."""
    import ctypes

    pr_set_pdeathsig = 1
    try:
        ctypes.CDLL(None, use_errno=True).prctl(pr_set_pdeathsig, int(signal.SIGKILL))
    except (OSError, AttributeError):  # no prctl: the parent's cancel() still kills it
        pass
    if os.getppid() != parent:
        os._exit(1)


class ForkedValue:
    """``compute()`` run in a forked copy of this process (module docstring), its value
    sent back pickled.

    Parameters
    ----------
    compute : callable
        Returns the value (picklable); called in the copy, and in the caller when the copy
        gives none.
    fork : bool, optional
        Compute in a copy (when :func:`can_fork`); False: no copy, :meth:`result` returns
        the fallback.
    fallback : callable, optional
        What :meth:`result` returns when the copy gives no value (default: ``compute()``,
        called in the caller).
    nice : int, optional
        The copy's niceness increment (``os.nice``): work that is not needed first yields
        the cores to work that is.
    keep_signals : bool, optional
        The copy keeps this process's SIGINT and SIGTERM dispositions (a process that
        ignores a Ctrl-C has a copy that does too); default: their default actions.
    """

    def __init__(
        self,
        compute: Callable[[], Any],
        fork: bool = True,
        fallback: Callable[[], Any] | None = None,
        nice: int = 0,
        keep_signals: bool = False,
    ) -> None:
        self._compute = compute
        self._fallback = compute if fallback is None else fallback
        self._nice = nice
        self._keep_signals = keep_signals
        self._pid: int | None = None
        self._read: int | None = None
        if fork and can_fork():
            self._start()

    @property
    def forked(self) -> bool:
        """Whether a copy is computing the array."""
        return self._pid is not None

    def _start(self) -> None:
        parent = os.getpid()
        read, write = os.pipe()
        with warnings.catch_warnings():
            # Python >= 3.12 warns when the process has threads (OpenBLAS's pool counts):
            # the copy takes no lock another thread may hold (it computes with numpy, whose
            # OpenBLAS re-initializes its pool in a forked process, and leaves by _exit)
            warnings.filterwarnings(
                "ignore", "This process .* is multi-threaded", DeprecationWarning
            )
            pid = os.fork()
        if pid == 0:  # the copy: compute, send, leave without the parent's exit handlers
            code = 1
            try:
                os.close(read)
                if not self._keep_signals:
                    signal.signal(signal.SIGINT, signal.SIG_DFL)
                    signal.signal(signal.SIGTERM, signal.SIG_DFL)
                _die_with_parent(parent)
                if self._nice > 0:
                    os.nice(self._nice)
                data = self._encode(self._compute())
                with os.fdopen(write, "wb") as pipe:
                    pipe.write(data)
                code = 0
            except BaseException:  # the parent computes it again and raises
                pass
            finally:
                os._exit(code)
        os.close(write)
        self._pid, self._read = pid, read

    @staticmethod
    def _encode(value: Any) -> bytes:
        import pickle

        return pickle.dumps(value, protocol=pickle.HIGHEST_PROTOCOL)

    @staticmethod
    def _decode(data: bytes) -> Any:
        import pickle

        return pickle.loads(data)  # noqa: S301 - this process's own copy wrote it

    def result(self) -> Any:
        """The value: the copy's when it sent one (waiting for it), else computed here.

        Returns
        -------
        object
            What ``compute()`` returns.
        """
        if self._pid is not None:
            try:
                found, value = self._collect()
            except BaseException:  # a Ctrl-C while waiting: no copy left behind
                self.cancel()
                raise
            if found:
                return value
        return self._fallback()

    def _collect(self) -> tuple[bool, Any]:
        assert self._pid is not None and self._read is not None
        with os.fdopen(self._read, "rb") as pipe:
            self._read = None
            data = pipe.read()
        _, status = os.waitpid(self._pid, 0)
        self._pid = None
        if not data or not os.WIFEXITED(status) or os.WEXITSTATUS(status) != 0:
            return False, None
        return True, self._decode(data)

    def cancel(self) -> None:
        """Stop the copy (if any) and reap it; :meth:`result` then computes here."""
        if self._read is not None:
            os.close(self._read)
            self._read = None
        if self._pid is not None:
            try:
                os.kill(self._pid, signal.SIGKILL)
            except ProcessLookupError:  # pragma: no cover - already reaped elsewhere
                pass
            os.waitpid(self._pid, 0)
            self._pid = None


class ForkedArray(ForkedValue):
    """An array computed in a forked copy of this process (module docstring), sent back in
    ``numpy.save``'s format (no pickle).

    Parameters
    ----------
    compute : callable
        Returns the array (any shape and numeric dtype); called in the copy, and in the
        caller when the copy gives no array.
    fork : bool, optional
        Compute in a copy (when :func:`can_fork`); False computes in :meth:`result`.
    nice : int, optional
        As :class:`ForkedValue`'s.
    """

    def __init__(
        self, compute: Callable[[], NDArray[Any]], fork: bool = True, nice: int = 0
    ) -> None:
        super().__init__(compute, fork, nice=nice)

    @staticmethod
    def _encode(value: Any) -> bytes:
        buffer = io.BytesIO()  # np.save writes a real file with tofile (seeks)
        np.save(buffer, np.ascontiguousarray(value), allow_pickle=False)
        return buffer.getvalue()

    @staticmethod
    def _decode(data: bytes) -> Any:
        return np.load(io.BytesIO(data), allow_pickle=False)

    def result(self) -> NDArray[Any]:
        """The array: the copy's when it sent one (waiting for it), else computed here.

        Returns
        -------
        ndarray
            What ``compute()`` returns.
        """
        array: NDArray[Any] = super().result()
        return array
