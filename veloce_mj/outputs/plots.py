"""PNG plots of a run in the thesis' style (Figs 2.9, 2.11-2.13, 5.x, 6.x).

Consumes any object with the :class:`~veloce_mj.engine.simulation.SimulationResult` arrays (t, X,
X_d, q, q_d, torque, signals), so a replayed log plots the same way. Converts to mm and deg
here, at the reporting edge. The thesis focuses its plots on [2, 6] s (the default window
when the run is long enough); every title names the plotted window.

Drawn with the least matplotlib work that gives these figures (``veloce run`` pays it on
every run): :class:`matplotlib.figure.Figure` on the Agg canvas without pyplot's figure
registry, one four-panel figure reused for every time-series plot (axes and ticks are built
once), fixed margins instead of a ``tight_layout`` pass (which draws the whole figure once
more), the signals figure's y labels aligned at a fixed offset, and fast PNG compression.
matplotlib is imported on first use only; a :class:`RunPlotter` holds the prepared figures
(:meth:`RunPlotter.prepare` builds the 3-D path's and the signals figure's axes too), so a
process can pay matplotlib's fixed costs before the data exists, and
:meth:`RunPlotter.plan` lists the plots to draw, so that two processes can share them
(``veloce run`` does both in :mod:`veloce_mj.outputs.plot_worker`). A long time series is
drawn from the samples its axes' pixel columns show (:mod:`veloce_mj.outputs.envelope`),
so a long window costs about what a short one does.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from functools import partial
from pathlib import Path
from types import ModuleType
from typing import TYPE_CHECKING, Any, NamedTuple, Protocol

import numpy as np
import numpy.typing as npt
from numpy.typing import NDArray

from veloce_mj.outputs.envelope import SAMPLES_PER_COLUMN, envelope

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

THESIS_WINDOW = (2.0, 6.0)  # s
_AXES = ("x", "y", "z", "s")
_JOINTS = ("q1", "q2", "q3", "q4")
_TORQUES = ("tau1", "tau2", "tau3", "tau4")
_DPI = 110
#: PNG zlib level 3: faster to encode than Pillow's default 6, for slightly larger files
#: (level 1 is no faster on these figures).
_PNG = {"compress_level": 3}
#: Margins of the four-panel figure (fractions of 8 x 8 in): room for a y label and tick
#: labels up to 9 characters ("-650.0004") without offset notation.
_GRID_MARGINS = {"left": 0.14, "right": 0.975, "top": 0.955, "bottom": 0.065, "hspace": 0.15}


class RunArrays(Protocol):
    """What the plots read from a run (a :class:`~veloce_mj.engine.simulation.SimulationResult`, a
    replayed log): t (n,) s; X, X_d (n, 4) [x, y, z, s] m; q, q_d (n, 4) rad; torque (n, 4)
    N m; optionally ``signals`` (name -> (n, k))."""

    @property
    def t(self) -> npt.ArrayLike: ...
    @property
    def X(self) -> npt.ArrayLike: ...
    @property
    def X_d(self) -> npt.ArrayLike: ...
    @property
    def q(self) -> npt.ArrayLike: ...
    @property
    def q_d(self) -> npt.ArrayLike: ...
    @property
    def torque(self) -> npt.ArrayLike: ...


def pyplot() -> ModuleType:
    """matplotlib's pyplot on the non-interactive Agg backend (imported on first use)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _figure(width: float, height: float) -> Figure:
    """A figure of ``width`` x ``height`` in on the Agg canvas, outside pyplot's registry (so
    it needs no ``close`` and pyplot is never imported)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), dpi=_DPI)  # saved at its own resolution: no
    FigureCanvasAgg(fig)  # relayout at another dpi (measured: 25 % of the drawing time)
    return fig


def _window(t: NDArray[np.float64], window: Sequence[float] | None) -> NDArray[np.bool_]:
    if window is None:
        window = THESIS_WINDOW if len(t) and t[-1] >= THESIS_WINDOW[1] else (0.0, np.inf)
    return (t >= window[0]) & (t <= window[1])


def window_label(t: NDArray[np.float64]) -> str:
    """The plotted window of times ``t`` (n,) s, for a title: ``"t = 2-6 s"``."""
    return f"t = {t[0]:g}-{t[-1]:g} s" if len(t) else "no samples"


#: One line of a panel: values (n,), colour, legend label (None: unlabelled), width (pt).
PanelLine = tuple[NDArray[np.float64], str, "str | None", float]


class _Panels:
    """A figure 8 in wide of ``n`` stacked axes sharing time, redrawn for each plot.

    Building the axes and their ticks is most of a figure's cost, so they are built once (a
    process can build them before the data exists) and only the lines, labels, title and
    legend change between plots.

    Parameters
    ----------
    n : int
        Number of axes.
    height : float
        Figure height, in.
    margins : mapping
        :meth:`matplotlib.figure.Figure.subplots_adjust` arguments (fixed margins: no
        ``tight_layout`` pass, which draws the whole figure once more).
    label_offset : float, optional
        Every y label's right edge this far left of its axes, in (aligned, at no cost);
        default: each placed past its own tick labels at each draw.
    """

    def __init__(
        self,
        n: int,
        height: float,
        margins: Mapping[str, float],
        label_offset: float | None = None,
    ) -> None:
        from matplotlib.transforms import offset_copy

        self.fig = _figure(8, height)
        self.axes: list[Axes] = list(np.atleast_1d(self.fig.subplots(n, 1, sharex=True)))
        self.fig.subplots_adjust(**margins)
        for ax in self.axes:
            ax.grid(True, alpha=0.3)
            ax.ticklabel_format(axis="y", useOffset=False)  # absolute values, no "-6.5e2"
            if label_offset is not None:  # (aligning them measures every axes' tick labels)
                left = offset_copy(ax.transAxes, fig=self.fig, x=-label_offset, units="inches")
                ax.yaxis.set_label_coords(0.0, 0.5, transform=left)
        self.axes[-1].set_xlabel("time [s]")

    def draw(
        self,
        t: NDArray[np.float64],
        panels: Sequence[Sequence[PanelLine]],
        ylabels: Sequence[str],
        title: str,
        legend: Mapping[str, Any] | None = None,
        label_size: float | None = None,
    ) -> Figure:
        """Draw ``panels[i]``'s lines against t (n,) s in axes i with y label ``ylabels[i]``
        (font size ``label_size`` pt, default matplotlib's), replacing the previous plot's;
        a legend on the top axes with ``legend``'s arguments when given; the figure."""
        for ax, lines, ylabel in zip(self.axes, panels, ylabels, strict=True):
            for line in list(ax.lines):
                line.remove()
            drawn = [
                # explicit colours: the axes' colour cycle keeps counting across plots
                ax.plot(t, values, color=colour, label=label, lw=width)[0]
                for values, colour, label, width in lines
            ]
            ax.relim()  # forget the previous plot's data limits
            ax.autoscale_view()
            _keep_visible_samples(ax, t, drawn)
            ax.set_ylabel(ylabel, fontsize=label_size)
        top = self.axes[0]
        if top.legend_ is not None:
            top.legend_.remove()
        if legend is not None:
            top.legend(**legend)
        top.set_title(title)
        return self.fig


def _keep_visible_samples(ax: Axes, t: NDArray[np.float64], lines: Sequence[Any]) -> None:
    """Reduce each of ``lines`` (against t (n,) s, the view limits set) to the samples its
    pixel columns show (:func:`~veloce_mj.outputs.envelope.envelope`); nothing to do for a
    line of few samples per column."""
    if len(t) <= SAMPLES_PER_COLUMN * ax.bbox.width:
        return
    pixels = ax.transData.transform(np.column_stack((t, np.zeros_like(t))))[:, 0]
    for line in lines:
        values = np.asarray(line.get_ydata(), dtype=np.float64)
        kept = envelope(pixels, values)
        line.set_data(t[kept], values[kept])


def _grid() -> _Panels:
    """The four-panel figure of a run's time series (8 x 8 in)."""
    return _Panels(4, 8, _GRID_MARGINS)


def _draw_grid(
    grid: _Panels,
    t: NDArray[np.float64],
    series: Mapping[str, NDArray[np.float64]],
    unit: str,
    title: str,
    labels: Sequence[str],
) -> Figure:
    """Draw every series (n, 4) against t (n,) s on ``grid``, one coordinate ``labels[j]``
    per axes with unit ``unit``; the figure."""
    panels = [
        [(values[:, j], f"C{k}", name, 1.2) for k, (name, values) in enumerate(series.items())]
        for j in range(4)
    ]
    # a one-line legend names nothing the title does not
    legend = {"loc": "upper right", "fontsize": 8} if len(series) > 1 else None
    ylabels = [_axis_label(label, unit) for label in labels]
    return grid.draw(t, panels, ylabels, title, legend)


def png_bytes(fig: Any) -> bytes:
    """``fig`` drawn and encoded as PNG."""
    import io

    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=_DPI, pil_kwargs=_PNG)
    return buffer.getvalue()


