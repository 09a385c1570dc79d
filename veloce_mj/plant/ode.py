"""Plants integrated as ODEs in the actuated coordinates (``[plant] model = "analytical"``).

The multibody plant is MuJoCo's closed chain. The *analytical* plant integrates the thesis'
joint-space model (chapter 2, eqs. 2.12-2.21, :mod:`veloce_mj.dynamics.analytical`,
``"corrected"`` or ``"thesis"`` as printed) as an ODE in q (rad), q_dot (rad/s):

    M(q) q_ddot = tau - C(q, q_dot) q_dot - G(q) - tau_f - A sin(n q)
    M = diag(I_a) + J^T M_p J,  C q_dot = J^T M_p (J_dot q_dot),
    G = J^T M_p [0, 0, g, 0]^T + Ml_Ga g cos q                     (2.19, 2.20)
    J = J_x^-1 J_q,  J_dot q_dot = J_x^-1 (J_q_dot q_dot - J_x_dot X_dot)   (2.8, 2.11)
    tau_f = b q_dot + f_c sigma                  (viscous N m s/rad, Coulomb N m)
    A sin(n q): cogging, amplitude A (N m), n periods per revolution

The pose X = [x, y, z, s] (m) that J needs comes from Newton's method on the four sphere
equations (eq. 2.7, as :func:`veloce_mj.robot.kinematics.fk`, same tolerance 1e-13 m^2), warm
started from the previous pose; it is the plant's own loop-free state (no loop gap).

Integrator: classical RK4 at the physics step h (s), torque held over the step (zero-order
hold, as MuJoCo's ``ctrl``). RK4's local error is O(h^5): with the same model as the
feed-forward, PD-FF tracks to ~1e-9 m at h = 0.5 ms (tests/test_ode_plant.py), which is the
check that the plant and the feed-forward agree.

Coulomb friction sticks (a Karnopp-style stick-slip law, switched at the physics step; the
static level equals the sliding level f_c). Each joint with f_c > 0 is, over one RK4 step,
either *sliding* (sigma = +-1, the sign of its velocity at the step's start, held over the
step as the torque is) or *stuck* (q_dot = q_ddot = 0: the friction torque is the constraint
torque that holds it, and M q_ddot = ... is solved with the stuck joints' rows and columns
removed, :func:`coulomb_solve`). At the start of a step a joint at rest is stuck unless the
torque holding it exceeds f_c; then the joint whose excess is largest slides, in that
torque's direction, and the check is repeated (:func:`release`). At the end of a step a
sliding joint whose velocity reversed stops (q_dot = 0; the next step decides whether it
sticks); :func:`stick_slip_step` is the step of a plant with Coulomb friction. Between the
switches the right-hand side is smooth, so RK4 keeps its order; a stuck joint does not move
at all (no creep), a breakaway waits at most one step. A smooth f_c tanh(q_dot / v_c) would
have had to keep v_c above f_c h / (1.39 I_a) for RK4's stability, and crept at
v_c artanh(tau / f_c) under a load tau below the level (``docs/friction.md``).

Kernels (:mod:`veloce_mj.jit`): every function below that works per step is one source,
interpreted (reference) or compiled, over the arrays of :class:`OdeState` only. The model's
terms (the pose, M and C q_dot + G) are the kernels of
:mod:`veloce_mj.dynamics.analytical_kernels`, which a control law can call too.
"""

from __future__ import annotations

import math
from collections import namedtuple
from typing import Any

import numpy as np
import numpy.typing as npt
from numpy.typing import NDArray

from veloce_mj.dynamics.analytical_kernels import (
    FK_MAX_ITERATIONS,
    FK_TOLERANCE,
    arm_gravity,
    forward_kinematics,
    mass_and_bias,
    model_constants,
    scratch,
    solve4,
)
from veloce_mj.jit import kernel
from veloce_mj.robot.params import VeloceParams

__all__ = [
    "FK_MAX_ITERATIONS",
    "FK_TOLERANCE",
    "OdeModel",
    "OdeState",
    "acceleration",
    "forward_kinematics",
    "ode_model",
    "ode_state",
    "rk4_step",
    "solve4",
    "stick_slip_step",
]

FloatArray = NDArray[np.float64]

