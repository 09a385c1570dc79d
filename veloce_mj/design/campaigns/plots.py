"""``summary.png`` of a campaign: each main metric against each numeric swept key.

One panel per (metric, key): the completed runs as dots, one colour per variant, the runs
that did not complete as red crosses at the top of their variant's values. Without a numeric
swept key the x axis is the variant.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from veloce_mj.design.campaigns.csv_file import cell_float
from veloce_mj.outputs.plots import pyplot

if TYPE_CHECKING:
    from matplotlib.axes import Axes

#: Metrics plotted, when some row has them.
PLOTTED_METRICS = ("rmse_cartesian_mm", "max_torque_nm", "J")


def _panel(
    ax: Axes, rows: Sequence[dict[str, str]], metric: str, key: str, variants: Sequence[str]
) -> None:
    """One metric against one key (or the variant), every variant on the same axes."""
    for c, v in enumerate(variants):
        sel = [r for r in rows if r["variant"] == v and r["status"] == "completed"]
        y = [cell_float(r.get(metric, "")) for r in sel]
        x = (
            [cell_float(r[key]) for r in sel]
            if key != "variant"
            else [c + 0.1 * ((k % 5) - 2) for k in range(len(sel))]
        )
        ax.plot(x, y, "o", ms=4, alpha=0.7, color=f"C{c % 10}", label=v)
        bad = [r for r in rows if r["variant"] == v and r["status"] != "completed"]
        if bad and key != "variant":
            ax.plot(
                [cell_float(r[key]) for r in bad],
                [np.nanmax(y) if y else 0.0] * len(bad),
                "x",
                color="C3",
                label=f"{v} (not completed)",
            )
    if key == "variant":
        ax.set_xticks(range(len(variants)), variants)
    ax.set_xlabel(key)
    ax.set_ylabel(metric)
    ax.grid(True, alpha=0.3)


def plot_summary(
    rows: Sequence[dict[str, str]], numeric: Sequence[str], variants: Sequence[str], path: Path
) -> Path:
    """Write the summary figure.

    Parameters
    ----------
    rows : Sequence[dict[str, str]]
        The campaign CSV rows (strings).
    numeric : Sequence[str]
        Numeric swept keys (the first four become columns of panels).
    variants : Sequence[str]
        Variant names, in colour order.
    path : Path
        The PNG to write.

    Returns
    -------
    Path
        ``path``.
    """
    plt = pyplot()
    metrics = [
        m for m in PLOTTED_METRICS if any(math.isfinite(cell_float(r.get(m, ""))) for r in rows)
    ] or ["J"]
    cols = list(numeric[:4]) or ["variant"]
    fig, axes = plt.subplots(
        len(metrics), len(cols), figsize=(4.2 * len(cols), 2.8 * len(metrics)), squeeze=False
    )
    for i, m in enumerate(metrics):
        for j, key in enumerate(cols):
            _panel(axes[i][j], rows, m, key, variants)
            if i == 0 and j == 0:
                axes[i][j].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path
