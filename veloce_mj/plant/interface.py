"""The plants a scenario runs on (``[plant] model``), behind one interface for the engine.

* ``multibody`` (default): MuJoCo's closed chain of ``models/veloce.xml``
  (:class:`MultibodyPlant`), stepped by ``mj_kinematics`` and ``mj_step`` (RK4; ``mj_step1``
  and ``mj_step2`` under an Euler-type integrator).
* ``analytical``: the thesis' joint-space model (eqs. 2.12-2.21, ``analytical_variant``
  ``"corrected"`` or ``"thesis"`` as printed) integrated by RK4 at the physics step
  (:mod:`veloce_mj.plant.ode`), compiled like the controller.
* ``reduced``: Pinocchio's reduced closed-loop M, C, G of the same MJCF, integrated by the
  same RK4 (interpreted: Pinocchio is called four times per physics step).

Every plant exposes MuJoCo-like arrays (``qpos``, ``qvel``, ``ctrl``, ``site_xpos``) and the
ids into them, so one stepping loop (:func:`veloce_mj.engine.loop.run_ticks`) reads,
actuates and records them all; the ODE plants' own state is loop-free (loop gap 0) and their
pose X comes from their forward kinematics. Payload and parameter error act on each plant's
own model: MuJoCo's bodies, the analytical model's masses (a payload at E adds to the x, y, z
entries of M_p), Pinocchio's joint inertias. Friction sticks on every plant (MuJoCo's
stiffened ``frictionloss``; the ODE plants' stick-slip switching, ``docs/friction.md``); the
cogging torque -A sin(n q) acts at every physics step (:func:`cogging_step2` writes it into
the multibody plant's ``qfrc_applied``; the ODE plants have it in their right-hand side).
"""

from __future__ import annotations

import math
from collections import namedtuple
from collections.abc import Callable
from dataclasses import replace
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from veloce_mj.errors import ScenarioError
from veloce_mj.jit import kernel
from veloce_mj.plant import ode as ode_plant
from veloce_mj.plant.effects import Payload, PlantOptions, apply_model_effects, parameter_factors
from veloce_mj.plant.ode import rk4_step, stick_slip_step
from veloce_mj.robot import names
from veloce_mj.robot.model import control_point_calls, integrates_whole

if TYPE_CHECKING:
    from veloce_mj.robot.model import VeloceModel
    from veloce_mj.robot.params import VeloceParams


def _ids(a: Any) -> NDArray[np.int64]:
    return np.ascontiguousarray(a, dtype=np.int64)


#: The multibody plant's "model" argument of the loop's physics calls when cogging is on:
#: the model (``MjModel`` or its address) that ``mj_step1``/``mj_step2`` take, the data's
#: ``qpos`` and ``qfrc_applied`` views, the actuated joints' qpos and dof ids (4,), the
#: amplitude A (N m) and the periods n per revolution.
Cogging = namedtuple(
    "Cogging", ["model", "qpos", "qfrc_applied", "qpos_q", "dof_q", "amplitude", "periods"]
)


@kernel
def cogging_step1(step1: Callable[[Any, Any], object], m: Any, d: Any) -> None:
    """The tick's first MuJoCo call of a :data:`Cogging` plant (its model)."""
    step1(m.model, d)


@kernel
def cogging_step2(step2: Callable[[Any, Any], object], m: Any, d: Any) -> None:
    """``mj_step2`` of a :data:`Cogging` plant, the cogging torque -A sin(n q) of each
    actuated joint written into ``qfrc_applied`` first (at the step's positions, held over
    the step as the motor torque is)."""
    for j in range(4):
        q = m.qpos[m.qpos_q[j]]
        m.qfrc_applied[m.dof_q[j]] = -m.amplitude * math.sin(m.periods * q)
    step2(m.model, d)


