"""The simulation engine: a scenario in, a closed-loop MuJoCo run out.

Data flow (``docs/architecture.md``): scenario -> trajectory at the control period ->
feed-forward precomputed once from the nominal dynamics -> MuJoCo with the controller run
at MuJoCo's control point of every control tick (between ``mj_step1`` and ``mj_step2``, where
``mjcb_control`` would run; :mod:`veloce_mj.engine.loop`) -> :class:`SimulationResult`
(arrays in memory), which the metrics, plots and logs consume.

Start-up: a feed-forward found in no cache is computed in a forked copy of the process
(:mod:`veloce_mj.engine.forked`) while the loop compiles, the controller reset first with
zeros in its place (the loop's argument types), then with it (:func:`request_feedforward`).

Timing: the physics advances by ``timestep`` (default 0.5 ms, the model's); the controller
runs every ``control_period`` (a multiple of it) and its torque is held in between
(zero-order hold, as on real hardware). The loop counts ticks itself; after every chunk the
engine checks that ``data.time`` agrees with that clock. No control callback is installed
during a run (any user callback is suspended and restored afterwards, also on error:
:func:`control_callback`), nor MuJoCo's log file (:func:`no_log_file`).

Divergence: a NaN in the state, a loop gap above ``loop_gap_tolerance`` (m) in any recorded
row, any MuJoCo warning, or a Cartesian tracking error above ``max_tracking_error`` (m),
checked every :data:`WARNING_CHECK_PERIOD` of simulated time, stops the run with
:class:`~veloce_mj.errors.DivergenceError` (time and cause); the result recorded so far is
kept (status ``"diverged"``). Ctrl-C gives status ``"interrupted"`` with the partial result;
any other exception carries the partial result as ``exc.result``.
"""

from __future__ import annotations

import contextlib
import time as _time
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol, cast

import numpy as np
from numpy.typing import NDArray

from veloce_mj.control import controller as ctl
from veloce_mj.engine.loop import ControlLoop, loop_compiles
from veloce_mj.engine.recorder import RECORD_LAYOUT, Recorder
from veloce_mj.engine.scenario import Scenario, payload_schedule
from veloce_mj.errors import DivergenceError, ScenarioError
from veloce_mj.memory import check_fits
from veloce_mj.plant.effects import NOISE_WIDTH, PlantOptions, Sensors
from veloce_mj.plant.interface import Plant, make_plant
from veloce_mj.robot import names
from veloce_mj.robot.model import VeloceModel
from veloce_mj.trajectory import Trajectory, named_points, point_to_point

if TYPE_CHECKING:
    from veloce_mj.dynamics.base import Dynamics
    from veloce_mj.engine.forked import ForkedArray
    from veloce_mj.robot.params import VeloceParams

#: Feed-forward is evaluated on a grid no finer than this (s) and interpolated (cubic) onto
#: finer control grids: the quintic-derived torque is smooth, so the interpolation error is
#: far below the model errors, and the precompute stays within its time budget.
FEEDFORWARD_GRID = 1e-3
#: Niceness increment of the forked copy computing a feed-forward while the loop compiles.
FEEDFORWARD_NICE = 10
WARNING_CHECK_PERIOD = 0.05  # s of simulated time between divergence checks (see _advance)


class RecordObserver(Protocol):
    """A live consumer of the record (``simulate(..., observer=...)``), e.g. the Foxglove
    server :class:`veloce_mj.outputs.mcap.LiveServer`."""

    def on_record(
        self,
        columns: dict[str, NDArray[np.float64]],
        signals: dict[str, NDArray[np.float64]],
        i: int,
    ) -> None:
        """Row ``i`` of the recorder's arrays (name -> (rows,) or (rows, k)) is filled; it
        must be fast and must not modify the arrays."""


#: MuJoCo's control callback, ``callback(model, data)``.
ControlCallback = Callable[[Any, Any], None]


@contextlib.contextmanager
def no_log_file() -> Iterator[None]:
    """MuJoCo's log file off while the block runs, its settings restored on exit.

    MuJoCo appends every warning (a NaN in ``qvel``, say) to ``MUJOCO_LOG.TXT`` in the
    current folder, the user's, not the run's. A run reports MuJoCo's warnings itself
    (counted per kind in its divergence message); MuJoCo still prints them on stderr.
    """
    import mujoco

    config = getattr(mujoco, "MjLogConfig", None)  # MuJoCo 4's unified log
    if config is None:  # pragma: no cover - an older MuJoCo: nothing to turn off
        yield
        return
    previous = config.get()
    quiet = config.get()
    quiet.logto_file = False
    quiet.set()
    try:
        yield
    finally:
        previous.set()


@contextlib.contextmanager
def control_callback(callback: ControlCallback | None) -> Iterator[None]:
    """Install ``callback`` as MuJoCo's control callback; restore the previous one on exit."""
    import mujoco

    previous = mujoco.get_mjcb_control()
    mujoco.set_mjcb_control(callback)
    try:
        yield
    finally:
        mujoco.set_mjcb_control(previous)


