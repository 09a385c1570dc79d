"""The stepping loop: physics and control tick by tick, one source, interpreted or compiled.

Each control tick k (period ``dt = n_sub x timestep``) is::

    mj_step1(m, d)        positions, velocities, kinematics (where mjcb_control would run)
    control tick k        read q, q_dot; sensor model; law; saturation; ctrl; record row
    mj_step2(m, d)        actuation, constraints, integration
    (mj_step1; mj_step2) x (n_sub - 1)   torque held (zero-order hold)

``mj_step1`` + ``mj_step2`` is MuJoCo's documented split of ``mj_step`` for inserting control
between its halves, and equals ``mj_step`` with a control callback bit for bit (tested).
The last tick of a run is ``mj_step1`` and the control tick only (it is recorded, nothing
is integrated after it).

:func:`run_ticks` is a kernel (:mod:`veloce_mj.kernel`): interpreted it calls
``mujoco.mj_step1``/``mj_step2`` on the ``MjModel``/``MjData`` objects; compiled (the default)
numba calls the same two C functions of the loaded MuJoCo library through their addresses,
with the model and data pointers the bindings hand out (``_address``), so one compiled loop
per controller law runs a whole chunk without returning to Python. It touches only MuJoCo's
own arrays (qpos, qvel, ctrl, site_xpos, as numpy views from the bindings), the project's
buffers and the controller's declared arrays; it finds simulation time by counting ticks
(the engine checks at every chunk that ``data.time`` agrees, see ``simulation``), never by
reading ``mjData`` itself. Nothing process-specific is compiled in, so numba's on-disk
cache serves every later process (``veloce_mj.kernel.cache_dir``).

Units: SI throughout (rad, rad/s, N m, m, s, kg).
"""

from __future__ import annotations

import ctypes
import glob
import os
from collections import namedtuple

import numpy as np

from veloce_mj.kernel import HAVE_NUMBA, compiled, kernel, specialize
from veloce_mj.model import loop_gap

#: MuJoCo's arrays and the resolved ids the loop uses (ids from ``VeloceModel.ids``), and
#: the desired trajectory and precomputed sensor noise per tick.
Plumbing = namedtuple(
    "Plumbing",
    [
        "qpos",
        "qvel",
        "ctrl",
        "site_xpos",  # MuJoCo's arrays (views)
        "qpos_q",
        "dof_q",
        "actuators",
        "loop_pairs",  # (4,), (4,), (4,), (8, 2) int64 ids
        "ee_site",
        "qpos_s",  # int ids
        "q_d",
        "q_dot_d",
        "X_d",
        "noise",  # (n_ticks, 4|4|4|8) per tick
    ],
)
#: Run constants: control period dt s, substeps per tick, record every n-th tick, torque
#: limit N m, speed limit rad/s (0: none), encoder resolution rad (0: exact), sensors on.
Settings = namedtuple(
    "Settings", ["dt", "n_sub", "every", "torque_limit", "speed_limit", "resolution", "sensors"]
)
#: Per-tick scratch (4,) each, and counters [records written, ticks done] int64.
Scratch = namedtuple(
    "Scratch", ["q", "q_dot", "q_meas", "q_dot_meas", "tau_cmd", "tau", "counters"]
)


def law(k, t, q, q_dot, tau, p, s, tab, sig):  # pragma: no cover - bound per controller
    """Placeholder: :func:`run_ticks` is specialized with the controller's law."""
    raise NotImplementedError


@kernel
def measure(k, io, cfg, sc):
    """Sensor model: encoder rounding and precomputed noise (``veloce_mj.plant.Sensors``)."""
    for j in range(4):
        if cfg.sensors:
            sc.q_meas[j] = sc.q[j] + io.noise[k, j]
            sc.q_dot_meas[j] = sc.q_dot[j] + io.noise[k, 4 + j]
            if cfg.resolution != 0.0:
                sc.q_meas[j] = np.round(sc.q_meas[j] / cfg.resolution) * cfg.resolution
        else:
            sc.q_meas[j] = sc.q[j]
            sc.q_dot_meas[j] = sc.q_dot[j]


@kernel
def actuate(io, cfg, sc):
    """Saturate at +-torque_limit, apply the drive's speed clamp, write MuJoCo's ctrl."""
    for j in range(4):
        out = min(max(sc.tau_cmd[j], -cfg.torque_limit), cfg.torque_limit)
        if cfg.speed_limit != 0.0 and abs(sc.q_dot[j]) > cfg.speed_limit and out * sc.q_dot[j] > 0:
            out = 0.0
        sc.tau[j] = out
        io.ctrl[io.actuators[j]] = out


