"""The stepping loop: physics and control tick by tick, one source, interpreted or compiled.

Each control tick k (period ``dt = n_sub x timestep``) is::

    step1(m, d)           what the tick reads and records (where mjcb_control would run)
    control tick k        read q, q_dot; sensor model; law; saturation; ctrl; record row
    step(m, d)            integrate one physics step, ctrl held over it
    step x (n_sub - 1)    torque held (zero-order hold; the drive's torque loop gives each
                          step its own held value, ``veloce_mj.plant.drive``), each after
                          its own step1 when the step is MuJoCo's split

``step1`` and ``step`` depend on the model's integrator
(:meth:`veloce_mj.plant.interface.MultibodyPlant.engine`). The shipped model integrates with
``RK4``, which only the whole ``mj_step`` runs: ``step`` is ``mj_step`` (its four stages see
the same ``ctrl``) and ``step1`` is ``mj_kinematics``, the site positions the tick records
(the law's q and q_dot are ``qpos`` and ``qvel``, which ``mj_step`` leaves current; the
position and velocity stages of ``mj_step1`` would be computed again by ``mj_step``: work
for nothing). ``mj_kinematics`` + control + ``mj_step`` equals
``mj_step`` with ``ctrl`` set from the step's start state, and ``mj_step1`` +
control + ``mj_step``, bit for bit (tested). Under an Euler-type integrator (``Euler``,
``implicit``, ``implicitfast``) ``step1`` is ``mj_step1`` and ``step`` ``mj_step2``: MuJoCo's
documented split of ``mj_step`` for inserting control between its halves, equal to
``mj_step`` with a control callback bit for bit (tested). The remaining physics steps of a
control period need a ``step1`` only under that split (``Settings.split``, the plant's
``split_step``): ``mj_step`` computes its own kinematics, and nothing reads the state
between them. RK4 is what makes a run's figures
independent of the physics step (``docs/convergence.md``). The last tick of a run is
``step1`` and the control tick only (it is recorded, nothing is integrated after it).

:func:`run_ticks` is a kernel (:mod:`veloce_mj.jit`): interpreted it calls
``mujoco``'s two functions on the ``MjModel``/``MjData`` objects; compiled (the default)
numba calls the same two C functions of the loaded MuJoCo library through their addresses,
with the model and data pointers the bindings hand out (``_address``), so one compiled loop
per controller law runs a whole chunk without returning to Python. It touches only MuJoCo's
own arrays (qpos, qvel, ctrl, site_xpos, as numpy views from the bindings), the project's
buffers and the controller's declared arrays; it finds simulation time by counting ticks
(the engine checks at every chunk that ``data.time`` agrees, see ``simulation``), never by
reading ``mjData`` itself. Nothing process-specific is compiled in, so numba's on-disk
cache serves every later process (``veloce_mj.files.cache_folder("numba")``). Compiled, it
gets its named tuples of arrays as one descriptor of their addresses, shapes and strides
(:mod:`veloce_mj.engine.packing`), views of the same arrays rebuilt inside: numba then
compiles no wrapper that unboxes each of them from Python.

Units: SI throughout (rad, rad/s, N m, m, s, kg).
"""

from __future__ import annotations

import inspect
from collections import namedtuple
from collections.abc import Callable, Mapping, Sequence
from typing import TYPE_CHECKING, Any, NamedTuple, TypeVar, cast

import numpy as np
from numpy.typing import NDArray

from veloce_mj.control.layout import Arrays
from veloce_mj.engine.packing import Packed, packable, unpack
from veloce_mj.jit import HAVE_NUMBA, callee, compiled, compiled_before, kernel, specialize
from veloce_mj.plant.drive import (
    DriveSettings,
    DriveState,
    actuate,
    apply_torque,
    drive_constants,
    drive_settings,
    drive_state,
    hold,
    measure,
)
from veloce_mj.robot.model import loop_gap

