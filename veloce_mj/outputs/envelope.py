"""A plotted line reduced to the samples its figure can show: the M4 envelope.

A line of n samples drawn across an axes of w pixel columns (n >> w) is drawn, to within a
pixel, by the first, the smallest, the largest and the last sample of each pixel column
(the M4 aggregation [1]_): within a column the rasterized line spans the column's smallest
to largest value, and the first and last samples join it to its neighbours; what the
removed samples changed is where a stroke wider than a pixel spills into the next column.
The columns are the axes' own (each sample's x pixel from the axes' transform, the view
limits set): columns of equal width from the first sample, as general-purpose M4 libraries
bin them (``tsdownsample``), straddle the pixel columns, and a straddling column loses the
extremes of the pixel columns it shares.

The plots of a long run (a window of 60 s recorded at 1 kHz is 60 001 samples per line) are
then drawn from at most 4 w samples per line; a line with at most
:data:`SAMPLES_PER_COLUMN` samples per column is drawn whole (the shipped scenarios'
windows: reducing it would cost about what drawing the samples it removes does).
Non-finite samples (the last rows of a diverged run) are all kept, so that the line breaks
where matplotlib breaks it.

References
----------
.. [1] U. Jugel, Z. Jerzak, G. Hackenbroich, V. Markl, "M4: A Visualization-Oriented Time
   Series Data Aggregation", Proc. VLDB Endowment 7(10), 797-808, 2014.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = ["SAMPLES_PER_COLUMN", "envelope"]

#: A line with at most this many samples per pixel column is drawn whole.
SAMPLES_PER_COLUMN = 8


def envelope(pixels: NDArray[np.float64], values: NDArray[np.float64]) -> NDArray[np.intp]:
    """The samples of a line that its axes' pixel columns show (module docstring).

    Parameters
    ----------
    pixels : ndarray
        Each sample's x position on the canvas (n,), pixels, non-decreasing (the axes'
        ``transData`` of the sample times).
    values : ndarray
        The line (n,), any unit.

    Returns
    -------
    ndarray
        Indices of the kept samples (m,), increasing: in every pixel column its first,
        last, smallest and largest finite sample, and every non-finite one; all n when
        there are at most :data:`SAMPLES_PER_COLUMN` samples per column.

    Raises
    ------
    ValueError
        ``pixels`` and ``values`` of other lengths.
    """
    n = len(values)
    if len(pixels) != n:
        raise ValueError(f"pixels and values: expected the same length, got {len(pixels)} and {n}")
    column = np.floor(pixels).astype(np.int64)
    if n == 0 or n <= SAMPLES_PER_COLUMN * (column[-1] - column[0] + 1):
        return np.arange(n)
    starts = np.flatnonzero(np.r_[True, column[1:] != column[:-1]])
    ends = np.r_[starts[1:], n] - 1
    counts = ends - starts + 1
    finite = np.isfinite(values)
    kept = [starts, ends, np.flatnonzero(~finite)]
    clean = np.where(finite, values, np.nan)  # the extremes of the finite samples
    for extreme in (np.fmin, np.fmax):  # NaN-blind: a column of none gives NaN
        best = np.repeat(extreme.reduceat(clean, starts), counts)
        hits = np.flatnonzero(clean == best)
        first = np.ones(len(hits), dtype=bool)
        first[1:] = column[hits[1:]] != column[hits[:-1]]
        kept.append(hits[first])
    return np.unique(np.concatenate(kept))