@dataclass
class SimulationResult:
    """Recorded signals of a run (one row per recorded control tick).

    Attributes
    ----------
    scenario : Scenario
        The scenario run.
    t : ndarray
        (n,) s.
    q, q_dot : ndarray
        (n, 4) true joint state, rad, rad/s.
    q_meas : ndarray
        (n, 4) what the controller saw, rad.
    q_d, q_dot_d : ndarray
        (n, 4) desired joint state, rad, rad/s.
    X, X_d : ndarray
        (n, 4) measured and desired pose [x, y, z, s], m.
    torque : ndarray
        (n, 4) applied (delayed, saturated, lagged) torque, N m.
    torque_cmd : ndarray
        (n, 4) the controller's output, N m.
    loop_gap : ndarray
        (n,) m.
    payload : ndarray
        (n,) kg.
    signals : dict
        Controller internals, name -> (n, k).
    status : str
        ``"completed"``, ``"diverged"``, ``"interrupted"`` or ``"error"``.
    message : str
        Why the run stopped early ("" when it completed).
    """

    scenario: Scenario
    t: NDArray[np.float64]
    q: NDArray[np.float64]
    q_dot: NDArray[np.float64]
    q_meas: NDArray[np.float64]
    q_d: NDArray[np.float64]
    q_dot_d: NDArray[np.float64]
    X: NDArray[np.float64]
    X_d: NDArray[np.float64]
    torque: NDArray[np.float64]
    torque_cmd: NDArray[np.float64]
    loop_gap: NDArray[np.float64]
    payload: NDArray[np.float64]
    signals: dict[str, NDArray[np.float64]]
    status: str = "completed"
    message: str = ""
    stop_time: float | None = None
    wall_time_s: float = 0.0
    physics_steps: int = 0
    timestep: float = 0.0
    control_period: float = 0.0
    torque_limit: float = 127.0
    payload_events: list[tuple[float, float]] = field(default_factory=list)  # (t s, mass kg)
    joint_names: tuple[str, ...] = ()
    setup_time_s: float = 0.0
    loop_time_s: float = 0.0
    compiled: bool = False

    #: The engine's recorded arrays, in record order (``veloce_mj.engine.recorder.RECORD_LAYOUT``).
    ARRAYS = tuple(name for name, _ in RECORD_LAYOUT)

    def truncated(self, n: int) -> SimulationResult:
        """The first n rows (used when a run stops early)."""
        cut = {k: getattr(self, k)[:n] for k in self.ARRAYS}
        return replace(self, **cut, signals={k: v[:n] for k, v in self.signals.items()})

    def metrics(self, window: Sequence[float] | None = None) -> dict[str, Any]:
        """Tracking metrics (``veloce_mj.metrics``) plus run facts, units in the names."""
        from veloce_mj import metrics

        out: dict[str, Any] = dict(
            metrics.tracking_metrics(
                time=self.t,
                q=self.q,
                q_d=self.q_d,
                X=self.X,
                X_d=self.X_d,
                torque=self.torque,
                window=window,
            )
        )
        out["saturation_time_s"] = metrics.saturation_time(
            self.t, self.torque_cmd, self.torque_limit
        )
        out["max_loop_gap_m"] = float(np.max(self.loop_gap)) if len(self.t) else 0.0
        if "q_m" in self.signals and len(self.t):
            out.update(self._reference_model_metrics(window))
        out["status"] = self.status
        out["duration_s"] = float(self.t[-1]) if len(self.t) else 0.0
        if self.stop_time is not None:
            out["stop_time_s"] = self.stop_time
        return out

    def _reference_model_metrics(self, window: Sequence[float] | None) -> dict[str, float]:
        """Errors against the reference-model output q_m (MRAC: the thesis' tables match these;
        keys ``*_vs_qm_*``), Cartesian through the forward kinematics of q_m."""
        from veloce_mj import metrics
        from veloce_mj.robot import kinematics

        q_m = self.signals["q_m"]
        try:
            X_m = kinematics.fk(q_m, guess=self.X_d)
        except Exception:  # a diverged q_m has no pose: report joints only
            X_m = np.full_like(self.X, np.nan)
        m = metrics.tracking_metrics(
            time=self.t, q=self.q, q_d=q_m, X=self.X, X_d=X_m, torque=self.torque, window=window
        )
        keys = (
            "iae_joint_deg_s",
            "itae_joint_deg_s2",
            "rmse_joint_deg",
            "iae_cartesian_mm_s",
            "itae_cartesian_mm_s2",
            "rmse_cartesian_mm",
        )
        return {
            k.replace("_joint_", "_joint_vs_qm_").replace("_cartesian_", "_cartesian_vs_qm_"): m[k]
            for k in keys
        }


def build_trajectory(scenario: Scenario, dt: float, cache: bool = True) -> Trajectory:
    """The scenario's trajectory sampled every ``dt`` (s) over the scenario duration.

    With ``cache`` (``veloce run --no-cache`` turns it off) it is memoized per process
    (:data:`TRAJECTORY_MEMO_SIZE` trajectories; a report's or a sweep's runs share a few)
    and on disk (:mod:`veloce_mj.cache.trajectory`); every call returns arrays of its own.

    Parameters
    ----------
    scenario : Scenario
        The validated scenario (its ``[trajectory]`` and duration).
    dt : float
        Control period, s.
    cache : bool
        Use the memo and the on-disk cache.

    Returns
    -------
    Trajectory
        The desired trajectory at the control period.
    """
    tr = scenario["trajectory"]
    duration = scenario["duration"]
    points = named_points(tr["name"]) if tr["name"] is not None else np.asarray(tr["points"])
    if not cache:
        return point_to_point(points, tr["period"], dt, duration)
    from veloce_mj.cache import trajectory as trajectory_cache
    from veloce_mj.robot.params import DEFAULT_PARAMS
    from veloce_mj.trajectory import MIN_DET_JX

    key = trajectory_cache.cache_key(
        points=points,
        period=tr["period"],
        dt=dt,
        duration=duration,
        params=DEFAULT_PARAMS,
        min_det_jx=MIN_DET_JX,
    )
    traj = _TRAJECTORIES.pop(key, None) or trajectory_cache.load(key)
    if traj is None:
        traj = point_to_point(points, tr["period"], dt, duration)
        trajectory_cache.store(key, traj)
    _TRAJECTORIES[key] = traj  # the most recent last
    while len(_TRAJECTORIES) > TRAJECTORY_MEMO_SIZE:
        _TRAJECTORIES.pop(next(iter(_TRAJECTORIES)))
    return _copy_trajectory(traj)


