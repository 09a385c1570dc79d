"""The Python API in one import: ``import veloce_mj as vm``.

::

    import veloce_mj as vm

    vm.scenarios()                      # the shipped scenarios' names
    s = vm.load("pd_ff", duration=2.0)  # a validated scenario, overrides merged in
    run = vm.run("pd_ff", duration=2.0, plant={"preset": "hardware"},
                 controller={"params": {"kp": 300.0}})
    run.metrics["rmse_cartesian_mm"]    # what metrics.json holds
    run.t, run.q, run.X, run.X_d, run.torque, run.signals   # arrays, SI units
    run.plot()                          # the run's figures (shown inline in Jupyter)
    run.save("runs/pd_ff")              # exactly what ``veloce run`` writes
    run.to_mcap("pd_ff.mcap")           # the log alone
    ctx, c = vm.context("pd_ff")        # the controller's run context, reset: test a law

Overrides are the scenario's own tables and keys, merged into the file's values: a keyword
names a top-level key (``duration=2.0``) or a table (``plant={"preset": "hardware"}``),
whose mapping is merged key by key, nested tables included, so only what it names changes.
Dotted keys go in ``overrides={"plant.payload.mass": 2.0}`` and set exactly that value (a
mapping there replaces the table it names). Every function that takes a
scenario takes a shipped name, a TOML path or a :class:`~veloce_mj.engine.scenario.Scenario`.
The shipped controllers and the plug-ins (entry points, ``$VELOCE_PLUGINS``) load
themselves on first use.

This module sits beside the CLI, above the engine and the outputs (``docs/architecture.md``);
nothing in the package imports it.
"""

from __future__ import annotations

import functools
import io
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from veloce_mj.control.controller import ControlContext, Controller
    from veloce_mj.engine.scenario import Scenario
    from veloce_mj.engine.simulation import SimulationResult

__all__ = ["Run", "context", "load", "run", "scenarios"]


def scenarios() -> list[str]:
    """The names of the shipped scenarios, sorted (``veloce scenarios``).

    Returns
    -------
    list of str
        Names that :func:`load` and :func:`run` take.
    """
    from veloce_mj.resources import shipped_scenarios

    return list(shipped_scenarios())


def load(
    source: str | Path | Scenario,
    *,
    overrides: Mapping[str, Any] | None = None,
    **tables: Any,
) -> Scenario:
    """A validated scenario, with overrides merged in.

    Parameters
    ----------
    source : str, Path or Scenario
        A shipped scenario's name (``"pd_ff"``), a TOML file, or a scenario.
    overrides : mapping, optional
        Dotted keys and their values (``{"plant.payload.mass": 2.0}``), applied after
        ``tables``.
    **tables
        Top-level keys and tables of the scenario format (``duration=2.0``,
        ``controller={"params": {"kp": 300.0}}``); a mapping is merged into the table it
        names, key by key.

    Returns
    -------
    Scenario
        The scenario, validated again with the overrides.

    Raises
    ------
    ScenarioError
        The file is missing or invalid, or an override makes it invalid (one line naming the
        file and the key).
    """
    from veloce_mj.engine import scenario as sc

    base = source if isinstance(source, sc.Scenario) else sc.load(source)
    changes = {**tables, **dict(overrides or {})}
    return base.with_overrides(changes) if changes else base


def run(
    source: str | Path | Scenario,
    *,
    out: str | Path | None = None,
    overrides: Mapping[str, Any] | None = None,
    **tables: Any,
) -> Run:
    """Simulate a scenario headless.

    Parameters
    ----------
    source : str, Path or Scenario
        As :func:`load`.
    out : str or Path, optional
        Also write the run's files into this folder (:meth:`Run.save`).
    overrides : mapping, optional
        Dotted keys, as :func:`load`.
    **tables
        Top-level keys and tables, as :func:`load`.

    Returns
    -------
    Run
        The run; ``run.status`` says whether it completed, diverged or was interrupted.

    Raises
    ------
    ScenarioError
        Invalid scenario or overrides.
    """
    from veloce_mj.engine.simulation import simulate

    _load_controllers()
    result = Run(simulate(load(source, overrides=overrides, **tables)))
    if out is not None:
        result.save(out)
    return result


