"""Friction that sticks, screw friction and cogging on every plant (veloce_mj.plant.effects,
veloce_mj.plant.ode, veloce_mj.plant.interface; docs/friction.md), against closed forms.

Each plant starts at rest at ``X0`` with its own gravity torque G(q0) applied (the
analytical model's for the analytical plant, Pinocchio's reduced model of the MJCF for the
others: both hold their plant still to better than 1e-7 rad/s without friction), plus an
offset on joint 1. With the offset below the Coulomb level f_c every joint must stay put;
above it joint 1 alone breaks away (the others stay stuck) with the acceleration
(offset - f_c) / M_11, M_11 joint 1's inertia with the others locked.
"""

from __future__ import annotations

import functools

import numpy as np
import pytest

from veloce_mj.dynamics.analytical import AnalyticalDynamics
from veloce_mj.jit import HAVE_NUMBA, compiled
from veloce_mj.plant import ode as op
from veloce_mj.plant.effects import PlantOptions
from veloce_mj.plant.interface import (
    cogging_step1,
    cogging_step2,
    make_plant,
    ode_step2,
    ode_stick_slip_step2,
)
from veloce_mj.robot import kinematics
from veloce_mj.robot.model import VeloceModel

X0 = np.array([0.02, -0.03, -0.6, 0.01])
Q0 = kinematics.ik(X0)
FC = 0.2  # N m, the hardware preset's dry friction
PLANTS = ("multibody", "analytical", "reduced")
#: Physics step of each plant's test, s (the ODE plants are stepped interpreted here, the
#: compiled steps being checked equal to them bit for bit: a coarser step keeps their 1 s
#: runs short; RK4 holds the accuracy needed here).
STEP = {"multibody": 5e-4, "analytical": 2e-3, "reduced": 2e-3}


@functools.cache
def pinocchio():
    from veloce_mj.dynamics.pinocchio_dynamics import PinocchioDynamics

    return PinocchioDynamics()


def gravity_and_mass(model):
    """(G (4,) N m, M (4, 4) kg m^2) of the plant's own model at Q0."""
    if model == "analytical":
        dyn = AnalyticalDynamics("corrected")
        return dyn.G(Q0), dyn.M(Q0)
    dyn = pinocchio()
    return dyn.gravity_batch(Q0[None], X0[None])[0], dyn.mass_batch(Q0[None], X0[None])[0]


class Held:
    """A plant at rest at X0 with a constant torque, stepped by its own physics."""

    def __init__(self, model, tau, **options):
        self.vm = VeloceModel()
        h = STEP[model]
        self.plant = make_plant(self.vm, PlantOptions(model=model, **options), X0, h)
        self.plant.ctrl[self.plant.actuators] = tau
        self.h = h
        if model == "multibody":
            self.vm.mj.opt.timestep = h
            step1, step2, m, d = self.plant.engine(compiled=False)
            bound = self.plant.bindings(compiled=False)
            s1 = bound.get("physics_step1", lambda f, m, d: f(m, d))
            s2 = bound.get("physics_step2", lambda f, m, d: f(m, d))
            self._step = lambda: (s1(step1, m, d), s2(step2, m, d))  # mj_step under RK4
        elif model == "analytical":
            # interpreted: the compiled step equals it bit for bit
            # (test_compiled_stick_slip_step_equals_interpreted_bit_for_bit)
            step = op.stick_slip_step if self.plant.m.stiction else op.rk4_step
            self._step = lambda: step(self.plant.m, self.plant.d)
        else:
            step = op.reduced_step(self.plant._reduced.dynamics, self.plant.m.stiction)
            self._step = lambda: step(self.plant.m, self.plant.d)

    @property
    def q(self):
        return self.plant.qpos[self.plant.qpos_q].copy()

    @property
    def q_dot(self):
        return self.plant.qvel[self.plant.dof_q].copy()

    def run(self, duration):
        for _ in range(int(round(duration / self.h))):
            self._step()
        return self


def offset_torque(model, offset):
    G, _ = gravity_and_mass(model)
    tau = G.copy()
    tau[0] += offset
    return tau


@pytest.mark.parametrize("model", PLANTS)
def test_a_joint_below_its_coulomb_level_stays_put(model):
    """Half the Coulomb level on joint 1 for 1 s: every joint drifts less than 1e-3 rad.
    Fails with the previous laws (MuJoCo's default friction softness, the ODE plants'
    f_c tanh(q_dot / v_c): creep 1.2e-2 and 5.6e-3 rad/s here, docs/friction.md)."""
    held = Held(model, offset_torque(model, 0.5 * FC), dry_friction=FC)
    q0 = held.q
    drift = np.abs(held.run(1.0).q - q0).max()
    assert drift < 1e-3, drift
    if model != "multibody":  # the ODE plants' stuck joints do not move at all
        assert drift == 0.0