#: Trajectories memoized per process (~25 MB each for a 12 s run at 0.1 ms).
TRAJECTORY_MEMO_SIZE = 4
_TRAJECTORIES: dict[str, Trajectory] = {}


def _copy_trajectory(traj: Trajectory) -> Trajectory:
    """``traj`` with its arrays copied (no run sees the memoized arrays)."""
    copies: dict[str, Any] = {
        f.name: np.array(getattr(traj, f.name)) for f in fields(traj) if f.name != "period"
    }
    return replace(traj, **copies)


#: Scenario ``controller.feedforward_model`` -> :func:`veloce_mj.dynamics.make_dynamics` name.
FEEDFORWARD_MODELS = {
    "pinocchio": "pinocchio",
    "mujoco": "mujoco",
    "analytical": "corrected",
    "analytical_thesis": "thesis",
    "identified": "identified",  # needs the parameters file (controller.feedforward_params)
}


def nominal_dynamics(
    name: str,
    params: VeloceParams,
    model_path: str | Path | None = None,
    parameters_file: str | Path | None = None,
) -> Dynamics:
    """The nominal dynamics model a controller's feed-forward comes from.

    Parameters
    ----------
    name : str
        A ``controller.feedforward_model`` (a key of :data:`FEEDFORWARD_MODELS`).
    params : VeloceParams
        The robot's parameters.
    model_path : str or Path, optional
        The model file of the multibody models (default: the shipped one).
    parameters_file : str or Path, optional
        The output of ``veloce identify``, for ``identified``.

    Returns
    -------
    Dynamics
        The model.
    """
    from veloce_mj.dynamics import make_dynamics

    return make_dynamics(
        FEEDFORWARD_MODELS[name],
        model_path=model_path,
        params=params,
        parameters_file=parameters_file,
    )


class LazyDynamics:
    """A nominal dynamics model built on first use (a cached feed-forward needs none; a
    controller that reads :attr:`~veloce_mj.control.controller.ControlContext.dynamics` gets it)."""

    def __init__(
        self,
        name: str,
        params: VeloceParams,
        model_path: str | Path | None,
        parameters_file: str | Path | None = None,
    ) -> None:
        self._args = (name, params, model_path, parameters_file)
        self._dynamics: Dynamics | None = None

    def __getattr__(self, attr: str) -> Any:
        if attr.startswith("__") or attr in ("_args", "_dynamics"):
            raise AttributeError(attr)
        if self._dynamics is None:
            self._dynamics = nominal_dynamics(*self._args)
        return getattr(self._dynamics, attr)


def feedforward_along(dyn: Dynamics, traj: Trajectory) -> NDArray[np.float64]:
    """M q_ddot_d + C q_dot_d + G along a trajectory.

    Computed on a grid no finer than :data:`FEEDFORWARD_GRID` and interpolated (cubic
    spline) onto the trajectory's grid.

    Parameters
    ----------
    dyn : Dynamics
        The nominal model.
    traj : Trajectory
        The desired trajectory.

    Returns
    -------
    ndarray
        (n, 4) feed-forward torque, N m.
    """
    if traj.dt >= FEEDFORWARD_GRID - 1e-12 or len(traj.t) < 8:
        return dyn.inverse_batch(traj.q, traj.q_dot, traj.q_ddot, X=traj.X)
    from scipy.interpolate import CubicSpline

    stride = int(round(FEEDFORWARD_GRID / traj.dt))
    idx = np.unique(np.r_[np.arange(0, len(traj.t), stride), len(traj.t) - 1])
    coarse = dyn.inverse_batch(traj.q[idx], traj.q_dot[idx], traj.q_ddot[idx], X=traj.X[idx])
    fine: NDArray[np.float64] = CubicSpline(traj.t[idx], coarse, axis=0)(traj.t)
    return fine


#: (model name, parameters, model file, trajectory digest) -> (dynamics, feed-forward).
_FF_CACHE: dict[tuple[str, VeloceParams, str, str], tuple[Dynamics, NDArray[np.float64]]] = {}
_FF_CACHE_SIZE = 8


def clear_feedforward_cache() -> None:
    """Forget every memoized feed-forward of this process (see :func:`cached_feedforward`;
    the on-disk cache stays)."""
    _FF_CACHE.clear()


