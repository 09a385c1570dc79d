"""Joint-space dynamics of VELOCE three ways (thesis model, Pinocchio, MuJoCo).

All implement :class:`~veloce_mj.dynamics.base.Dynamics`: ``M(q)``, ``C(q, q_dot)``, ``G(q)``,
``inverse(q, q_dot, q_ddot)`` for one sample (shape (4,)), their batched forms over (n, 4)
arrays, and ``feedforward(trajectory)``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from veloce_mj.dynamics.analytical import AnalyticalDynamics
from veloce_mj.dynamics.base import Dynamics
from veloce_mj.dynamics.pinocchio_dynamics import PinocchioDynamics

if TYPE_CHECKING:
    from pathlib import Path

    from veloce_mj.robot.params import VeloceParams

#: Model names accepted by :func:`make_dynamics`.
MODEL_NAMES = ("thesis", "corrected", "pinocchio", "mujoco")


def make_dynamics(
    name: str,
    model_path: str | Path | None = None,
    params: VeloceParams | None = None,
    parameters_file: str | Path | None = None,
) -> Dynamics:
    """A dynamics model by name (``thesis``, ``corrected``, ``pinocchio``, ``mujoco``, or
    ``identified``).

    Parameters
    ----------
    name : str
        One of :data:`MODEL_NAMES`, or ``identified`` (the model ``veloce identify`` wrote to
        ``parameters_file``, :class:`~veloce_mj.dynamics.identified.IdentifiedDynamics`).
    model_path : str or Path or None, optional
        MJCF file of the multibody models (default: the shipped model).
    params : VeloceParams or None, optional
        Robot parameters (default: :data:`~veloce_mj.robot.params.DEFAULT_PARAMS`).
    parameters_file : str or Path or None, optional
        The parameters file of ``identified``.

    Raises
    ------
    ParameterError
        Unknown name, or ``identified`` without a readable parameters file.
    ModelError
        A parameters file of another model.
    """
    from veloce_mj.errors import ParameterError
    from veloce_mj.robot.params import DEFAULT_PARAMS

    params = DEFAULT_PARAMS if params is None else params
    if name == "identified":
        from veloce_mj.dynamics.identified import IdentifiedDynamics

        if parameters_file is None:
            raise ParameterError("the identified model needs its parameters file")
        return IdentifiedDynamics.from_file(parameters_file, model_path, params)
    if name in ("thesis", "corrected"):
        return AnalyticalDynamics(variant=name, params=params)
    if name == "pinocchio":
        return PinocchioDynamics(model_path, params)
    if name == "mujoco":
        from veloce_mj.dynamics.mujoco_dynamics import MujocoDynamics

        return MujocoDynamics(model_path, params)
    raise ParameterError(f"unknown dynamics model '{name}' (known: {', '.join(MODEL_NAMES)})")


__all__ = [
    "AnalyticalDynamics",
    "Dynamics",
    "MODEL_NAMES",
    "PinocchioDynamics",
    "make_dynamics",
]