@kernel
def record(k, io, cfg, sc, cols, rec, signal_buffer, payload):
    """Write row ``counters[0]`` of the record (columns: ``veloce_mj.recorder``)."""
    i = sc.counters[0]
    rec[i, cols.t] = k * cfg.dt
    for j in range(4):
        rec[i, cols.q + j] = sc.q[j]
        rec[i, cols.q_dot + j] = sc.q_dot[j]
        rec[i, cols.q_meas + j] = sc.q_meas[j]
        rec[i, cols.q_d + j] = io.q_d[k, j]
        rec[i, cols.q_dot_d + j] = io.q_dot_d[k, j]
        rec[i, cols.X_d + j] = io.X_d[k, j]
        rec[i, cols.torque + j] = sc.tau[j]
        rec[i, cols.torque_cmd + j] = sc.tau_cmd[j]
    for j in range(3):
        rec[i, cols.X + j] = io.site_xpos[io.ee_site, j]
    rec[i, cols.X + 3] = io.qpos[io.qpos_s]
    rec[i, cols.loop_gap] = loop_gap(io.site_xpos, io.loop_pairs)
    rec[i, cols.payload] = payload
    for j in range(signal_buffer.shape[0]):
        rec[i, cols.signals + j] = signal_buffer[j]
    sc.counters[0] = i + 1


@kernel
def run_ticks(
    step1,
    step2,
    m,
    d,
    k_start,
    k_stop,
    last_tick,
    io,
    cfg,
    sc,
    cols,
    rec,
    p,
    s,
    tab,
    sig,
    signal_buffer,
    payload,
):
    """Control ticks ``k_start .. k_stop - 1`` with their physics (module docstring)."""
    for k in range(k_start, k_stop):
        step1(m, d)
        for j in range(4):
            sc.q[j] = io.qpos[io.qpos_q[j]]
            sc.q_dot[j] = io.qvel[io.dof_q[j]]
        measure(k, io, cfg, sc)
        law(k, k * cfg.dt, sc.q_meas, sc.q_dot_meas, sc.tau_cmd, p, s, tab, sig)
        actuate(io, cfg, sc)
        if k % cfg.every == 0:
            record(k, io, cfg, sc, cols, rec, signal_buffer, payload)
        sc.counters[1] = k + 1
        if k == last_tick:
            return
        step2(m, d)
        for _ in range(1, cfg.n_sub):
            step1(m, d)
            step2(m, d)


# ---------------------------------------------------------------------- compiled access
def _mujoco_library() -> ctypes.CDLL:
    """The MuJoCo shared library the bindings loaded (same file: the same global state)."""
    import mujoco

    folder = os.path.dirname(mujoco.__file__)
    for pattern in ("libmujoco.so*", "libmujoco*.dylib", "mujoco.dll"):
        hits = sorted(glob.glob(os.path.join(folder, pattern)))
        if hits:
            return ctypes.CDLL(hits[0])
    raise RuntimeError(f"MuJoCo's shared library not found in {folder}")


_STEP_FUNCTIONS: tuple | None = None


def _compiled_steps():
    """``mj_step1`` and ``mj_step2`` as numba first-class functions (by address).

    Declared ``void(intp, intp)``: the model and data pointers travel as the integers the
    bindings give (``_address``); pointers and pointer-sized integers are passed identically
    by the C calling conventions of the supported platforms (x86-64, arm64).
    """
    global _STEP_FUNCTIONS
    if _STEP_FUNCTIONS is None:
        import numba.experimental.function_type  # noqa: F401 - registers WAP typing
        from numba import types

        lib = _mujoco_library()
        signature = types.void(types.intp, types.intp)

        class MujocoFunction(types.WrapperAddressProtocol):
            def __init__(self, name):
                self.name = name
                self.address = ctypes.cast(getattr(lib, name), ctypes.c_void_p).value

            def __wrapper_address__(self):
                return self.address

            def signature(self):
                return signature

        _STEP_FUNCTIONS = (MujocoFunction("mj_step1"), MujocoFunction("mj_step2"))
    return _STEP_FUNCTIONS


_EMPTY = namedtuple("Empty", [])()


def python_law(controller):
    """A law for a controller written as a Python ``__call__`` (no declared law): it runs
    interpreted only, calling the controller and copying its ``signals()`` every tick."""
    buffer = np.zeros(sum(np.size(v) for v in controller.signals().values()))

    def law(k, t, q, q_dot, tau, p, s, tab, sig):
        tau[:] = controller(t, q, q_dot)
        np.concatenate([np.ravel(v) for v in controller.signals().values()], out=buffer)

    return law, buffer


def loop_function(law_function, fast: bool):
    """:func:`run_ticks` bound to ``law_function``: compiled when ``fast`` and numba is on."""
    if fast and HAVE_NUMBA:
        return compiled(run_ticks, law=law_function)
    return specialize(run_ticks, law=law_function)


