"""Plant effects the controller does not model: payload, friction, sensors, actuator limits.

All are off by default (scenario ``[plant]`` keys, see ``scenarios/README.md``).

* Payload: a point mass m_pl (kg) at the end-effector E, added to the lower plate body by
  changing its mass, centre of mass and inertia (parallel-axis theorem) in the running model,
  then ``mj_setConst`` refreshes the derived constants. Momentum convention: qvel is kept,
  i.e. the payload instantly moves with the plate (like a mass grasped by a gripper that
  already moves with it); the shipped schedules change the payload at move boundaries, where
  the plate is at rest, so the convention does not act there.
* Friction on the actuated joints: viscous b (N m s/rad, MuJoCo's implicit joint damping)
  and dry f_c (N m, MuJoCo's ``frictionloss``, a constraint, exact stiction); the screw
  joints are left alone (``frictionloss`` on a joint in a joint equality breaks the coupling,
  mujoco issue 2430).
* Encoder: positions quantized to 2 pi / ppr (no quadrature interpolation, the coarse case);
  velocities come from the drive's estimator, modelled as exact plus optional noise.
* Measurement noise: Gaussian, std in rad and rad/s, from the scenario's seeded generator.
* Actuators: torque saturated at +-limit (N m); optional speed limit (rpm): a joint above it
  gets no torque pushing it faster (the drive's speed clamp).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class PlantOptions:
    """Plant effects (SI units; 0 disables an effect)."""

    torque_limit: float = 127.0
    speed_limit: float = 0.0  # rad/s
    viscous_friction: float = 0.0
    dry_friction: float = 0.0
    encoder_ppr: int = 0
    position_noise: float = 0.0
    velocity_noise: float = 0.0
    mass_scale: float = 1.0

    @classmethod
    def from_scenario(cls, plant: dict) -> PlantOptions:
        return cls(
            torque_limit=plant["torque_limit"],
            speed_limit=plant["speed_limit_rpm"] * 2 * math.pi / 60,
            viscous_friction=plant["viscous_friction"],
            dry_friction=plant["dry_friction"],
            encoder_ppr=plant["encoder_ppr"],
            position_noise=plant["position_noise"],
            velocity_noise=plant["velocity_noise"],
            mass_scale=plant["mass_scale"],
        )


def apply_model_effects(model, ids, options: PlantOptions) -> None:
    """Write friction, mass scaling and the actuator range into a (run-private) ``MjModel``.

    The actuators' ``ctrlrange`` follows ``torque_limit`` (the MJCF's +-127 N m is the drive's
    rating, the default limit): the engine saturates the command at the limit and writes it to
    ``ctrl``, so with the range equal to the limit the recorded torque is the applied one
    (a wider limit would otherwise be clamped by MuJoCo silently, and the metrics would
    report torques that were never applied).
    """
    import mujoco

    model.actuator_ctrllimited[ids.actuators] = 1
    model.actuator_ctrlrange[ids.actuators] = (-options.torque_limit, options.torque_limit)
    model.dof_damping[ids.dof_q] = options.viscous_friction
    model.dof_frictionloss[ids.dof_q] = options.dry_friction
    if options.mass_scale != 1.0:
        model.body_mass[:] *= options.mass_scale
        model.body_inertia[:] *= options.mass_scale
    d = mujoco.MjData(model)
    mujoco.mj_setConst(model, d)


class Payload:
    """Point-mass payload at the end-effector, merged into the lower plate body."""

    def __init__(self, model, body: int):
        import mujoco

        self.model, self.body = model, body
        self._scratch = mujoco.MjData(model)  # for mj_setConst's qpos0 pass, allocated once
        self.mass0 = float(model.body_mass[body])
        self.ipos0 = model.body_ipos[body].copy()
        self.inertia0 = model.body_inertia[body].copy()
        self.mass = 0.0

    def set(self, mass: float) -> None:
        """Set the payload to ``mass`` kg (0 removes it) and refresh derived constants."""
        import mujoco

        m0, c0 = self.mass0, self.ipos0
        total = m0 + mass
        c = m0 * c0 / total  # payload at the body origin (the end-effector point E)
        d0, d1 = c0 - c, -c  # offsets of the plate's and the payload's centres of mass

        def par(d):  # parallel-axis terms of an offset d (m), per principal axis
            return np.array([d[1] ** 2 + d[2] ** 2, d[0] ** 2 + d[2] ** 2, d[0] ** 2 + d[1] ** 2])

        self.model.body_mass[self.body] = total
        self.model.body_ipos[self.body] = c
        self.model.body_inertia[self.body] = self.inertia0 + m0 * par(d0) + mass * par(d1)
        mujoco.mj_setConst(self.model, self._scratch)
        self.mass = mass


class Sensors:
    """Encoder resolution and measurement noise of a run (applied by the stepping loop,
    :func:`veloce_mj.control_loop.measure`, as saturation is by
    :func:`veloce_mj.control_loop.actuate`).

    The noise of the whole run is drawn up front from the scenario's seeded generator
    (``noise[k] = [q noise (4), q_dot noise (4)]`` for control tick k), so the interpreted and
    the compiled paths see the same samples and a run is reproducible.
    """

    def __init__(self, options: PlantOptions, rng: np.random.Generator, n_ticks: int):
        self.res = 2 * math.pi / options.encoder_ppr if options.encoder_ppr else 0.0
        self.noise = np.zeros((n_ticks, 8))
        if options.position_noise or options.velocity_noise:
            std = np.repeat([options.position_noise, options.velocity_noise], 4)
            self.noise[:] = rng.normal(0.0, 1.0, (n_ticks, 8)) * std
        self.active = bool(self.res or options.position_noise or options.velocity_noise)
