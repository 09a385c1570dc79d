"""The task a worker process runs for the tuning and the campaigns: simulate, then score.

A worker starts without the controllers registered (a fresh process imports only what it
unpickles), so every task registers them first (:func:`register_controllers`, through the
``veloce_mj.controllers`` entry points: the core never imports the plug-in package itself).

**Feed-forward cache.** Model-based feed-forward (``needs_feedforward`` controllers, e.g.
PD-FF) is the same for every run of one trajectory and nominal model; the engine memoizes
it per process (:func:`veloce_mj.engine.simulation.cached_feedforward`), so each worker computes it
once; the result is bitwise the same as an uncached run (tested).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

from veloce_mj.control import controller as ctl
from veloce_mj.design.scoring import ALPHA1, ALPHA2, DIVERGED_PENALTY, Window, run_cost

if TYPE_CHECKING:
    from veloce_mj.engine.scenario import Scenario
    from veloce_mj.engine.simulation import SimulationResult


def register_controllers() -> None:
    """Register the controllers in this process (worker processes need it too).

    Loads the ``veloce_mj.controllers`` entry points (and ``$VELOCE_PLUGINS``); the core
    never imports the plug-in package itself.
    """
    ctl.load_plugins()


def simulate_cached(scenario: Scenario, cache_feedforward: bool = True) -> SimulationResult:
    """:func:`veloce_mj.engine.simulation.simulate` in a worker: registers the controllers first.

    Parameters
    ----------
    scenario : Scenario
        The scenario to run.
    cache_feedforward : bool, optional
        Reuse the per-process feed-forward cache; False empties it first (to check that
        caching changes nothing).

    Returns
    -------
    SimulationResult
        The run (status ``"completed"``, ``"diverged"``, ...).

    Raises
    ------
    KeyboardInterrupt
        The run was interrupted (Ctrl-C or SIGTERM): the batch ends there.
    """
    from veloce_mj.engine.simulation import (
        clear_feedforward_cache,
        end_batch_if_interrupted,
        simulate,
    )

    register_controllers()
    if not cache_feedforward:
        clear_feedforward_cache()
    return end_batch_if_interrupted(simulate(scenario))  # Ctrl-C ends the search or campaign


@dataclass(frozen=True)
class ScoredRun:
    """A simulated run and its J.

    Attributes
    ----------
    result : SimulationResult
        The run.
    cost : float
        J (eq 5.8) of the run, or the divergence penalty.
    """

    result: SimulationResult
    cost: float


def simulate_and_score(
    scenario: Scenario,
    *,
    alpha1: float = ALPHA1,
    alpha2: float = ALPHA2,
    penalty: float = DIVERGED_PENALTY,
    window: Window = None,
    cache_feedforward: bool = True,
) -> ScoredRun:
    """Simulate a scenario (in this process) and score it with :func:`~veloce_mj.design.
    scoring.run_cost`.

    Parameters
    ----------
    scenario : Scenario
        The scenario to run.
    alpha1, alpha2 : float, optional
        Eq 5.8 weights (thesis: 1, 0.02).
    penalty : float, optional
        Base of the divergence penalty.
    window : Window, optional
        (t1, t2) s of the integral, or None for the whole run.
    cache_feedforward : bool, optional
        Reuse the per-process feed-forward cache.

    Raises
    ------
    KeyboardInterrupt
        The run was interrupted.
    """
    result = simulate_cached(scenario, cache_feedforward)
    return ScoredRun(result, run_cost(result, alpha1, alpha2, penalty, window))
