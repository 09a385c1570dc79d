"""The run's record: one preallocated (rows, columns) float64 array, columns declared once.

Columns follow :data:`RECORD_LAYOUT` (name, width), then the controller's signals in the order
of its layout. :class:`Recorder` gives named views into the array (``cols``, ``signals``) and
:attr:`Recorder.columns`, the first column of every engine entry as a named tuple of ints,
which the control loop (interpreted or compiled) writes through: the layout exists once.

Units: t s; q, q_meas, q_d rad; q_dot, q_dot_d rad/s; X, X_d [x, y, z, s] m; torque and
torque_cmd N m (applied after saturation, and commanded); loop_gap m; payload kg.
"""

from __future__ import annotations

from collections import namedtuple
from collections.abc import Mapping
from typing import Any, Protocol, cast

import numpy as np
import numpy.typing as npt
from numpy.typing import NDArray

#: Engine columns of the record array, (name, width), in order; controller signals follow.
RECORD_LAYOUT = (
    ("t", 1),
    ("q", 4),
    ("q_dot", 4),
    ("q_meas", 4),
    ("q_d", 4),
    ("q_dot_d", 4),
    ("X", 4),
    ("X_d", 4),
    ("torque", 4),
    ("torque_cmd", 4),
    ("loop_gap", 1),
    ("payload", 1),
)
#: Engine entries of width 1, viewed as (rows,) (a signal of size 1 stays (rows, 1)).
_SCALAR_COLUMNS = tuple(name for name, width in RECORD_LAYOUT if width == 1)


class Columns(Protocol):
    """First column (int) of every engine entry, named as in :data:`RECORD_LAYOUT`, and of
    the signals (``signals``): a :data:`RecordColumns` named tuple."""

    def __getattr__(self, name: str) -> int: ...


#: First column of every engine entry, and of the signals (``signals``). Its fields come
#: from RECORD_LAYOUT (one source), which mypy's namedtuple support cannot read.
RecordColumns: Any = namedtuple("RecordColumns", [n for n, _ in RECORD_LAYOUT] + ["signals"])  # type: ignore[misc]


def record_columns() -> Columns:
    """The first columns of :data:`RECORD_LAYOUT`'s entries and of the signals."""
    starts = np.cumsum([0] + [w for _, w in RECORD_LAYOUT])
    return cast(Columns, RecordColumns(*(int(c) for c in starts)))


class Recorder:
    """Preallocated record of ``n`` rows for the given signals.

    Parameters
    ----------
    n : int
        Rows to hold.
    signals : mapping
        The controller's signals, name -> 1-D array (their sizes give the columns).

    Attributes
    ----------
    data : ndarray
        (n, width) the record, float64 in the units of the module docstring.
    n : int
        Rows written so far.
    cols : dict
        Engine entry name -> view into ``data``, (n,) or (n, width).
    signals : dict
        Signal name -> (n, size) view into ``data``.
    columns : Columns
        The first columns, for the stepping loop.
    """

    def __init__(self, n: int, signals: Mapping[str, npt.ArrayLike]) -> None:
        layout = list(RECORD_LAYOUT) + [(k, int(np.size(v))) for k, v in signals.items()]
        self.width = sum(w for _, w in layout)
        self.data = np.zeros((n, self.width))
        self.n = 0
        views: dict[str, NDArray[np.float64]] = {}
        c = 0
        for name, w in layout:
            scalar = w == 1 and name in _SCALAR_COLUMNS
            views[name] = self.data[:, c] if scalar else self.data[:, c : c + w]
            c += w
        self.cols = {k: views[k] for k, _ in RECORD_LAYOUT}
        self.signals = {k: views[k] for k in signals}
        self.columns = record_columns()
