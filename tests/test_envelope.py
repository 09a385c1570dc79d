"""veloce_mj.outputs.envelope: a long line reduced to its M4 envelope keeps the first, last,
smallest and largest sample of every pixel column (checked exactly against each column's
samples, found here by a plain loop), keeps every NaN, keeps a short line whole, and draws
the figure of the whole line (drawn by matplotlib: every pixel of either has one of the
other at most a row and a column away; every 20th sample alone misses the extremes)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from veloce_mj.outputs.envelope import SAMPLES_PER_COLUMN, envelope


def test_a_line_of_few_samples_per_column_is_kept_whole() -> None:
    pixels = np.linspace(0.0, 99.999, SAMPLES_PER_COLUMN * 100)  # 100 columns
    assert np.array_equal(envelope(pixels, np.sin(pixels)), np.arange(len(pixels)))
    assert len(envelope(np.zeros(0), np.zeros(0))) == 0


@settings(max_examples=60, deadline=None)
@given(
    n=st.integers(2, 20000),
    width=st.floats(1.0, 800.0),
    offset=st.floats(0.0, 1.0),
    seed=st.integers(0, 2**32 - 1),
)
def test_every_column_keeps_its_first_last_smallest_and_largest_sample(n, width, offset, seed):
    rng = np.random.default_rng(seed)
    pixels = offset + np.sort(rng.uniform(0.0, width, n))
    values = np.cumsum(rng.normal(size=n))  # a random walk: extremes anywhere in a column
    values[rng.integers(0, n, 3)] = rng.choice([np.nan, np.inf, 5.0], 3)
    kept = envelope(pixels, values)
    assert np.all(np.diff(kept) > 0)
    columns = np.floor(pixels).astype(int)
    if n <= SAMPLES_PER_COLUMN * (columns[-1] - columns[0] + 1):
        assert np.array_equal(kept, np.arange(n))
        return
    assert len(kept) <= 4 * len(np.unique(columns)) + np.count_nonzero(~np.isfinite(values))
    assert set(np.flatnonzero(~np.isfinite(values))) <= set(kept)
    for c in np.unique(columns):
        mine = np.flatnonzero(columns == c)
        theirs = kept[columns[kept] == c]
        assert theirs[0] == mine[0] and theirs[-1] == mine[-1], c
        finite = mine[np.isfinite(values[mine])]
        if len(finite):
            shown = values[theirs][np.isfinite(values[theirs])]
            assert shown.min() == values[finite].min() and shown.max() == values[finite].max()


def test_bad_input_is_refused() -> None:
    with pytest.raises(ValueError, match="same length"):
        envelope(np.zeros(3), np.zeros(4))


def ink(t: np.ndarray, v: np.ndarray, reduce: bool) -> tuple[np.ndarray, int]:
    """The pixels the line darkens, drawn alone on an 8 x 3 in axes at 110 dpi (reduced to
    its envelope first when ``reduce``), and the number of samples drawn."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(8, 3), dpi=110)
    canvas = FigureCanvasAgg(fig)
    ax = fig.add_axes((0.1, 0.1, 0.85, 0.8))
    ax.set_axis_off()
    (line,) = ax.plot(t, v, color="k", lw=1.0)
    ax.autoscale_view()
    if reduce:
        kept = envelope(ax.transData.transform(np.column_stack((t, v)))[:, 0], v)
        line.set_data(t[kept], v[kept])
    canvas.draw()
    return np.asarray(canvas.buffer_rgba())[..., 0] < 128, len(line.get_xdata())


def within_a_pixel(a: np.ndarray, b: np.ndarray) -> bool:
    """Whether every pixel of ``a`` has a pixel of ``b`` at most one row and one column away."""
    from scipy.ndimage import binary_dilation

    return not np.any(a & ~binary_dilation(b, np.ones((3, 3), dtype=bool)))


def test_the_envelope_draws_the_figure_of_the_whole_line() -> None:
    rng = np.random.default_rng(0)
    t = np.linspace(0.0, 60.0, 60001)
    for noise in (0.0, 0.01, 0.05):  # noise: columns full of samples, extremes anywhere
        v = np.sin(2 * np.pi * 0.3 * t) + noise * rng.normal(size=t.size)
        whole, _ = ink(t, v, reduce=False)
        reduced, drawn = ink(t, v, reduce=True)
        assert drawn <= 4 * 8 * 110 < t.size / 10
        assert within_a_pixel(whole, reduced) and within_a_pixel(reduced, whole), noise
    strided, _ = ink(t[::20], v[::20], reduce=False)  # a reduction that misses extremes
    assert not within_a_pixel(whole, strided)


def test_a_long_window_is_plotted_from_its_envelope_with_the_whole_line_s_limits(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    from veloce_mj.outputs import plots

    rng = np.random.default_rng(1)
    t = np.linspace(0.0, 60.0, 60001)
    series = {"error": np.cumsum(rng.normal(size=(t.size, 4)), axis=0)}

    def panels() -> list[tuple[int, float, tuple, tuple]]:
        fig = plots._draw_grid(plots._grid(), t, series, "mm", "error", "xyzs")
        return [
            (len(ax.lines[0].get_xdata()), ax.bbox.width, ax.get_xlim(), ax.get_ylim())
            for ax in fig.axes
        ]

    reduced = panels()
    monkeypatch.setattr(plots, "SAMPLES_PER_COLUMN", 10**9)  # every sample drawn
    whole = panels()
    for (n, width, xlim, ylim), (n_whole, _, xlim_whole, ylim_whole) in zip(
        reduced, whole, strict=True
    ):
        assert n <= 4 * width < n_whole == t.size
        assert xlim == xlim_whole and ylim == ylim_whole