if TYPE_CHECKING:
    from veloce_mj.control.controller import Controller, Law
    from veloce_mj.engine.recorder import Columns, Recorder
    from veloce_mj.engine.split_compile import Call
    from veloce_mj.plant.effects import PlantOptions, Sensors
    from veloce_mj.plant.interface import Plant
    from veloce_mj.trajectory import Trajectory

#: What :func:`run_ticks` steps: an ``MjModel`` and ``MjData`` (interpreted) or their
#: addresses (compiled).
ModelT = TypeVar("ModelT")
DataT = TypeVar("DataT")


class Plumbing(NamedTuple):
    """MuJoCo's arrays and the resolved ids the loop uses (ids from ``VeloceModel.ids``), and
    the desired trajectory and precomputed sensor noise per tick."""

    qpos: NDArray[np.float64]  # MuJoCo's arrays (views): (nq,) rad | m
    qvel: NDArray[np.float64]  # (nv,) rad/s | m/s
    ctrl: NDArray[np.float64]  # (nu,) N m
    site_xpos: NDArray[np.float64]  # (nsite, 3) m
    qpos_q: NDArray[np.int64]  # (4,) qpos addresses of q1..q4
    dof_q: NDArray[np.int64]  # (4,) dof addresses of q1..q4
    actuators: NDArray[np.int64]  # (4,) actuator ids
    loop_pairs: NDArray[np.int64]  # (8, 2) site ids of the loop closures
    ee_site: int  # end-effector site id
    qpos_s: int  # qpos address of the screw slide s
    q_d: NDArray[np.float64]  # (n_ticks, 4) rad
    q_dot_d: NDArray[np.float64]  # (n_ticks, 4) rad/s
    X_d: NDArray[np.float64]  # (n_ticks, 4) [x, y, z, s] m
    noise: NDArray[np.float64]  # (n_ticks, 8) [q (rad), q_dot (rad/s)] per tick


class Settings(NamedTuple):
    """Run constants (the drive's, saturation included, are in ``DriveSettings``)."""

    dt: float  # control period, s
    n_sub: int  # physics steps per control tick
    every: int  # record every n-th tick
    split: bool  # the physics step is MuJoCo's split: step1 before every step2


class Scratch(NamedTuple):
    """Per-tick scratch, (4,) each, and the counters."""

    q: NDArray[np.float64]  # rad
    q_dot: NDArray[np.float64]  # rad/s
    q_meas: NDArray[np.float64]  # rad
    q_dot_meas: NDArray[np.float64]  # rad/s
    tau_cmd: NDArray[np.float64]  # N m, the law's output
    tau: NDArray[np.float64]  # N m, saturated
    counters: NDArray[np.int64]  # (2,) [records written, ticks done]


def law(  # pragma: no cover - bound per controller
    k: int,
    t: float,
    q: NDArray[np.float64],
    q_dot: NDArray[np.float64],
    tau: NDArray[np.float64],
    p: Arrays,
    s: Arrays,
    tab: Arrays,
    sig: Arrays,
) -> None:
    """Placeholder: :func:`run_ticks` is specialized with the controller's law."""
    raise NotImplementedError


@kernel
def physics_step1(step1: Callable[[ModelT, DataT], object], m: ModelT, d: DataT) -> None:
    """The tick's first MuJoCo call: ``mj_kinematics`` under RK4, else ``mj_step1`` (the
    ODE plants bind their own)."""
    step1(m, d)


@kernel
def physics_step2(step2: Callable[[ModelT, DataT], object], m: ModelT, d: DataT) -> None:
    """The physics step after the tick: ``mj_step2``, or ``mj_step`` under RK4 (the ODE
    plants bind their own)."""
    step2(m, d)


