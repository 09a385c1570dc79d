"""The run to show: read from a run's MCAP log, or simulated from a scenario first.

``SOURCE`` is what ``veloce render`` and ``veloce view`` take: a file ending in ``.mcap`` is
a log (every recorded row, from its ``/record`` topic: nothing is re-run), anything else a
scenario (a TOML file or a shipped name such as ``pd_ff``), simulated headless in memory
(no outputs written).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from veloce_mj.engine.scenario import Scenario
    from veloce_mj.engine.simulation import SimulationResult


def is_log(source: str | Path) -> bool:
    """Whether ``source`` names a run log (an ``.mcap`` file) rather than a scenario."""
    return Path(source).suffix.lower() == ".mcap"


def load_scenario(source: str | Path, overrides: Mapping[str, Any] | None = None) -> Scenario:
    """The scenario ``source`` (file or shipped name), with ``overrides`` applied."""
    from veloce_mj.control.controller import load_plugins
    from veloce_mj.engine import scenario as sc
    from veloce_mj.resources import scenario_file

    load_plugins()  # the shipped controllers (entry point), and $VELOCE_PLUGINS
    s = sc.load(scenario_file(source))
    return s.with_overrides(dict(overrides)) if overrides else s


def load_run(
    source: str | Path,
    overrides: Mapping[str, Any] | None = None,
    progress: Callable[[float], None] | None = None,
) -> SimulationResult:
    """The run ``source`` names: a log read back, or a scenario simulated.

    Parameters
    ----------
    source : str or Path
        ``RUN.mcap``, or a scenario file or shipped name.
    overrides : mapping, optional
        Scenario overrides (dotted keys, e.g. ``{"duration": 2.0}``); refused for
        a log.
    progress : callable, optional
        The simulation's progress callback (fraction 0..1).

    Raises
    ------
    LogError
        The log is missing or unreadable.
    ScenarioError
        The scenario is missing or invalid.
    VeloceError
        Overrides given for a log.
    """
    from veloce_mj.errors import VeloceError

    if is_log(source):
        from veloce_mj.outputs.mcap import result_from_log

        if overrides:
            raise VeloceError("a log is shown as recorded: scenario overrides apply to scenarios")
        return result_from_log(source)
    from veloce_mj.engine.simulation import simulate

    return simulate(load_scenario(source, overrides), progress=progress)