def cached_feedforward(
    model_name: str,
    params: VeloceParams,
    traj: Trajectory,
    model_path: str | Path | None = None,
    disk: bool = True,
    parameters_file: str | Path | None = None,
) -> tuple[Dynamics, NDArray[np.float64]]:
    """(dynamics, feed-forward (n, 4) N m) for a trajectory, memoized per process and on disk.

    Repeated runs of one scenario (PSO, sweeps over gains or plant effects) share the same
    desired trajectory and nominal model, so the precompute is done once per process, and,
    with ``disk`` (``veloce run --no-cache`` turns it off), once per machine
    (:mod:`veloce_mj.cache.feedforward`: keyed by the model file's hash, the parameters, the
    model name, the trajectory and the project version). On a disk hit the dynamics model is
    built only if a controller uses it (:class:`LazyDynamics`). Entries are read-only arrays.
    The ``identified`` model reads ``parameters_file`` (checked against the model file on
    every call); its content hash is part of both cache keys.

    Parameters
    ----------
    model_name : str
        A ``controller.feedforward_model``.
    params : VeloceParams
        The robot's parameters.
    traj : Trajectory
        The desired trajectory.
    model_path : str or Path, optional
        The model file (default: the shipped one).
    disk : bool
        Read and fill the on-disk cache (and the per-process memo).
    parameters_file : str or Path, optional
        The output of ``veloce identify``, for ``identified``.

    Returns
    -------
    tuple
        (dynamics, (n, 4) feed-forward torque N m, read-only).

    Raises
    ------
    ModelError
        An ``identified`` parameters file of another model or parameter count.
    """
    return request_feedforward(
        model_name, params, traj, model_path, disk, parameters_file, background=False
    ).result()


class FeedforwardRequest:
    """A run's feed-forward: found (in the memo or on disk) or being computed.

    :func:`request_feedforward` makes one; :meth:`result` gives (dynamics, feed-forward),
    filling the caches the first time.

    Parameters
    ----------
    dyn : Dynamics
        The nominal model.
    job : ForkedArray or None
        Computes the feed-forward (None: found, :meth:`ready`).
    store : callable
        Called once with the computed feed-forward (fills the caches); returns what
        :meth:`result` returns.
    found : ndarray, optional
        The feed-forward found in a cache (then no job).
    """

    def __init__(
        self,
        dyn: Dynamics,
        job: ForkedArray | None,
        store: Callable[[NDArray[np.float64]], tuple[Dynamics, NDArray[np.float64]]],
        found: NDArray[np.float64] | None = None,
    ) -> None:
        self._dyn, self._job, self._store, self._found = dyn, job, store, found

    @classmethod
    def ready(cls, dyn: Dynamics, found: NDArray[np.float64]) -> FeedforwardRequest:
        """The request of a feed-forward found in a cache."""
        return cls(dyn, None, lambda ff: (dyn, ff), found)

    @property
    def dynamics(self) -> Dynamics:
        """The nominal model."""
        return self._dyn

    @property
    def pending(self) -> bool:
        """Whether the feed-forward is being computed in a forked copy of this process."""
        return self._found is None and self._job is not None and self._job.forked

    def result(self) -> tuple[Dynamics, NDArray[np.float64]]:
        """(dynamics, (n, 4) feed-forward torque N m, read-only), waiting for the
        computation when it is pending."""
        if self._found is None:
            assert self._job is not None
            ff = self._job.result()
            ff.flags.writeable = False
            self._found = ff
            self._job = None
            return self._store(ff)
        return self._dyn, self._found

    def cancel(self) -> None:
        """Stop a pending computation (a failed or interrupted run)."""
        if self._job is not None:
            self._job.cancel()


def request_feedforward(
    model_name: str,
    params: VeloceParams,
    traj: Trajectory,
    model_path: str | Path | None = None,
    disk: bool = True,
    parameters_file: str | Path | None = None,
    background: bool = True,
) -> FeedforwardRequest:
    """The feed-forward of :func:`cached_feedforward`, found or started.

    Found in the per-process memo or the disk cache, it is ready; else it is computed in a
    forked copy of this process (``background``, :class:`~veloce_mj.engine.forked.ForkedArray`)
    while the caller goes on (a run compiles its loop meanwhile), or in
    :meth:`FeedforwardRequest.result`.

    Parameters
    ----------
    model_name, params, traj, model_path, disk, parameters_file
        As :func:`cached_feedforward`.
    background : bool, optional
        Compute in a forked copy of the process (where the platform forks).

    Returns
    -------
    FeedforwardRequest
        The request.

    Raises
    ------
    ModelError
        An ``identified`` parameters file of another model or parameter count.
    """
    import hashlib

    from veloce_mj.cache import feedforward as feedforward_cache
    from veloce_mj.engine.forked import ForkedArray
    from veloce_mj.resources import model_path as shipped_model

    key_name, name = model_name, FEEDFORWARD_MODELS[model_name]
    if model_name == "identified":  # the parameters file's content hash names the model
        from veloce_mj.dynamics.parameters_check import checked_parameters_digest

        file = Path(model_path) if model_path is not None else shipped_model()
        key_name = name = f"identified:{checked_parameters_digest(parameters_file, file)}"
    h = hashlib.sha1()
    for a in (traj.t, traj.q, traj.q_dot, traj.q_ddot):
        h.update(np.ascontiguousarray(a).tobytes())
    key = (key_name, params, str(model_path), h.hexdigest())
    if disk and key in _FF_CACHE:
        return FeedforwardRequest.ready(*_FF_CACHE[key])
    file = Path(model_path) if model_path is not None else shipped_model()
    digest = (
        feedforward_cache.cache_key(
            model_path=file, params=params, model_name=name, traj=traj, grid=FEEDFORWARD_GRID
        )
        if disk
        else ""
    )
    ff = feedforward_cache.load(digest, len(traj.t)) if disk else None
    dyn: Dynamics
    if ff is None:
        dyn = nominal_dynamics(model_name, params, model_path, parameters_file)
    else:
        dyn = cast("Dynamics", LazyDynamics(model_name, params, model_path, parameters_file))

    def remember(found: NDArray[np.float64]) -> tuple[Dynamics, NDArray[np.float64]]:
        """(dyn, found), in the per-process memo when the caches are on."""
        if not disk:
            return dyn, found
        if len(_FF_CACHE) >= _FF_CACHE_SIZE:
            _FF_CACHE.pop(next(iter(_FF_CACHE)))
        _FF_CACHE[key] = (dyn, found)
        return _FF_CACHE[key]

    if ff is not None:
        ff.flags.writeable = False
        return FeedforwardRequest.ready(*remember(ff))

    def store(computed: NDArray[np.float64]) -> tuple[Dynamics, NDArray[np.float64]]:
        if disk:
            feedforward_cache.store(digest, computed)
        return remember(computed)

    # needed at the first tick, after the loop's compile: it yields the cores to that
    job = ForkedArray(lambda: feedforward_along(dyn, traj), fork=background, nice=FEEDFORWARD_NICE)
    return FeedforwardRequest(dyn, job, store)