@kernel(inline=False)  # the same for every law: compiled once, called once per tick
def record(
    k: int,
    io: Plumbing,
    cfg: Settings,
    sc: Scratch,
    cols: Columns,
    rec: NDArray[np.float64],
    signal_buffer: NDArray[np.float64],
    payload: float,
) -> None:
    """Write row ``sc.counters[0]`` of the record at control tick ``k``.

    Parameters
    ----------
    k : int
        Control tick.
    io : Plumbing
        MuJoCo's arrays, the ids and the desired trajectory.
    cfg : Settings
        Run constants (the control period).
    sc : Scratch
        This tick's state, measurement and torques; its row counter is advanced.
    cols : Columns
        First column of every entry (:mod:`veloce_mj.engine.recorder`).
    rec : ndarray
        The record (rows, columns), written.
    signal_buffer : ndarray
        The law's signals in one array.
    payload : float
        Payload mass now, kg.
    """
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
    step1: Callable[[ModelT, DataT], object],
    step2: Callable[[ModelT, DataT], object],
    m: ModelT,
    d: DataT,
    k_start: int,
    k_stop: int,
    last_tick: int,
    packed: Any,
    payload: float,
) -> None:
    """Control ticks ``k_start .. k_stop - 1`` with their physics (module docstring).

    Parameters
    ----------
    step1, step2 : callable
        The tick's first call and the physics step (``mj_kinematics`` and ``mj_step`` under
        RK4, ``mj_step1`` and ``mj_step2`` otherwise; or their addresses' compiled forms).
    m, d : object
        The model and data they step (``MjModel``/``MjData`` or their addresses).
    k_start, k_stop : int
        First control tick to run and the one after the last.
    last_tick : int
        The run's last tick (no integration after it).
    packed : ndarray or tuple
        The objects below (:data:`PACKED`), in a tuple, or their descriptor
        (:mod:`veloce_mj.engine.packing`: what a compiled loop is given, when they are
        packable), taken out of it by ``unpack``.
    io : Plumbing
        MuJoCo's arrays, the ids, the desired trajectory and the sensor noise.
    cfg : Settings
        Run constants.
    sc : Scratch
        Per-tick scratch and counters.
    dcfg : DriveSettings
        The drive's constants (:mod:`veloce_mj.plant.drive`).
    dst : DriveState
        The drive's state.
    cols : Columns
        First column of every entry of the record.
    rec : ndarray
        The record (rows, columns).
    p, s, tab, sig : Arrays
        The law's parameters, state, tables and signals.
    signal_buffer : ndarray
        The law's signals in one array.
    payload : float
        Payload mass over the chunk, kg.
    """
    io: Plumbing = unpack(packed, 0)
    cfg: Settings = unpack(packed, 1)
    sc: Scratch = unpack(packed, 2)
    dcfg: DriveSettings = unpack(packed, 3)
    dst: DriveState = unpack(packed, 4)
    cols: Columns = unpack(packed, 5)
    rec: NDArray[np.float64] = unpack(packed, 6)
    p: Arrays = unpack(packed, 7)
    s: Arrays = unpack(packed, 8)
    tab: Arrays = unpack(packed, 9)
    sig: Arrays = unpack(packed, 10)
    signal_buffer: NDArray[np.float64] = unpack(packed, 11)
    for k in range(k_start, k_stop):
        physics_step1(step1, m, d)
        for j in range(4):
            sc.q[j] = io.qpos[io.qpos_q[j]]
            sc.q_dot[j] = io.qvel[io.dof_q[j]]
        measure(
            k=k,
            dt=cfg.dt,
            noise=io.noise,
            q=sc.q,
            q_dot=sc.q_dot,
            q_meas=sc.q_meas,
            q_dot_meas=sc.q_dot_meas,
            cfg=dcfg,
            st=dst,
        )
        # the law's arguments by position: a controller names its own parameters
        law(k, k * cfg.dt, sc.q_meas, sc.q_dot_meas, sc.tau_cmd, p, s, tab, sig)
        actuate(k=k, tau_cmd=sc.tau_cmd, q_dot=sc.q_dot, tau=sc.tau, cfg=dcfg, st=dst)
        apply_torque(io.ctrl, io.actuators, sc.tau, dcfg, dst)
        if k % cfg.every == 0:
            record(
                k=k,
                io=io,
                cfg=cfg,
                sc=sc,
                cols=cols,
                rec=rec,
                signal_buffer=signal_buffer,
                payload=payload,
            )
        sc.counters[1] = k + 1
        if k == last_tick:
            return
        physics_step2(step2, m, d)
        hold(io.ctrl, io.actuators, dcfg, dst)
        for _ in range(1, cfg.n_sub):
            if cfg.split:  # a whole step (RK4's mj_step) needs no first call
                physics_step1(step1, m, d)
            physics_step2(step2, m, d)
            hold(io.ctrl, io.actuators, dcfg, dst)