@pytest.mark.parametrize("model", PLANTS)
def test_above_its_level_a_joint_breaks_away_with_the_net_torque(model):
    """1.5 f_c on joint 1: it accelerates with (tau - f_c) / M_11 (within 3 % over 0.04 s;
    the multibody plant's soft loop closures add a start-up transient of about 1 %), the
    other joints stay stuck (their share of the coupling is below f_c)."""
    _, M = gravity_and_mass(model)
    held = Held(model, offset_torque(model, 1.5 * FC), dry_friction=FC)
    q0, T = held.q, 0.04
    dq = held.run(T).q - q0
    expected = 0.5 * (0.5 * FC / M[0, 0]) * T * T
    assert dq[0] == pytest.approx(expected, rel=0.03)
    assert np.abs(dq[1:]).max() < 1e-3 * expected


@pytest.mark.parametrize("model", PLANTS)
def test_a_sliding_joint_stops_where_coulomb_friction_stops_it_and_stays(model):
    """Joint 1 launched at v0 with G held: friction alone decelerates it, it stops after
    v0 M_11 / f_c (the others stuck) at v0^2 M_11 / (2 f_c), then stays."""
    G, M = gravity_and_mass(model)
    held = Held(model, G, dry_friction=FC)
    v0 = 0.2
    held.plant.qvel[held.plant.dof_q[0]] = v0
    if model == "multibody":  # the rest of the chain moves with joint 1 (qvel: every dof)
        import mujoco

        d, vm = held.plant.data, held.vm
        # the closed chain's velocities for q_dot = (v0, 0, 0, 0): X_dot = J q_dot
        q_dot = np.array([v0, 0.0, 0.0, 0.0])
        X1 = X0 + 1e-7 * (kinematics.jacobian(X0, Q0) @ q_dot) / v0
        qpos1 = vm.configuration(X1)
        mujoco.mj_differentiatePos(vm.mj, d.qvel, 1e-7 / v0, d.qpos, qpos1)
        mujoco.mj_forward(vm.mj, d)
    q0 = held.q
    t_stop = v0 * M[0, 0] / FC
    stop = v0 * v0 * M[0, 0] / (2 * FC)
    held.run(2 * t_stop)
    travelled = held.q[0] - q0[0]
    assert travelled == pytest.approx(stop, rel=0.03)
    assert abs(held.q_dot[0]) < 1e-5 * v0
    at_rest = held.q
    assert np.abs(held.run(0.1).q - at_rest).max() < 1e-6


def test_creep_of_the_multibody_friction_is_orders_below_the_bound():
    """MuJoCo's frictionloss, stiffened (loop closures' solref/solimp): the creep at half
    the level is below 1e-5 rad/s (it was 0.0114 rad/s with MuJoCo's default softness)."""
    held = Held("multibody", offset_torque("multibody", 0.5 * FC), dry_friction=FC)
    held.run(0.5)
    assert abs(held.q_dot[0]) < 1e-5


def test_friction_constraints_are_as_stiff_as_the_loop_closures():
    from veloce_mj.robot import names

    vm = VeloceModel()
    make_plant(vm, PlantOptions(dry_friction=FC, screw_friction=1.0), X0, 5e-4)
    m, ids = vm.mj, vm.ids
    screw = m.joint(names.SCREW_SLIDE).dofadr[0]
    for dof in (*ids.dof_q, screw):
        np.testing.assert_array_equal(m.dof_solref[dof], m.eq_solref[ids.helical_eq])
        np.testing.assert_array_equal(m.dof_solimp[dof], m.eq_solimp[ids.helical_eq])
    assert m.dof_frictionloss[screw] == 1.0
    np.testing.assert_array_equal(m.dof_frictionloss[ids.dof_q], FC)


def screw_torque(force):
    """Joint torques (4,) N m of a force (N) along the screw's slide s: J^T e_s force."""
    return kinematics.jacobian(X0, Q0)[3] * force


def test_screw_friction_holds_the_slide_below_its_level_and_lets_go_above():
    """A generalized force along s of half / 1.5 times ``screw_friction`` (no joint
    friction): the robot stays put / accelerates with M^-1 J_s^T (F - F_s)."""
    F_s = 2.0
    G, M = gravity_and_mass("multibody")
    below = Held("multibody", G + screw_torque(0.5 * F_s), screw_friction=F_s)
    q0 = below.q
    assert np.abs(below.run(1.0).q - q0).max() < 1e-3
    T = 0.04
    above = Held("multibody", G + screw_torque(1.5 * F_s), screw_friction=F_s)
    dq = above.run(T).q - q0
    expected = 0.5 * np.linalg.solve(M, screw_torque(0.5 * F_s)) * T * T
    np.testing.assert_allclose(dq, expected, rtol=0.05, atol=0.05 * np.abs(expected).max())
    vm = above.vm
    s_travel = above.plant.data.qpos[vm.ids.qpos_s] - X0[3]
    assert s_travel > 0 and vm.helical_error(above.plant.data) < 1e-6


def test_screw_friction_is_refused_on_the_ode_plants():
    from veloce_mj.errors import ScenarioError

    with pytest.raises(ScenarioError, match="plant.screw_friction"):
        make_plant(VeloceModel(), PlantOptions(model="analytical", screw_friction=1.0), X0, 5e-4)


