"""The convergence plot of a gain search: best J per iteration over every evaluation's J."""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from veloce_mj.design.scoring import DIVERGED_PENALTY
from veloce_mj.outputs.plots import pyplot


def plot_convergence(
    history: Sequence[float],
    path: str | os.PathLike[str],
    *,
    evaluations: Sequence[tuple[int, float]] = (),
    initial: float | None = None,
    title: str = "",
) -> Path:
    """Convergence plot: best J after each iteration, each evaluation's J as a dot.

    Two panels share the iteration axis: the top one holds every evaluation (log scale
    when J spans more than a factor 20), the bottom one zooms on the best J.

    Parameters
    ----------
    history : Sequence[float]
        Best cost after iteration 1, 2, ...
    path : str or os.PathLike[str]
        PNG file to write.
    evaluations : Sequence[tuple[int, float]], optional
        (iteration, J) of every evaluation (penalties are left out).
    initial : float or None, optional
        J with the scenario's own gains (dashed line), or None.
    title : str, optional
        Figure title.

    Returns
    -------
    Path
        The PNG written.
    """
    from matplotlib.ticker import MaxNLocator

    plt = pyplot()
    fig, (ax, bx) = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    ev = [(i, c) for i, c in evaluations if math.isfinite(c) and c < DIVERGED_PENALTY]
    n_div = len(evaluations) - len(ev)
    if ev:
        it, c = zip(*ev, strict=True)
        ax.plot(
            it,
            c,
            ".",
            color="0.6",
            ms=4,
            label="evaluations" + (f" ({n_div} diverged, not shown)" if n_div else ""),
        )
    h = np.asarray(history, dtype=float)
    iters = np.arange(1, h.size + 1)
    for a in (ax, bx):
        if h.size:
            a.plot(iters, h, "-o", color="C0", lw=1.8, ms=3, label="best J")
        if initial is not None and math.isfinite(initial):
            a.axhline(initial, color="C3", ls="--", lw=1, label="scenario's own values")
        a.grid(True, alpha=0.3)
        a.xaxis.set_major_locator(MaxNLocator(integer=True))
    finite = [
        v
        for v in [*h.tolist(), *(c for _, c in ev), *([initial] if initial else [])]
        if math.isfinite(v) and v > 0
    ]
    if finite and max(finite) / min(finite) > 20:
        ax.set_yscale("log")
    ax.set_ylabel("J (eq 5.8)")
    bx.set_ylabel("best J (zoom)")
    bx.set_xlabel("iteration")
    ax.set_title(title)
    ax.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    out = Path(path)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out
