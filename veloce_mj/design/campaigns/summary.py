"""Summary of a campaign table: counts by status and, per variant, the main metrics' ranges.

``summary.json`` holds ``runs`` (rows in the CSV), ``status`` (rows by status) and, per
variant, ``runs``, ``completed`` and for each metric of :data:`SUMMARY_METRICS` the mean, min
and max over its completed runs. ``summary.png`` (:mod:`veloce_mj.design.campaigns.plots`)
plots each main metric against each numeric swept key.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from veloce_mj.design.campaigns.csv_file import cell_float, read_rows

SUMMARY_METRICS = (
    "rmse_cartesian_mm",
    "max_error_cartesian_mm",
    "rmse_joint_deg",
    "max_torque_nm",
    "iau_nm_s",
    "J",
)


def _variant_stats(rows: Sequence[dict[str, str]], variant: str) -> dict[str, Any]:
    """Runs, completed runs and the mean/min/max of each summary metric of one variant."""
    sel = [r for r in rows if r["variant"] == variant and r["status"] == "completed"]
    stats = {}
    for m in SUMMARY_METRICS:
        vals = np.array([cell_float(r.get(m, "")) for r in sel])
        vals = vals[np.isfinite(vals)]
        if vals.size:
            stats[m] = {
                "mean": float(vals.mean()),
                "min": float(vals.min()),
                "max": float(vals.max()),
            }
    return {
        "runs": sum(r["variant"] == variant for r in rows),
        "completed": len(sel),
        "metrics": stats,
    }


def _numeric_keys(rows: Sequence[dict[str, str]], swept: Sequence[str]) -> list[str]:
    """Swept keys with a number in every row and more than one value."""
    return [
        k
        for k in swept
        if rows
        and all(math.isfinite(cell_float(r.get(k, ""))) for r in rows)
        and len({r.get(k) for r in rows}) > 1
    ]


def summarize(
    csv_path: str | os.PathLike[str],
    out_dir: str | os.PathLike[str],
    swept: Sequence[str] = (),
    plots: bool = True,
) -> tuple[Path, Path | None, dict[str, int]]:
    """Write summary.json (and summary.png) from a campaign CSV.

    Parameters
    ----------
    csv_path : str or os.PathLike[str]
        The campaign table.
    out_dir : str or os.PathLike[str]
        Folder of the outputs.
    swept : Sequence[str], optional
        The swept override keys (the numeric ones become the plot's x axes).
    plots : bool, optional
        Write summary.png.

    Returns
    -------
    tuple
        (summary.json path, summary.png path or None, status counts).
    """
    rows = read_rows(csv_path)
    out = Path(out_dir)
    counts: dict[str, int] = {}
    for r in rows:
        counts[r["status"]] = counts.get(r["status"], 0) + 1
    variants = sorted({r["variant"] for r in rows})
    per_variant = {v: _variant_stats(rows, v) for v in variants}
    summary = {"runs": len(rows), "status": counts, "variants": per_variant}
    summary_path = out / "summary.json"
    summary_path.write_text(json.dumps(summary, indent=2) + "\n")
    plot_path = None
    if plots and rows:
        from veloce_mj.design.campaigns.plots import plot_summary

        plot_path = plot_summary(rows, _numeric_keys(rows, swept), variants, out / "summary.png")
    return summary_path, plot_path, counts
