"""The drive between controller and plant: sensing, delay, saturation and the torque loop.

Per control tick k (period dt, s) the stepping loop (:mod:`veloce_mj.engine.loop`) calls
:func:`measure` before the law and :func:`actuate` after it, and :func:`hold` after every
physics step (h, s). Each effect is off by default (``[plant]`` keys, ``scenarios/README.md``):

* Encoder: q_meas = (round(x / res + phi_j) - phi_j) res, x = q + n_q, with
  res = 2 pi / (ppr m), or 2 pi / (4 ppr m) with quadrature decoding, rad; m the counts
  per pulse of a sin/cos encoder's interpolation (1: none); n_q the precomputed position
  noise (rad); phi_j the count grid's phase on joint j, in counts (0 with
  ``encoder_phase = "aligned"``, drawn per seed in [-1/2, 1/2) with ``"random"``:
  :class:`~veloce_mj.plant.effects.Sensors`). The phase is a constant shift of the grid:
  it changes which angles read which count, so each seed's quantization error is its own,
  and no velocity estimator sees it other than through those counts.
* Velocity estimator (rad/s), each plus the velocity noise n_v (``docs/sensing.md``):

  - ``exact``: q_dot.
  - ``difference``: v_k = (q_meas,k - q_meas,k-1) / dt.
  - ``filtered``: the difference through a first-order low-pass of cut-off f_v (Hz),
    discretized exactly for a sampled input held over dt: y_k = a y_k-1 + (1 - a) v_k,
    a = exp(-2 pi f_v dt).
  - ``tracking``: a type-2 tracking observer (a PLL on the counts): the position error
    drives a PI, proportional into the position estimate and integral into the velocity
    estimate, which integrates to the position estimate. Per control period (the
    predictor-corrector, alpha-beta, form of the sampled loop):
    x_pred = x_k-1 + dt v_k-1, e_k = q_meas,k - x_pred, x_k = x_pred + l_1 e_k,
    v_k = v_k-1 + l_2 e_k. Its characteristic polynomial
    z^2 - (2 - l_1 - l_2 dt) z + (1 - l_1) is given a double root at p = exp(-2 pi f_o dt),
    the image of the continuous loop's two poles at -2 pi f_o (critically damped, bandwidth
    f_o, Hz): l_1 = 1 - p^2, l_2 = (1 - p)^2 / dt. q_meas -> v is
    l_2 z (z - 1) / (z - p)^2: a ramp is tracked with no steady-state error, a count step c
    gives v_k = c l_2 (k + 1) p^k. At k = 0 it starts locked on the first count
    (x_0 = q_meas,0, v_0 = 0).
  - ``period`` (1/T, the M/T method): the count edges of x are timed by a counter clock
    f_c (Hz; 0: exact times). x moves linearly between two ticks (the edge times within a
    period are interpolated from the positions at its ends); the last edge of a period,
    at the boundary (c -+ 1/2) res of the count c it enters, gets the time
    t_e = floor(f_c t) / f_c. A period with edges gives v = (c_e - c_e') res / (t_e - t_e'),
    (c_e', t_e') the previous estimate's last edge; a period without edges keeps the last
    estimate bounded by one count over the time since the last edge,
    |v_k| <= res / (k dt - t_e') (a slowing or stopped axis decays as 1 / t, as drives
    do). At k = 0 the reference edge is the start (c_0 at t = 0).

  At k = 0 every estimator but ``exact`` gives v_0 = 0 (the trajectories start at rest).
* Control delay: the torque applied at tick k is the command of tick k - n_d (n_d whole
  control periods; a ring buffer of n_d + 1 commands).
* Saturation at +-torque_limit (N m) and the drive's speed clamp (no torque pushing a joint
  faster than speed_limit rad/s), on the delayed command.
* Torque loop: the motor torque follows the saturated command u through a first-order lag of
  bandwidth f_a (Hz), solved exactly per physics step for u held over the control period:
  tau_{n+1} = b tau_n + (1 - b) u, b = exp(-2 pi f_a h). What the plant is given over
  physics step n (MuJoCo's ``ctrl``, held over the step) is the lag's mean over that step,
  u + (tau_n - u) c with c = (1 - b) / (2 pi f_a h): the torque impulse of every step is
  the continuous loop's exactly, so the step adds no lag of its own (giving tau_n, the
  value at the step's start, would delay the torque by about h / 2 and make the figures
  depend on h to first order). The recorded ``torque`` is the motor torque at the tick.

A run starts in the steady state of holding its start pose: the delay line and the torque
loop start filled with the first tick's command (no artificial start-up transient).

Every function is a kernel (:mod:`veloce_mj.jit`): one source, interpreted or compiled,
bit-for-bit equal (tests/test_drive.py, tests/test_sensing.py).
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
#: (0: no lag) and its step-mean coefficient c, sensors on (noise or encoder), saturation
#: N m, speed clamp rad/s (0: none),
#: the tracking observer's gains l_1 (1) and l_2 (1/s), the period estimator's counter
#: clock Hz (0: exact edge times).
DriveSettings = namedtuple(
    "DriveSettings",
    [
        "resolution",
        "estimator",
        "velocity_alpha",
        "delay",
        "lag",
        "lag_mean",
        "sensors",
        "torque_limit",
        "speed_limit",
        "observer_l1",
        "observer_l2",
        "clock",
    ],
)
#: Compile-time constants of the drive (:func:`drive_constants`; bound by the compiled loop in
#: the kernels that read them, as a law's constants are,
#: :meth:`veloce_mj.control.controller.Controller.law_constants`). Each only states what the
#: settings decide at run time: True (the default) tests the setting, False compiles the
#: kernels without the branch the setting rules out (the ideal plant's sensor model is a
#: copy of the true state, its drive has no torque loop).
DRIVE_SENSORS = True  # the sensor model may add noise, counts or an estimator
DRIVE_LAG = True  # the torque loop may lag

#: Drive state: previous measured position (4,) rad, filtered or period velocity (4,) rad/s,
#: delay line (n_d + 1, 4) N m, saturated command (4,) N m, motor torque (4,) N m; the
#: tracking observer's position estimate (4,) rad and velocity estimate (4,) rad/s; the period
#: estimator's previous position x (4,) rad, previous count, last edge's count and time (4,) s;
#: the encoder grid's phase (4,) counts (constant over the run).
DriveState = namedtuple(
    "DriveState",
    [
        "q_prev",
        "velocity",
        "queue",
        "command",
        "motor",
        "observer_x",
        "observer_v",
        "x_prev",
        "count_prev",
        "edge_count",
        "edge_time",
        "encoder_phase",
    ],
)


def observer_gains(f_o: float, dt: float) -> tuple[float, float]:
    """The tracking observer's gains (module docstring: a double pole at exp(-2 pi f_o dt)).

    Parameters
    ----------
    f_o : float
        Observer bandwidth, Hz (both poles at -2 pi f_o).
    dt : float
        Control period, s.

    Returns
    -------
    tuple of float
        l_1 (1) and l_2 (1/s).
    """
    p = math.exp(-2 * math.pi * f_o * dt)
    return 1 - p * p, (1 - p) ** 2 / dt


def encoder_resolution(options: PlantOptions) -> float:
    """Encoder step, rad: 2 pi / (ppr m), or 2 pi / (4 ppr m) with quadrature; 0 when exact.

    Parameters
    ----------
    options : PlantOptions
        The run's options (``encoder_ppr``, ``encoder_quadrature``, ``encoder_interpolation``).

    Returns
    -------
    float
        The step; without interpolation (m = 1) the options' own
        (:attr:`~veloce_mj.plant.effects.PlantOptions.encoder_resolution`).
    """
    m = int(options.encoder_interpolation)
    if not options.encoder_ppr or m == 1:
        return float(options.encoder_resolution)
    counts = int(options.encoder_ppr) * (4 if options.encoder_quadrature else 1) * m
    return 2 * math.pi / counts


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
    resolution = encoder_resolution(options)
    estimator = options.velocity_estimator
    filter_hz, bandwidth_hz = options.velocity_filter_hz, options.actuator_bandwidth_hz
    alpha = math.exp(-2 * math.pi * filter_hz * dt) if estimator == "filtered" else 0.0
    rate = 2 * math.pi * bandwidth_hz * h  # 2 pi f_a h
    lag = math.exp(-rate) if bandwidth_hz > 0 else 0.0
    # the lag's mean over a step, (1 - b) / (2 pi f_a h), by expm1: no cancellation at small h
    lag_mean = -math.expm1(-rate) / rate if bandwidth_hz > 0 else 0.0
    code = ESTIMATORS[estimator]
    noise = bool(options.position_noise or options.velocity_noise)
    observer = (
        observer_gains(options.velocity_observer_hz, dt) if estimator == "tracking" else (0.0, 0.0)
    )
    return DriveSettings(
        resolution=float(resolution),
        estimator=code,
        velocity_alpha=alpha,
        delay=int(options.control_delay),
        lag=lag,
        lag_mean=lag_mean,
        sensors=bool(noise or resolution or code),
        torque_limit=float(options.torque_limit),
        speed_limit=float(options.speed_limit),
        observer_l1=observer[0],
        observer_l2=observer[1],
        clock=float(options.encoder_clock_hz) if estimator == "period" else 0.0,
    )


def drive_constants(cfg: Any) -> dict[str, bool]:
    """The drive's compile-time constants for settings ``cfg`` (:data:`DRIVE_SENSORS`,
    :data:`DRIVE_LAG`).

    Parameters
    ----------
    cfg : DriveSettings
        The drive's settings (:func:`drive_settings`).

    Returns
    -------
    dict
        Global name -> bool.
    """
    return {"DRIVE_SENSORS": bool(cfg.sensors), "DRIVE_LAG": bool(cfg.lag != 0.0)}


def drive_state(delay: int, encoder_phase: FloatArray | None = None) -> Any:
    """A zeroed :data:`DriveState` for a delay of ``delay`` control periods.

    Parameters
    ----------
    delay : int
        Control periods between measurement and applied torque.
    encoder_phase : ndarray, optional
        (4,) the encoder grid's phase per joint, counts (default: zeros, ``aligned``).

    Returns
    -------
    DriveState
        Zeroed arrays (the first tick fills the delay line and the motor torque), the
        phase copied.
    """
    z = np.zeros
    phase = z(4) if encoder_phase is None else np.array(encoder_phase, dtype=np.float64)
    if phase.shape != (4,):
        raise ValueError(f"encoder_phase: expected shape (4,), got {phase.shape}")
    return DriveState(
        q_prev=z(4),
        velocity=z(4),
        queue=z((delay + 1, 4)),
        command=z(4),
        motor=z(4),
        observer_x=z(4),
        observer_v=z(4),
        x_prev=z(4),
        count_prev=z(4),
        edge_count=z(4),
        edge_time=z(4),
        encoder_phase=phase,
    )


@kernel(inline=False)  # large and the same for every law: compiled once, called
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
        if not DRIVE_SENSORS or not cfg.sensors:
            q_meas[j] = q[j]
            q_dot_meas[j] = q_dot[j]
            continue
        x = q[j] + noise[k, j]
        q_meas[j] = x
        if cfg.resolution != 0.0:
            phi = st.encoder_phase[j]
            # np.rint: np.round to 0 decimals (half to even), which numba compiles slowly
            q_meas[j] = (np.rint(x / cfg.resolution + phi) - phi) * cfg.resolution
            x += phi * cfg.resolution  # the period estimator times edges on the same grid
        if cfg.estimator == 0:
            q_dot_meas[j] = q_dot[j] + noise[k, 4 + j]
            continue
        if cfg.estimator == 3:
            v = _track(k, j, dt, q_meas[j], cfg, st)
        elif cfg.estimator == 4:
            v = _period(k, j, dt, x, cfg, st)
        else:
            v = 0.0 if k == 0 else (q_meas[j] - st.q_prev[j]) / dt
            st.q_prev[j] = q_meas[j]
            if cfg.estimator == 2:
                v = cfg.velocity_alpha * st.velocity[j] + (1.0 - cfg.velocity_alpha) * v
                st.velocity[j] = v
        q_dot_meas[j] = v + noise[k, 4 + j]


@kernel
def _track(k: int, j: int, dt: float, y: float, cfg: Any, st: Any) -> float:
    """One control period of joint ``j``'s tracking observer on the count position ``y`` (rad).

    Returns the velocity estimate (rad/s) of tick ``k`` (module docstring).
    """
    if k == 0:
        st.observer_x[j] = y
        st.observer_v[j] = 0.0
        return 0.0
    x = st.observer_x[j] + dt * st.observer_v[j]
    e = y - x
    st.observer_x[j] = x + cfg.observer_l1 * e
    v: float = st.observer_v[j] + cfg.observer_l2 * e
    st.observer_v[j] = v
    return v


@kernel
def _period(k: int, j: int, dt: float, x: float, cfg: Any, st: Any) -> float:
    """One control period of joint ``j``'s 1/T estimator on the encoder's input ``x`` (rad).

    Returns the velocity estimate (rad/s) of tick ``k`` (module docstring: the last edge of
    the period timed by the counter clock, or the bound of one count over the time since the
    last edge when the period has none).
    """
    res = cfg.resolution
    c = np.rint(x / res)
    if k == 0:
        st.edge_count[j] = c
        st.edge_time[j] = 0.0
        v = 0.0
    elif c != st.count_prev[j]:
        b = (c - 0.5) * res if c > st.count_prev[j] else (c + 0.5) * res
        step = x - st.x_prev[j]
        frac = min(max((b - st.x_prev[j]) / step, 0.0), 1.0) if step != 0.0 else 1.0
        t_edge = (k - 1 + frac) * dt
        if cfg.clock != 0.0:
            t_edge = math.floor(t_edge * cfg.clock) / cfg.clock
        span = t_edge - st.edge_time[j]
        v = st.velocity[j]
        if span > 0.0:
            v = (c - st.edge_count[j]) * res / span
            st.edge_count[j] = c
            st.edge_time[j] = t_edge
    else:
        bound = res / (k * dt - st.edge_time[j])
        v = min(max(st.velocity[j], -bound), bound)
    st.velocity[j] = v
    st.x_prev[j] = x
    st.count_prev[j] = c
    return v


@kernel(inline=False)  # large and the same for every law: compiled once, called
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
        if not DRIVE_LAG or cfg.lag == 0.0:
            tau[j] = out
        else:
            if k == 0:
                st.motor[j] = out
            tau[j] = st.motor[j]


@kernel
def apply_torque(
    ctrl: FloatArray, actuators: NDArray[np.int64], tau: FloatArray, cfg: Any, st: Any
) -> None:
    """Give the plant its torque for the tick's first physics step: ``tau`` (the output of
    :func:`actuate`) without a torque loop, else the lag's mean over the step.

    Parameters
    ----------
    ctrl : ndarray
        MuJoCo's ``ctrl`` (nu,), N m, written.
    actuators : ndarray
        (4,) actuator ids.
    tau : ndarray
        (4,) the torque at the tick, N m (:func:`actuate`).
    cfg : DriveSettings
        The drive's constants (the lag coefficients).
    st : DriveState
        The drive's state (saturated command, motor torque).
    """
    for j in range(4):
        if not DRIVE_LAG or cfg.lag == 0.0:
            ctrl[actuators[j]] = tau[j]
        else:
            ctrl[actuators[j]] = st.command[j] + (st.motor[j] - st.command[j]) * cfg.lag_mean


@kernel
def hold(ctrl: FloatArray, actuators: NDArray[np.int64], cfg: Any, st: Any) -> None:
    """After a physics step: advance the torque loop by one step and give the plant the
    lag's mean over the next step (:func:`apply_torque`).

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
    if not DRIVE_LAG or cfg.lag == 0.0:
        return
    for j in range(4):
        st.motor[j] = cfg.lag * st.motor[j] + (1.0 - cfg.lag) * st.command[j]
    apply_torque(ctrl, actuators, st.motor, cfg, st)
