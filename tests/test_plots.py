"""The run plots (:mod:`veloce_mj.outputs.plots`) and the imports that keep commands light.

Plots: every figure of :func:`~veloce_mj.outputs.plots.save_run_plots` is written with the expected
title (naming the plotted window), axis labels with units, no offset notation on any axis
(z and s sit near -650 mm and -20 mm), a legend only where it names several lines, and
limits of its own data although one figure is reused across the plots.

Imports (each in a fresh interpreter, reading ``sys.modules``): building the ``veloce``
parser (``veloce --help``) and ``veloce scenarios`` import none of MuJoCo, Pinocchio,
matplotlib, numba, SciPy; ``veloce run --no-plots`` imports no matplotlib; ``import
veloce_mj`` needs neither numpy nor :mod:`importlib.metadata`, and its public names still
import.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest

HEAVY = ("mujoco", "pinocchio", "matplotlib", "numba", "scipy")
S_LABEL = "s [mm]\n(plate rotation: 3 deg/mm)"  # s = (p / pi) alpha, p = 60 mm
GRID_FILES = {
    "cartesian.png": ("Cartesian coordinates", ["x [mm]", "y [mm]", "z [mm]", S_LABEL]),
    "cartesian_error.png": ("Cartesian tracking error", ["x [mm]", "y [mm]", "z [mm]", S_LABEL]),
    "joint_error.png": ("joint tracking error", [f"q{j} [deg]" for j in range(1, 5)]),
    "torques.png": ("control torques", [f"tau{j} [N m]" for j in range(1, 5)]),
    "adaptive_torques.png": ("adaptive torques", [f"tau{j} [N m]" for j in range(1, 5)]),
}


def _run(duration: float, dt: float = 2e-3) -> SimpleNamespace:
    """A synthetic run: square path at z = -0.65 m, s = -0.02 m with micrometre errors."""
    t = np.arange(0.0, duration + dt / 2, dt)
    Xd = np.column_stack(
        [0.15 * np.cos(np.pi * t), 0.15 * np.sin(np.pi * t), -0.65 + 0 * t, -0.02 + 0 * t]
    )
    X = Xd + 1e-6 * np.sin(7.0 * t)[:, None]
    qd = 0.3 * np.sin(np.outer(t, [1.0, 2.0, 3.0, 4.0]))
    torque = 1.0 + np.cos(np.outer(t, [1.0, 1.5, 2.0, 2.5]))
    return SimpleNamespace(
        t=t,
        X=X,
        X_d=Xd,
        q=qd + 1e-5,
        q_d=qd,
        torque=torque,
        signals={"tau_adaptive": 0.01 * torque},
    )


def _capture(monkeypatch: pytest.MonkeyPatch) -> dict[str, dict[str, Any]]:
    """Record each figure's texts when it is encoded (the grid figure is redrawn in place),
    under its file's name once written."""
    import io

    from matplotlib.figure import Figure
    from PIL import Image

    from veloce_mj.outputs import plots

    seen: dict[str, dict[str, Any]] = {}
    drawn: list[dict[str, Any]] = []
    encode, write = plots.png_bytes, plots.write_pngs

    def png_bytes(fig: Figure) -> bytes:
        data = encode(fig)  # draws: offset texts are computed here
        axes = fig.get_axes()
        legend = axes[0].get_legend()
        drawn.append(
            {
                "size": Image.open(io.BytesIO(data)).size,  # pixels of the PNG
                "titles": [ax.get_title() for ax in axes],
                "xlabels": [ax.get_xlabel() for ax in axes],
                "ylabels": [ax.get_ylabel() for ax in axes],
                "zlabel": getattr(axes[0], "get_zlabel", lambda: None)(),
                "offsets": [
                    a.get_offset_text().get_text()
                    for ax in axes
                    for a in (ax.xaxis, ax.yaxis, getattr(ax, "zaxis", ax.yaxis))
                ],
                "legend": None if legend is None else [x.get_text() for x in legend.get_texts()],
                "lines": [len(ax.lines) for ax in axes],
                "ylims": [ax.get_ylim() for ax in axes],
            }
        )
        return data

    def write_pngs(pngs: dict[Path, bytes]) -> list[Path]:
        assert len(drawn) == len(pngs)  # each written plot was encoded just before
        seen.update({path.name: state for path, state in zip(pngs, drawn, strict=True)})
        drawn.clear()
        return write(pngs)

    monkeypatch.setattr(plots, "png_bytes", png_bytes)  # every plot is encoded through it
    monkeypatch.setattr(plots, "write_pngs", write_pngs)  # and written through it
    return seen


