"""A loop's kernels compiled in two processes at once: a forked copy and this one.

A cold start compiles a law's loop (:func:`veloce_mj.engine.loop.run_ticks`) on one core:
numba types the loop, compiling every kernel it calls as it meets them, then lowers and
optimizes the whole. The kernels that every law's loop calls (the sensor model, the drive's
actuation, the record: marked ``inline=False``, compiled on their own) depend only on the
run's argument types, known before the loop compiles, as do a law's own large kernels
(:meth:`veloce_mj.control.controller.Controller.law_kernels`). :func:`compile_split`
compiles some of them in a forked copy of the process
(:class:`~veloce_mj.engine.forked.ForkedValue`) while this process compiles the others,
and installs the copy's compiled forms as numba installs one it loads from its cache
(:func:`veloce_mj.jit.install_overload`); the loop's compile then finds them all
compiled. The copy compiles the same code for the same types: the machine code is the one
this process would have built. Whatever fails (the copy, a type this process would not
have asked for) leaves the kernel to the loop's own compile.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

from veloce_mj.engine.forked import ForkedValue
from veloce_mj.jit import compiled_overload, install_overload

__all__ = ["Call", "compile_split"]

#: A kernel's dispatcher (:func:`veloce_mj.jit.callee`) and the numba types of its arguments.
Call = tuple[Callable[..., Any], tuple[Any, ...]]


def compile_split(here: Sequence[Call], aside: Sequence[Call]) -> None:
    """Compile ``here`` in this process while a forked copy compiles ``aside`` (in its
    order), then install the copy's (module docstring).

    Parameters
    ----------
    here, aside : sequence of Call
        The kernels compiled by this process and by the copy.
    """
    job = ForkedValue(
        lambda: [_attempt(compiled_overload, d, args) for d, args in aside],
        fork=bool(aside),
        fallback=list,  # no copy: nothing to install, the loop compiles them
    )
    try:
        for dispatcher, args in here:
            _attempt(dispatcher.compile, args)  # type: ignore[attr-defined]
        compiled: list[bytes | None] = job.result()
    except BaseException:
        job.cancel()
        raise
    for (dispatcher, _), data in zip(aside, compiled, strict=False):
        if data is not None:
            _attempt(install_overload, dispatcher, data)


def _attempt(step: Callable[..., Any], *args: Any) -> Any:
    """``step(*args)``, or None when it raises an error: whatever fails here, the loop's
    own compile meets again and reports (a Ctrl-C is deferred around the whole compile)."""
    try:
        return step(*args)
    except Exception:  # noqa: BLE001 - see above
        return None