def save_png(fig: Any, path: Path) -> None:
    """Write ``fig`` as a PNG atomically (see :func:`write_pngs`)."""
    write_pngs({path: png_bytes(fig)})


def write_pngs(pngs: Mapping[Path, bytes]) -> list[Path]:
    """Write encoded plots (path -> PNG bytes) atomically (:mod:`veloce_mj.files`: never a
    half-written file; a full disk is one line, exit 2); returns the paths, in order."""
    from veloce_mj.files import write_atomic

    for path, data in pngs.items():
        write_atomic(path, data, "plot")
    return list(pngs)


def _plate_degrees_per_mm() -> float:
    """The plate's rotation per mm of s: s = (p / pi) alpha (eq 2.1), p the screw's pitch."""
    from veloce_mj.robot.params import DEFAULT_PARAMS

    return 180.0 / (1e3 * DEFAULT_PARAMS.p)


def _axis_label(name: str, unit: str) -> str:
    """A panel's y label; the fourth Cartesian coordinate says what it is, the screw's
    travel s whose plate rotation is alpha = (pi / p) s."""
    if name == "s" and unit == "mm":
        return f"s [mm]\n(plate rotation: {_plate_degrees_per_mm():g} deg/mm)"
    return f"{name} [{unit}]"


def _path_3d(
    X: NDArray[np.float64], Xd: NDArray[np.float64], title: str, fig: Figure | None = None
) -> Figure:
    """Desired (dashed) and actual end-effector paths, positions (n, 3+) mm, in 3-D, drawn
    on ``fig`` (from :func:`_path_figure`, not drawn on yet) or a new figure."""
    fig = fig if fig is not None else _path_figure()
    ax: Any = fig.axes[0]  # an mplot3d Axes3D
    ax.plot(*Xd[:, :3].T, "--", label="desired", lw=1.2)
    ax.plot(*X[:, :3].T, label="actual", lw=1.0)
    _equal_axes(ax, np.vstack([X[:, :3], Xd[:, :3]]))
    ax.ticklabel_format(useOffset=False)  # the z offset overlapped the z label
    ax.set_xlabel("x [mm]")
    ax.set_ylabel("y [mm]")
    ax.zaxis.set_tick_params(pad=12)  # labels like "-650.004" clear of their tick marks
    ax.set_zlabel("z [mm]", labelpad=30)
    ax.legend()
    ax.set_title(title)
    return fig


