"""`veloce replay RUN.mcap [--out DIR]`: metrics and plots regenerated from a run's log alone.

Reads the log with :func:`veloce_mj.outputs.mcap.result_from_log` (the full-resolution
``/record`` topic, the scenario and run facts from the metadata) and feeds the same
consumers as ``veloce run``, through the same writer
(:func:`veloce_mj.outputs.run_files.write_outputs`): ``metrics.json`` (same keys and values
as the live run's) and the PNG plots. Default output folder: ``replay/`` next to the log.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from veloce_mj.errors import OutputError


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Add ``replay`` to the ``veloce`` sub-commands."""
    p = sub.add_parser("replay", help="recompute metrics and plots from a run's MCAP log")
    p.add_argument("log", help="MCAP log written by `veloce run` (run.mcap)")
    p.add_argument("--out", default=None, help="output folder (default: <log folder>/replay)")
    p.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    p.add_argument("--json", action="store_true", help="print the metrics as JSON")
    p.set_defaults(handler=replay_command)


def replay(log: str | Path, out: str | Path, plots: bool = True) -> dict[str, Any]:
    """Write ``metrics.json`` (and the plots) in ``out`` from the log alone.

    Parameters
    ----------
    log : str or Path
        The run's MCAP log.
    out : str or Path
        The output folder (created when missing).
    plots : bool
        Draw the PNG plots.

    Returns
    -------
    dict
        The metrics written to ``metrics.json``.

    Raises
    ------
    LogError
        The log is missing, unreadable or not a run log.
    OutputError
        ``out`` cannot be written.
    """
    from veloce_mj.outputs.mcap import result_from_log
    from veloce_mj.outputs.run_files import write_outputs

    result = result_from_log(log)
    out = Path(out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"cannot create output folder {out}: {exc.strerror or exc}") from None
    return write_outputs(result, out, plots=plots, npz=False, mcap=False)


def replay_command(args: argparse.Namespace) -> int:
    """Handler of ``veloce replay``."""
    from veloce_mj.outputs.manifest import warn_if_changed
    from veloce_mj.outputs.mcap.reader import read_metadata

    log = Path(args.log)
    out = Path(args.out) if args.out else log.parent / "replay"
    warn_if_changed(log)
    metrics = replay(log, out, plots=not args.no_plots)
    end = read_metadata(log).get("log_end")
    if end is None:
        print(
            "veloce: note: the log was not finalized (the writer was killed); replayed "
            "the part before the cut",
            file=sys.stderr,
        )
    elif end.get("complete") == "false":
        print(
            f"veloce: note: writing the log was interrupted ({end.get('reason', 'unknown')})"
            "; replayed what it holds",
            file=sys.stderr,
        )
    if args.json:
        print(json.dumps(metrics, indent=2))
    else:
        nan = float("nan")
        print(
            f"{log}: {metrics['status']}; RMSE {metrics.get('rmse_cartesian_mm', nan):.4f} mm"
            f" (Cartesian), {metrics.get('rmse_joint_deg', nan):.5f} deg (joint); max torque"
            f" {metrics.get('max_torque_nm', nan):.2f} N m -> {out}"
        )
    return 0