class MultibodyPlant:
    """MuJoCo's closed chain (the run-private ``MjModel`` of ``vm``, with the plant effects).

    Parameters
    ----------
    vm : VeloceModel
        The model (its ``MjModel`` is changed: it is the run's own).
    options : PlantOptions
        The plant effects (friction, limits, parameter error, passive damping).
    X0 : ndarray
        Start pose (4,), m, at rest.
    """

    model_name = "multibody"
    can_compile = True

    def __init__(self, vm: VeloceModel, options: PlantOptions, X0: NDArray[np.float64]) -> None:
        self.vm = vm
        apply_model_effects(vm.mj, vm.ids, options)
        self.data = vm.make_data(X0)
        self.payload = Payload(vm.mj, vm.ids.lower_plate_body)
        d, ids = self.data, vm.ids
        self.qpos, self.qvel, self.ctrl, self.site_xpos = d.qpos, d.qvel, d.ctrl, d.site_xpos
        self.qpos_q, self.dof_q, self.actuators = (
            _ids(ids.qpos_q),
            _ids(ids.dof_q),
            _ids(ids.actuators),
        )
        self.loop_pairs = _ids(ids.loop_site_pairs)
        self.ee_site, self.qpos_s = int(ids.end_effector_site), int(ids.qpos_s)
        self.cogging = (float(options.cogging_torque), float(options.cogging_periods))
        if not options.cogging_periods:
            self.cogging = (0.0, 0.0)

    @property
    def time(self) -> float:
        """Simulation time, s (MuJoCo's)."""
        return float(self.data.time)

    @property
    def split_step(self) -> bool:
        """Whether a physics step is MuJoCo's split, ``mj_step1`` then ``mj_step2`` (an
        Euler-type integrator), rather than one ``mj_step`` (RK4,
        :func:`~veloce_mj.robot.model.integrates_whole`)."""
        return not integrates_whole(self.vm.mj)

    @property
    def payload_mass(self) -> float:
        return float(self.payload.mass)

    def set_payload(self, mass: float) -> None:
        """Set the payload to ``mass`` kg (:meth:`veloce_mj.plant.effects.Payload.set`)."""
        import mujoco

        previous = mujoco.get_mjcb_control()
        mujoco.set_mjcb_control(None)  # mj_setConst runs a forward pass
        try:
            self.payload.set(mass)
        finally:
            mujoco.set_mjcb_control(previous)

    def engine(self, compiled: bool) -> tuple[object, object, object, object]:
        """(step1, step2, model, data) for :func:`~veloce_mj.engine.loop.run_ticks`: MuJoCo's
        two calls around the control point
        (:func:`~veloce_mj.robot.model.control_point_calls`: ``mj_kinematics`` and
        ``mj_step`` under RK4, else ``mj_step1`` and ``mj_step2``)."""
        import mujoco

        names = control_point_calls(self.vm.mj)
        if compiled:
            from veloce_mj.plant.mujoco_steps import compiled_steps

            step1, step2 = compiled_steps(names)
            return (step1, step2, self._model_argument(self.vm.mj._address), self.data._address)
        step1, step2 = (getattr(mujoco, n) for n in names)
        return (step1, step2, self._model_argument(self.vm.mj), self.data)

    def _model_argument(self, model: object) -> object:
        """``model``, or the :data:`Cogging` around it when cogging is on."""
        amplitude, periods = self.cogging
        if not amplitude:
            return model
        return Cogging(model, self.qpos, self.data.qfrc_applied, self.qpos_q, self.dof_q,
                       amplitude, periods)  # fmt: skip

    def bindings(self, compiled: bool) -> dict[str, Callable[..., object]]:
        """Kernel bindings of the loop's physics calls: MuJoCo's (the defaults), or
        :func:`cogging_step1`/:func:`cogging_step2` when cogging is on."""
        if not self.cogging[0]:
            return {}
        return {"physics_step1": cogging_step1, "physics_step2": cogging_step2}

    def warnings(self) -> str:
        """MuJoCo's warnings so far (``""`` when none)."""
        import mujoco

        counts = self.data.warning.number  # one array read; most checks find no warning
        if not counts.any():
            return ""
        hits = [f"{mujoco.mjtWarning(i).name} x{int(c)}" for i, c in enumerate(counts) if c]
        return ", ".join(hits)

    def failure(self) -> str:
        """Why the state is unusable (``""`` when it is fine)."""
        if not (np.isfinite(self.data.qpos).all() and np.isfinite(self.data.qvel).all()):
            return "NaN in the state"
        return ""

    def loop_gap(self) -> float:
        """Largest loop-closure gap now, m."""
        return self.vm.loop_gap(self.data)

    def finish(self) -> None:
        """After the last tick: refresh the derived quantities (``mj_forward``)."""
        import mujoco

        mujoco.mj_forward(self.vm.mj, self.data)


