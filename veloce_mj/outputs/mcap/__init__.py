"""MCAP logs of runs, Foxglove replay and a live Foxglove view.

The log is the record of a run: it carries the robot (``/scene``, ``/tf``), every signal
(decimated per-row topics for Foxglove's plots, and ``/record`` with every recorded row),
and the scenario, versions, status and final metrics as metadata. See
:mod:`veloce_mj.outputs.mcap.writer` for the topics, schemas and the time epoch.

Public API:

- :func:`write_mcap` (result -> file; finalized whatever happens),
- :class:`LogStream` (observer for ``simulate``: the same file written as the run goes,
  flushed at least every second of simulated time, so that a killed process leaves a log
  readable up to its last flush; :meth:`LogStream.finish` completes it with the result),
- :func:`check_writable` (before a run: fails early with :class:`~veloce_mj.errors.OutputError`;
  :func:`estimated_size` sizes the free-space check),
- :func:`read` (file -> numpy arrays per topic and field, with the ``mcap`` reader only),
  :func:`read_metadata`,
- :func:`result_from_log` (file -> :class:`~veloce_mj.engine.simulation.SimulationResult`; status
  ``"truncated"`` for a log cut short), :class:`LogError` and :class:`CorruptLogError`
  (a damaged record, with its byte offset),
- :class:`LiveServer` (observer for ``simulate``: the same channels on a Foxglove WebSocket),
  :class:`Fanout` (several observers of one run),
- :func:`load_layout` / :data:`LAYOUT_PATH` (the shipped Foxglove layout).

The package is named ``veloce_mj.outputs.mcap``; inside it, the standard library's ``logging`` is
not needed (absolute imports keep ``import logging`` elsewhere unaffected).
"""

from __future__ import annotations

from veloce_mj.errors import CorruptLogError, LogError
from veloce_mj.outputs.mcap.foxglove_layout import LAYOUT_PATH, build_layout, load_layout
from veloce_mj.outputs.mcap.live import LiveServer
from veloce_mj.outputs.mcap.observers import Fanout
from veloce_mj.outputs.mcap.reader import read, read_metadata, result_from_log
from veloce_mj.outputs.mcap.stream import LogStream
from veloce_mj.outputs.mcap.writer import (
    DEFAULT_LOG_RATE_HZ,
    EPOCH_NS,
    SCHEMAS,
    check_writable,
    estimated_size,
    write_mcap,
)

__all__ = [
    "DEFAULT_LOG_RATE_HZ",
    "EPOCH_NS",
    "LAYOUT_PATH",
    "SCHEMAS",
    "CorruptLogError",
    "Fanout",
    "LiveServer",
    "LogError",
    "LogStream",
    "build_layout",
    "check_writable",
    "estimated_size",
    "load_layout",
    "read",
    "read_metadata",
    "result_from_log",
    "write_mcap",
]
