"""Writing a run to MCAP with foxglove-sdk's writer and its typed Foxglove schemas.

Topics (schema: content), poses in the ``base`` frame, SI units unless a field says otherwise:

- ``/tf`` (``foxglove.FrameTransforms``): every body but the base, parent ``base``
  (reconstructed from the recorded X, :class:`~veloce_mj.logging.scene.BodyPoses`);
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
- ``/record`` (protobuf ``veloce.RecordBlock``, :mod:`~veloce_mj.logging.record`): every
  recorded row of every array, full resolution.

The per-row messages are encoded for all rows at once (:mod:`~veloce_mj.logging.encode`)
against the SDK's schemas and the numeric ``veloce.*`` schemas
(:mod:`~veloce_mj.logging.numeric_message`, exact doubles: about 1.5 us a message where the
same numbers as JSON text took 20-30 us); the scene uses the SDK's message classes. Channels,
schemas and the MCAP writer are foxglove-sdk's. The ``log`` metadata record's ``units`` maps
the message paths whose names do not carry their unit to it.

Time: log time (and every message timestamp) is simulation time in nanoseconds from
:data:`EPOCH_NS` = 0, i.e. ``log_time = round(t * 1e9)``: a run always starts at
1970-01-01T00:00:00 in Foxglove's clock, and the timeline reads as seconds of simulation.
The wall-clock date of the run is in the ``run`` metadata record. Messages are written in
log-time order.

Rate: the per-row topics carry every ``log_every``-th recorded row (default: about
:data:`DEFAULT_LOG_RATE_HZ` of simulated time, from ``output.log_every`` when set); ``/record``
carries every row, in blocks of :data:`RECORD_BLOCK_S` of simulated time, so replayed
metrics equal the live ones whatever the decimation.

Robustness: the file is always finalized (summary written) when writing ends, also on an
exception or Ctrl-C in the middle of writing (the exception is re-raised afterwards, and the
``log_end`` metadata record says ``complete: false``); a truncated result (a run that
diverged, failed or was interrupted) is written as far as it goes, its ``run`` metadata
carries the status. A Ctrl-C that comes while the file is finalized is held until it is
complete (:mod:`~veloce_mj.logging.interrupt`).

This module writes the file; the pieces it uses live in modules of their own, and their
public names are re-exported here (``from veloce_mj.logging.writer import RunChannels``
keeps working): the channels and the per-row encoding in :mod:`~veloce_mj.logging.channels`,
the time base and decimation in :mod:`~veloce_mj.logging.timeline`, the metadata records in
:mod:`~veloce_mj.logging.metadata`, the versions in :mod:`~veloce_mj.logging.versions`, and
the pre-run location and free-space check in :mod:`~veloce_mj.logging.disk`.
"""

from __future__ import annotations

import functools
import json
from pathlib import Path
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np
import numpy.typing as npt

from veloce_mj import names
from veloce_mj.errors import OutputError, ParameterError
from veloce_mj.logging import record as rec
from veloce_mj.logging.channels import (
    AXES,
    ROW_TOPICS,
    SCHEMAS,
    TORQUE_PREFIX,
    Prepared,
    RunChannels,
    as_2d,
)
from veloce_mj.logging.disk import SPACE_MARGIN, check_writable, estimated_size
from veloce_mj.logging.interrupt import sigint_deferred
from veloce_mj.logging.metadata import metadata_records
from veloce_mj.logging.timeline import (
    DEFAULT_LOG_RATE_HZ,
    EPOCH_NS,
    RECORD_BLOCK_S,
    auto_log_every,
    log_times_ns,
    record_period,
    resolve_log_every,
)
from veloce_mj.logging.versions import versions

if TYPE_CHECKING:
    from foxglove.mcap import MCAPWriteOptions

    from veloce_mj.logging.scene import BodyPoses, RobotGeometry
    from veloce_mj.model import VeloceModel
    from veloce_mj.simulation import SimulationResult