#: Constants of the analytical plant: the model's (``dyn_*``, read by the kernels of
#: :mod:`veloce_mj.dynamics.analytical_kernels`: geometry, radial unit vectors, upper-plate
#: flags, I_a (4,) kg m^2 and Ml_Ga (4,) kg m per arm, M_p (4, 4) kg), then the plant's own:
#: viscous (4,) N m s/rad, coulomb (4,) N m, stiction (bool: some coulomb > 0), cogging
#: amplitude A N m and periods n per revolution, step h s.
OdeModel = namedtuple(
    "OdeModel",
    ["dyn_geometry", "dyn_U", "dyn_D", "dyn_I_a", "dyn_Ml_Ga", "dyn_M_p", "viscous", "coulomb",
     "stiction", "cogging", "cogging_periods", "step"],
)  # fmt: skip
#: State and scratch. qpos (5,): q1..q4 rad, s m (MuJoCo-like layout: the stepping loop reads
#: it as it reads MuJoCo's); qvel (4,) rad/s; ctrl (4,) N m; site_xpos (2, 3) m: row 0 the
#: end-effector E (row 1 equal, the loop-free "gap" pair); X (4,) pose m; time (1,) s;
#: friction mode (4,) of each joint over the step: +-1 sliding that way, 0 stuck (a joint
#: without Coulomb friction keeps 0); the kernels' scratch (``dyn_*``); Mq (4, 4) (M at the
#: last evaluation), Mf (4, 4); dyn_v (8, 4) (row 4: the last right-hand side without the
#: stuck joints' friction, 6: the stage's pose, 7: the stuck system's right side);
#: stage (4, 2, 4).
OdeState = namedtuple(
    "OdeState",
    ["qpos", "qvel", "ctrl", "site_xpos", "X", "time", "mode", "dyn_Jx", "dyn_A", "dyn_J", "Mq",
     "Mf", "dyn_BC", "dyn_BCd", "dyn_v", "stage", "failed"],
)  # fmt: skip


@kernel(inline=False)  # large: called, not merged (compile time)
def acceleration(
    q: FloatArray,
    q_dot: FloatArray,
    tau: FloatArray,
    X: FloatArray,
    m: Any,
    st: Any,
    q_ddot: FloatArray,
) -> bool:
    """q_ddot (4,) rad/s^2 of the analytical model (module docstring) at q, q_dot, torque tau.

    ``X`` must be the pose of ``q`` (from :func:`forward_kinematics`). Returns False on a
    singular J_x or M.
    """
    rhs = st.dyn_v[4]
    if not mass_and_bias(q=q, q_dot=q_dot, X=X, m=m, w=st, M=st.Mq, bias=rhs):
        return False
    # right side tau - J^T M_p (J_dot q_dot + g e_z) - Ml_Ga g cos q - tau_f
    for i in range(4):
        friction = m.viscous[i] * q_dot[i] + m.coulomb[i] * st.mode[i]
        rhs[i] = tau[i] - rhs[i] - arm_gravity(q, m, i) - friction
        if m.cogging != 0.0:
            rhs[i] -= m.cogging * math.sin(m.cogging_periods * q[i])
    return coulomb_solve(st.Mq, rhs, m, st, q_ddot)


@kernel
def coulomb_solve(Mq: FloatArray, rhs: FloatArray, m: Any, st: Any, q_ddot: FloatArray) -> bool:
    """q_ddot (4,) rad/s^2 of M q_ddot = rhs (4,) N m under the friction modes ``st.mode``.

    ``rhs`` holds the sliding joints' Coulomb torque f_c sigma already. A stuck joint (mode 0,
    f_c > 0) gets q_ddot = 0 and leaves the system: its row and column of M are replaced by
    the identity's (in ``st.Mf``), so the others see it locked. Without Coulomb friction
    (``m.stiction`` false) this is ``solve4(Mq, rhs)``. Returns False on a singular M.
    """
    if not m.stiction:
        return solve4(Mq, rhs, q_ddot, st.dyn_A)
    Mf, b = st.Mf, st.dyn_v[7]
    for i in range(4):
        stuck_i = m.coulomb[i] > 0.0 and st.mode[i] == 0.0
        b[i] = 0.0 if stuck_i else rhs[i]
        for j in range(4):
            stuck_j = m.coulomb[j] > 0.0 and st.mode[j] == 0.0
            if stuck_i:
                Mf[i, j] = 1.0 if i == j else 0.0
            else:
                Mf[i, j] = 0.0 if stuck_j else Mq[i, j]
    return solve4(Mf, b, q_ddot, st.dyn_A)


@kernel
def release(m: Any, st: Any, q_ddot: FloatArray) -> bool:
    """After an evaluation at the start of a step (``st.Mq``, the right-hand side in
    ``st.dyn_v[4]``, its q_ddot (4,) rad/s^2): the stuck joint whose holding torque
    rhs_i - (M q_ddot)_i most exceeds its level f_c starts sliding in that torque's direction
    (its mode +-1). Returns True when a joint was released."""
    rhs = st.dyn_v[4]
    worst, k, sign = 0.0, -1, 0.0
    for i in range(4):
        if m.coulomb[i] > 0.0 and st.mode[i] == 0.0:
            hold = rhs[i]
            for j in range(4):
                hold -= st.Mq[i, j] * q_ddot[j]
            excess = abs(hold) - m.coulomb[i]
            if excess > worst:
                worst, k, sign = excess, i, (1.0 if hold > 0.0 else -1.0)
    if k < 0:
        return False
    st.mode[k] = sign
    return True


