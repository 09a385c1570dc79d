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
"""

from __future__ import annotations

from veloce_mj.errors import CorruptLogError, LogError
from veloce_mj.outputs.mcap.disk import check_writable, estimated_size
from veloce_mj.outputs.mcap.foxglove_layout import LAYOUT_PATH, load_layout
from veloce_mj.outputs.mcap.live import LiveServer
from veloce_mj.outputs.mcap.observers import Fanout
from veloce_mj.outputs.mcap.reader import read, read_metadata, result_from_log
from veloce_mj.outputs.mcap.stream import LogStream
from veloce_mj.outputs.mcap.writer import write_mcap

__all__ = [
    "LAYOUT_PATH",
    "CorruptLogError",
    "Fanout",
    "LiveServer",
    "LogError",
    "LogStream",
    "check_writable",
    "estimated_size",
    "load_layout",
    "read",
    "read_metadata",
    "result_from_log",
    "write_mcap",
]
