"""The run's MCAP log written as the run goes, so that a killed process leaves a readable log.

:class:`LogStream` is an observer for :func:`veloce_mj.engine.simulation.simulate`: the engine
calls :meth:`LogStream.on_record` after each recorded row, and the rows are written in batches
(the messages of :mod:`veloce_mj.outputs.mcap.writer`, same topics, schemas and fields), each
batch ending the current chunk and flushed to the file system: at least every
:data:`FLUSH_SIM_S` of simulated time and every :data:`FLUSH_WALL_S` of wall-clock time
(checked about every :data:`CHECK_SIM_S` of simulated time; the wall clock starts at the run's
first row, after its setup). A batch holds the messages before its last row, so the batch of
each second ends on whole ``/record`` blocks. Its cost over the same log written after the run
is the per-batch part of encoding and of the poses. A process killed by SIGKILL or by the
out-of-memory killer leaves a file without summary whose complete chunks hold every row up to
the last flush; :func:`~veloce_mj.outputs.mcap.reader.read` reads it as truncated and
:func:`~veloce_mj.outputs.mcap.reader.result_from_log` rebuilds the run up to there (status
``"truncated"``).

File layout: the ``scenario``, ``parameters``, ``versions`` and ``log_start`` records
(:func:`~veloce_mj.outputs.mcap.metadata.start_record`: time steps, torque limit, joints: what a
reader of a cut log needs) are written and flushed when the stream opens, before the run's
first row; :meth:`LogStream.finish` writes the rest of the rows, then the ``run``,
``result``, ``metrics`` and ``log`` records of the finished result (the same as a log
written after the run), ``log_end`` and the summary. The messages and their order are those
of :func:`~veloce_mj.outputs.mcap.writer.write_mcap` for the same result
(:class:`~veloce_mj.outputs.mcap.logfile.LogFile`).

Faults: a Ctrl-C that lands while a batch is written is held until the batch is complete
(the engine then stops the run as interrupted and the log is finished with its result); an
error while streaming stops the stream (kept in :attr:`LogStream.error`) and
:meth:`LogStream.finish` writes the whole log again from the result.
"""

from __future__ import annotations

import contextlib
import json
import math
import time
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from veloce_mj.errors import OutputError
from veloce_mj.interrupts import signals_deferred
from veloce_mj.outputs.mcap.channels import as_2d
from veloce_mj.outputs.mcap.logfile import LogFile, compression_of, failure_reason, robot
from veloce_mj.outputs.mcap.metadata import metadata_records, scenario_records, start_record
from veloce_mj.outputs.mcap.timeline import log_every_of, record_block_rows
from veloce_mj.outputs.mcap.versions import versions
from veloce_mj.robot import names

if TYPE_CHECKING:
    from veloce_mj.engine.scenario import Scenario
    from veloce_mj.engine.simulation import SimulationResult

#: The log is flushed at least every this much simulated time, s.
FLUSH_SIM_S = 1.0
#: ... and at least every this much wall-clock time, s (a slow run).
FLUSH_WALL_S = 10.0
#: Simulated time between two looks at the wall clock, s (the engine's chunk).
CHECK_SIM_S = 0.05
#: A row index no run reaches (the stream stopped).
_NEVER = 2**62
#: Records written once the run is finished (the others are written when the stream opens).
END_RECORDS = ("run", "result", "metrics", "log")


def engine_periods(scenario: Scenario, model_timestep: float) -> tuple[float, float]:
    """(physics time step, control period) of a run of ``scenario``, s, as the engine sets
    them: the scenario's ``simulation.timestep`` (else the model's ``model_timestep``), and
    the control period rounded to a whole number of physics steps."""
    sim = scenario["simulation"]
    dt_phys = float(sim["timestep"]) if sim["timestep"] is not None else float(model_timestep)
    n_sub = max(1, int(round(sim["control_period"] / dt_phys)))
    return dt_phys, n_sub * dt_phys