#: The parameters of :func:`run_ticks` (the chunks' arguments are bound to them by name).
RUN_TICKS = inspect.signature(run_ticks)

#: The objects :func:`run_ticks` gets in its ``packed`` argument, in order (the names of
#: its docstring's parameters).
PACKED = ("io", "cfg", "sc", "dcfg", "dst", "cols", "rec", "p", "s", "tab", "sig",
          "signal_buffer")  # fmt: skip

#: The law arguments of a plain-Python controller (it has no declared arrays).
_EMPTY = cast(Arrays, namedtuple("Empty", [])())


def python_law(controller: Controller) -> tuple[Law, NDArray[np.float64]]:
    """A law for a controller written as a Python ``__call__`` (no declared law).

    It runs interpreted only, calling the controller and copying its ``signals()`` every
    tick into the returned buffer.

    Parameters
    ----------
    controller : Controller
        A reset controller without a declared law.

    Returns
    -------
    tuple
        (the law, its signal buffer of the total signal size).
    """
    buffer = np.zeros(sum(np.size(v) for v in controller.signals().values()))

    def law(
        k: int,
        t: float,
        q: NDArray[np.float64],
        q_dot: NDArray[np.float64],
        tau: NDArray[np.float64],
        p: Arrays,
        s: Arrays,
        tab: Arrays,
        sig: Arrays,
    ) -> None:
        tau[:] = controller(t, q, q_dot)
        np.concatenate([np.ravel(v) for v in controller.signals().values()], out=buffer)

    return law, buffer


def loop_function(
    law_function: Law,
    fast: bool,
    bindings: Mapping[str, Callable[..., object]] | None = None,
    constants: Mapping[str, bool | int | float] | None = None,
    packed_types: tuple[Any, ...] | None = None,
) -> Callable[..., object]:
    """:func:`run_ticks` bound to a law and a plant's physics.

    Parameters
    ----------
    law_function : Law
        The controller's law.
    fast : bool
        Compile it (when numba is on).
    bindings : mapping, optional
        A plant's physics calls (:meth:`veloce_mj.plant.interface.OdePlant.bindings`).
    constants : mapping, optional
        The law's compile-time constants
        (:meth:`veloce_mj.control.controller.Controller.law_constants`).
    packed_types : tuple, optional
        The numba types of the objects of :data:`PACKED`, when the compiled loop gets
        their descriptor (:func:`veloce_mj.engine.packing.unpacker`); without them it gets
        them in a tuple.

    Returns
    -------
    callable
        The loop, compiled or interpreted.
    """
    # Any: none of them is compiled()'s `inline`
    extra: dict[str, Any] = {**(bindings or {}), **(constants or {})}
    if fast and HAVE_NUMBA:
        from veloce_mj.engine.packing import tuple_item, unpacker

        unpack_compiled = tuple_item() if packed_types is None else unpacker(packed_types)
        return compiled(run_ticks, law=law_function, unpack=unpack_compiled, **extra)
    return specialize(run_ticks, law=law_function, **extra)