def _path_figure() -> Figure:
    """The empty figure of :func:`_path_3d` (7 x 6 in, one 3-D axes)."""
    fig = _figure(7, 6)
    fig.add_subplot(projection="3d")
    return fig


#: The smallest span of the 3-D path's axes, mm: a path that stays at one point is drawn in a
#: box of this size, not magnified to its rounding noise.
MIN_SPAN_MM = 10.0


def _equal_axes(ax: Any, points: NDArray[np.float64]) -> None:
    """One scale on the three axes (mm), spanning the points (n, 3): a micrometre error is not
    drawn as large as a 300 mm move (autoscaling each axis magnified z by about 1e5)."""
    if not len(points) or not np.all(np.isfinite(points)):
        return
    low, high = points.min(axis=0), points.max(axis=0)
    centre, half = (low + high) / 2, max(float(np.max(high - low)), MIN_SPAN_MM) / 2
    for axis, c in zip("xyz", centre, strict=True):
        getattr(ax, f"set_{axis}lim")(c - half, c + half)
    ax.set_box_aspect((1.0, 1.0, 1.0))


class RunPlotter:
    """Draws a run's plots (:meth:`save`); built once, it can draw many runs.

    Building it pays matplotlib's fixed costs (the import, the four-panel figure's axes and
    ticks, a first draw that loads the fonts and fills the glyph caches), so a process can
    build it ahead of the data: :mod:`veloce_mj.outputs.plot_worker` does so while the simulation
    runs, and :meth:`prepare` builds the other figures' axes too.
    """

    def __init__(self, warm_up: bool = False) -> None:
        self.grid = _grid()
        self._signals: dict[int, _Panels] = {}  # signals figures by panel count
        self._path: Figure | None = None  # a 3-D figure built ahead, used once
        if warm_up:  # mplot3d imported, fonts and glyph caches loaded before the first plot
            # (drawing a whole synthetic run instead cost more CPU and no less wall time)
            self.grid.fig.canvas.draw()
            _figure(2, 2).add_subplot(projection="3d").figure.canvas.draw()

    def prepare(self, signals: int) -> None:
        """Build ahead the axes of the 3-D path and of a signals figure of ``signals``
        panels (the run's declared signals; another count is built when drawn)."""
        if self._path is None:
            self._path = _path_figure()
            self._path.canvas.draw()  # its axes' ticks are built at a first draw
        if signals > 0 and signals not in self._signals:
            self._signals_for(signals).fig.canvas.draw()

    def _signals_for(self, n: int) -> _Panels:
        if n not in self._signals:
            self._signals[n] = _signals_panels(n)
        return self._signals[n]

    def save(
        self,
        result: RunArrays,
        out_dir: str | Path,
        window: Sequence[float] | None = None,
        title: str = "",
        units: Mapping[str, str] | None = None,
    ) -> list[Path]:
        """Write the run's plots to ``out_dir``; returns the written paths (see
        :func:`save_run_plots`)."""
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        pngs = self.render(result, window, title, units)
        return write_pngs({out / name: data for name, data in pngs.items()})

    def render(
        self,
        result: RunArrays,
        window: Sequence[float] | None = None,
        title: str = "",
        units: Mapping[str, str] | None = None,
    ) -> dict[str, bytes]:
        """The run's plots encoded, file name -> PNG bytes, in :meth:`save`'s order (nothing
        written: :mod:`veloce_mj.outputs.plot_worker` draws them before the run may keep
        them)."""
        return {plot.name: plot.draw() for plot in self.plan(result, window, title, units)}

    def plan(
        self,
        result: RunArrays,
        window: Sequence[float] | None = None,
        title: str = "",
        units: Mapping[str, str] | None = None,
    ) -> list[PlannedPlot]:
        """The run's plots still to draw, in :meth:`save`'s order (:meth:`render` draws
        them; two processes can share them out)."""
        t, sel, X, Xd, prefix, suffix = _selection(result, window, title)
        path_title = prefix + "end-effector path" + suffix
        plots = [PlannedPlot("path_3d.png", 4, partial(self._path_png, X, Xd, path_title))]
        for fname, series, unit, what, labels in _time_series(result, sel, X, Xd):
            args = (t, series, unit, prefix + what + suffix, labels)
            plots.append(PlannedPlot(fname, 4, partial(self._grid_png, *args)))
        signals = _signal_rows(result, sel)
        if signals and len(t) >= 2:
            what = prefix + "controller signals" + suffix
            draw = partial(self._signals_png, t, signals, units or {}, what)
            plots.append(PlannedPlot(SIGNALS_FILE, len(signals), draw))
        return plots

    def _path_png(self, X: NDArray[np.float64], Xd: NDArray[np.float64], title: str) -> bytes:
        fig, self._path = self._path, None  # the figure built ahead, once
        return png_bytes(_path_3d(X, Xd, title, fig))

    def _grid_png(self, *args: Any) -> bytes:
        return png_bytes(_draw_grid(self.grid, *args))

    def _signals_png(
        self, t: NDArray[np.float64], signals: Mapping[str, NDArray[np.float64]], *args: Any
    ) -> bytes:
        return png_bytes(_draw_signals(self._signals_for(len(signals)), t, signals, *args))


