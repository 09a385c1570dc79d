"""The objective of the gain tuning: controller parameters x -> J of the simulated scenario.

One evaluation = one closed-loop MuJoCo run of the scenario with the controller parameters
overridden (``controller.params.<name> = value``) and, optionally, a shorter duration or
other settings, scored by :func:`veloce_mj.design.scoring.run_cost` (J of eq 5.8, or the
divergence penalty). :class:`ScenarioCost` is a picklable module-level object, so
:class:`~veloce_mj.design.tuning.pso.ProcessPoolEvaluator` can ship it to worker processes, which
register the controllers themselves (:mod:`veloce_mj.design.scenario_task`).
"""

from __future__ import annotations

import math
import os
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from veloce_mj.control import controller as ctl
from veloce_mj.control.tunable import SCALES, from_search, to_search
from veloce_mj.design.scenario_task import register_controllers, simulate_and_score
from veloce_mj.design.scoring import ALPHA1, ALPHA2, DIVERGED_PENALTY, Window
from veloce_mj.engine.scenario import Scenario, load
from veloce_mj.errors import ParameterError

_PARAMETER_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")


@dataclass(frozen=True)
class Evaluation:
    """One cost evaluation.

    Attributes
    ----------
    cost : float
        J, or the divergence penalty.
    status : str
        The run's status ("completed", "diverged").
    message : str
        Why it diverged ("" otherwise).
    wall_time_s : float
        Wall time of the run, s.
    """

    cost: float
    status: str
    message: str
    wall_time_s: float


class ScenarioCost:
    """Picklable cost ``x -> J``: simulate a scenario with controller parameters set to x.

    Parameters
    ----------
    scenario : Scenario or str or os.PathLike[str]
        A :class:`~veloce_mj.engine.scenario.Scenario` or a path to its TOML file.
    params : Sequence[str]
        Controller parameter names, one per component of x (e.g. kp, kd).
    duration : float or None, optional
        Simulated time, s (None: the scenario's).
    overrides : Mapping[str, Any] or None, optional
        Further scenario overrides for the evaluations (dotted keys), e.g.
        ``{"simulation.control_period": 1e-3}`` to tune at a coarser control period.
    alpha1, alpha2 : float, optional
        Eq 5.8 weights (thesis: 1, 0.02).
    penalty : float, optional
        Base of the divergence penalty (:mod:`veloce_mj.design.scoring`).
    window : Window, optional
        (t1, t2) s of the integral, or None for the whole run.
    cache_feedforward : bool, optional
        Reuse the feed-forward between runs of one process.
    scales : Sequence[str] or None, optional
        The scale each component of x is on: ``"linear"`` (x is the value) or ``"log"`` (x
        is log10 of the value; :mod:`veloce_mj.control.tunable`); None: all linear.
    """

    def __init__(
        self,
        scenario: Scenario | str | os.PathLike[str],
        params: Sequence[str],
        *,
        duration: float | None = None,
        overrides: Mapping[str, Any] | None = None,
        alpha1: float = ALPHA1,
        alpha2: float = ALPHA2,
        penalty: float = DIVERGED_PENALTY,
        window: Window = None,
        cache_feedforward: bool = True,
        scales: Sequence[str] | None = None,
    ):
        base = scenario if isinstance(scenario, Scenario) else load(Path(scenario))
        ov = dict(overrides or {})
        if duration is not None:
            ov["duration"] = float(duration)
        if ov:
            base = base.with_overrides(ov)
        self.scenario = base
        self.params = _checked_names(params)
        self.alpha1, self.alpha2 = float(alpha1), float(alpha2)
        self.penalty = float(penalty)
        if not (math.isfinite(self.penalty) and self.penalty > 0):
            raise ParameterError(f"penalty must be finite and > 0, got {penalty}")
        self.window = window
        self.cache_feedforward = cache_feedforward
        self.scales = checked_scales(scales, len(self.params))

    def values(self, x: npt.ArrayLike) -> dict[str, float]:
        """The parameter values of position x, shape (dim,) on the search scales, as
        {name: float} in the parameters' units."""
        a = np.asarray(x, dtype=float).reshape(-1)
        if a.size != len(self.params):
            raise ParameterError(f"expected {len(self.params)} values, got {a.size}")
        return {
            name: from_search(float(u), scale)
            for name, u, scale in zip(self.params, a, self.scales, strict=True)
        }

    def position(self, values: Mapping[str, float]) -> npt.NDArray[np.float64]:
        """The search position (dim,) of parameter values {name: value} (inverse of
        :meth:`values`)."""
        return np.array(
            [
                to_search(float(values[n]), sc)
                for n, sc in zip(self.params, self.scales, strict=True)
            ]
        )

    def scenario_at(self, x: npt.ArrayLike) -> Scenario:
        """The scenario with ``controller.params.<name>`` set from x."""
        return self.scenario.with_overrides(
            {f"controller.params.{k}": v for k, v in self.values(x).items()}
        )

    def check(self, x: npt.ArrayLike) -> None:
        """Build the controller at x (no simulation): raises on unknown names or bad values.

        Raises
        ------
        ScenarioError
            Unknown controller or parameter name.
        ParameterError
            A value the controller rejects.
        """
        register_controllers()
        c = self.scenario_at(x)["controller"]
        ctl.create(c["name"], c["params"])

    def evaluate(self, x: npt.ArrayLike) -> Evaluation:
        """Simulate at x and return J with the run's status."""
        run = simulate_and_score(
            self.scenario_at(x),
            alpha1=self.alpha1,
            alpha2=self.alpha2,
            penalty=self.penalty,
            window=self.window,
            cache_feedforward=self.cache_feedforward,
        )
        r = run.result
        return Evaluation(run.cost, r.status, r.message, r.wall_time_s)

    def __call__(self, x: npt.ArrayLike) -> float:
        return self.evaluate(x).cost


def checked_scales(scales: Sequence[str] | None, n: int) -> tuple[str, ...]:
    """The search scale of each of n parameters ("linear" when None).

    Raises
    ------
    ParameterError
        A count that differs from n, or an unknown scale.
    """
    out = ("linear",) * n if scales is None else tuple(scales)
    if len(out) != n:
        raise ParameterError(f"{n} parameters but {len(out)} scales")
    for scale in out:
        if scale not in SCALES:
            raise ParameterError(f"unknown scale {scale!r} (expected one of {', '.join(SCALES)})")
    return out


def _checked_names(params: Sequence[str]) -> tuple[str, ...]:
    """The parameter names as a tuple: at least one, no repeat, each an identifier."""
    names = tuple(params)
    if not names:
        raise ParameterError("no parameter to tune")
    if len(set(names)) != len(names):
        raise ParameterError(f"repeated parameter name in {', '.join(names)}")
    for name in names:
        if not _PARAMETER_NAME.fullmatch(name):
            raise ParameterError(f"invalid controller parameter name {name!r}")
    return names
