"""The drive between controller and plant: sensing, delay, saturation and the torque loop.

Per control tick k (period dt, s) the stepping loop (:mod:`veloce_mj.engine.loop`) calls
:func:`measure` before the law and :func:`actuate` after it, and :func:`hold` after every
physics step (h, s). Each effect is off by default (``[plant]`` keys, ``scenarios/README.md``):

* Encoder: q_meas = round((q + n_q) / res) res with res = 2 pi / (ppr, or 4 ppr with
  quadrature decoding), rad; n_q the precomputed position noise (rad).
* Velocity estimator (rad/s): ``exact`` q_dot + n_v; ``difference``
  v_k = (q_meas,k - q_meas,k-1) / dt (+ n_v); ``filtered`` the difference through a
  first-order low-pass of cut-off f_v (Hz), discretized exactly for a sampled input held over
  dt: y_k = a y_k-1 + (1 - a) v_k, a = exp(-2 pi f_v dt). At k = 0 the estimators start at
  rest (v_0 = 0: the trajectories start at rest).
* Control delay: the torque applied at tick k is the command of tick k - n_d (n_d whole
  control periods; a ring buffer of n_d + 1 commands).
* Saturation at +-torque_limit (N m) and the drive's speed clamp (no torque pushing a joint
  faster than speed_limit rad/s), on the delayed command.
* Torque loop: the motor torque follows the saturated command u through a first-order lag of
  bandwidth f_a (Hz), discretized exactly per physics step for u held over the control
  period: tau_{n+1} = b tau_n + (1 - b) u, b = exp(-2 pi f_a h); tau_n is applied (MuJoCo's
  ``ctrl``) over physics step n. The recorded ``torque`` is the motor torque at the tick.

A run starts in the steady state of holding its start pose: the delay line and the torque
loop start filled with the first tick's command (no artificial start-up transient).

Every function is a kernel (:mod:`veloce_mj.jit`): one source, interpreted or compiled,
bit-for-bit equal (tests/test_drive.py).
"""

from __future__ import annotations

import math
from collections import namedtuple
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from veloce_mj.jit import kernel
from veloce_mj.plant.settings import SETTING

if TYPE_CHECKING:
    from veloce_mj.plant.effects import PlantOptions

FloatArray = NDArray[np.float64]

#: Velocity estimator codes (``[plant] velocity_estimator``), in the order of the setting's
#: choices (:data:`veloce_mj.plant.settings.SETTINGS`).
ESTIMATORS = {name: code for code, name in enumerate(SETTING["velocity_estimator"].choices or ())}

#: Drive constants: encoder resolution rad (0: exact), estimator code, velocity filter
#: coefficient a, delay n_d (control periods), torque-loop coefficient b per physics step
#: (0: no lag), sensors on (noise or encoder), saturation N m, speed clamp rad/s (0: none).
DriveSettings = namedtuple(
    "DriveSettings",
    [
        "resolution",
        "estimator",
        "velocity_alpha",
        "delay",
        "lag",
        "sensors",
        "torque_limit",
        "speed_limit",
    ],
)
#: Drive state: previous measured position (4,) rad, filtered velocity (4,) rad/s, delay line
#: (n_d + 1, 4) N m, saturated command (4,) N m, motor torque (4,) N m.
DriveState = namedtuple("DriveState", ["q_prev", "velocity", "queue", "command", "motor"])


def drive_settings(options: PlantOptions, dt: float, h: float) -> Any:
    """The :data:`DriveSettings` of a run (see the module docstring for each quantity).

    Parameters
    ----------
    options : PlantOptions
        The run's plant options (encoder, estimator, delay, torque loop, limits, noise).
    dt : float
        Control period, s.
    h : float
        Physics step, s.

    Returns
    -------
    DriveSettings
        The drive's constants; the sensors are on when an encoder, an estimator other than
        ``exact`` or any measurement noise is.
    """
    resolution = options.encoder_resolution
    estimator = options.velocity_estimator
    filter_hz, bandwidth_hz = options.velocity_filter_hz, options.actuator_bandwidth_hz
    alpha = math.exp(-2 * math.pi * filter_hz * dt) if estimator == "filtered" else 0.0
    lag = math.exp(-2 * math.pi * bandwidth_hz * h) if bandwidth_hz > 0 else 0.0
    code = ESTIMATORS[estimator]
    noise = bool(options.position_noise or options.velocity_noise)
    return DriveSettings(
        resolution=float(resolution),
        estimator=code,
        velocity_alpha=alpha,
        delay=int(options.control_delay),
        lag=lag,
        sensors=bool(noise or resolution or code),
        torque_limit=float(options.torque_limit),
        speed_limit=float(options.speed_limit),
    )