def compile_or_explain(
    function: Callable[..., object],
    args: tuple[object, ...],
    controller: Controller,
    split: Sequence[Call] | None = None,
) -> None:
    """Call the compiled loop; a law numba cannot compile becomes one line naming the
    controller and numba's reason (its typing errors are pages long).

    A damaged numba cache is removed and the law compiled afresh
    (:func:`veloce_mj.jit.call_rebuilding_a_damaged_cache`). A Ctrl-C or SIGTERM during the
    call (compilation, or loading from the cache, and the first chunk) is held and delivered
    when the call returns (:mod:`veloce_mj.interrupts`): raised inside numba's compiler it
    would be swallowed there ("Exception ignored") and the run would go on.

    Parameters
    ----------
    function : callable
        The compiled loop (:func:`loop_function`).
    args : tuple
        Its arguments, in :func:`run_ticks`' order.
    controller : Controller
        The controller whose law it runs (named in the error).
    split : sequence of Call, optional
        Kernels it calls to compile first, shared with a forked copy meanwhile
        (:func:`veloce_mj.engine.split_compile.compile_split`).

    Raises
    ------
    ControllerDefinitionError
        The law does not compile.
    """
    from numba.core.errors import NumbaError

    from veloce_mj.errors import ControllerDefinitionError
    from veloce_mj.interrupts import signals_deferred
    from veloce_mj.jit import call_rebuilding_a_damaged_cache

    try:
        with signals_deferred():
            if split is not None:
                from veloce_mj.engine.split_compile import compile_split

                compile_split(split)
            call_rebuilding_a_damaged_cache(function, *args)
    except NumbaError as exc:
        lines = [ln.strip() for ln in str(exc).splitlines() if ln.strip()]
        first = next(
            (i for i, ln in enumerate(lines) if not ln.startswith(("Failed in", "During:"))), 0
        )
        reason = lines[first] if lines else type(exc).__name__
        if reason.endswith(":") and first + 1 < len(lines):  # "... found for signature:"
            reason = f"{reason} {lines[first + 1].removeprefix('>>>').strip()}"
        name = getattr(controller, "name", "") or type(controller).__name__
        if "Untyped global name" in reason or "is not defined" in reason:
            reason += "; mark helper functions with @veloce_mj.jit.kernel"
        if "Unknown attribute" in reason and "of type Module" in reason:
            reason += "; call a kernel by its own name (from module import kernel)"
        if "NRT" in reason or "No implementation of function" in reason:
            reason += "; a law allocates nothing: declare the array in its layout instead"
        raise ControllerDefinitionError(
            f"controller '{name}': its law does not compile ({reason}); see "
            f"docs/controllers.md, or run it interpreted ([simulation] fast_path = false)"
        ) from None


def split_enabled() -> bool:
    """Whether a cold loop compiles its kernels in two processes
    (:mod:`veloce_mj.engine.split_compile`): not with ``VELOCE_SPLIT_COMPILE=0`` (a machine
    whose cores are busy with other work), nor where the platform does not fork."""
    import os

    from veloce_mj.engine.forked import can_fork

    return os.environ.get("VELOCE_SPLIT_COMPILE", "").strip() != "0" and can_fork()


def loop_compiles(plant: Plant, controller: Controller, fast: bool) -> bool:
    """Whether :class:`ControlLoop` runs ``controller`` on ``plant`` compiled: asked
    (``fast``), numba on, a plant that compiles and a controller that writes a law.

    Parameters
    ----------
    plant : Plant
        The plant.
    controller : Controller
        The controller.
    fast : bool
        Compiled asked for (``[simulation] fast_path``).

    Returns
    -------
    bool
        The loop is compiled.
    """
    return bool(fast and HAVE_NUMBA and plant.can_compile and controller.declares_law())


