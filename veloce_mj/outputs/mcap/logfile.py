"""One MCAP run log being written: the writer, the run's channels and the message schedule.

:class:`LogFile` holds an open foxglove-sdk MCAP writer and the run's channels
(:class:`~veloce_mj.outputs.mcap.channels.RunChannels`), and writes the run's messages in
log-time order as its rows become available:

- :meth:`LogFile.write_rows` writes every message that lies strictly before the time of the
  last row given: the logged rows, the full ``/record`` blocks and the scene and payload
  changes before it. Whatever comes later (more rows, later payload changes) has a later log
  time, so messages written batch after batch are in the order of one sort of them all;
- :meth:`LogFile.write_rest` writes all that remains of a finished run (the last row, the
  last, partial ``/record`` block, the payload changes up to its end).

Writing a whole result in one call (:func:`~veloce_mj.outputs.mcap.writer.write_mcap`) and
writing it as the run goes (:class:`~veloce_mj.outputs.mcap.stream.LogStream`) thus give the same
messages, in the same order. Messages at equal log times keep the order scene, payload, row,
``/record`` block. :meth:`LogFile.close` writes the ``log_end`` record and the summary.
"""

from __future__ import annotations

import functools
import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, NamedTuple

import numpy as np
import numpy.typing as npt

from veloce_mj.errors import OutputError, ParameterError
from veloce_mj.interrupts import signals_deferred
from veloce_mj.outputs.mcap import digest
from veloce_mj.outputs.mcap import record as rec
from veloce_mj.outputs.mcap.channels import RunChannels, as_2d
from veloce_mj.outputs.mcap.timeline import EPOCH_NS, log_times_ns

if TYPE_CHECKING:
    from foxglove.mcap import MCAPWriteOptions

    from veloce_mj.engine.scenario import Scenario
    from veloce_mj.outputs.mcap.scene import BodyPoses, RobotGeometry
    from veloce_mj.robot.model import VeloceModel

#: Default chunk compression (scenario key ``output.mcap_compression``): "lz4", between
#: "none" (larger files) and "zstd" (smaller files, slower: it compresses inside the log
#: calls).
COMPRESSION = "lz4"
#: A payload change at or before this time (s) is the payload at t = 0.
_AT_START = 1e-12


def compression_of(scenario: Scenario, compression: str | None) -> str:
    """The chunk compression: ``compression``, else the scenario's
    ``output.mcap_compression``, else :data:`COMPRESSION`."""
    if compression is not None:
        return compression
    try:
        return str(scenario["output"]["mcap_compression"])
    except (KeyError, TypeError):
        return COMPRESSION


def write_options(compression: str) -> MCAPWriteOptions:
    """MCAP writer options: chunked, indexed, with summary, compressed with ``compression``.

    Raises
    ------
    ParameterError
        An unknown compression.
    """
    from foxglove.mcap import MCAPCompression, MCAPWriteOptions

    codecs = {"zstd": MCAPCompression.Zstd, "lz4": MCAPCompression.Lz4, "none": None}
    if compression not in codecs:
        raise ParameterError(
            f"MCAP compression must be one of {', '.join(codecs)}, got {compression!r}"
        )
    return MCAPWriteOptions(compression=codecs[compression])


def robot(model_path: str | Path | None) -> tuple[VeloceModel, BodyPoses, RobotGeometry]:
    """(VeloceModel, BodyPoses, RobotGeometry) of a model file, memoized per process (keyed
    by path and modification time): the geometry and the pose solver depend only on the file.
    """
    from veloce_mj.resources import model_path as shipped_model

    p = Path(model_path) if model_path is not None else shipped_model()
    return _robot_cached(str(p.resolve()), p.stat().st_mtime_ns if p.exists() else 0)


@functools.lru_cache(maxsize=4)
def _robot_cached(path: str, mtime_ns: int) -> tuple[VeloceModel, BodyPoses, RobotGeometry]:
    from veloce_mj.outputs.mcap.scene import BodyPoses, RobotGeometry
    from veloce_mj.robot.model import VeloceModel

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
#: Order of the kinds of message at equal log times.
_SCENE, _PAYLOAD, _ROW, _BLOCK = range(4)


