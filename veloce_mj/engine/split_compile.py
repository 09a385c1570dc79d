"""A loop's kernels compiled in two processes at once: a forked copy and this one.

A cold start compiles a law's loop (:func:`veloce_mj.engine.loop.run_ticks`) on one core:
numba types the loop, compiling every kernel it calls as it meets them, then lowers and
optimizes the whole. The kernels that every law's loop calls (the sensor model, the drive's
actuation, the record: marked ``inline=False``, compiled on their own) depend only on the
run's argument types, known before the loop compiles, as do a law's own large kernels
(:meth:`veloce_mj.control.controller.Controller.law_kernels`). :func:`compile_split`
shares them between this process and a forked copy of it through a queue
(:func:`veloce_mj.engine.shared_queue.share_out`: each kernel goes to one process, and
whichever finishes first takes the next, however long each kernel compiles), and
installs the copy's compiled forms as numba installs one it loads from its cache
(:func:`veloce_mj.jit.install_overload`); the loop's compile then finds them all
compiled. The copy compiles the same code for the same types: the machine code is the one
this process would have built. Whatever fails (the copy, a type this process would not
have asked for) leaves the kernel to the loop's own compile.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

from veloce_mj.engine.shared_queue import QUEUE_LIMIT, share_out
from veloce_mj.jit import compiled_overload, install_overload

__all__ = ["Call", "compile_split"]

#: A kernel's dispatcher (:func:`veloce_mj.jit.callee`) and the numba types of its arguments.
Call = tuple[Callable[..., Any], tuple[Any, ...]]


def compile_split(calls: Sequence[Call]) -> None:
    """Compile ``calls`` shared between this process and a forked copy, each kernel by the
    first of the two to be free, in ``calls``' order (the largest first balances them
    best; this process takes the first before the copy starts), then install the copy's
    (module docstring).

    Parameters
    ----------
    calls : sequence of Call
        The kernels to compile (at most :data:`~veloce_mj.engine.shared_queue.QUEUE_LIMIT`;
        any beyond are left to the loop's own compile).
    """
    calls = list(calls)[:QUEUE_LIMIT]

    def here(i: int) -> None:
        dispatcher, args = calls[i]
        _attempt(dispatcher.compile, args)  # type: ignore[attr-defined]

    def there(i: int) -> bytes | None:
        return _attempt(compiled_overload, *calls[i])  # type: ignore[no-any-return]

    _, compiled = share_out(len(calls), here, there)
    for i, data in compiled.items():
        if data is not None:
            _attempt(install_overload, calls[i][0], data)


def _attempt(step: Callable[..., Any], *args: Any) -> Any:
    """``step(*args)``, or None when it raises an error: whatever fails here, the loop's
    own compile meets again and reports (a Ctrl-C is deferred around the whole compile)."""
    try:
        return step(*args)
    except Exception:  # noqa: BLE001 - see above
        return None
