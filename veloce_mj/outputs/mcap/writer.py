"""Writing a run to MCAP with foxglove-sdk's writer and its typed Foxglove schemas.

Topics (schema: content), poses in the ``base`` frame, SI units unless a field says otherwise:

- ``/tf`` (``foxglove.FrameTransforms``): every body but the base, parent ``base``
  (reconstructed from the recorded X, :class:`~veloce_mj.outputs.mcap.scene.BodyPoses`);
- ``/scene`` (``foxglove.SceneUpdate``): the robot's geoms, one frame-locked entity per body,
  written at t = 0 and again at each payload change (payload sphere);
- ``/joint_states`` (``foxglove.JointStates``): q (rad), q_dot (rad/s), applied torque (N m);
- ``/joint_states/desired`` (``foxglove.JointStates``): q_d, q_dot_d;
- ``/pose/actual``, ``/pose/desired`` (``foxglove.PoseInFrame``): X and X_d (orientation: the
  screw angle about z);
- ``/cartesian`` (protobuf ``veloce.Cartesian``): ``desired``/``actual`` x, y, z, s (m),
  ``error_mm`` x, y, z, s, norm (X_d - X, mm);
- ``/torques`` (protobuf ``veloce.Torques``): ``applied``, ``commanded`` and each ``tau_*``
  signal of the controller (tau_pd, tau_ff, tau_adaptive, ...), N m by joint name;
- ``/controller`` (protobuf ``veloce.Controller``): every other controller signal (a double,
  or a repeated double for a vector) and ``q_meas`` (what the controller saw, rad);
- ``/health`` (protobuf ``veloce.Health``): ``loop_gap_m``, ``payload_kg``;
- ``/payload`` (JSON ``veloce.PayloadEvent``): the payload at t = 0 and at each change;
- ``/record`` (protobuf ``veloce.RecordBlock``, :mod:`~veloce_mj.outputs.mcap.record`): every
  recorded row of every array, full resolution.

The per-row messages are encoded for all rows at once (:mod:`~veloce_mj.outputs.mcap.encode`)
against the SDK's schemas and the numeric ``veloce.*`` schemas
(:mod:`~veloce_mj.outputs.mcap.numeric_message`, exact doubles, encoded without building
message objects); the scene uses the SDK's message classes. Channels, schemas and the MCAP
writer are foxglove-sdk's. The ``log`` metadata record's ``units`` maps
the message paths whose names do not carry their unit to it.

Time: log time (and every message timestamp) is simulation time in nanoseconds from
:data:`~veloce_mj.outputs.mcap.timeline.EPOCH_NS` = 0, i.e. ``log_time = round(t * 1e9)``:
a run always starts at 1970-01-01T00:00:00 in Foxglove's clock, and the timeline reads as
seconds of simulation.
The wall-clock date of the run is in the ``run`` metadata record. Messages are written in
log-time order.

Rate: the per-row topics carry every ``log_every``-th recorded row (default: about
:data:`~veloce_mj.outputs.mcap.timeline.DEFAULT_LOG_RATE_HZ` of simulated time, from
``output.log_every`` when set); ``/record`` carries every row, in blocks of
:data:`~veloce_mj.outputs.mcap.timeline.RECORD_BLOCK_S` of simulated time, so replayed
metrics equal the live ones whatever the decimation.

Crash safety: ``veloce run`` writes the log as the run goes
(:class:`~veloce_mj.outputs.mcap.stream.LogStream`, flushed at least every second of simulated
time), so that a killed process leaves a log readable up to its last flush; this module
writes a finished result in one call. Both write the same messages in the same order
(:class:`~veloce_mj.outputs.mcap.logfile.LogFile`).

Robustness: the file is always finalized (summary written) when writing ends, also on an
exception or Ctrl-C in the middle of writing (the exception is re-raised afterwards, and the
``log_end`` metadata record says ``complete: false``); a truncated result (a run that
diverged, failed or was interrupted) is written as far as it goes, its ``run`` metadata
carries the status. A Ctrl-C that comes while the file is finalized is held until it is
complete (:mod:`~veloce_mj.interrupts`).

This module writes the file; the pieces it uses live in modules of their own: the channels
and the per-row encoding in :mod:`~veloce_mj.outputs.mcap.channels`,
the time base and decimation in :mod:`~veloce_mj.outputs.mcap.timeline`, the open file and the
message schedule in :mod:`~veloce_mj.outputs.mcap.logfile`, the metadata records in
:mod:`~veloce_mj.outputs.mcap.metadata`, the versions in
:mod:`~veloce_mj.outputs.mcap.versions`, and the pre-run location and free-space check in
:mod:`~veloce_mj.outputs.mcap.disk`.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING, Any

from veloce_mj.outputs.mcap.channels import as_2d
from veloce_mj.outputs.mcap.logfile import LogFile, compression_of, failure_reason
from veloce_mj.outputs.mcap.metadata import metadata_records
from veloce_mj.outputs.mcap.timeline import record_block_rows, record_period, resolve_log_every
from veloce_mj.robot import names

if TYPE_CHECKING:
    from veloce_mj.engine.simulation import SimulationResult

__all__ = [
    "array_len",
    "record_period",
    "resolve_log_every",
    "write_mcap",
]


def write_mcap(
    result: SimulationResult,
    path: str | Path,
    log_every: int | None = None,
    *,
    model_path: str | Path | None = None,
    compression: str | None = None,
    metrics: dict[str, Any] | None = None,
) -> Path:
    """Write a (possibly partial) simulation result to an MCAP file.

    Parameters
    ----------
    result : SimulationResult
        The run (any status, any length: a truncated result is written as far as it goes).
    path : str or Path
        The ``.mcap`` file to write (replaced if it exists).
    log_every : int, optional
        Log every n-th recorded row on the per-row topics (None: the scenario's
        ``output.log_every``, or about
        :data:`~veloce_mj.outputs.mcap.timeline.DEFAULT_LOG_RATE_HZ`).
    model_path : str or Path, optional
        The MJCF the run used (default: the shipped model).
    compression : {"lz4", "zstd", "none"}, optional
        Chunk compression (None: the scenario's ``output.mcap_compression``, else
        :data:`~veloce_mj.outputs.mcap.logfile.COMPRESSION`).
    metrics : dict, optional
        The run's final metrics if already computed (``veloce run`` writes them to
        metrics.json too), so they are not computed twice.

    Returns
    -------
    Path
        The path written.

    Raises
    ------
    OutputError
        The file cannot be created or finalized.
    ParameterError
        An invalid ``log_every`` or ``compression``.
    KeyboardInterrupt
        Re-raised after the file is finalized, if it came mid-write.
    """
    path = Path(path)
    every = resolve_log_every(result, log_every)
    n = array_len(result)
    block_rows = record_block_rows(record_period(result))
    log = LogFile(path, compression_of(result.scenario, compression), every, block_rows, model_path)
    complete, reason = False, ""
    try:
        meta = metadata_records(result, n, every, block_rows, log.frames, metrics)
        signals = {k: as_2d(v) for k, v in result.signals.items()}
        log.open_channels(
            result.joint_names or names.ACTUATED_JOINTS, {k: v.shape[1] for k, v in signals.items()}
        )
        assert log.channels is not None  # opened just above
        meta["log"]["units"] = json.dumps(log.channels.units())
        log.write_metadata(meta)
        arrays = {k: getattr(result, k) for k in result.ARRAYS}
        log.write_rest(arrays, signals, n, result.payload_events)
        complete = True
    except BaseException as exc:
        reason = failure_reason(exc)
        raise
    finally:
        log.close(complete, reason)
    return path


def array_len(result: SimulationResult) -> int:
    """Rows every array of ``result`` has (the shortest one's length)."""
    lens = [len(getattr(result, k)) for k in result.ARRAYS]
    lens += [len(v) for v in result.signals.values()]
    return min(lens) if lens else 0
