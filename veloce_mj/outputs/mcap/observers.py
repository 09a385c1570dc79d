"""Several observers of one run: ``simulate`` takes one, ``veloce run`` may feed two (the
streamed MCAP log and the live Foxglove server)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

if TYPE_CHECKING:
    from veloce_mj.engine.simulation import RecordObserver


class Fanout:
    """An observer that hands every recorded row to each of ``observers``, in order.

    Parameters
    ----------
    observers : sequence of RecordObserver
        Objects with ``on_record(columns, signals, i)`` (see
        :class:`veloce_mj.engine.simulation.RecordObserver`).
    """

    def __init__(self, observers: Sequence[RecordObserver]) -> None:
        self.observers = list(observers)

    def on_record(
        self,
        columns: dict[str, npt.NDArray[np.float64]],
        signals: dict[str, npt.NDArray[np.float64]],
        i: int,
    ) -> None:
        """Row ``i`` of the engine's arrays is filled: pass it on to every observer."""
        for observer in self.observers:
            observer.on_record(columns, signals, i)
