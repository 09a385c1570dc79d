"""The plant's true parameters, for runs that came from a simulation.

A simulated log carries its scenario, hence the plant the torques came from: the MJCF with
each moving body's mass and rotational inertia scaled by the ``[plant] parameter_error``
draws and ``mass_scale`` (:func:`veloce_mj.plant.effects.parameter_factors`, the same draws for the
same seed), a constant payload as a point mass at the end-effector, and the friction keys.
This module turns that into the values the identification estimates: the standard
parameters theta (p,), then the base parameters theta_b = theta_1 + K theta_2, and the
friction parameters per kind (:mod:`~veloce_mj.dynamics.friction`).

Only the multibody and the reduced plants share the MJCF's parameters; the analytical plant
has its own model (its inertial values are not comparable, its friction is).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from veloce_mj.dynamics.base import FloatArray
from veloce_mj.dynamics.identified_parameters import IdentifiedParameters
from veloce_mj.dynamics.regressor import ClosedChainRegressor
from veloce_mj.errors import ParameterError
from veloce_mj.identification.base_parameters import BaseParameters


@dataclass(frozen=True)
class PlantTruth:
    """True values of a simulated plant.

    Attributes
    ----------
    standard : FloatArray or None
        (p,) standard parameters, or None when the plant is not the MJCF's (the analytical plant).
    friction : dict[str, FloatArray]
        Kind -> (4,) values per actuated joint (``passive``: the same value, the passive hinges'
        damping, repeated once).
    plant_model : str
        The ``[plant] model`` the run used.
    """

    standard: FloatArray | None
    friction: dict[str, FloatArray]
    plant_model: str

    def friction_values(self, kinds: tuple[str, ...]) -> FloatArray:
        """The true friction parameters in the column order of ``kinds``."""
        from veloce_mj.dynamics import friction

        parts: list[FloatArray] = [self.friction[k][: friction.WIDTH[k]] for k in kinds]
        return np.concatenate(parts) if parts else np.zeros(0)


def plant_truth(
    regressor: ClosedChainRegressor, scenario: Mapping[str, Any], payload: float = 0.0
) -> PlantTruth | None:
    """The true values of the plant of a validated ``scenario`` (its ``plant`` table and
    ``seed``), with a constant ``payload`` (kg) at the end-effector; None when the scenario
    has no plant table (a log that did not come from a simulation)."""
    import pinocchio as pin

    from veloce_mj.plant.effects import PlantOptions, parameter_factors
    from veloce_mj.robot import names

    plant = scenario.get("plant") if hasattr(scenario, "get") else None
    if not isinstance(plant, Mapping) or "viscous_friction" not in plant:
        return None
    options = PlantOptions.from_scenario(plant, int(scenario.get("seed", 0) or 0))
    friction = {
        "viscous": np.full(4, options.viscous_friction),
        "coulomb": np.full(4, options.dry_friction),
        "passive": np.full(4, options.passive_damping if options.model == "multibody" else 0.0),
    }
    if options.model == "analytical":
        return PlantTruth(None, friction, options.model)
    model = regressor.dynamics.pin_model
    inertias = [model.inertias[j].copy() for j in range(model.njoints)]
    for body, (f_mass, f_inertia) in parameter_factors(options).items():
        j = regressor.body_index(body) + 1
        inertia = inertias[j]
        inertias[j] = pin.Inertia(inertia.mass * f_mass, inertia.lever, inertia.inertia * f_inertia)
    if payload:  # a point mass at E, the plate body's origin (as the plants add it)
        frame = model.frames[model.getFrameId(names.LOWER_PLATE)]
        j = int(frame.parentJoint)
        point = pin.Inertia(float(payload), frame.placement.translation, np.zeros((3, 3)))
        inertias[j] = inertias[j] + point
    return PlantTruth(regressor.standard_parameters(inertias), friction, options.model)


def truth_parameters(
    regressor: ClosedChainRegressor,
    base: BaseParameters,
    truth: PlantTruth,
    kinds: tuple[str, ...] = (),
    model_sha256: str | None = None,
) -> IdentifiedParameters:
    """The plant's true values as a parameters file's content (the "true" feed-forward of a
    comparison; zero standard deviations).

    Raises
    ------
    ParameterError
        A plant whose inertial parameters are not the MJCF's (analytical).
    """
    from veloce_mj.dynamics import friction
    from veloce_mj.dynamics.identified_parameters import file_sha256

    if truth.standard is None:
        raise ParameterError(f"the {truth.plant_model} plant has no MJCF parameters")
    path = regressor.model_path
    fvalues = truth.friction_values(kinds)
    return IdentifiedParameters(
        columns=base.columns.copy(),
        names=base.names,
        values=base.base_values(truth.standard),
        std=np.zeros(base.rank),
        friction_names=friction.names(kinds),
        friction_values=fvalues,
        friction_std=np.zeros(len(fvalues)),
        n_standard=regressor.n_parameters,
        model_sha256=model_sha256 or file_sha256(path),
        model_file=path.name,
        identification={"source": f"true values of the {truth.plant_model} plant"},
    )