def drive_state(delay: int) -> Any:
    """A zeroed :data:`DriveState` for a delay of ``delay`` control periods.

    Parameters
    ----------
    delay : int
        Control periods between measurement and applied torque.

    Returns
    -------
    DriveState
        Zeroed arrays (the first tick fills the delay line and the motor torque).
    """
    z = np.zeros
    return DriveState(q_prev=z(4), velocity=z(4), queue=z((delay + 1, 4)), command=z(4), motor=z(4))


@kernel
def measure(
    k: int,
    dt: float,
    noise: FloatArray,
    q: FloatArray,
    q_dot: FloatArray,
    q_meas: FloatArray,
    q_dot_meas: FloatArray,
    cfg: Any,
    st: Any,
) -> None:
    """Sensor model at control tick ``k``: what the controller measures of the true state.

    Parameters
    ----------
    k : int
        Control tick.
    dt : float
        Control period, s.
    noise : ndarray
        (n_ticks, 8) measurement noise per tick, rad and rad/s
        (:class:`~veloce_mj.plant.effects.Sensors`).
    q, q_dot : ndarray
        (4,) true joint positions and rates, rad and rad/s.
    q_meas, q_dot_meas : ndarray
        (4,) the measured ones, written.
    cfg : DriveSettings
        The drive's constants.
    st : DriveState
        The drive's state (the estimators' memory), updated.
    """
    for j in range(4):
        if not cfg.sensors:
            q_meas[j] = q[j]
            q_dot_meas[j] = q_dot[j]
            continue
        q_meas[j] = q[j] + noise[k, j]
        if cfg.resolution != 0.0:
            q_meas[j] = np.round(q_meas[j] / cfg.resolution) * cfg.resolution
        if cfg.estimator == 0:
            q_dot_meas[j] = q_dot[j] + noise[k, 4 + j]
            continue
        v = 0.0 if k == 0 else (q_meas[j] - st.q_prev[j]) / dt
        st.q_prev[j] = q_meas[j]
        if cfg.estimator == 2:
            v = cfg.velocity_alpha * st.velocity[j] + (1.0 - cfg.velocity_alpha) * v
            st.velocity[j] = v
        q_dot_meas[j] = v + noise[k, 4 + j]


@kernel
def actuate(
    k: int,
    tau_cmd: FloatArray,
    q_dot: FloatArray,
    tau: FloatArray,
    cfg: Any,
    st: Any,
) -> None:
    """Delay, saturate and speed-clamp the law's command at control tick ``k``.

    Parameters
    ----------
    k : int
        Control tick.
    tau_cmd : ndarray
        (4,) the law's command, N m.
    q_dot : ndarray
        (4,) true joint rates, rad/s (the speed clamp's).
    tau : ndarray
        (4,) the torque applied now, N m, written (the motor torque when the torque loop
        lags).
    cfg : DriveSettings
        The drive's constants (delay, limits, lag).
    st : DriveState
        The drive's state (delay line, saturated command, motor torque), updated.
    """
    n = cfg.delay + 1
    for j in range(4):
        if k == 0:
            for i in range(n):
                st.queue[i, j] = tau_cmd[j]
        st.queue[k % n, j] = tau_cmd[j]
        out = st.queue[(k + n - cfg.delay) % n, j]
        out = min(max(out, -cfg.torque_limit), cfg.torque_limit)
        if cfg.speed_limit != 0.0 and abs(q_dot[j]) > cfg.speed_limit and out * q_dot[j] > 0:
            out = 0.0
        st.command[j] = out
        if cfg.lag == 0.0:
            tau[j] = out
        else:
            if k == 0:
                st.motor[j] = out
            tau[j] = st.motor[j]


@kernel
def hold(ctrl: FloatArray, actuators: NDArray[np.int64], cfg: Any, st: Any) -> None:
    """After a physics step: advance the torque loop by one step and apply its output.

    Parameters
    ----------
    ctrl : ndarray
        MuJoCo's ``ctrl`` (nu,), N m, written.
    actuators : ndarray
        (4,) actuator ids.
    cfg : DriveSettings
        The drive's constants (the lag coefficient).
    st : DriveState
        The drive's state (saturated command, motor torque), updated.
    """
    if cfg.lag == 0.0:
        return
    for j in range(4):
        st.motor[j] = cfg.lag * st.motor[j] + (1.0 - cfg.lag) * st.command[j]
        ctrl[actuators[j]] = st.motor[j]