@kernel
def ode_step1(step1: object, m: Any, d: Any) -> None:
    """The ODE plants' first half-step: nothing (their pose is current after every step)."""


@kernel
def ode_step2(step2: object, m: Any, d: Any) -> None:
    """The analytical plant's physics step: one RK4 step (:func:`ode_plant.rk4_step`)."""
    rk4_step(m, d)


@kernel
def ode_stick_slip_step2(step2: object, m: Any, d: Any) -> None:
    """The analytical plant's physics step with Coulomb friction
    (:func:`ode_plant.stick_slip_step`)."""
    stick_slip_step(m, d)


def analytical_params(params: VeloceParams, options: PlantOptions) -> tuple[VeloceParams, Any]:
    """The analytical plant's parameters and per-arm (I_a, Ml_Ga) factors (4, 2) under the
    parameter error of :func:`~veloce_mj.plant.effects.parameter_factors` (same draws as MuJoCo's
    bodies): plate parts and screw perturb m_tp (and its lower/upper split), m_s, I_s; the
    rods' mean mass factor m_fa; each rear arm's factors its own I_a and Ml_Ga.

    Parameters
    ----------
    params : VeloceParams
        The nominal parameters.
    options : PlantOptions
        The run's options (parameter error, mass scale, seed).

    Returns
    -------
    tuple
        (perturbed :class:`~veloce_mj.robot.params.VeloceParams`, (4, 2) arm factors).
    """
    f = parameter_factors(options)
    lower, upper = (
        params.m_lower * f[names.LOWER_PLATE][0],
        params.m_upper * f[names.UPPER_PLATE][0],
    )
    rods = float(np.mean([f[b][0] for b in names.ROD_BODIES]))
    out = replace(
        params,
        m_tp=lower + upper,
        m_lower_frac=lower / (lower + upper),
        m_s=params.m_s * f[names.SCREW][0],
        I_s=params.I_s * f[names.SCREW][1],
        m_fa=params.m_fa * rods,
    )
    arms = np.array([[f[b][1], f[b][0]] for b in names.REAR_ARMS])
    return out, arms


class OdePlant:
    """The analytical or the reduced plant (module docstring), in MuJoCo-like arrays.

    Parameters
    ----------
    vm : VeloceModel
        The model (its parameters; the reduced plant's Pinocchio model is its file).
    options : PlantOptions
        The plant effects (``model``, ``analytical_variant``, friction, errors).
    X0 : ndarray
        Start pose (4,), m, at rest.
    timestep : float
        Physics step h, s.
    """

    def __init__(
        self, vm: VeloceModel, options: PlantOptions, X0: NDArray[np.float64], timestep: float
    ) -> None:
        from veloce_mj.robot import kinematics

        if options.screw_friction:
            raise ScenarioError(
                f"plant.screw_friction: applies to the multibody plant only (the "
                f"{options.model} plant has no screw joint)"
            )
        self.model_name = options.model
        self.can_compile = options.model == "analytical"
        params, arms = analytical_params(vm.params, options)
        self.m = ode_plant.ode_model(
            params=params,
            variant=options.analytical_variant,
            step=timestep,
            viscous=options.viscous_friction,
            coulomb=options.dry_friction,
            arm_factors=arms,
            cogging=options.cogging_torque,
            cogging_periods=options.cogging_periods,
        )
        self._M_p0 = self.m.dyn_M_p.copy()
        self.d = ode_plant.ode_state(kinematics.ik(X0, vm.params), np.zeros(4), X0)
        ode_plant.publish_pose(self.d)
        self.qpos, self.qvel, self.ctrl, self.site_xpos = (
            self.d.qpos,
            self.d.qvel,
            self.d.ctrl,
            self.d.site_xpos,
        )
        self.qpos_q = self.dof_q = self.actuators = _ids(np.arange(4))
        self.loop_pairs = _ids([[0, 1]])
        self.ee_site, self.qpos_s = 0, 4
        self.payload_mass = 0.0
        self._reduced = ReducedModel(vm, options) if options.model == "reduced" else None

    @property
    def time(self) -> float:
        return float(self.d.time[0])

    def set_payload(self, mass: float) -> None:
        """A point mass ``mass`` kg at E: the x, y, z entries of M_p (analytical), the lower
        plate's joint inertia (reduced)."""
        if self._reduced is not None:
            self._reduced.set_payload(mass)
        else:
            self.m.dyn_M_p[:] = self._M_p0
            for i in range(3):
                self.m.dyn_M_p[i, i] += mass
        self.payload_mass = float(mass)

    #: One call integrates a whole step (:attr:`MultibodyPlant.split_step`).
    split_step = False

    def engine(self, compiled: bool) -> tuple[object, object, object, object]:
        return (0, 0, self.m, self.d)

    def bindings(self, compiled: bool) -> dict[str, Callable[..., object]]:
        if self._reduced is None:
            step2 = ode_stick_slip_step2 if self.m.stiction else ode_step2
            return {"physics_step1": ode_step1, "physics_step2": step2}
        step = ode_plant.reduced_step(self._reduced.dynamics, self.m.stiction)

        def reduced_step2(step2: object, m: Any, d: Any) -> None:
            step(m, d)

        return {"physics_step1": ode_step1, "physics_step2": reduced_step2}

    def warnings(self) -> str:
        return ""

    def failure(self) -> str:
        if self.d.failed[0]:
            return f"{self.model_name} plant: singular pose (forward kinematics or M failed)"
        if not (np.isfinite(self.d.qpos).all() and np.isfinite(self.d.qvel).all()):
            return "NaN in the state"
        return ""

    def loop_gap(self) -> float:
        return 0.0

    def finish(self) -> None:
        pass