__all__ = [
    "AXES",
    "COMPRESSION",
    "DEFAULT_LOG_RATE_HZ",
    "EPOCH_NS",
    "RECORD_BLOCK_S",
    "ROW_TOPICS",
    "SCHEMAS",
    "SPACE_MARGIN",
    "TORQUE_PREFIX",
    "Prepared",
    "RunChannels",
    "as_2d",
    "auto_log_every",
    "check_writable",
    "estimated_size",
    "log_times_ns",
    "metadata_records",
    "record_period",
    "resolve_log_every",
    "versions",
    "write_mcap",
]

#: Default chunk compression (scenario key ``output.mcap_compression``): "lz4" (10 s PD-FF
#: run at 1 kHz: 3.2 MB in 23 ms; "none": 5.4 MB in 17 ms; "zstd": 2.4 MB in 39 ms, it
#: compresses inside the log calls).
COMPRESSION = "lz4"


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
        ``output.log_every``, or about :data:`DEFAULT_LOG_RATE_HZ`).
    model_path : str or Path, optional
        The MJCF the run used (default: the shipped model).
    compression : {"lz4", "zstd", "none"}, optional
        Chunk compression (None: the scenario's ``output.mcap_compression``, else
        :data:`COMPRESSION`).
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
    import foxglove

    path = Path(path)
    every = resolve_log_every(result, log_every)
    n = _array_len(result)
    vm, poses, geometry = _robot(model_path)
    idx = np.arange(0, n, every)
    t = np.asarray(result.t, dtype=float)[:n]
    t_ns = log_times_ns(t)
    cols = {k: np.asarray(getattr(result, k))[:n] for k in result.ARRAYS}
    signals = {k: as_2d(v)[:n] for k, v in result.signals.items()}
    rp = record_period(result)
    block_rows = max(1, int(round(RECORD_BLOCK_S / rp))) if rp > 0 else 100
    meta = metadata_records(result, n, every, block_rows, poses.frames, metrics)

    if compression is None:
        try:
            compression = result.scenario["output"]["mcap_compression"]
        except (KeyError, TypeError):
            compression = COMPRESSION
    options = _write_options(compression)
    ctx = foxglove.Context()
    try:
        writer = foxglove.open_mcap(path, allow_overwrite=True, context=ctx, writer_options=options)
    except Exception as exc:
        raise OutputError(f"cannot create the MCAP log {path}: {exc}") from None
    written, complete, reason = 0, False, ""
    chans: RunChannels | None = None
    try:
        chans = RunChannels(
            ctx,
            poses.frames,
            result.joint_names or names.ACTUATED_JOINTS,
            {k: v.shape[1] for k, v in signals.items()},
            screw_ratio=vm.params.screw_ratio,
            record=True,
        )
        meta["log"]["units"] = json.dumps(chans.units())
        for name, record in meta.items():
            writer.write_metadata(name, record)
        pos, quat = poses.poses(cols["X"][idx], cols["q"][idx])
        prep = chans.prepare(
            t_ns[idx],
            {k: v[idx] for k, v in cols.items()},
            {k: v[idx] for k, v in signals.items()},
            pos,
            quat,
        )
        blocks = rec.BlockEncoder(rec.columns_of(result, n))
        for item in _schedule(result, t, t_ns, idx, block_rows):
            if isinstance(item, _Row):
                chans.log_row(prep, item.j)
            elif isinstance(item, _Scene):
                chans.log_scene(geometry.scene_update(item.mass, item.t_ns), item.t_ns)
            elif isinstance(item, _Payload):
                chans.log_payload(item.mass, item.t, item.t_ns)
            else:
                chans.log_record(blocks.encode(item.start, item.stop), int(t_ns[item.stop - 1]))
            written += 1
        complete = True
    except BaseException as exc:
        reason = f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__
        raise
    finally:
        try:
            with sigint_deferred():
                writer.write_metadata(
                    "log_end",
                    {"complete": json.dumps(complete), "reason": reason, "messages": str(written)},
                )
                if chans is not None:
                    chans.close()
                writer.close()
        except KeyboardInterrupt:
            raise
        except Exception as exc:
            raise OutputError(f"cannot finalize the MCAP log {path}: {exc}") from None
    return path