def context(
    source: str | Path | Scenario,
    *,
    controller: Controller | None = None,
    overrides: Mapping[str, Any] | None = None,
    **tables: Any,
) -> tuple[ControlContext, Controller]:
    """The context a run of the scenario would give its controller, and the controller,
    reset: a law tested tick by tick in one call (``ctx, c = vm.context("pd_ff")``, then
    ``c(t, q, q_dot)``: one tick of the law, interpreted, the torque (4,) N m; or the law
    itself on ``c.p``, ``c.s``, ``c.tab``, ``c.sig``).

    Parameters
    ----------
    source : str, Path or Scenario
        As :func:`load`.
    controller : Controller, optional
        Your controller (default: the scenario's, from its parameters).
    overrides : mapping, optional
        Dotted keys, as :func:`load`.
    **tables
        Top-level keys and tables, as :func:`load`.

    Returns
    -------
    tuple
        (:class:`~veloce_mj.control.controller.ControlContext`: the trajectory, control
        period, feed-forward, parameters, torque limit and nominal model of the run; the
        reset controller).

    Raises
    ------
    ScenarioError
        Invalid scenario or overrides, or what the run would refuse before it starts.
    """
    from veloce_mj.engine.simulation import control_context

    _load_controllers()
    return control_context(load(source, overrides=overrides, **tables), controller)


@functools.cache
def _load_controllers() -> None:
    """The shipped controllers and the plug-ins, registered once per process."""
    from veloce_mj.control.controller import load_plugins

    load_plugins()


class Run:
    """A finished run: its metrics, its arrays (SI units), its figures and files.

    Attribute access falls through to the
    :class:`~veloce_mj.engine.simulation.SimulationResult` (``t`` (n,) s, ``q``, ``q_d``,
    ``q_dot`` (n, 4) rad and rad/s, ``X``, ``X_d`` (n, 4) m, ``torque`` (n, 4) N m,
    ``signals`` (name -> (n, ...)), ``status``, ``message``, ...).

    Parameters
    ----------
    result : SimulationResult
        What :func:`~veloce_mj.engine.simulation.simulate` returned.
    """

    def __init__(self, result: SimulationResult) -> None:
        self.result = result

    def __getattr__(self, name: str) -> Any:
        if name == "result":  # not set yet (unpickling): no recursion
            raise AttributeError(name)
        return getattr(self.result, name)

    def __repr__(self) -> str:
        rmse = self.metrics.get("rmse_cartesian_mm")
        figure = f", RMSE {rmse:.4g} mm" if isinstance(rmse, float) else ""
        return f"<Run {self.result.scenario.name!r}: {self.result.status}{figure}>"

    @functools.cached_property
    def metrics(self) -> dict[str, Any]:
        """What ``metrics.json`` holds: the tracking indices (each unit in its key's name),
        the status, the saturation time and the run's settings."""
        from veloce_mj.outputs.run_files import run_metrics

        return run_metrics(self.result)

    def plot(self, window: tuple[float, float] | None = None) -> dict[str, Figure]:
        """The run's figures, as ``veloce run`` draws them (file name -> figure).

        Inside Jupyter (an IPython kernel) the figures are also displayed.

        Parameters
        ----------
        window : (float, float), optional
            Time window [t1, t2] s (default: the scenario's ``output.plot_window``, else the
            thesis' [2, 6] s when the run reaches 6 s, else the whole run).

        Returns
        -------
        dict
            ``"path_3d.png"``, ``"cartesian.png"``, ... -> :class:`matplotlib.figure.Figure`.
        """
        from veloce_mj.outputs.plots import run_figures, signal_units

        data = self.result.scenario.data
        chosen = window if window is not None else data.get("output", {}).get("plot_window")
        units = signal_units(data.get("controller", {}).get("name"))
        figures = run_figures(self.result, chosen, self.result.scenario.name or "", units)
        _display(figures.values())
        return figures

    def save(self, folder: str | Path) -> Path:
        """Write exactly what ``veloce run`` writes: ``metrics.json``, ``results.npz``, the
        plots and ``run.mcap``.

        Parameters
        ----------
        folder : str or Path
            The output folder (created when missing; files of the same names replaced).

        Returns
        -------
        Path
            The folder.

        Raises
        ------
        OutputError
            A file cannot be written.
        """
        from veloce_mj.outputs.run_files import write_outputs

        write_outputs(self.result, folder)
        return Path(folder)

    def to_mcap(self, path: str | Path) -> Path:
        """Write the run's MCAP log (the file ``veloce run`` writes as ``run.mcap``).

        Parameters
        ----------
        path : str or Path
            The ``.mcap`` file.

        Returns
        -------
        Path
            The file.
        """
        from veloce_mj.outputs.mcap import write_mcap

        return write_mcap(self.result, path, metrics=self.metrics)


def _display(figures: Any) -> None:
    """Show figures inline when running in an IPython kernel (Jupyter); else nothing."""
    import sys

    if "IPython" not in sys.modules:
        return
    from IPython import get_ipython
    from IPython.display import Image, display

    shell = get_ipython()
    if shell is None or getattr(shell, "kernel", None) is None:
        return
    for fig in figures:  # as PNG bytes: the figures live outside pyplot, whatever the backend
        buffer = io.BytesIO()
        fig.savefig(buffer, format="png")
        display(Image(data=buffer.getvalue(), format="png"))  # type: ignore[no-untyped-call]