class PlannedPlot(NamedTuple):
    """A plot of a run still to draw (:meth:`RunPlotter.plan`)."""

    #: Its file name.
    name: str
    #: Its number of axes, a measure of its drawing time.
    panels: int
    #: Draws and encodes it: its PNG bytes.
    draw: Callable[[], bytes]


def _selection(
    result: RunArrays, window: Sequence[float] | None, title: str
) -> tuple[
    NDArray[np.float64], NDArray[np.bool_], NDArray[np.float64], NDArray[np.float64], str, str
]:
    """(t, samples, X mm, X_d mm, title prefix, title suffix) of the plotted window."""
    t = np.asarray(result.t)
    sel = _window(t, window)
    t = t[sel]
    X, Xd = 1e3 * np.asarray(result.X)[sel], 1e3 * np.asarray(result.X_d)[sel]
    prefix = f"{title}: " if title else ""
    return t, sel, X, Xd, prefix, f" ({window_label(t)})"


def run_figures(
    result: RunArrays,
    window: Sequence[float] | None = None,
    title: str = "",
    units: Mapping[str, str] | None = None,
) -> dict[str, Figure]:
    """The figures :func:`save_run_plots` writes, in memory, one figure each.

    Parameters
    ----------
    result : SimulationResult
        The run (any object with its arrays).
    window : sequence of float, optional
        [t1, t2] s, as :func:`save_run_plots`.
    title : str
        Title prefix (the scenario's name).
    units : mapping, optional
        Signal name -> SI unit, for the signals figure (:func:`signal_units`).

    Returns
    -------
    dict
        File name (``"path_3d.png"``, ...) -> :class:`matplotlib.figure.Figure`.
    """
    t, sel, X, Xd, prefix, suffix = _selection(result, window, title)
    figures = {"path_3d.png": _path_3d(X, Xd, prefix + "end-effector path" + suffix)}
    for fname, series, unit, what, labels in _time_series(result, sel, X, Xd):
        figures[fname] = _draw_grid(_grid(), t, series, unit, prefix + what + suffix, labels)
    signals = _signal_rows(result, sel)
    if signals and len(t) >= 2:
        what = prefix + "controller signals" + suffix
        panels = _signals_panels(len(signals))
        figures[SIGNALS_FILE] = _draw_signals(panels, t, signals, units or {}, what)
    return figures


