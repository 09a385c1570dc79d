"""Checking, before a run, that its MCAP log can be written: location and free space.

:func:`check_writable` writes, syncs and removes a probe file next to the log and compares
the free space with :func:`estimated_size` plus :data:`SPACE_MARGIN`, so that a run does
not simulate for minutes and then fail to save.
"""

from __future__ import annotations

import contextlib
import os
import shutil
from pathlib import Path
from typing import TYPE_CHECKING

from veloce_mj.errors import OutputError
from veloce_mj.outputs.mcap.timeline import DEFAULT_LOG_RATE_HZ

if TYPE_CHECKING:
    from veloce_mj.engine.scenario import Scenario

#: Free space asked of the output location beyond the expected log size, bytes.
SPACE_MARGIN = 8 * 2**20
#: Bytes of the probe file written to test the location.
PROBE_BYTES = 65536


def estimated_size(
    scenario: Scenario | None = None,
    duration: float | None = None,
    record_period_s: float = 1e-3,
    columns: int = 64,
) -> int:
    """A generous estimate of a run's log size, bytes (for the free-space check).

    ``/record`` takes 8 bytes per column per recorded row, the per-row topics about 4 kB per
    logged row at the default rate; compression is ignored (the estimate is an upper bound).

    Parameters
    ----------
    scenario : Scenario, optional
        The run's scenario (``duration``, ``simulation.control_period``,
        ``simulation.record_every``), if known.
    duration : float, optional
        Simulated time, s (default: the scenario's, else 20 s).
    record_period_s : float
        Time between recorded rows, s (overridden by the scenario).
    columns : int
        Recorded values per row.
    """
    if scenario is not None:
        sim = scenario["simulation"]
        record_period_s = sim["control_period"] * sim["record_every"]
        if duration is None:
            duration = scenario["duration"]
    duration = 20.0 if duration is None else max(float(duration), 0.1)
    rows = duration / record_period_s
    logged = duration * min(DEFAULT_LOG_RATE_HZ, 1.0 / record_period_s)
    return int(rows * columns * 8 + logged * 4096 + 2**20)


def check_writable(
    path: str | Path,
    expected_bytes: int | None = None,
    scenario: Scenario | None = None,
) -> Path:
    """Check, before a simulation starts, that the MCAP can be written at ``path``.

    Creates the parent folder if needed, writes, syncs and removes a probe file next to
    ``path``, and checks the free space: ``expected_bytes`` (default:
    :func:`estimated_size` of ``scenario``, or of a 20 s run) plus :data:`SPACE_MARGIN`.

    Returns
    -------
    Path
        ``path`` as a :class:`~pathlib.Path`.

    Raises
    ------
    OutputError
        The location is not a writable folder, ``path`` is a folder, or the disk is
        (nearly) full; the message names the path and the cause.
    """
    path = Path(path)
    parent = path.parent
    if path.is_dir():
        raise OutputError(f"cannot write the MCAP log to {path}: it is a folder")
    try:
        parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(
            f"cannot create the folder {parent} for the MCAP log: {exc.strerror or exc}"
        ) from None
    _write_probe(parent / f".{path.name}.{os.getpid()}.probe", path)
    if expected_bytes is None:
        expected_bytes = estimated_size(scenario)
    need = expected_bytes + SPACE_MARGIN
    free = free_bytes(parent)
    if free is not None and free < need:
        raise OutputError(
            f"not enough free space for the MCAP log in {parent}: "
            f"{free / 2**20:.1f} MiB free, {need / 2**20:.1f} MiB needed"
        )
    return path


def free_bytes(folder: Path) -> int | None:
    """Free space in ``folder``'s file system, bytes (None: it cannot be told)."""
    try:
        return shutil.disk_usage(folder).free
    except OSError:
        return None


def _write_probe(probe: Path, target: Path) -> None:
    """Write, sync and remove ``probe``; an error names ``target``, the log to be written."""
    try:
        with open(probe, "wb") as f:
            f.write(b"\0" * PROBE_BYTES)
            f.flush()
            os.fsync(f.fileno())
    except OSError as exc:
        raise OutputError(f"cannot write the MCAP log to {target}: {exc.strerror or exc}") from None
    finally:
        with contextlib.suppress(OSError):
            probe.unlink()