@kernel
def derivative(
    y: FloatArray, tau: FloatArray, X: FloatArray, m: Any, st: Any, dy: FloatArray
) -> bool:
    """dy/dt of y = [q, q_dot] (2, 4) into dy (2, 4); the pose ``X`` follows q (warm start)."""
    if not forward_kinematics(y[0], X, m, st):
        return False
    for j in range(4):
        dy[0, j] = y[1, j]
    return acceleration(q=y[0], q_dot=y[1], tau=tau, X=X, m=m, st=st, q_ddot=dy[1])


@kernel(inline=False)  # compiled once for every law's loop (the loop calls it per step)
def rk4_step(m: Any, st: Any) -> None:
    """One RK4 step of length ``m.step`` with the torque ``st.ctrl`` held; updates q, q_dot,
    the pose, the end-effector position and the time. Sets ``st.failed[0]`` on a singular
    pose (the state is then NaN, which the engine reports as diverged)."""
    y0, yk, kk = st.stage[0], st.stage[1], st.stage[2]
    acc = st.stage[3]
    Xk = st.dyn_v[6]
    h = m.step
    for j in range(4):
        y0[0, j] = st.qpos[j]
        y0[1, j] = st.qvel[j]
        acc[0, j] = 0.0
        acc[1, j] = 0.0
    ok = True
    for stage in range(4):
        weight = 1.0 if stage in (0, 3) else 2.0
        frac = 0.0 if stage == 0 else (1.0 if stage == 3 else 0.5)
        for j in range(4):
            Xk[j] = st.X[j]
            if stage == 0:
                yk[0, j] = y0[0, j]
                yk[1, j] = y0[1, j]
            else:
                yk[0, j] = y0[0, j] + frac * h * kk[0, j]
                yk[1, j] = y0[1, j] + frac * h * kk[1, j]
        ok = ok and derivative(y=yk, tau=st.ctrl, X=Xk, m=m, st=st, dy=kk)
        for r in range(2):
            for j in range(4):
                acc[r, j] += weight * kk[r, j]
    for j in range(4):
        st.qpos[j] = y0[0, j] + h / 6.0 * acc[0, j]
        st.qvel[j] = y0[1, j] + h / 6.0 * acc[1, j]
    ok = ok and forward_kinematics(st.qpos, st.X, m, st)
    if not ok:
        st.failed[0] = 1
        for j in range(4):
            st.qpos[j] = math.nan
            st.qvel[j] = math.nan
            st.X[j] = math.nan
    publish_pose(st)
    st.time[0] += h


@kernel
def publish_pose(st: Any) -> None:
    """Copy the pose into the MuJoCo-like views: qpos[4] = s, site_xpos rows = E."""
    st.qpos[4] = st.X[3]
    for k in range(3):
        st.site_xpos[0, k] = st.X[k]
        st.site_xpos[1, k] = st.X[k]


@kernel(inline=False)  # as rk4_step
def stick_slip_step(m: Any, st: Any) -> None:
    """:func:`rk4_step` with Coulomb friction that sticks (module docstring): the friction
    modes of the step set from the state at its start (a joint at rest stays stuck unless
    :func:`release` lets it go), then the RK4 step under them, then a sliding joint whose
    velocity reversed is stopped. The step of a plant with ``m.stiction`` (without it,
    :func:`rk4_step` itself)."""
    y0, kk = st.stage[0], st.stage[2]
    Xk = st.dyn_v[6]
    stuck = False
    for j in range(4):
        y0[0, j] = st.qpos[j]
        y0[1, j] = st.qvel[j]
        if m.coulomb[j] > 0.0:
            v = st.qvel[j]
            st.mode[j] = 0.0 if v == 0.0 else (1.0 if v > 0.0 else -1.0)
            stuck = stuck or v == 0.0
    for _ in range(4 if stuck else 0):
        for j in range(4):
            Xk[j] = st.X[j]
        if not derivative(y=y0, tau=st.ctrl, X=Xk, m=m, st=st, dy=kk):
            break  # the step itself fails and reports it
        if not release(m, st, kk[1]):
            break
    rk4_step(m, st)
    for j in range(4):
        if st.qvel[j] * st.mode[j] < 0.0:
            st.qvel[j] = 0.0  # a sliding joint's velocity reversed: it stops