def end_batch_if_interrupted(result: SimulationResult) -> SimulationResult:
    """Raise KeyboardInterrupt for a run the user interrupted; else return the result.

    :func:`simulate` turns Ctrl-C (and SIGTERM, delivered the same way) into a result with
    status ``"interrupted"``, so that ``veloce run`` keeps the partial run's outputs. A caller
    that runs many simulations (a report, a league, a search, a benchmark) must stop there
    instead of going on with the next run: this is the one place that says so.

    Raises
    ------
    KeyboardInterrupt
        ``result.status == "interrupted"``.
    """
    if result.status == "interrupted":
        raise KeyboardInterrupt(result.message)
    return result


def simulate(
    scenario: Scenario,
    *,
    model_path: str | Path | None = None,
    progress: Callable[[float], None] | None = None,
    controller: ctl.Controller | None = None,
    observer: RecordObserver | None = None,
    cache: bool = True,
    phase: Callable[[str], None] | None = None,
) -> SimulationResult:
    """Run a scenario headless.

    Parameters
    ----------
    scenario : Scenario
        A validated scenario.
    model_path : str or Path, optional
        MJCF file (default: the shipped model).
    progress : callable, optional
        Called with the completed fraction (0..1) about 100 times per run.
    controller : Controller, optional
        An already-built controller to use instead of the scenario's (tests).
    observer : RecordObserver, optional
        Live consumer with ``on_record(columns, signals, i)``, called after row i of the
        recorder's preallocated arrays (name -> array) is filled (e.g. the live Foxglove
        server); it must be fast and must not modify the arrays.
    cache : bool
        Read and fill the on-disk feed-forward cache (:func:`cached_feedforward`).
    phase : callable, optional
        Called with the name of each phase as it starts: ``"feed-forward"``, ``"compile"``
        (the first chunk of a compiled run: compiling, or loading the compiled loop from
        numba's cache), ``"simulate"``.

    Returns
    -------
    SimulationResult
        The result; ``status`` says whether the run completed, diverged or was interrupted.
    """
    # a user's callback must not run inside model compilation; no log file in the user's folder
    with control_callback(None), no_log_file():
        return _simulate(
            scenario,
            model_path=model_path,
            progress=progress,
            controller=controller,
            observer=observer,
            cache=cache,
            phase=phase,
        )


def _steps(scenario: Scenario, model: Any) -> tuple[float, int]:
    """(physics step s, physics steps per control period) of ``scenario`` on ``model``
    (an ``MjModel``: its own step unless ``[simulation] timestep`` gives one)."""
    sim = scenario["simulation"]
    dt_phys = float(sim["timestep"] if sim["timestep"] is not None else model.opt.timestep)
    dt_c = sim["control_period"]
    n_sub = int(round(dt_c / dt_phys))
    if n_sub < 1 or abs(dt_c / dt_phys - n_sub) > 1e-6:
        raise ScenarioError(
            f"simulation.control_period: expected a multiple of the physics "
            f"timestep {dt_phys:g} s, got {dt_c:g} s"
        )
    return dt_phys, n_sub


def preflight(
    scenario: Scenario, model_path: str | Path | None = None, cache: bool = True
) -> float:
    """Every check :func:`simulate` makes before its run, and nothing else: the periods,
    the run's size, the trajectory (reachable, its cache filled), the windows and records,
    the controller's parameters. A command calls it before it touches its output folder,
    so that a refused run leaves a previous run's files as they were.

    Parameters
    ----------
    scenario : Scenario
        The validated scenario.
    model_path : str or Path or None, optional
        The MJCF file (default: the shipped model).
    cache : bool, optional
        Read and fill the trajectory cache.

    Returns
    -------
    float
        The run's simulated duration, s (its trajectory's).

    Raises
    ------
    ScenarioError, ParameterError
        What :func:`simulate` would refuse before running.
    """
    traj = _checked_setup(scenario, VeloceModel(model_path).mj, cache, None)[3]
    return float(traj.duration)


def _checked_setup(
    scenario: Scenario, model: Any, cache: bool, controller: ctl.Controller | None
) -> tuple[float, int, PlantOptions, Trajectory, ctl.Controller]:
    """What a run needs before its plant is built, every check made on the way: (physics
    step s, physics steps per control period, plant options, trajectory, controller: the
    one given, else the scenario's, created)."""
    dt_phys, n_sub = _steps(scenario, model)
    dt_c = n_sub * dt_phys
    check_run_size(scenario, dt_c)
    plant = PlantOptions.from_scenario(scenario["plant"], scenario["seed"])
    traj = build_trajectory(scenario, dt_c, cache)
    check_windows_and_records(scenario, traj)
    if controller is None:
        controller = ctl.create(scenario["controller"]["name"], scenario["controller"]["params"])
    return dt_phys, n_sub, plant, traj, controller