class LogFile:
    """An MCAP run log open for writing (see the module docstring).

    Parameters
    ----------
    path : str or Path
        The ``.mcap`` file (replaced if it exists).
    compression : {"lz4", "zstd", "none"}
        Chunk compression.
    log_every : int
        The per-row topics carry rows 0, log_every, 2 log_every, ...
    block_rows : int
        Rows per ``/record`` block.
    model_path : str or Path, optional
        The MJCF of the run (default: the shipped model).

    Raises
    ------
    ParameterError
        An unknown compression.
    OutputError
        The file cannot be created.
    """

    def __init__(
        self,
        path: str | Path,
        compression: str,
        log_every: int,
        block_rows: int,
        model_path: str | Path | None = None,
    ) -> None:
        import foxglove

        quiet_sdk_logging()
        self.path = Path(path)
        options = write_options(compression)
        self.vm, self.poses, self.geometry = robot(model_path)
        self.every, self.block_rows = int(log_every), int(block_rows)
        self.context = foxglove.Context()
        try:
            self.writer = foxglove.open_mcap(
                self.path, allow_overwrite=True, context=self.context, writer_options=options
            )
        except Exception as exc:
            raise OutputError(f"cannot create the MCAP log {self.path}: {exc}") from None
        self.channels: RunChannels | None = None
        self._digest = digest.Chain()  # the metadata records' digest chain
        self.written = 0  # schedule items written (a row counts once for its topics)
        self.closed = False
        self._next_row = 0  # next logged row (a multiple of log_every)
        self._next_block = 0  # first row of the next /record block
        self._scene0 = False  # the scene and payload at t = 0 are written
        self._event = 0  # payload changes before this index of the schedule are written
        # the /record encoder, and the mappings it was made of (the same ones batch after batch)
        self._block_encoder: rec.BlockEncoder | None = None
        self._encoded: tuple[Mapping[str, npt.ArrayLike], Mapping[str, npt.ArrayLike]] | None = None

    @property
    def frames(self) -> list[str]:
        """Child frames of ``/tf`` (every body but the base)."""
        return self.poses.frames

    def open_channels(self, joint_names: Sequence[str], signal_widths: Mapping[str, int]) -> None:
        """Create the run's channels (once) for these joints and controller signals."""
        if self.channels is None:
            self.channels = RunChannels(
                self.context,
                self.frames,
                joint_names,
                signal_widths,
                screw_ratio=self.vm.params.screw_ratio,
                record=True,
            )

    def write_metadata(self, records: Mapping[str, Mapping[str, str]]) -> None:
        """Write metadata records (name -> string map), in order, then the digest record of
        every metadata record so far (:mod:`~veloce_mj.outputs.mcap.digest`)."""
        for name, record in records.items():
            self.writer.write_metadata(name, dict(record))
            self._digest.add(name, record)
        self.writer.write_metadata(*self._digest.record())

    def flush(self) -> None:
        """End the current chunk and hand everything written so far to the file system."""
        self.writer.flush()

    # ------------------------------------------------------------------ messages

    def write_rows(
        self,
        arrays: Mapping[str, npt.ArrayLike],
        signals: Mapping[str, npt.ArrayLike],
        n: int,
        events: Sequence[tuple[float, float]],
    ) -> None:
        """Write every message due strictly before the time of row n - 1 of a run going on.

        Parameters
        ----------
        arrays : mapping of str to array_like, each with at least n rows
            The run's arrays by name (``t``, ``q``, ... in ``SimulationResult.ARRAYS``
            order); rows [0, n) are filled.
        signals : mapping of str to array_like, each (>= n, k)
            The controller's signals by name.
        n : int
            Rows available.
        events : sequence of (float, float)
            The payload schedule (time s, mass kg) known so far.
        """
        if n < 2:
            return
        self._write(arrays, signals, n - 1, n, events, None)

    def write_rest(
        self,
        arrays: Mapping[str, npt.ArrayLike],
        signals: Mapping[str, npt.ArrayLike],
        n: int,
        events: Sequence[tuple[float, float]],
    ) -> None:
        """Write every message of a finished run of n rows not written yet.

        Parameters are those of :meth:`write_rows`; ``events`` is the run's payload schedule
        (``SimulationResult.payload_events``): the changes up to the last row are written.
        """
        t = np.asarray(arrays["t"], dtype=float)
        end = float(t[n - 1]) if n else 0.0
        self._write(arrays, signals, n, n, events, end)

    def _write(
        self,
        arrays: Mapping[str, npt.ArrayLike],
        signals: Mapping[str, npt.ArrayLike],
        m: int,
        n: int,
        events: Sequence[tuple[float, float]],
        end: float | None,
    ) -> None:
        """Write the messages of rows [.., m) of the n available, in log-time order, with
        the payload changes before the log time of row n - 1 (a run going on: ``end`` None)
        or up to the end time ``end`` (s) of a finished run (m = n)."""
        final = end is not None
        first = min(self._next_row, self._next_block)  # rows before it are all written
        t_ns = log_times_ns(np.asarray(arrays["t"], dtype=float)[first:n])  # of rows first..
        horizon = None if final else int(t_ns[n - 1 - first])
        cols = {k: np.asarray(v) for k, v in arrays.items()}
        sig = {k: as_2d(v) for k, v in signals.items()}
        self.open_channels_for(sig)
        chans = self.channels
        assert chans is not None  # opened just above
        items = self._changes(events, horizon, end)
        idx = np.arange(self._next_row, m, self.every)
        items.extend((int(t_ns[i - first]), _ROW, _Row(j)) for j, i in enumerate(idx.tolist()))
        starts = range(self._next_block, m if final else m - self.block_rows + 1, self.block_rows)
        blocks = [(a, min(a + self.block_rows, m)) for a in starts]
        items.extend((int(t_ns[b - 1 - first]), _BLOCK, _Block(a, b)) for a, b in blocks)
        items.sort(key=lambda it: (it[0], it[1]))
        prep = None
        if len(idx):
            pos, quat = self.poses.poses(cols["X"][idx], cols["q"][idx])
            prep = chans.prepare(
                t_ns[idx - first],
                {k: v[idx] for k, v in cols.items()},
                {k: v[idx] for k, v in sig.items()},
                pos,
                quat,
            )
        encoder = self._encoder(arrays, signals) if blocks else None
        for t_item, _, item in items:
            if isinstance(item, _Row):
                assert prep is not None  # rows were prepared
                chans.log_row(prep, item.j)
            elif isinstance(item, _Scene):
                chans.log_scene(self.geometry.scene_update(item.mass, item.t_ns), item.t_ns)
            elif isinstance(item, _Payload):
                chans.log_payload(item.mass, item.t, item.t_ns)
            else:
                assert encoder is not None  # blocks are due
                chans.log_record(encoder.encode(item.start, item.stop), t_item)
            self.written += 1
        if len(idx):
            self._next_row = int(idx[-1]) + self.every
        if blocks:
            self._next_block = blocks[-1][1]

    def _encoder(
        self, arrays: Mapping[str, npt.ArrayLike], signals: Mapping[str, npt.ArrayLike]
    ) -> rec.BlockEncoder:
        """The ``/record`` block encoder of these arrays (kept while the caller passes the
        same mappings: the engine's record, batch after batch)."""
        src = self._encoded
        if (
            self._block_encoder is None
            or src is None
            or src[0] is not arrays
            or src[1] is not signals
        ):
            self._block_encoder = rec.BlockEncoder(rec.record_columns(arrays, signals))
            self._encoded = (arrays, signals)
        return self._block_encoder

    def open_channels_for(self, signals: Mapping[str, npt.NDArray[np.float64]]) -> None:
        """Create the channels (once) for the shipped joints and these 2-D signals."""
        from veloce_mj.robot import names

        self.open_channels(names.ACTUATED_JOINTS, {k: v.shape[1] for k, v in signals.items()})

    def _changes(
        self, events: Sequence[tuple[float, float]], horizon_ns: int | None, end: float | None
    ) -> list[tuple[int, int, _Item]]:
        """The scene and payload messages not yet written of a run going on (those before
        log time ``horizon_ns``) or finished (``end``: those up to its end time, s).

        ``events`` are the payload changes (time s, mass kg) in increasing time, the same
        list batch after batch, longer as the run goes (the engine's schedule): the payload
        at t = 0 is the last change at or before :data:`_AT_START`; each later change is a
        scene and a payload message at its time.
        """
        out: list[tuple[int, int, _Item]] = []
        if horizon_ns is not None and horizon_ns <= EPOCH_NS:
            return out
        limit = math.inf if end is None else end + _AT_START
        if not self._scene0:
            mass0 = 0.0
            for te, mass in events:
                if te <= min(_AT_START, limit):
                    mass0 = float(mass)
            out += [
                (EPOCH_NS, _SCENE, _Scene(mass0, EPOCH_NS)),
                (EPOCH_NS, _PAYLOAD, _Payload(0.0, mass0, EPOCH_NS)),
            ]
            self._scene0 = True
        while self._event < len(events):
            te, mass = float(events[self._event][0]), float(events[self._event][1])
            tns = int(log_times_ns(te))
            if horizon_ns is not None and tns >= horizon_ns:
                break  # a later batch's
            self._event += 1
            if _AT_START < te <= limit:
                out += [(tns, _SCENE, _Scene(mass, tns)), (tns, _PAYLOAD, _Payload(te, mass, tns))]
        return out

    # ------------------------------------------------------------------ closing

    def close(self, complete: bool, reason: str = "") -> None:
        """Write the ``log_end`` record, close the channels and finish the file (summary,
        indexes). A Ctrl-C meanwhile is held until the file is complete (idempotent).

        Raises
        ------
        OutputError
            The file cannot be finalized.
        KeyboardInterrupt
            A Ctrl-C came while the file was finalized.
        """
        if self.closed:
            return
        self.closed = True
        end = {"complete": json.dumps(complete), "reason": reason, "messages": str(self.written)}
        try:
            with signals_deferred():
                self.write_metadata({digest.END: end})
                if self.channels is not None:
                    self.channels.close()
                self.writer.close()
        except KeyboardInterrupt:
            raise
        except Exception as exc:
            raise OutputError(f"cannot finalize the MCAP log {self.path}: {exc}") from None


@functools.cache
def quiet_sdk_logging() -> None:
    """Keep foxglove-sdk's own log lines off stderr, once per process: a writer whose disk
    filled printed one ``error logging message: McapError(...)`` line per message (1,459
    in a 6 s run); the workbench reports its own errors in one line. The SDK's first
    ``set_log_level`` call also configures Python's root logger; that is undone here."""
    import logging

    import foxglove

    root = logging.getLogger()
    handlers, level = list(root.handlers), root.level
    foxglove.set_log_level("CRITICAL")  # the SDK logs nothing at CRITICAL or above
    root.handlers[:] = handlers
    root.setLevel(level)


def failure_reason(exc: BaseException) -> str:
    """``log_end``'s ``reason`` for an exception: its type, and its message if any."""
    return f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__
