"""Plant effects the controller does not model: payload, friction, model error, sensing,
actuation. All are off by default (scenario ``[plant]`` keys, declared once in
:mod:`veloce_mj.plant.settings`); ``[plant] preset = "hardware"`` switches on a documented
set (:data:`veloce_mj.plant.settings.HARDWARE_PRESET`).

* Payload: a point mass m_pl (kg) at the end-effector E, added to the lower plate body by
  changing its mass, centre of mass and inertia (parallel-axis theorem) in the running model,
  then ``mj_setConst`` refreshes the derived constants. Momentum convention: qvel is kept,
  i.e. the payload instantly moves with the plate (like a mass grasped by a gripper that
  already moves with it); the shipped schedules change the payload at move boundaries, where
  the plate is at rest, so the convention does not act there.
* Friction on the actuated joints: viscous b (N m s/rad, MuJoCo's implicit joint damping)
  and dry f_c (N m, MuJoCo's ``frictionloss``). ``frictionloss`` is a soft constraint: in
  the stick regime the joint creeps at a rate proportional to its load, set by the
  constraint's reference (``dof_solref``) and impedance (``dof_solimp``). They are written
  equal to the loop closures' (the helical equality's ``eq_solref``/``eq_solimp``: time
  constant 2 h, impedance 0.9999), which brings the creep far below an encoder count
  (measured figures in ``docs/friction.md``). Screw
  friction F_s (N, ``screw_friction``) is a ``frictionloss`` on the screw's slide with the
  same stiffness: the helical equality holds then (mujoco issue 2430 reports the coupling
  broken by a soft one). Passive damping b_p (N m s/rad) on the passive joints: the rods'
  universal joints and the screw's rotation; not on the plate's virtual slide and ball
  joints.
* Cogging torque -A sin(n q) on each actuated joint (``cogging_torque`` A N m,
  ``cogging_periods`` n per revolution), a position-dependent torque applied at every
  physics step (:func:`veloce_mj.plant.interface.cogging` on the multibody plant's
  ``qfrc_applied``; in the ODE plants' right-hand side).
* Parameter error: every moving body's mass and rotational inertia are multiplied by
  1 + sigma z (z standard normal, clipped to +-3, one draw for the mass and one for the
  inertia of each body, in the body order of :data:`MOVING_BODIES`) from a generator seeded
  by the scenario's seed on its own stream (:func:`parameter_factors`), so the noise of a
  run and its model error are independent and the same seed gives the same plant. The
  controller's nominal model (feed-forward, L1 bound) is the unperturbed file.
* Sensing and actuation (encoder, velocity estimator, delay, torque loop, saturation, speed
  clamp) are applied by the stepping loop through :mod:`veloce_mj.plant.drive`; the measurement
  noise and the encoder grid's phase are drawn here (:class:`Sensors`): the noise from the
  scenario's seed, the phase (uniform in [-1/2, 1/2) counts per joint) on a stream of its
  own, so switching one on leaves the other's draws as they were.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, TypeVar

import numpy as np
from numpy.typing import NDArray

from veloce_mj.plant.settings import option_settings
from veloce_mj.robot import names

if TYPE_CHECKING:
    import mujoco

    from veloce_mj.robot.model import ModelIds


#: Moving bodies of the MJCF whose mass and inertia ``parameter_error`` perturbs, in draw
#: order (the base and the world are fixed).
MOVING_BODIES = (
    *names.REAR_ARMS,
    *names.ROD_BODIES,
    names.LOWER_PLATE,
    names.UPPER_PLATE,
    names.SCREW,
)
#: Seed stream of the parameter error (the noise uses the scenario's seed directly).
PARAMETER_STREAM = 1
#: Seed stream of the encoder grid's phase (``encoder_phase = "random"``).
ENCODER_PHASE_STREAM = 2


T = TypeVar("T")


def _declared_options(cls: type[T]) -> type[T]:
    """``cls`` made a frozen dataclass with one field per option of
    :data:`~veloce_mj.plant.settings.SETTINGS` (type and default from the declaration), then
    ``seed``; the fields are listed in its docstring."""
    declared = option_settings()
    cls.__annotations__ = {s.field: s.option_type for s in declared} | {"seed": int}
    doc = ["", "Attributes", "----------"]
    for s in declared:
        setattr(cls, s.field, s.option_default)
        unit = s.option_unit or s.unit
        doc += [f"{s.field} : {s.option_type.__name__}", f"    ``{s.name}``: {s.doc}"]
        doc[-1] += f" ({unit})" if unit else ""
    cls.seed = 0  # type: ignore[attr-defined]
    doc += ["seed : int", "    The scenario's seed (the parameter error's stream)."]
    cls.__doc__ = (cls.__doc__ or "") + "\n".join(f"    {line}" if line else "" for line in doc)
    return dataclass(frozen=True)(cls)


@_declared_options
class PlantOptions:
    """Plant effects of a run, SI units (0 disables an effect): one field per scenario key of
    ``[plant]`` (:data:`veloce_mj.plant.settings.SETTINGS`), the speed limit in rad/s.
    """

    if TYPE_CHECKING:  # the fields come from the declarations, which mypy cannot read

        def __init__(self, **values: Any) -> None: ...

        def __getattr__(self, name: str) -> Any: ...

    @classmethod
    def from_scenario(cls, plant: Mapping[str, Any], seed: int = 0) -> PlantOptions:
        """The options of a validated scenario's ``[plant]`` table.

        Parameters
        ----------
        plant : mapping
            The validated ``[plant]`` table (speed limit in rpm there).
        seed : int
            The scenario's seed.

        Returns
        -------
        PlantOptions
            Every option from its key, converted to the option's unit.
        """
        values = {s.field: s.to_option(plant[s.name]) for s in option_settings()}
        return cls(**values, seed=seed)

    @property
    def encoder_resolution(self) -> float:
        """Encoder step, rad: 2 pi / (ppr, or 4 ppr with quadrature); 0 when exact."""
        if not self.encoder_ppr:
            return 0.0
        counts: int = self.encoder_ppr * (4 if self.encoder_quadrature else 1)
        return 2 * math.pi / counts


def parameter_factors(options: PlantOptions) -> dict[str, tuple[float, float]]:
    """Per-body (mass factor, inertia factor) of the plant's parameter error.

    ``1 + sigma z`` with z ~ N(0, 1) clipped to +-3 (sigma <= 0.3 keeps every factor >= 0.1),
    drawn in :data:`MOVING_BODIES` order from ``default_rng([seed, PARAMETER_STREAM])``; all
    factors are 1 when ``parameter_error`` is 0. ``mass_scale`` multiplies both.

    Parameters
    ----------
    options : PlantOptions
        The run's options (``parameter_error``, ``mass_scale``, ``seed``).

    Returns
    -------
    dict
        Body name -> (mass factor, inertia factor), for every body of :data:`MOVING_BODIES`.
    """
    sigma, scale = options.parameter_error, options.mass_scale
    if not sigma:
        return {b: (scale, scale) for b in MOVING_BODIES}
    rng = np.random.default_rng([options.seed, PARAMETER_STREAM])
    z = np.clip(rng.standard_normal((len(MOVING_BODIES), 2)), -3.0, 3.0)
    f = 1.0 + sigma * z
    return {
        b: (scale * float(f[i, 0]), scale * float(f[i, 1])) for i, b in enumerate(MOVING_BODIES)
    }


def apply_model_effects(model: mujoco.MjModel, ids: ModelIds, options: PlantOptions) -> None:
    """Write friction, mass scaling and the actuator range into a (run-private) ``MjModel``.

    Friction (module docstring): ``frictionloss`` on the actuated joints and the screw's
    slide, their ``dof_solref``/``dof_solimp`` those of the helical equality (these only act
    on a joint's friction constraint, so a plant without dry friction is unchanged).

    The actuators' ``ctrlrange`` follows ``torque_limit`` (the MJCF's +-127 N m is the drive's
    rating, the default limit): the engine saturates the command at the limit and writes it to
    ``ctrl``, so with the range equal to the limit the recorded torque is the applied one
    (a wider limit would otherwise be clamped by MuJoCo silently, and the metrics would
    report torques that were never applied).

    Parameters
    ----------
    model : mujoco.MjModel
        The run's own model (changed in place).
    ids : ModelIds
        Its resolved ids (actuators, actuated dofs).
    options : PlantOptions
        The plant effects.
    """
    import mujoco

    model.actuator_ctrllimited[ids.actuators] = 1
    model.actuator_ctrlrange[ids.actuators] = (-options.torque_limit, options.torque_limit)
    model.dof_damping[ids.dof_q] = options.viscous_friction
    model.dof_frictionloss[ids.dof_q] = options.dry_friction
    screw = model.joint(names.SCREW_SLIDE).dofadr[0]
    model.dof_frictionloss[screw] = options.screw_friction
    stiff = [*ids.dof_q, screw]  # the friction constraints as stiff as the loop closures
    model.dof_solref[stiff] = model.eq_solref[ids.helical_eq]
    model.dof_solimp[stiff] = model.eq_solimp[ids.helical_eq]
    if options.passive_damping:
        passive = [*(j for i in names.CHAINS for k in names.RODS for j in names.rod_joints(i, k))]
        for joint in (*passive, names.SCREW_HINGE):
            model.dof_damping[model.joint(joint).dofadr[0]] = options.passive_damping
    for body, (f_mass, f_inertia) in parameter_factors(options).items():
        b = model.body(body).id
        model.body_mass[b] *= f_mass
        model.body_inertia[b] *= f_inertia
    d = mujoco.MjData(model)
    mujoco.mj_setConst(model, d)


class Payload:
    """Point-mass payload at the end-effector, merged into the lower plate body.

    Parameters
    ----------
    model : mujoco.MjModel
        The run's model (changed in place).
    body : int
        Id of the lower plate body.
    """

    def __init__(self, model: mujoco.MjModel, body: int) -> None:
        import mujoco

        self.model, self.body = model, body
        self._scratch = mujoco.MjData(model)  # for mj_setConst's qpos0 pass, allocated once
        self.mass0 = float(model.body_mass[body])  # kg, without payload
        self.ipos0: NDArray[np.float64] = model.body_ipos[body].copy()  # (3,) m
        self.inertia0: NDArray[np.float64] = model.body_inertia[body].copy()  # (3,) kg m^2
        self.mass = 0.0

    def set(self, mass: float) -> None:
        """Set the payload to ``mass`` kg (0 removes it) and refresh derived constants."""
        import mujoco

        m0, c0 = self.mass0, self.ipos0
        total = m0 + mass
        c = m0 * c0 / total  # payload at the body origin (the end-effector point E)
        d0, d1 = c0 - c, -c  # offsets of the plate's and the payload's centres of mass

        def par(d: NDArray[np.float64]) -> NDArray[np.float64]:
            # parallel-axis terms of an offset d (3,) m, per principal axis, m^2
            return np.array([d[1] ** 2 + d[2] ** 2, d[0] ** 2 + d[2] ** 2, d[0] ** 2 + d[1] ** 2])

        self.model.body_mass[self.body] = total
        self.model.body_ipos[self.body] = c
        self.model.body_inertia[self.body] = self.inertia0 + m0 * par(d0) + mass * par(d1)
        mujoco.mj_setConst(self.model, self._scratch)
        self.mass = mass


#: Measurement noise per control tick: q (rad) then q_dot (rad/s), one per actuated joint.
NOISE_WIDTH = 2 * len(names.ACTUATED_JOINTS)


class Sensors:
    """Measurement noise of a run (applied by the stepping loop,
    :func:`veloce_mj.plant.drive.measure`, with the encoder of
    :func:`veloce_mj.plant.drive.drive_settings`).

    The noise of the whole run is drawn up front from the scenario's seeded generator
    (``noise[k] = [q noise (4), q_dot noise (4)]`` for control tick k), so the interpreted and
    the compiled paths see the same samples and a run is reproducible.

    Parameters
    ----------
    options : PlantOptions
        The run's plant options (``position_noise``, ``velocity_noise``).
    rng : numpy.random.Generator
        The scenario's seeded generator.
    n_ticks : int
        Control ticks of the run.

    Attributes
    ----------
    noise : ndarray
        (n_ticks, :data:`NOISE_WIDTH`) noise per control tick, rad and rad/s.
    encoder_phase : ndarray
        (4,) the encoder grid's phase per joint, counts: zeros unless ``encoder_phase`` is
        ``"random"``, then uniform in [-1/2, 1/2) from ``default_rng([seed,``
        :data:`ENCODER_PHASE_STREAM` ``])``.
    """

    def __init__(self, options: PlantOptions, rng: np.random.Generator, n_ticks: int) -> None:
        joints = len(names.ACTUATED_JOINTS)
        self.noise = np.zeros((n_ticks, NOISE_WIDTH))
        if options.position_noise or options.velocity_noise:
            std = np.repeat([options.position_noise, options.velocity_noise], joints)
            self.noise[:] = rng.normal(0.0, 1.0, (n_ticks, NOISE_WIDTH)) * std
        self.encoder_phase = np.zeros(joints)
        if options.encoder_phase == "random":
            phase_rng = np.random.default_rng([options.seed, ENCODER_PHASE_STREAM])
            self.encoder_phase[:] = phase_rng.uniform(-0.5, 0.5, joints)