def ode_model(
    params: VeloceParams,
    variant: str,
    step: float,
    viscous: float = 0.0,
    coulomb: float = 0.0,
    arm_factors: npt.ArrayLike | None = None,
    cogging: float = 0.0,
    cogging_periods: int = 0,
) -> Any:
    """The :data:`OdeModel` of the analytical plant.

    Parameters
    ----------
    params : VeloceParams
        Robot parameters (the plant's own, perturbed by ``parameter_error`` if any).
    variant : str
        ``"corrected"`` or ``"thesis"``
        (:class:`~veloce_mj.dynamics.analytical.AnalyticalDynamics`).
    step : float
        Physics step h, s.
    viscous, coulomb : float
        Friction on each actuated joint, N m s/rad and N m.
    arm_factors : array_like, optional
        (4, 2) per-arm factors on (I_a, Ml_Ga) (the rear arms' own parameter errors).
    cogging : float
        Cogging amplitude A on each actuated joint, N m (torque -A sin(n q)).
    cogging_periods : int
        Cogging periods n per revolution.

    Returns
    -------
    OdeModel
        The plant's constants.
    """
    consts = model_constants(params, variant)
    arm = np.ones((4, 2)) if arm_factors is None else np.asarray(arm_factors, dtype=float)
    consts["dyn_I_a"] = consts["dyn_I_a"] * arm[:, 0]
    consts["dyn_Ml_Ga"] = consts["dyn_Ml_Ga"] * arm[:, 1]
    return OdeModel(
        **consts,
        viscous=np.full(4, float(viscous)),
        coulomb=np.full(4, float(coulomb)),
        stiction=bool(coulomb > 0.0),
        cogging=float(cogging) if cogging_periods else 0.0,
        cogging_periods=float(cogging_periods),
        step=float(step),
    )


def ode_state(q: npt.ArrayLike, q_dot: npt.ArrayLike, X: npt.ArrayLike) -> Any:
    """A fresh :data:`OdeState` at joint angles ``q`` (4,) rad, rates ``q_dot`` (4,) rad/s and
    the pose ``X`` (4,) m of ``q`` (or a guess near it)."""
    z = np.zeros
    st = OdeState(
        qpos=z(5),
        qvel=z(4),
        ctrl=z(4),
        site_xpos=z((2, 3)),
        X=np.array(X, dtype=float),
        time=z(1),
        mode=z(4),
        Mq=z((4, 4)),
        Mf=z((4, 4)),
        **scratch(rows=8),
        stage=z((4, 2, 4)),
        failed=z(1, dtype=np.int64),
    )
    st.qpos[:4] = np.asarray(q, dtype=float)
    st.qvel[:] = np.asarray(q_dot, dtype=float)
    return st


def reduced_derivative(dynamics: Any) -> Any:
    """:func:`derivative` for the *reduced* plant: Pinocchio's reduced closed-loop model.

    M (n, 4, 4) and C q_dot + G (N m) come from one pass of
    :meth:`~veloce_mj.dynamics.pinocchio_dynamics.PinocchioDynamics.terms_batch` at the pose
    the kernels' forward kinematics gives. Plain Python (Pinocchio is called per evaluation),
    so the reduced plant runs interpreted only; friction and cogging as on the analytical
    plant (without Coulomb friction M is solved by numpy, as before stiction existed).
    """
    zero = np.zeros((1, 4))

    def derivative(
        y: FloatArray, tau: FloatArray, X: FloatArray, m: Any, st: Any, dy: FloatArray
    ) -> bool:
        if not forward_kinematics(y[0], X, m, st):
            return False
        q, q_dot = y[0], y[1]
        M, _, h = dynamics.terms_batch(q[None], q_dot[None], zero, X=X[None].copy())
        friction = m.viscous * q_dot + m.coulomb * st.mode
        rhs = tau - h[0] - friction
        if m.cogging != 0.0:
            rhs = rhs - m.cogging * np.sin(m.cogging_periods * q)
        dy[0] = q_dot
        if not m.stiction:
            dy[1] = np.linalg.solve(M[0], rhs)
            return True
        st.Mq[:] = M[0]
        st.dyn_v[4] = rhs
        return bool(coulomb_solve(st.Mq, st.dyn_v[4], m, st, dy[1]))

    return derivative


def reduced_step(dynamics: Any, stiction: bool = False) -> Any:
    """:func:`rk4_step` (or :func:`stick_slip_step` with ``stiction``) over Pinocchio's
    reduced model (interpreted; see :func:`reduced_derivative`)."""
    from veloce_mj.jit import specialize

    derivative = reduced_derivative(dynamics)
    step = specialize(rk4_step, derivative=derivative)
    if not stiction:
        return step
    return specialize(stick_slip_step, derivative=derivative, rk4_step=step)