A_COG, N_COG = 0.05, 12


def ode_acceleration(model, q, **kw):
    """(q_ddot (4,), pose X (4,)) of an ODE plant at rest at q with no torque (options ``kw``)."""
    from veloce_mj.robot.params import DEFAULT_PARAMS

    m = op.ode_model(DEFAULT_PARAMS, "corrected", 5e-4, **kw)
    X = kinematics.fk(q, X0)
    st = op.ode_state(q, np.zeros(4), X)
    y, dy = np.stack([st.qpos[:4].copy(), st.qvel.copy()]), np.zeros((2, 4))
    derivative = op.derivative if model == "analytical" else op.reduced_derivative(pinocchio())
    assert derivative(y=y, tau=np.zeros(4), X=st.X, m=m, st=st, dy=dy)
    return dy[1], X


@pytest.mark.parametrize("model", ["analytical", "reduced"])
def test_cogging_torque_of_the_ode_plants_is_minus_a_sin_nq(model):
    """The acceleration with cogging minus without it, times M, is -A sin(n q) per joint:
    the sign and the period of the formula."""
    for q in (Q0, Q0 + np.array([0.01, -0.02, 0.03, 0.0])):
        with_cog, X = ode_acceleration(model, q, cogging=A_COG, cogging_periods=N_COG)
        without, _ = ode_acceleration(model, q)
        if model == "analytical":
            M = AnalyticalDynamics("corrected").M(q)
        else:
            M = pinocchio().mass_batch(q[None], X[None])[0]
        np.testing.assert_allclose(
            M @ (with_cog - without), -A_COG * np.sin(N_COG * q), rtol=1e-8, atol=1e-12
        )


def test_cogging_torque_of_the_multibody_plant_is_minus_a_sin_nq():
    """The multibody plant's physics call writes -A sin(n q) into ``qfrc_applied`` of the
    actuated joints at the step's positions; with ``cogging_periods`` 0 nothing is bound."""
    import mujoco

    vm = VeloceModel()
    plant = make_plant(vm, PlantOptions(cogging_torque=A_COG, cogging_periods=N_COG), X0, 5e-4)
    assert plant.bindings(False) == {
        "physics_step1": cogging_step1,
        "physics_step2": cogging_step2,
    }
    _, _, m, d = plant.engine(compiled=False)
    q = plant.qpos[plant.qpos_q].copy()
    cogging_step1(mujoco.mj_step1, m, d)
    cogging_step2(mujoco.mj_step2, m, d)
    np.testing.assert_array_equal(plant.data.qfrc_applied[plant.dof_q], -A_COG * np.sin(N_COG * q))
    off = make_plant(VeloceModel(), PlantOptions(cogging_torque=A_COG), X0, 5e-4)
    assert off.bindings(False) == {}


@pytest.mark.parametrize("model", PLANTS)
def test_cogging_below_the_coulomb_level_is_held(model):
    """Cogging A < f_c - offset: the joints still stick (the cogging is part of the torque
    the friction holds)."""
    held = Held(
        model,
        offset_torque(model, 0.25 * FC),
        dry_friction=FC,
        cogging_torque=0.5 * FC,
        cogging_periods=N_COG,
    )
    q0 = held.q
    assert np.abs(held.run(0.2).q - q0).max() < 1e-3


@pytest.mark.skipif(not HAVE_NUMBA, reason="numba disabled (VELOCE_NO_NUMBA)")
def test_compiled_stick_slip_step_equals_interpreted_bit_for_bit():
    """From rest with torques around the Coulomb level (joints stuck, released one by one,
    stopping at reversals) and cogging: the compiled stick-slip step equals the interpreted
    one; the analytical plant binds it as its physics step."""
    from veloce_mj.robot.params import DEFAULT_PARAMS

    G, _ = gravity_and_mass("analytical")
    m = op.ode_model(
        DEFAULT_PARAMS, "corrected", 5e-4, viscous=0.1, coulomb=FC, cogging=0.05,
        cogging_periods=N_COG,
    )  # fmt: skip
    a, b = (op.ode_state(Q0, np.zeros(4), X0) for _ in range(2))
    step = compiled(op.stick_slip_step)
    modes = set()
    for k in range(400):
        a.ctrl[:] = b.ctrl[:] = G + 0.3 * np.sin(2 * np.pi * 5e-4 * k * np.array([5, 7, 11, 13]))
        op.stick_slip_step(m, a)
        step(m, b)
        modes.add(tuple(a.mode))
    for name in ("qpos", "qvel", "X", "site_xpos", "time", "mode"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    assert len(modes) > 3  # stuck and sliding joints, both ways
    plant = make_plant(VeloceModel(), PlantOptions(model="analytical", dry_friction=FC), X0, 5e-4)
    assert plant.bindings(True)["physics_step2"] is ode_stick_slip_step2
    ideal = make_plant(VeloceModel(), PlantOptions(model="analytical"), X0, 5e-4)
    assert ideal.bindings(True)["physics_step2"] is ode_step2
