"""The controller protocol and the registry through which scenarios name controllers.

A controller sees what a real one would: the time t (s), the measured actuated joint
positions q (4,) rad and velocities q_dot (4,) rad/s, and, through its
:class:`ControlContext`, the desired trajectory sampled at the control period and any
precomputed feed-forward. It returns four torques (N m); the engine saturates them at the
actuator limit. It never reads MuJoCo state.

Controllers live in the ``controllers`` package (or any third-party package) and register
themselves with :func:`register`; the core finds them through the ``veloce_mj.controllers``
entry-point group (:func:`load_plugins`), never by importing ``controllers`` itself.
"""

from __future__ import annotations

import abc
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from veloce_mj.errors import ParameterError, ScenarioError
from veloce_mj.params import DEFAULT_PARAMS, VeloceParams
from veloce_mj.trajectory import Trajectory


@dataclass(frozen=True)
class ControlContext:
    """What a controller may know before the run.

    Attributes:
        trajectory: desired trajectory sampled at the control period (tick k at t = k dt).
        dt: control period, s.
        feedforward: (n, 4) feed-forward torque M(q_d) q_ddot_d + C(q_d, q_dot_d) q_dot_d +
            G(q_d) along the trajectory, N m (None unless the controller asks for it).
        params: nominal robot parameters (what the designer believes).
        torque_limit: actuator limit, N m.
        dynamics: the nominal dynamics model the feed-forward came from, or None.
    """

    trajectory: Trajectory
    dt: float
    feedforward: np.ndarray | None = None
    params: VeloceParams = DEFAULT_PARAMS
    torque_limit: float = DEFAULT_PARAMS.torque_limit
    dynamics: Any = None

    def tick(self, t: float) -> int:
        """Index of the trajectory sample for time t (s), clipped to the trajectory."""
        return min(int(t / self.dt + 0.5), len(self.trajectory.t) - 1)


class Controller(abc.ABC):
    """Base class of every controller.

    Subclasses declare ``PARAMETERS`` (name -> default) and validate in ``__init__``;
    unknown parameter names are rejected by :func:`create`. ``needs_feedforward`` asks the
    engine to precompute :attr:`ControlContext.feedforward`. ``signals()`` returns the
    internal signals to record/log (name -> 1-D array), e.g. ``tau_pd``, ``tau_ff``,
    ``tau_adaptive``, adaptive parameters; the engine preallocates one column per entry
    after :meth:`reset`.
    """

    name: ClassVar[str] = ""
    PARAMETERS: ClassVar[Mapping[str, Any]] = {}
    needs_feedforward: ClassVar[bool] = False

    @abc.abstractmethod
    def reset(self, context: ControlContext) -> None:
        """Prepare for a run (allocate buffers, reset states)."""

    @abc.abstractmethod
    def __call__(self, t: float, q: np.ndarray, q_dot: np.ndarray) -> np.ndarray:
        """Torque (4,) N m for time t (s), measured q (4,) rad and q_dot (4,) rad/s."""

    def signals(self) -> dict[str, np.ndarray]:
        """Current internal signals (name -> 1-D float array); read after every call."""
        return {}


REGISTRY: dict[str, type[Controller]] = {}
ENTRY_POINT_GROUP = "veloce_mj.controllers"


def register(name: str) -> Callable[[type[Controller]], type[Controller]]:
    """Class decorator registering a controller under ``name``."""

    def deco(cls: type[Controller]) -> type[Controller]:
        cls.name = name
        REGISTRY[name] = cls
        return cls

    return deco


_loaded = False


def load_plugins() -> None:
    """Import every package registered in the ``veloce_mj.controllers`` entry-point group."""
    global _loaded
    if _loaded:
        return
    from importlib.metadata import entry_points

    for ep in entry_points(group=ENTRY_POINT_GROUP):
        ep.load()
    _loaded = True


def create(name: str, params: Mapping[str, Any] | None = None, where: str = "controller"):
    """Instantiate a registered controller with validated parameters.

    Raises:
        ScenarioError: unknown controller name or parameter (naming ``where``).
        ParameterError: a parameter value the controller rejects.
    """
    load_plugins()
    if name not in REGISTRY:
        raise ScenarioError(f"{where}.name: unknown controller '{name}' "
                            f"(registered: {', '.join(sorted(REGISTRY)) or 'none'})")
    cls = REGISTRY[name]
    params = dict(params or {})
    unknown = sorted(set(params) - set(cls.PARAMETERS))
    if unknown:
        raise ScenarioError(f"{where}.params: unknown parameter(s) {', '.join(unknown)} for "
                            f"'{name}' (expected: {', '.join(cls.PARAMETERS)})")
    try:
        return cls(**params)
    except (TypeError, ParameterError) as exc:
        raise ParameterError(f"{where}.params ({name}): {exc}") from None
