"""Python's cyclic garbage collector in the ``veloce`` program's own process.

CPython's collector traverses every tracked object at each full collection, and at the
interpreter's exit runs several more over whatever is left. A ``veloce run`` process holds
a heap of library objects that live until it exits (numba's compiler and type registry,
MuJoCo's bindings, SciPy, the controllers), built while it imports and compiles: the full
collections during that set-up and the final ones at exit traverse all of it and find
nothing to free (``veloce bench``'s whole-process table measures what they cost, see
``docs/performance.md``). So, in the program's own process only (:func:`own_process`, called
by :func:`veloce_mj.cli.entry`; never in a process that embeds :func:`veloce_mj.cli.main`,
a test or a notebook, whose heap is its owner's):

* :func:`defer` turns automatic collection off while a run sets itself up;
* :func:`settle`, when the run starts stepping (or ends before), moves every object then
  alive into the collector's permanent generation (:func:`gc.freeze`) and turns collection
  back on: what the run allocates from there on is collected as usual, and collections no
  longer traverse the set-up's heap. Cyclic garbage made during the set-up (numba's
  compiler leaves some) stays allocated until the process exits;
* :func:`freeze_for_exit`, once the command has returned, freezes the heap so that the
  interpreter's final collections skip it. Exit handlers and stream flushing still run;
  every output is closed by then.

A caller that had turned the collector off keeps it off: :func:`settle` only turns on what
:func:`defer` turned off.
"""

from __future__ import annotations

import gc

__all__ = ["defer", "freeze_for_exit", "own_process", "settle"]


class _State:
    """This process's part: whether it is the ``veloce`` program's own, and whether
    :func:`defer` turned collection off (so that :func:`settle` turns it back on)."""

    own = False
    deferred = False


def own_process() -> None:
    """Declare this process the ``veloce`` program's own (:func:`veloce_mj.cli.entry`)."""
    _State.own = True


def defer() -> None:
    """Turn automatic collection off until :func:`settle`, in the program's own process
    when it is on."""
    if _State.own and gc.isenabled():
        gc.disable()
        _State.deferred = True


def settle() -> None:
    """After :func:`defer`: freeze every object now alive and turn collection back on (a
    second call does nothing)."""
    if _State.deferred:
        _State.deferred = False
        gc.freeze()
        gc.enable()


def freeze_for_exit() -> None:
    """Freeze the heap before the program's interpreter exits (its own process only)."""
    if _State.own:
        gc.freeze()