def compile_or_explain(function, args, controller) -> None:
    """Call the compiled loop; a law numba cannot compile becomes one line naming the
    controller and numba's reason (its typing errors are pages long)."""
    from numba.core.errors import NumbaError

    from veloce_mj.errors import ControllerDefinitionError

    try:
        function(*args)
    except NumbaError as exc:
        lines = [ln.strip() for ln in str(exc).splitlines() if ln.strip()]
        reason = next(
            (ln for ln in lines if not ln.startswith(("Failed in", "During:"))),
            lines[0] if lines else type(exc).__name__,
        )
        name = getattr(controller, "name", "") or type(controller).__name__
        if "Untyped global name" in reason or "is not defined" in reason:
            reason += "; mark helper functions with @veloce_mj.kernel.kernel"
        if "NRT" in reason or "No implementation of function" in reason:
            reason += "; a law allocates nothing: declare the array in its layout instead"
        raise ControllerDefinitionError(
            f"controller '{name}': its law does not compile ({reason}); see "
            f"docs/controllers.md, or run it interpreted ([simulation] fast_path = false)"
        ) from None


class ControlLoop:
    """Runs a reset controller on a model and data, chunk by chunk (see :func:`run_ticks`).

    Args:
        vm: the :class:`~veloce_mj.model.VeloceModel` (ids).
        data: its ``MjData``.
        controller: a reset :class:`~veloce_mj.controller.Controller`.
        traj: desired trajectory at the control period.
        plant: :class:`~veloce_mj.plant.PlantOptions`. sensors: :class:`~veloce_mj.plant.Sensors`.
        recorder: :class:`~veloce_mj.recorder.Recorder`; record_every: ticks between rows.
        payload: :class:`~veloce_mj.plant.Payload`. n_sub: physics steps per control tick.
        fast: run compiled (when numba is available).
    """

    def __init__(
        self,
        vm,
        data,
        controller,
        traj,
        plant,
        sensors,
        recorder,
        record_every: int,
        payload,
        n_sub: int,
        fast: bool = True,
    ):
        ids = vm.ids
        self.controller, self.recorder, self.payload = controller, recorder, payload
        self.n_ticks = len(traj.t)
        as_ids = lambda a: np.ascontiguousarray(a, dtype=np.int64)  # noqa: E731
        contiguous = np.ascontiguousarray
        self.io = Plumbing(
            data.qpos,
            data.qvel,
            data.ctrl,
            data.site_xpos,
            as_ids(ids.qpos_q),
            as_ids(ids.dof_q),
            as_ids(ids.actuators),
            as_ids(ids.loop_site_pairs),
            int(ids.end_effector_site),
            int(ids.qpos_s),
            contiguous(traj.q),
            contiguous(traj.q_dot),
            contiguous(traj.X),
            contiguous(sensors.noise),
        )
        self.cfg = Settings(
            float(traj.dt),
            int(n_sub),
            int(record_every),
            float(plant.torque_limit),
            float(plant.speed_limit),
            float(sensors.res),
            bool(sensors.active),
        )
        z = lambda: np.zeros(4)  # noqa: E731
        self.sc = Scratch(z(), z(), z(), z(), z(), z(), np.zeros(2, dtype=np.int64))
        if controller.declares_law():
            self.compiled = bool(fast and HAVE_NUMBA)
            self._run = loop_function(type(controller).law, self.compiled)
            c = controller
            self._law_args = (c.p, c.s, c.tab, c.sig, c.signal_buffer)
        else:
            self.compiled = False
            law_function, buffer = python_law(controller)
            self._run = loop_function(law_function, False)
            self._law_args = (_EMPTY, _EMPTY, _EMPTY, _EMPTY, buffer)
        if self.compiled:
            step1, step2 = _compiled_steps()
            self._engine = (step1, step2, vm.mj._address, data._address)
        else:
            import mujoco

            self._engine = (mujoco.mj_step1, mujoco.mj_step2, vm.mj, data)

    def advance(self, k_start: int, k_stop: int) -> None:
        """Run control ticks ``k_start .. k_stop - 1`` (the run's last tick integrates
        nothing after its control), then update the recorder's row count.

        Raises:
            ControllerDefinitionError: the law does not compile (first compiled chunk).
        """
        args = (
            *self._engine,
            k_start,
            k_stop,
            self.n_ticks - 1,
            self.io,
            self.cfg,
            self.sc,
            self.recorder.columns,
            self.recorder.data,
            *self._law_args,
            float(self.payload.mass),
        )
        if self.compiled and k_start == 0:
            compile_or_explain(self._run, args, self.controller)
        else:
            self._run(*args)
        self.recorder.n = int(self.sc.counters[0])

    def ticks_done(self) -> int:
        return int(self.sc.counters[1])

    def set_payload(self, mass: float) -> None:
        self.payload.set(mass)