def _request(
    scenario: Scenario,
    vm: VeloceModel,
    traj: Trajectory,
    controller: ctl.Controller,
    cache: bool,
    background: bool,
) -> FeedforwardRequest | None:
    """The run's feed-forward request (None when its controller needs none)."""
    if not controller.needs_feedforward:
        return None
    return request_feedforward(
        model_name=scenario["controller"]["feedforward_model"],
        params=vm.params,
        traj=traj,
        model_path=vm.path,
        disk=cache,
        parameters_file=scenario["controller"].get("feedforward_params"),
        background=background,
    )


def _context(
    vm: VeloceModel,
    traj: Trajectory,
    dt_c: float,
    plant: PlantOptions,
    feedforward: tuple[Dynamics, NDArray[np.float64]] | None,
) -> ctl.ControlContext:
    """The context a run resets its controller with ((dynamics, feed-forward) when it
    needs them)."""
    dyn, ff = feedforward if feedforward is not None else (None, None)
    return ctl.ControlContext(
        trajectory=traj,
        dt=dt_c,
        feedforward=ff,
        params=vm.params,
        torque_limit=plant.torque_limit,
        dynamics=dyn,
    )


def control_context(
    scenario: Scenario,
    controller: ctl.Controller | None = None,
    model_path: str | Path | None = None,
    cache: bool = True,
) -> tuple[ctl.ControlContext, ctl.Controller]:
    """The context a run of ``scenario`` would reset its controller with, and that
    controller, reset: for testing a law tick by tick without a plant.

    Every check of the run is made (:func:`preflight`'s); the trajectory, the control period,
    the feed-forward (when the controller needs it) and the nominal model are the run's.

    Parameters
    ----------
    scenario : Scenario
        The validated scenario.
    controller : Controller, optional
        The controller to reset (default: the scenario's, created from its parameters).
    model_path : str or Path or None, optional
        The MJCF file (default: the shipped model).
    cache : bool, optional
        Read and fill the trajectory and feed-forward caches.

    Returns
    -------
    tuple
        (:class:`~veloce_mj.control.controller.ControlContext`, the reset controller).
    """
    vm = VeloceModel(model_path)
    dt_phys, n_sub, plant, traj, controller = _checked_setup(scenario, vm.mj, cache, controller)
    request = _request(scenario, vm, traj, controller, cache, background=False)
    ctx = _context(vm, traj, n_sub * dt_phys, plant, request.result() if request else None)
    controller.reset(ctx)
    return ctx, controller


def _zeros_for(
    request: FeedforwardRequest, traj: Trajectory
) -> tuple[Dynamics, NDArray[np.float64]]:
    """(the request's dynamics, a read-only feed-forward of zeros): what a controller is
    reset with while its loop compiles and the feed-forward is computed."""
    zeros = np.zeros((len(traj.t), len(names.ACTUATED_JOINTS)))
    zeros.flags.writeable = False
    return request.dynamics, zeros