def _write_options(compression: str) -> MCAPWriteOptions:
    """MCAP writer options: chunked, indexed, with summary, compressed with ``compression``."""
    from foxglove.mcap import MCAPCompression, MCAPWriteOptions

    codecs = {"zstd": MCAPCompression.Zstd, "lz4": MCAPCompression.Lz4, "none": None}
    if compression not in codecs:
        raise ParameterError(
            f"MCAP compression must be one of {', '.join(codecs)}, got {compression!r}"
        )
    return MCAPWriteOptions(compression=codecs[compression])


def _array_len(result: SimulationResult) -> int:
    """Rows every array of ``result`` has (the shortest one's length)."""
    lens = [len(getattr(result, k)) for k in result.ARRAYS]
    lens += [len(v) for v in result.signals.values()]
    return min(lens) if lens else 0


def _robot(model_path: str | Path | None) -> tuple[VeloceModel, BodyPoses, RobotGeometry]:
    """(VeloceModel, BodyPoses, RobotGeometry) of a model file, memoized per process (keyed
    by path and modification time): the geometry and the pose solver depend only on the file.
    """
    from veloce_mj import MODEL_PATH

    p = Path(model_path) if model_path is not None else MODEL_PATH
    return _robot_cached(str(p.resolve()), p.stat().st_mtime_ns if p.exists() else 0)


@functools.lru_cache(maxsize=4)
def _robot_cached(path: str, mtime_ns: int) -> tuple[VeloceModel, BodyPoses, RobotGeometry]:
    from veloce_mj.logging.scene import BodyPoses, RobotGeometry
    from veloce_mj.model import VeloceModel

    vm = VeloceModel(path)
    return vm, BodyPoses(vm), RobotGeometry(vm.mj)


# --------------------------------------------------------------------------- schedule


class _Row(NamedTuple):
    """Logged row ``j`` (index into the prepared rows) on every per-row topic."""

    j: int


class _Scene(NamedTuple):
    """The scene with a payload of ``mass`` kg, at log time ``t_ns``."""

    mass: float
    t_ns: int


class _Payload(NamedTuple):
    """A payload change to ``mass`` kg at simulation time ``t`` (s), log time ``t_ns``."""

    t: float
    mass: float
    t_ns: int


class _Block(NamedTuple):
    """The ``/record`` block of rows [start, stop)."""

    start: int
    stop: int


_Item = _Row | _Scene | _Payload | _Block


def _schedule(
    result: SimulationResult,
    t: npt.NDArray[np.float64],
    t_ns: npt.NDArray[np.int64],
    idx: npt.NDArray[np.intp],
    block_rows: int,
) -> list[_Item]:
    """Every message to write, in log-time order (scene, payload, rows, record blocks).

    Parameters
    ----------
    result : SimulationResult
        The run (its payload events).
    t, t_ns : ndarray, shape (n,)
        Times of the rows written, s, and their log times, ns.
    idx : ndarray of int, shape (m,)
        The logged rows.
    block_rows : int
        Rows per ``/record`` block.
    """
    n = len(t)
    end = float(t[-1]) if n else 0.0
    events = [(float(te), float(mass)) for te, mass in result.payload_events if te <= end + 1e-12]
    mass0 = 0.0
    later = []
    for te, mass in events:
        if te <= 1e-12:
            mass0 = mass
        else:
            later.append((te, mass))
    items: list[tuple[int, int, _Item]] = [
        (EPOCH_NS, 0, _Scene(mass0, EPOCH_NS)),
        (EPOCH_NS, 1, _Payload(0.0, mass0, EPOCH_NS)),
    ]
    for te, mass in later:
        tns = int(log_times_ns(te))
        items.append((tns, 0, _Scene(mass, tns)))
        items.append((tns, 1, _Payload(te, mass, tns)))
    items.extend((int(t_ns[i]), 2, _Row(j)) for j, i in enumerate(idx))
    for start in range(0, n, block_rows):
        stop = min(start + block_rows, n)
        items.append((int(t_ns[stop - 1]), 3, _Block(start, stop)))
    items.sort(key=lambda it: (it[0], it[1]))
    return [item for _, _, item in items]
