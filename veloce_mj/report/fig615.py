"""Fig 6.15's claim tested: "faster convergence for higher beta" (L1-FF, FO adaptation).

Each beta runs with the payload schedule (on at 2.8 s, off at 5.6 s) and, for each window,
with a twin identical up to that window's change: without payload (the change at 2.8 s), and
with the payload staying on (the change at 5.6 s). Until the change the run and its twin are
the same run, so ``e_d = x_err(run) - x_err(twin)`` is the response to that change alone
(the tracking error of the trajectory and the earlier change cancel). Per beta and window
(the change falls 0.2 s after the window's start): the peak ``|e_d|``, the IAE of ``e_d``,
the equivalent decay time ``IAE / peak`` (``tau`` for an exponential ``peak exp(-t/tau)``:
how fast the error converges whatever its size) and the settling time (the last instant
``|e_d|`` exceeds :data:`SETTLE_FRACTION` of the peak, from the change; the window's length
when it never settles).

The claim is reproduced when the decay time falls with beta in both windows (Spearman's
rank correlation <= -:data:`TREND`), reversed when it rises (>= +:data:`TREND`), else not
reproduced (no monotone trend).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]

#: Settling threshold: a fraction of the window's peak |e_d|.
SETTLE_FRACTION = 0.1
#: |Spearman rho| above which the settling times follow beta (monotone enough).
TREND = 0.8
#: Delay of the payload change after each window's start, s (``FIG615_WINDOWS``).
CHANGE_AFTER = 0.2
REPRODUCED = "reproduced"
REVERSED = "reversed (slower for higher beta)"
NOT_REPRODUCED = "not reproduced (no monotone trend)"


@dataclass(frozen=True)
class Response:
    """The disturbance response of one beta in one window.

    Attributes
    ----------
    peak_mm : float
        Largest ``|e_d|`` after the change, mm.
    settle_s : float
        Settling time from the change, s (last instant ``|e_d|`` > fraction x peak).
    iae_mm_s : float
        Integral of ``|e_d|`` from the change to the window's end, mm s.
    decay_s : float
        Equivalent decay time IAE / peak, s.
    """

    peak_mm: float
    settle_s: float
    iae_mm_s: float
    decay_s: float


def response(t: FloatArray, e_d: FloatArray, t_change: float, t_end: float) -> Response | None:
    """The response to a change at ``t_change`` (s) until ``t_end`` (s).

    Parameters
    ----------
    t : (n,) array
        Time, s.
    e_d : (n,) array
        The disturbance response, m.
    t_change, t_end : float
        The change and the window's end, s.

    Returns
    -------
    Response or None
        None when no sample falls after the change or the response is zero.
    """
    sel = (t >= t_change) & (t <= t_end)
    if np.count_nonzero(sel) < 2:
        return None
    ts, e = t[sel], np.abs(e_d[sel])
    peak = float(np.max(e))
    if peak == 0:
        return None
    above = np.nonzero(e > SETTLE_FRACTION * peak)[0]
    settle = float(ts[above[-1]] - t_change)
    iae = float(np.sum(0.5 * (e[1:] + e[:-1]) * np.diff(ts)))
    return Response(peak * 1e3, settle, iae * 1e3, iae / peak)


def trend(betas: Sequence[float], values: Sequence[float]) -> float:
    """Spearman's rank correlation of ``values`` with ``betas`` (nan when undefined)."""
    from scipy import stats

    if len(betas) < 3 or np.ptp(np.asarray(values, dtype=float)) == 0:
        return math.nan
    return float(stats.spearmanr(betas, values).statistic)


def claim_verdict(rhos: Sequence[float]) -> str:
    """:data:`REPRODUCED` when every window's rho <= -TREND, :data:`REVERSED` when every
    one >= TREND, else :data:`NOT_REPRODUCED`."""
    if rhos and all(math.isfinite(r) and r <= -TREND for r in rhos):
        return REPRODUCED
    if rhos and all(math.isfinite(r) and r >= TREND for r in rhos):
        return REVERSED
    return NOT_REPRODUCED


@dataclass(frozen=True)
class Fig615:
    """The test of Fig 6.15 on one plant: responses per beta and window, the rank
    correlation of the decay time with beta per window, and the verdict."""

    betas: tuple[float, ...]
    responses: dict[float, list[Response | None]]
    rhos: list[float]
    verdict: str


#: One beta's arrays: time (s), x error of the run (m), and per window the twin's x error (m).
Arrays = tuple[FloatArray, FloatArray, Sequence[FloatArray]]


def analyse(runs: Mapping[float, Arrays | None], windows: Sequence[tuple[float, float]]) -> Fig615:
    """Responses, trends and verdict of the beta sweep.

    Parameters
    ----------
    runs : mapping beta -> (t, x_err of the run, [x_err of each window's twin]) or None
        The arrays of each beta's runs (same grid), s and m; None: missing.
    windows : sequence of (t1, t2)
        The windows, s; the change falls :data:`CHANGE_AFTER` after t1.

    Returns
    -------
    Fig615
    """
    responses: dict[float, list[Response | None]] = {}
    for beta, arrays in runs.items():
        if arrays is None:
            responses[beta] = [None] * len(windows)
            continue
        t, x_err, twins = arrays
        row: list[Response | None] = []
        for (t1, t2), twin in zip(windows, twins, strict=True):
            n = min(len(t), len(x_err), len(twin))
            row.append(response(t[:n], x_err[:n] - twin[:n], t1 + CHANGE_AFTER, t2))
        responses[beta] = row
    rhos = []
    for w in range(len(windows)):
        pairs = [(b, resp.decay_s) for b, r in responses.items() if (resp := r[w]) is not None]
        rhos.append(trend([b for b, _ in pairs], [s for _, s in pairs]))
    return Fig615(tuple(runs), responses, rhos, claim_verdict(rhos))