#: The figure of every signal a controller declares, one panel each.
SIGNALS_FILE = "signals.png"


def signal_units(controller: str | None) -> dict[str, str]:
    """The declared signals of a registered controller, name -> SI unit (empty when the
    name is unknown or the controller declares none)."""
    from veloce_mj.control import controller as ctl

    if not controller:
        return {}
    ctl.load_plugins()
    cls = ctl.REGISTRY.get(controller)
    return {} if cls is None else {f.name: f.unit for f in cls.layout.signals}


def _signal_rows(result: RunArrays, sel: NDArray[np.bool_]) -> dict[str, NDArray[np.float64]]:
    """The controller's signals in the samples ``sel`` (n,), name -> (m, k) in declaration
    order (empty for a controller without signals)."""
    signals = getattr(result, "signals", {}) or {}
    count = int(sel.sum())
    return {k: np.asarray(v)[sel].reshape(count, -1) for k, v in signals.items()}


#: Where the signals figure's y labels end, in left of the axes: room for tick labels of
#: nine characters at matplotlib's default size ("-0.000025").
_SIGNAL_LABEL_OFFSET = 0.85


def _signals_panels(n: int) -> _Panels:
    """The figure of ``n`` controller signals, one panel each, y labels aligned."""
    height = 1.0 + 1.3 * n  # in
    return _Panels(n, height, _signals_margins(height), label_offset=_SIGNAL_LABEL_OFFSET)


