"""The score of a finished run: J of thesis eq 5.8, or the divergence penalty.

Cost (thesis eq 5.8)::

    J = int_0^T (alpha1 |e(t)| + alpha2 |Gamma(t)|) dt,   alpha1 = 1, alpha2 = 0.02

computed by :func:`veloce_mj.metrics.pso_cost` over the whole simulated run: ``e = q_d - q``
are the four actuated-joint tracking errors in rad, ``Gamma`` the four applied (saturated)
joint torques in N m, and ``|.|`` is the Euclidean norm over the four joints at each instant.

A **diverged** run (NaN, loop gap, MuJoCo warning; ``SimulationResult.status ==
"diverged"``) costs the finite penalty ``penalty * (2 - f)``, f = the fraction of the
duration simulated before the divergence, so ``J_div`` lies in [penalty, 2 penalty]
(default penalty 1e6, far above any completed run): a particle never becomes a best by
diverging, and one that diverges later ranks better than one that diverges at once.

Both the tuning (:mod:`veloce_mj.design.tuning.tune`) and the campaigns
(:mod:`veloce_mj.design.campaigns.sweep`) score their runs with :func:`run_cost`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence, Sized
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from veloce_mj.engine.scenario import Scenario
    from veloce_mj.engine.simulation import SimulationResult

#: Base of the cost of a diverged run: J_div = DIVERGED_PENALTY * (2 - completed fraction).
DIVERGED_PENALTY = 1.0e6
#: Thesis eq 5.8 weights: alpha1 on the joint error norm, alpha2 on the torque norm.
ALPHA1 = 1.0
ALPHA2 = 0.02

#: Integration window (t1, t2) of J, s; None for the whole run.
Window = Sequence[float] | None


def run_cost(
    result: SimulationResult,
    alpha1: float = ALPHA1,
    alpha2: float = ALPHA2,
    penalty: float = DIVERGED_PENALTY,
    window: Window = None,
) -> float:
    """J (eq 5.8) of a finished run, or the divergence penalty.

    Parameters
    ----------
    result : SimulationResult
        A :class:`~veloce_mj.engine.simulation.SimulationResult`.
    alpha1 : float, optional
        Weight of the joint error norm, 1/(rad s) implied (thesis: 1).
    alpha2 : float, optional
        Weight of the torque norm, 1/(N m s) implied (thesis: 0.02).
    penalty : float, optional
        Base of the divergence penalty, ``J_div = penalty (2 - f)``.
    window : Window, optional
        (t1, t2) s to integrate over, or None for the whole run.

    Returns
    -------
    float
        J (dimensionless sum of the weighted rad s and N m s terms).

    Raises
    ------
    KeyboardInterrupt
        The run was interrupted (not a cost: the search must stop).
    """
    from veloce_mj.metrics import pso_cost

    if result.status == "interrupted":
        raise KeyboardInterrupt
    duration = scenario_duration(result.scenario)
    if result.status == "completed" and len(result.t) > 1:
        J = float(pso_cost(result.t, result.q_d - result.q, result.torque, alpha1, alpha2, window))
        if math.isfinite(J):
            return J
    return float(penalty) * (2.0 - _completed_fraction(result, duration))


def _completed_fraction(result: SimulationResult, duration: float) -> float:
    """Fraction in [0, 1] of ``duration`` (s) simulated before the run stopped."""
    if result.stop_time is not None:
        done = float(result.stop_time)
    else:
        done = float(result.t[-1]) if len(result.t) else 0.0
    return min(max(done / duration, 0.0), 1.0) if duration > 0 else 0.0


def scenario_duration(scenario: Scenario) -> float:
    """The simulated time of a scenario, s: ``duration``, else its trajectory's length."""
    if scenario["duration"] is not None:
        return float(scenario["duration"])
    from veloce_mj.trajectory import NAMED_POINTS

    tr = scenario["trajectory"]
    if tr["name"] is not None and tr["name"] in NAMED_POINTS:
        points: Callable[[], Sized] = NAMED_POINTS[tr["name"]]
        n = len(points())
    else:
        n = len(tr["points"] or [0, 0])
    return float(tr["period"]) * (n - 1)