class LogStream:
    """An MCAP run log written while ``simulate(..., observer=stream)`` runs.

    Parameters
    ----------
    path : str or Path
        The ``.mcap`` file (replaced if it exists; created, with its first records, here).
    scenario : Scenario
        The run's scenario (time steps, decimation, payload schedule, compression).
    model_path : str or Path, optional
        The MJCF of the run (default: the shipped model).
    log_every : int, optional
        Decimation of the per-row topics (None: the scenario's ``output.log_every``, else
        about 50 Hz of simulated time).
    compression : {"lz4", "zstd", "none"}, optional
        Chunk compression (None: the scenario's ``output.mcap_compression``).
    flush_sim_s, flush_wall_s : float
        Flush at least every ``flush_sim_s`` of simulated time and every ``flush_wall_s``
        of wall-clock time, s.

    Raises
    ------
    OutputError
        The file cannot be created.
    ParameterError
        An invalid ``log_every`` or ``compression``.
    """

    def __init__(
        self,
        path: str | Path,
        scenario: Scenario,
        *,
        model_path: str | Path | None = None,
        log_every: int | None = None,
        compression: str | None = None,
        flush_sim_s: float = FLUSH_SIM_S,
        flush_wall_s: float = FLUSH_WALL_S,
    ) -> None:
        vm = robot(model_path)[0]
        dt_phys, dt_c = engine_periods(scenario, vm.mj.opt.timestep)
        rp = dt_c * int(scenario["simulation"]["record_every"])
        self.scenario, self.model_path = scenario, model_path
        self.log_every, self.compression = log_every, compression
        every = log_every_of(scenario, rp, log_every)
        blocks = record_block_rows(rp)
        self.file = LogFile(path, compression_of(scenario, compression), every, blocks, model_path)
        self.path = self.file.path
        self.error: BaseException | None = None
        self.flushes = 0
        self.flush_wall_s = float(flush_wall_s)
        self._rows_per_flush = max(1, int(round(flush_sim_s / rp)))
        self._check_rows = max(1, int(round(CHECK_SIM_S / rp)))
        self._flushed_to = 0  # the last flush wrote the messages of rows [0, _flushed_to)
        self._due = 0  # next row index at which on_record acts (flush, or look at the clock)
        self._last_flush: float | None = None  # wall clock of the last flush (or first row)
        self._events: list[tuple[float, float]] = []
        self._events_until = -math.inf  # simulated time the schedule above covers, s
        try:
            self.file.write_metadata(
                {
                    **scenario_records(scenario),
                    "versions": versions(),
                    "log_start": start_record(
                        scenario, dt_phys, dt_c, every, blocks, flush_sim_s, flush_wall_s
                    ),
                }
            )
            self.file.flush()
        except BaseException as exc:
            self.abort(failure_reason(exc), remove=True)
            raise

    # ------------------------------------------------------------------ observer hook

    def on_record(
        self,
        columns: dict[str, npt.NDArray[np.float64]],
        signals: dict[str, npt.NDArray[np.float64]],
        i: int,
    ) -> None:
        """Row i of the engine's arrays is filled: write and flush a batch when one is due
        (called by the engine after each recorded row; most calls return at once)."""
        if i < self._due:
            return
        now = time.perf_counter()
        if self._last_flush is None:  # the first row: the wall clock starts after the setup
            self._last_flush = now
        # a batch writes the rows before row i (see LogFile.write_rows): flushing when row i
        # is a whole period past the last batch's end writes whole /record blocks
        if i > self._flushed_to and (
            i - self._flushed_to >= self._rows_per_flush
            or now - self._last_flush >= self.flush_wall_s
        ):
            self._flush_rows(columns, signals, i + 1)
        if self.error is None:
            self._due = min(self._flushed_to + self._rows_per_flush, i + self._check_rows)

    def _flush_rows(
        self,
        columns: Mapping[str, npt.NDArray[np.float64]],
        signals: Mapping[str, npt.NDArray[np.float64]],
        n: int,
    ) -> None:
        """Write what rows [0, n) make due and flush (an error stops the stream)."""
        if self.error is not None or self.file.closed:
            return
        try:
            with signals_deferred():  # a batch is written whole, then Ctrl-C goes on
                t_last = float(columns["t"][n - 1])
                size = _size(self.path)
                self.file.write_rows(columns, signals, n, self._schedule(t_last))
                self.file.flush()
                self._check_space(_size(self.path) - size, t_last)
        except Exception as exc:  # never stop the run for its log: finish() writes it again
            self.error = exc
            self._due = _NEVER
            return
        self.flushes += 1
        self._flushed_to = n - 1
        self._last_flush = time.perf_counter()

    def _check_space(self, batch_bytes: int, t: float) -> None:
        """Stop streaming (an OutputError) when the log's disk has less room left than two
        batches like the last and :data:`~veloce_mj.outputs.mcap.disk.SPACE_MARGIN`: the
        SDK's writer fails silently and for good once a write hits a full disk, so the
        stream stops while its file is whole (``finish`` writes the log again, or reports
        the full disk in one line)."""
        from veloce_mj.outputs.mcap.disk import SPACE_MARGIN, free_bytes

        free = free_bytes(self.path.parent)
        if free is not None and free < 2 * max(batch_bytes, 0) + SPACE_MARGIN:
            raise OutputError(
                f"cannot write the MCAP log {self.path}: {free / 2**20:.1f} MiB left on its "
                f"disk at t = {t:.3f} s"
            )

    def _schedule(self, t: float) -> list[tuple[float, float]]:
        """The payload schedule (time s, mass kg) up to simulated time t at least (the
        engine's own, recomputed with a horizon that doubles as the run goes)."""
        from veloce_mj.engine.scenario import payload_schedule

        if t > self._events_until:
            self._events_until = max(2.0 * self._events_until, t + 1.0)
            self._events = payload_schedule(self.scenario, self._events_until)
        return self._events

    # ------------------------------------------------------------------ ending

    def finish(self, result: SimulationResult, metrics: dict[str, Any] | None = None) -> Path:
        """Write the rest of ``result`` and its records, and finish the file.

        Parameters
        ----------
        result : SimulationResult
            The run the stream observed (any status; a partial result is written as far as
            it goes).
        metrics : dict, optional
            Its final metrics if already computed.

        Returns
        -------
        Path
            The log.

        Raises
        ------
        OutputError
            The file cannot be written or finalized.
        KeyboardInterrupt
            Re-raised after the file is finalized, if it came mid-write.
        """
        from veloce_mj.outputs.mcap.writer import array_len, write_mcap

        if self.error is not None or self.file.closed:  # the stream broke: write it whole
            with contextlib.suppress(Exception):
                self.file.close(False, failure_reason(self.error or RuntimeError("closed")))
            return write_mcap(
                result,
                self.path,
                self.log_every,
                model_path=self.model_path,
                compression=self.compression,
                metrics=metrics,
            )
        n = array_len(result)
        f = self.file
        complete, reason = False, ""
        try:
            signals = {k: as_2d(v) for k, v in result.signals.items()}
            f.open_channels(
                result.joint_names or names.ACTUATED_JOINTS,
                {k: v.shape[1] for k, v in signals.items()},
            )
            arrays = {k: getattr(result, k) for k in result.ARRAYS}
            f.write_rest(arrays, signals, n, result.payload_events)
            meta = metadata_records(result, n, f.every, f.block_rows, f.frames, metrics)
            assert f.channels is not None  # opened above
            meta["log"]["units"] = json.dumps(f.channels.units())
            f.write_metadata({k: meta[k] for k in END_RECORDS})
            complete = True
        except BaseException as exc:
            reason = failure_reason(exc)
            raise
        finally:
            f.close(complete, reason)
        return self.path

    def abort(self, reason: str, remove: bool = False) -> None:
        """Finish the file without a result (``log_end`` says ``complete: false`` and why),
        or remove it with ``remove`` (a run that failed before its first row). Idempotent;
        errors closing the file are ignored (the run's own error is the one to report)."""
        with contextlib.suppress(Exception):
            self.file.close(False, reason)
        if remove:
            with contextlib.suppress(OSError):
                self.path.unlink()

    @property
    def closed(self) -> bool:
        """Whether the file is finished (or aborted)."""
        return self.file.closed


def _size(path: Path) -> int:
    """A file's size, bytes (0 when it cannot be read)."""
    try:
        return path.stat().st_size
    except OSError:
        return 0