def _draw_signals(
    panels: _Panels,
    t: NDArray[np.float64],
    signals: Mapping[str, NDArray[np.float64]],
    units: Mapping[str, str],
    title: str,
) -> Figure:
    """One panel per signal (m, k) against t (m,) s, in declaration order, each labelled
    with its SI unit from ``units`` (name -> unit); a signal of four columns is one line per
    joint, named in the top legend."""
    lines = [
        [
            (rows[:, j], f"C{j}", f"joint {j + 1}" if rows.shape[1] == 4 else None, 1.0)
            for j in range(rows.shape[1])
        ]
        for rows in signals.values()
    ]
    labelled = any(label is not None for _, _, label, _ in lines[0])
    legend = {"loc": "upper right", "fontsize": 7, "ncol": 4} if labelled else None
    ylabels = [f"{name} [{units.get(name) or '-'}]" for name in signals]
    return panels.draw(t, lines, ylabels, title, legend, label_size=8)


def _signals_margins(height: float) -> dict[str, float]:
    """Fixed margins of the signals figure, ``height`` in tall (fractions): the four-panel
    figure's sides, and room in inches for the title and the time axis' labels (a
    ``tight_layout`` pass draws the whole figure once more)."""
    return {
        "left": _GRID_MARGINS["left"],
        "right": _GRID_MARGINS["right"],
        "top": 1.0 - 0.35 / height,
        "bottom": 0.5 / height,
        "hspace": 0.3,
    }


def _time_series(
    result: RunArrays, sel: NDArray[np.bool_], X: NDArray[np.float64], Xd: NDArray[np.float64]
) -> list[tuple[str, dict[str, NDArray[np.float64]], str, str, Sequence[str]]]:
    """(file, series, unit, title, axis labels) of every four-panel plot of a run, the
    samples ``sel`` (n,) chosen; ``X``, ``Xd`` the selected poses in mm."""
    q, qd = np.degrees(np.asarray(result.q)[sel]), np.degrees(np.asarray(result.q_d)[sel])
    torque = np.asarray(result.torque)[sel]
    plots: list[tuple[str, dict[str, NDArray[np.float64]], str, str, Sequence[str]]] = [
        ("cartesian.png", {"desired": Xd, "actual": X}, "mm", "Cartesian coordinates", _AXES),
        ("cartesian_error.png", {"error": Xd - X}, "mm", "Cartesian tracking error", _AXES),
        ("joint_error.png", {"error": qd - q}, "deg", "joint tracking error", _JOINTS),
        ("torques.png", {"applied": torque}, "N m", "control torques", _TORQUES),
    ]
    signals = getattr(result, "signals", {}) or {}
    if "tau_adaptive" in signals:
        adaptive = {"adaptive": np.asarray(signals["tau_adaptive"])[sel]}
        plots.append(("adaptive_torques.png", adaptive, "N m", "adaptive torques", _TORQUES))
    return plots


def save_run_plots(
    result: RunArrays,
    out_dir: str | Path,
    window: Sequence[float] | None = None,
    title: str = "",
    units: Mapping[str, str] | None = None,
) -> list[Path]:
    """Write the run's plots to ``out_dir``; returns the written paths.

    Files: ``path_3d.png`` (desired vs actual end-effector path, Fig 2.9),
    ``cartesian.png`` (x, y, z, s desired vs actual, mm, Fig 2.11), ``cartesian_error.png``
    (mm, Fig 2.12), ``joint_error.png`` (deg), ``torques.png`` (N m, Fig 2.13) and, when the
    controller reports ``tau_adaptive``, ``adaptive_torques.png``; ``signals.png`` (every
    signal the controller declares, one panel each, labelled with ``units``, name -> SI
    unit). ``window`` [t1, t2] s (default: [2, 6] s when the run reaches 6 s, else all of
    it) is named in every title.
    """
    return RunPlotter().save(result, out_dir, window, title, units)