class ControlLoop:
    """Runs a reset controller on a plant, chunk by chunk (see :func:`run_ticks`).

    Parameters
    ----------
    plant : Plant
        A :class:`~veloce_mj.plant.interface.MultibodyPlant` or
        :class:`~veloce_mj.plant.interface.OdePlant` (its arrays, ids, stepping functions and
        payload).
    controller : Controller
        A reset :class:`~veloce_mj.control.controller.Controller`.
    traj : Trajectory
        Desired trajectory at the control period.
    options : PlantOptions
        The plant effects (:class:`~veloce_mj.plant.effects.PlantOptions`): the drive's
        constants come from them.
    sensors : Sensors
        The run's measurement noise (:class:`~veloce_mj.plant.effects.Sensors`).
    recorder : Recorder
        The run's record (:class:`~veloce_mj.engine.recorder.Recorder`).
    record_every : int
        Control ticks between recorded rows.
    n_sub : int
        Physics steps per control tick.
    timestep : float
        Physics step, s.
    fast : bool
        Run compiled (when numba is available and the plant can be compiled).
    """

    def __init__(
        self,
        plant: Plant,
        controller: Controller,
        traj: Trajectory,
        options: PlantOptions,
        sensors: Sensors,
        recorder: Recorder,
        record_every: int,
        n_sub: int,
        timestep: float,
        fast: bool = True,
    ) -> None:
        self.controller, self.recorder, self.plant = controller, recorder, plant
        self.n_ticks = len(traj.t)
        contiguous = np.ascontiguousarray
        self.io = Plumbing(
            qpos=plant.qpos,
            qvel=plant.qvel,
            ctrl=plant.ctrl,
            site_xpos=plant.site_xpos,
            qpos_q=plant.qpos_q,
            dof_q=plant.dof_q,
            actuators=plant.actuators,
            loop_pairs=plant.loop_pairs,
            ee_site=plant.ee_site,
            qpos_s=plant.qpos_s,
            q_d=contiguous(traj.q),
            q_dot_d=contiguous(traj.q_dot),
            X_d=contiguous(traj.X),
            noise=contiguous(sensors.noise),
        )
        self.cfg = Settings(
            dt=float(traj.dt),
            n_sub=int(n_sub),
            every=int(record_every),
            split=bool(plant.split_step),
        )
        self.dcfg = drive_settings(options, dt=float(traj.dt), h=timestep)
        self.dst = drive_state(options.control_delay, sensors.encoder_phase)
        self.sc = Scratch(
            **{name: np.zeros(4) for name in Scratch._fields if name != "counters"},
            counters=np.zeros(2, dtype=np.int64),
        )
        self._law_args: dict[str, Arrays | NDArray[np.float64]]
        law_function: Law
        if controller.declares_law():
            self.compiled = loop_compiles(plant, controller, fast)
            law_function = type(controller).law
            c = controller
            self._law_args = dict(p=c.p, s=c.s, tab=c.tab, sig=c.sig, signal_buffer=c.signal_buffer)
        else:
            self.compiled = False
            law_function, buffer = python_law(controller)
            self._law_args = dict(p=_EMPTY, s=_EMPTY, tab=_EMPTY, sig=_EMPTY, signal_buffer=buffer)
        # the law's compile-time constants and the drive's (bound where a kernel reads them)
        law_constants = controller.law_constants() if controller.declares_law() else {}
        self._constants = {**law_constants, **drive_constants(self.dcfg)}
        self._packing: Packed | None = None
        objects = self._packed_objects()
        if self.compiled and all(packable(obj) for obj in objects):
            import numba

            typeof: Callable[[object], object] = numba.typeof
            self._packing = Packed(tuple(typeof(o) for o in objects))
        self._run = loop_function(
            law_function,
            self.compiled,
            plant.bindings(self.compiled),
            self._constants,
            None if self._packing is None else self._packing.numba_types,
        )
        self._engine = plant.engine(self.compiled)

    def _packed_objects(self) -> tuple[object, ...]:
        """The objects of :data:`PACKED`, this chunk's, in its order."""
        cols, rec = self.recorder.columns, self.recorder.data
        named = dict(io=self.io, cfg=self.cfg, sc=self.sc, dcfg=self.dcfg, dst=self.dst,
                     cols=cols, rec=rec, **self._law_args)  # fmt: skip
        return tuple(named[name] for name in PACKED)

    def advance(self, k_start: int, k_stop: int) -> None:
        """Run control ticks ``k_start .. k_stop - 1`` (the run's last tick integrates
        nothing after its control), then update the recorder's row count.

        Parameters
        ----------
        k_start, k_stop : int
            First control tick to run and the one after the last.

        Raises
        ------
        ControllerDefinitionError
            The law does not compile (first compiled chunk).
        """
        step1, step2, m, d = self._engine
        objects = self._packed_objects()
        # bound by keyword, handed over by position
        args = RUN_TICKS.bind(
            step1=step1,
            step2=step2,
            m=m,
            d=d,
            k_start=k_start,
            k_stop=k_stop,
            last_tick=self.n_ticks - 1,
            packed=objects if self._packing is None else self._packing.descriptor(objects),
            payload=float(self.plant.payload_mass),
        ).args
        try:
            if self.compiled and k_start == 0:
                compile_or_explain(self._run, args, self.controller, self._split())
            else:
                self._run(*args)
        finally:  # rows written before a Ctrl-C (raised after the call) are kept
            self.recorder.n = int(self.sc.counters[0])

    def _split(self) -> list[Call] | None:
        """The kernels the loop calls with their argument types, the largest first (the
        law's own, :meth:`Controller.law_kernels
        <veloce_mj.control.controller.Controller.law_kernels>`, then the shared ones of
        :func:`run_ticks`), when the loop is compiled neither in this process nor in the
        disk cache (None else): shared with a forked copy at compile time
        (:func:`veloce_mj.engine.split_compile.compile_split`)."""
        overloads = getattr(self._run, "overloads", None)  # None: not numba's dispatcher
        if overloads is None or overloads or compiled_before(self._run) or not split_enabled():
            return None
        import numba

        typeof: Callable[[object], object] = numba.typeof

        io, cfg, sc, dcfg, dst = self.io, self.cfg, self.sc, self.dcfg, self.dst
        signal_buffer = self._law_args["signal_buffer"]
        cols, rec = self.recorder.columns, self.recorder.data
        calls: list[tuple[Callable[..., object], dict[str, Any]]] = [
            # k = 0 and payload = 0.0: int64 and float64, as in the loop
            (measure, dict(k=0, dt=cfg.dt, noise=io.noise, q=sc.q, q_dot=sc.q_dot,
                           q_meas=sc.q_meas, q_dot_meas=sc.q_dot_meas, cfg=dcfg, st=dst)),
            (record, dict(k=0, io=io, cfg=cfg, sc=sc, cols=cols, rec=rec,
                          signal_buffer=signal_buffer, payload=0.0)),
            (actuate, dict(k=0, tau_cmd=sc.tau_cmd, q_dot=sc.q_dot, tau=sc.tau, cfg=dcfg,
                           st=dst)),
        ]  # fmt: skip
        constants = self._constants  # the loop binds them in whichever kernel reads them
        typed = [
            (
                callee(f, **constants),
                tuple(typeof(a) for a in inspect.signature(f).bind(**kw).args),
            )
            for f, kw in calls
        ]
        try:  # a hint: a controller's mistake in it costs the split, never the run
            own = [
                (callee(f, **constants), tuple(typeof(a) for a in args))
                for f, args in self.controller.law_kernels()
            ]
        except Exception:  # noqa: BLE001 - see above
            own = []
        return own + typed

    def precompile(self) -> None:
        """Compile the loop for this run's argument types without running a tick (nothing
        when it runs interpreted); the first chunk then runs at once.

        Raises
        ------
        ControllerDefinitionError
            The law does not compile.
        """
        if self.compiled:
            self.advance(0, 0)

    def ticks_done(self) -> int:
        """Control ticks run so far."""
        return int(self.sc.counters[1])

    def set_payload(self, mass: float) -> None:
        """Set the plant's payload to ``mass`` kg."""
        self.plant.set_payload(mass)