class ReducedModel:
    """Pinocchio's reduced dynamics of the plant (parameter error and payload applied to its
    joint inertias; the controller's nominal Pinocchio model is a separate instance)."""

    def __init__(self, vm: VeloceModel, options: PlantOptions) -> None:
        import pinocchio as pin

        from veloce_mj.dynamics.pinocchio_dynamics import PinocchioDynamics

        self.dynamics = PinocchioDynamics(vm.path, vm.params)
        pm = self.dynamics.pin_model
        self._pin = pin
        self._body_joint = {}
        for frame in pm.frames:
            if frame.type == pin.FrameType.BODY:
                self._body_joint[frame.name] = (frame.parentJoint, frame.placement)
        for body, (f_mass, f_inertia) in parameter_factors(options).items():
            jid, _ = self._body_joint[body]
            I = pm.inertias[jid]
            pm.inertias[jid] = pin.Inertia(I.mass * f_mass, I.lever, I.inertia * f_inertia)
        jid, placement = self._body_joint[names.LOWER_PLATE]
        self._plate_joint, self._E = jid, placement.translation.copy()
        self._plate_inertia = pm.inertias[jid].copy()
        self.dynamics.pin_data = pm.createData()

    def set_payload(self, mass: float) -> None:
        pin, pm = self._pin, self.dynamics.pin_model
        point = pin.Inertia(float(mass), self._E, np.zeros((3, 3)))
        pm.inertias[self._plate_joint] = self._plate_inertia + point
        self.dynamics.pin_data = pm.createData()


def make_plant(
    vm: VeloceModel, options: PlantOptions, X0: NDArray[np.float64], timestep: float
) -> MultibodyPlant | OdePlant:
    """The plant of ``options.model`` at the start pose ``X0``, at rest.

    Parameters
    ----------
    vm : VeloceModel
        The model.
    options : PlantOptions
        The plant effects (``model`` picks the plant).
    X0 : ndarray
        Start pose (4,), m.
    timestep : float
        Physics step, s (the ODE plants' RK4 step).

    Returns
    -------
    MultibodyPlant or OdePlant
        The plant.
    """
    if options.model == "multibody":
        return MultibodyPlant(vm, options, X0)
    return OdePlant(vm, options, X0, timestep)


#: Any plant the engine runs (the interface of :class:`MultibodyPlant`).
Plant = MultibodyPlant | OdePlant