def test_run_plots_titles_labels_no_offset(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Every file is written; titles name the run and the [2, 6] s window; y labels carry
    units; no axis uses offset notation; only the two-line plot has a legend; each panel
    holds only its own lines and is scaled to them (the figure is reused)."""
    from veloce_mj.outputs.plots import save_run_plots

    seen = _capture(monkeypatch)
    run = _run(8.0)
    written = save_run_plots(run, tmp_path, title="demo")
    assert [p.name for p in written] == ["path_3d.png", *GRID_FILES, "signals.png"]
    assert all(p.stat().st_size > 10_000 for p in written)

    path = seen["path_3d.png"]
    assert path["titles"] == ["demo: end-effector path (t = 2-6 s)"]
    assert path["xlabels"] == ["x [mm]"] and path["ylabels"] == ["y [mm]"]
    assert path["zlabel"] == "z [mm]"
    assert path["legend"] == ["desired", "actual"]
    assert path["size"] == (770, 660)  # 7 x 6 in at 110 dpi
    assert not any(path["offsets"]), path["offsets"]

    for name, (what, ylabels) in GRID_FILES.items():
        fig = seen[name]
        assert fig["size"] == (880, 880), name  # 8 x 8 in at 110 dpi
        assert fig["titles"][0] == f"demo: {what} (t = 2-6 s)", name
        assert fig["ylabels"] == ylabels, name
        assert fig["xlabels"][-1] == "time [s]", name
        assert not any(fig["offsets"]), (name, fig["offsets"])
        n_lines = 2 if name == "cartesian.png" else 1
        assert fig["lines"] == [n_lines] * 4, name
        assert fig["legend"] == (["desired", "actual"] if n_lines == 2 else None), name
    # torques (0..2 N m) and adaptive torques (0..0.02 N m) each get their own limits
    assert seen["torques.png"]["ylims"][0][1] > 1.9
    assert seen["adaptive_torques.png"]["ylims"][0][1] < 0.03


def test_short_run_plots_whole_run(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A run shorter than 6 s is plotted whole, and the title says so; no adaptive plot
    without ``tau_adaptive``."""
    from veloce_mj.outputs.plots import save_run_plots

    seen = _capture(monkeypatch)
    run = _run(3.0)
    run.signals = {}
    written = save_run_plots(run, tmp_path)
    assert "adaptive_torques.png" not in {p.name for p in written}
    assert seen["torques.png"]["titles"][0] == "control torques (t = 0-3 s)"


def _modules_after(code: str) -> dict[str, bool]:
    """Which of HEAVY (and numpy, importlib.metadata) a fresh interpreter holds after
    running ``code``."""
    probe = (
        f"{code}\nimport sys, json\n"
        f"print(json.dumps({{m: m in sys.modules for m in "
        f"{[*HEAVY, 'numpy', 'importlib.metadata']!r}}}))"
    )
    done = subprocess.run(
        [sys.executable, "-c", probe], capture_output=True, text=True, check=True, timeout=300
    )
    result: dict[str, bool] = json.loads(done.stdout.strip().splitlines()[-1])
    return result


def test_help_imports_no_heavy_module() -> None:
    """Building the whole ``veloce`` parser (what ``veloce --help`` does) imports none of
    MuJoCo, Pinocchio, matplotlib, numba, SciPy."""
    loaded = _modules_after("from veloce_mj.cli import build_parser\nbuild_parser()")
    assert not any(loaded[m] for m in HEAVY), loaded


def test_scenarios_imports_no_heavy_module() -> None:
    """``veloce scenarios`` (text and JSON) lists without MuJoCo, numba or matplotlib."""
    for flag in ("", ", '--json'"):
        loaded = _modules_after(
            "import contextlib, io\nfrom veloce_mj.cli import main\n"
            f"with contextlib.redirect_stdout(io.StringIO()):\n    main(['scenarios'{flag}])"
        )
        assert not any(loaded[m] for m in HEAVY), (flag, loaded)


def test_run_without_plots_imports_no_matplotlib(tmp_path: Path) -> None:
    """``veloce run --no-plots --no-mcap`` never imports matplotlib (nor does importing
    :mod:`veloce_mj.outputs.plots`)."""
    out = tmp_path / "run"
    loaded = _modules_after(
        "import veloce_mj.outputs.plots\nfrom veloce_mj.cli import main\n"
        f"assert main(['run', 'pd_ff', '--duration', '0.02', '--no-plots', '--no-mcap', "
        f"'--quiet', '--out', {str(out)!r}]) == 0"
    )
    assert not loaded["matplotlib"], loaded
    assert (out / "metrics.json").is_file() and not list(out.glob("*.png"))


def test_package_import_is_light_and_names_importable() -> None:
    """``import veloce_mj`` loads neither numpy nor importlib.metadata; ``__version__``,
    ``MODEL_PATH`` and ``PACKAGE_DIR`` still import (the version on first access)."""
    loaded = _modules_after("import veloce_mj")
    assert not loaded["numpy"] and not loaded["importlib.metadata"], loaded
    import veloce_mj
    from veloce_mj import MODEL_PATH, PACKAGE_DIR, __version__

    assert isinstance(__version__, str) and __version__
    assert MODEL_PATH.is_file() and PACKAGE_DIR.is_dir()
    with pytest.raises(AttributeError):
        _ = veloce_mj.no_such_name  # type: ignore[attr-defined]


def test_cli_defaults_match_the_modules_they_mirror(vm: Any) -> None:
    """The workspace flags' defaults equal :mod:`veloce_mj.design.workspace`'s, and the
    physics step that ``veloce scenarios`` reads from the MJCF equals MuJoCo's."""
    from veloce_mj.cli import workspace
    from veloce_mj.design import workspace as ws
    from veloce_mj.engine.convergence import model_timestep

    for name in ("DEFAULT_X", "DEFAULT_Y", "DEFAULT_Z", "DEFAULT_S", "DEFAULT_STEP"):
        assert getattr(workspace, name) == getattr(ws, name), name
    assert model_timestep() == vm.mj.opt.timestep


def test_the_path_is_drawn_at_one_scale_and_s_says_what_it_is():
    """path_3d: the three axes span the same length (a 3 um error was drawn as tall as a
    300 mm move); the fourth Cartesian panel names the plate's rotation per mm of s
    (s = (p / pi) alpha, p = 60 mm: 3 deg/mm)."""
    import numpy as np

    from veloce_mj.outputs.plots import run_figures

    t = np.linspace(0.0, 1.0, 50)
    X = np.zeros((50, 4))
    X[:, 0] = 0.15 * np.cos(np.pi * t)  # a 300 mm move in x
    X[:, 2] = -0.65 + 3e-6 * np.sin(9 * t)  # micrometres in z
    run = type("Run", (), {"t": t, "X": X, "X_d": X.copy(), "q": np.zeros((50, 4))})()
    run.q_d, run.torque, run.signals = np.zeros((50, 4)), np.zeros((50, 4)), {}
    figures = run_figures(run)
    ax = figures["path_3d.png"].axes[0]
    spans = [np.ptp(getattr(ax, f"get_{a}lim")()) for a in "xyz"]
    assert spans == pytest.approx([300.0, 300.0, 300.0], rel=1e-9)
    s_label = figures["cartesian.png"].axes[3].get_ylabel()
    assert s_label.startswith("s [mm]") and "3 deg/mm" in s_label


def test_an_empty_fig615_panel_says_why(monkeypatch, tmp_path):
    """A shortened report's runs end before the second window: that panel says so (the
    run's end and the window) instead of staying blank; the first panel keeps its lines."""
    import matplotlib.pyplot as plt

    from veloce_mj.report import figures

    kept = []
    monkeypatch.setattr(plt, "close", lambda fig=None: kept.append(fig))
    t = np.linspace(0.0, 3.0, 301)
    curves = [
        figures.Curve(label=f"beta = {b}", t=t, y=1e-4 * b * np.sin(5 * t)) for b in (0.6, 0.9)
    ]
    figures.fig615(curves, [(2.6, 4.4), (5.4, 7.2)], tmp_path / "f.png")
    first, second = kept[-1].axes
    assert len(first.lines) == 2 + 1  # two betas and the change's marker
    texts = [x.get_text() for x in second.texts]
    assert texts == ["no data: the runs end at t = 3 s,\nbefore this window (5.4-7.2 s)"]
    assert not [x.get_text() for x in first.texts]