def _simulate(
    scenario: Scenario,
    model_path: str | Path | None,
    progress: Callable[[float], None] | None,
    controller: ctl.Controller | None,
    observer: RecordObserver | None,
    cache: bool = True,
    phase: Callable[[str], None] | None = None,
) -> SimulationResult:
    start_wall = _time.perf_counter()
    say = phase or (lambda name: None)
    timing = {"setup": 0.0, "loop": 0.0}
    vm = VeloceModel(model_path)
    m = vm.mj
    sim = scenario["simulation"]
    dt_phys, n_sub, plant, traj, controller = _checked_setup(scenario, m, cache, controller)
    m.opt.timestep = dt_phys
    dt_c = n_sub * dt_phys
    body = make_plant(vm, plant, traj.X[0], dt_phys)
    n_ticks = len(traj.t)
    every = sim["record_every"]
    events = payload_schedule(scenario, traj.duration)

    def new_loop() -> ControlLoop:
        """The run's loop on a fresh record, for the controller as last reset."""
        return ControlLoop(
            plant=body,
            controller=controller,
            traj=traj,
            options=plant,
            sensors=Sensors(plant, np.random.default_rng(scenario["seed"]), n_ticks),
            recorder=Recorder((n_ticks - 1) // every + 1, controller.signals()),
            record_every=every,
            n_sub=n_sub,
            timestep=dt_phys,
            fast=sim["fast_path"],
        )

    if controller.needs_feedforward:
        say("feed-forward")
    # compiled, the loop compiles while a forked copy computes an uncached feed-forward:
    # the controller reset first with zeros in its place (the same argument types)
    background = loop_compiles(body, controller, sim["fast_path"])
    request = _request(scenario, vm, traj, controller, cache, background=background)
    pending = request is not None and request.pending
    if pending:
        assert request is not None
        controller.reset(_context(vm, traj, dt_c, plant, _zeros_for(request, traj)))
    else:
        controller.reset(_context(vm, traj, dt_c, plant, request.result() if request else None))
    loop = new_loop()
    recorder = loop.recorder
    status, message = "completed", ""
    stop_time: float | None = None
    timing["setup"] = _time.perf_counter() - start_wall
    try:
        with control_callback(None):  # the loop runs the controller between mj_step1/2
            if pending:
                assert request is not None
                say("compile")
                loop.precompile()
                controller.reset(_context(vm, traj, dt_c, plant, request.result()))
                loop = new_loop()  # the new arrays (the compiled loop is memoized)
                recorder = loop.recorder
            say("compile" if loop.compiled and not pending else "simulate")
            _advance(
                plant=body,
                dt_c=dt_c,
                loop=loop,
                events=events,
                n_ticks=n_ticks,
                sim=sim,
                progress=progress,
                observer=observer,
                recorder=recorder,
                say=say if not pending else (lambda name: None),
            )
    except DivergenceError as exc:
        status, message, stop_time = "diverged", str(exc), exc.time
    except KeyboardInterrupt:
        status, message = "interrupted", "interrupted by the user (Ctrl-C)"
        stop_time = body.time
    except Exception as exc:
        exc.result = _result(  # type: ignore[attr-defined]
            scenario=scenario,
            recorder=recorder,
            start_wall=start_wall,
            loop=loop,
            dt_phys=dt_phys,
            dt_c=dt_c,
            plant=plant,
            events=events,
            status="error",
            message=f"{type(exc).__name__}: {exc}",
            stop_time=body.time,
        )
        raise
    finally:
        if request is not None:
            request.cancel()
    timing["loop"] = _time.perf_counter() - start_wall - timing["setup"]
    if progress:
        progress(1.0)
    result = _result(
        scenario=scenario,
        recorder=recorder,
        start_wall=start_wall,
        loop=loop,
        dt_phys=dt_phys,
        dt_c=dt_c,
        plant=plant,
        events=events,
        status=status,
        message=message,
        stop_time=stop_time,
    )
    result.setup_time_s, result.loop_time_s = timing["setup"], timing["loop"]
    result.compiled = loop.compiled
    return result


#: Doubles per control tick of the trajectory: t, then the 4-vectors X, X_dot, X_ddot, q,
#: q_dot, q_ddot (every per-tick field of :class:`~veloce_mj.trajectory.Trajectory`).
TRAJECTORY_DOUBLES = 1 + len(names.ACTUATED_JOINTS) * sum(
    1 for f in fields(Trajectory) if f.name not in ("t", "points", "period")
)
#: Doubles per control tick a controller's table may hold (an allowance: the controller is
#: not built yet when the size is checked).
TABLE_DOUBLES = 16
#: Memory a run holds per control tick, bytes: the trajectory, the feed-forward (one torque
#: per joint), the sensor noise and the controller's table (the record is counted apart),
#: twice over for the trajectory's block-wise temporaries.
BYTES_PER_TICK = (
    np.dtype(np.float64).itemsize
    * (TRAJECTORY_DOUBLES + len(names.ACTUATED_JOINTS) + NOISE_WIDTH + TABLE_DOUBLES)
    * 2
)
#: Doubles per recorded row a controller's signals may add to the engine's columns (an
#: allowance, as :data:`TABLE_DOUBLES`).
SIGNAL_DOUBLES = 81
#: Bytes per recorded row: the engine's columns (:data:`~veloce_mj.engine.recorder.RECORD_LAYOUT`)
#: and the signals' allowance.
BYTES_PER_ROW = np.dtype(np.float64).itemsize * (
    sum(width for _, width in RECORD_LAYOUT) + SIGNAL_DOUBLES
)


def check_run_size(scenario: Scenario, dt_c: float) -> None:
    """Refuse, before any work, a run whose arrays would not fit in the available memory.

    Parameters
    ----------
    scenario : Scenario
        The validated scenario (its duration and record decimation).
    dt_c : float
        Control period, s.

    Raises
    ------
    ScenarioError
        Naming the duration, the estimate and what is available.
    """
    duration, key = scenario["duration"], "duration"
    if duration is None:  # the trajectory's own length: its segments times its period
        tr = scenario["trajectory"]
        points = named_points(tr["name"]) if tr["name"] is not None else tr["points"]
        duration, key = float(tr["period"]) * (len(points) - 1), "trajectory.period"
    n_ticks = int(duration / dt_c) + 1
    every = scenario["simulation"]["record_every"]
    needed = n_ticks * BYTES_PER_TICK + (n_ticks // every + 1) * BYTES_PER_ROW
    check_fits(
        needed,
        f"{key}: a {duration:g} s run at a {dt_c:g} s control period",
        "shorten the run, or raise simulation.record_every and control_period",
        ScenarioError,
    )


def check_windows_and_records(scenario: Scenario, traj: Trajectory) -> None:
    """Refuse, before the run, settings that could only fail after it: a metrics or plot
    window outside the run (a metrics window also beyond its last recorded instant), a
    control delay not shorter than the run (its delay line would hold the whole run), a log
    decimation above the recorded rows, a record decimation leaving fewer than two rows.

    Parameters
    ----------
    scenario : Scenario
        The validated scenario.
    traj : Trajectory
        The run's trajectory (its length).

    Raises
    ------
    ScenarioError
        Naming the key, its value and the run's length.
    """
    end = traj.duration
    for key in ("metrics_window", "plot_window"):
        window = scenario["output"][key]
        if window is not None and (window[0] >= end or window[1] <= 0):
            raise ScenarioError(
                f"output.{key}: [{window[0]:g}, {window[1]:g}] s lies outside the run "
                f"[0, {end:g}] s"
            )
    every = scenario["simulation"]["record_every"]
    last = float(traj.t[((len(traj.t) - 1) // every) * every])  # the last recorded instant
    window = scenario["output"]["metrics_window"]
    if window is not None and window[1] > last + 1e-9 * max(1.0, last):
        # the metrics are computed over recorded time only (veloce_mj.metrics)
        raise ScenarioError(
            f"output.metrics_window: [{window[0]:g}, {window[1]:g}] s reaches beyond the "
            f"run's last recorded instant ({last:g} s)"
        )
    delay = scenario["plant"]["control_delay"]
    if delay >= len(traj.t):
        raise ScenarioError(
            f"plant.control_delay: {delay:g} control periods is not shorter than the run "
            f"({len(traj.t)} control ticks, {end:g} s)"
        )
    every = scenario["simulation"]["record_every"]
    rows = (len(traj.t) - 1) // every + 1
    log_every = scenario["output"]["log_every"]
    if log_every > rows:
        raise ScenarioError(
            f"output.log_every: {log_every} is more than the run's {rows} recorded rows "
            f"(the log would hold one sample; 0 chooses it from the run)"
        )
    if rows < 2:
        raise ScenarioError(
            f"simulation.record_every: {every} leaves {rows} recorded row(s) in a {end:g} s "
            f"run of {len(traj.t)} control ticks (at least 2 are needed)"
        )


def _advance(
    plant: Plant,
    dt_c: float,
    loop: ControlLoop,
    events: Sequence[tuple[float, float]],
    n_ticks: int,
    sim: Mapping[str, Any],
    progress: Callable[[float], None] | None,
    observer: RecordObserver | None,
    recorder: Recorder,
    say: Callable[[str], None] = lambda name: None,
) -> None:
    """Step the physics in chunks of about :data:`WARNING_CHECK_PERIOD`, cut at payload
    events, checking for divergence and feeding the observer after each chunk."""
    chunk = max(1, int(round(WARNING_CHECK_PERIOD / dt_c)))
    event_ticks = [(int(round(t / dt_c)), mass) for t, mass in events]
    tolerance = 0.5 * dt_c / loop.cfg.n_sub  # half a physics step
    from veloce_mj.interrupts import signals_deferred

    # Ctrl-C and SIGTERM held within each compiled chunk, delivered when it returns: raised
    # inside numba's dispatch (it calls Python methods of the step functions) a
    # KeyboardInterrupt became a TypeError (seen once in CI)
    with signals_deferred(holding=False) as hold:
        k, fed, checked = 0, 0, 0
        while k < n_ticks - 1:
            while event_ticks and event_ticks[0][0] <= k:
                loop.set_payload(event_ticks.pop(0)[1])
            stop = min(n_ticks - 1, k + chunk, event_ticks[0][0] if event_ticks else n_ticks)
            with hold.held():
                loop.advance(k, stop)
            if k == 0 and loop.compiled:
                say("simulate")
            k = stop
            if k == n_ticks - 1:
                with hold.held():  # the last tick: control and record, no integration
                    loop.advance(k, n_ticks)
                plant.finish()
            _check_chunk(
                plant=plant,
                recorder=recorder,
                first=checked,
                sim=sim,
                clock=k * dt_c,
                tolerance=tolerance,
            )
            checked = recorder.n
            if observer is not None:
                for i in range(fed, recorder.n):
                    observer.on_record(recorder.cols, recorder.signals, i)
                fed = recorder.n
            if progress:
                progress(k / (n_ticks - 1))


def _check_chunk(
    plant: Plant,
    recorder: Recorder,
    first: int,
    sim: Mapping[str, Any],
    clock: float,
    tolerance: float,
) -> None:
    """Raise :class:`DivergenceError` (at the chunk's end time) on a NaN in the state, a
    simulation time that disagrees with the engine's tick clock ``clock`` (s; MuJoCo resets
    the state after a NaN/Inf in its accelerations), a loop gap above tolerance in any row
    recorded since row ``first`` (or now, if none was), a MuJoCo warning, or a runaway
    Cartesian tracking error at the last recorded row."""
    now = plant.time
    if abs(now - clock) > tolerance:
        raise DivergenceError(
            clock,
            f"MuJoCo reset the simulation (its time is {now:.4f} s"
            f"; {plant.warnings() or 'no warning'})",
        )
    if failure := plant.failure():
        raise DivergenceError(now, failure)
    n, tol = recorder.n, sim["loop_gap_tolerance"]
    gap = float(np.max(recorder.cols["loop_gap"][first:n])) if n > first else plant.loop_gap()
    if gap > tol:
        raise DivergenceError(now, f"loop gap {gap:.3e} m above tolerance {tol:.1e} m")
    if sim["stop_on_warning"] and (w := plant.warnings()):
        raise DivergenceError(now, f"MuJoCo warning: {w}")
    if n:
        err = float(np.linalg.norm(recorder.cols["X"][n - 1] - recorder.cols["X_d"][n - 1]))
        if err > sim["max_tracking_error"]:
            raise DivergenceError(
                now,
                f"Cartesian tracking error {1e3 * err:.1f} mm "
                f"above {1e3 * sim['max_tracking_error']:.0f} mm",
            )


def _result(
    scenario: Scenario,
    recorder: Recorder,
    status: str,
    message: str,
    stop_time: float | None,
    start_wall: float,
    loop: ControlLoop,
    dt_phys: float,
    dt_c: float,
    plant: PlantOptions,
    events: Sequence[tuple[float, float]],
) -> SimulationResult:
    n = recorder.n
    # the result's array fields (ARRAYS), as keywords: mypy cannot match ** to field names
    cols: dict[str, Any] = {k: v[:n] for k, v in recorder.cols.items()}
    return SimulationResult(
        scenario=scenario,
        **cols,
        signals={k: v[:n] for k, v in recorder.signals.items()},
        status=status,
        message=message,
        stop_time=stop_time,
        wall_time_s=_time.perf_counter() - start_wall,
        physics_steps=int(round(max(loop.ticks_done() - 1, 0) * dt_c / dt_phys)),
        timestep=dt_phys,
        control_period=dt_c,
        torque_limit=plant.torque_limit,
        payload_events=list(events),
        joint_names=names.ACTUATED_JOINTS,
    )
