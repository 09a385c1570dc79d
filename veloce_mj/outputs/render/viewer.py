"""The interactive viewer: MuJoCo's own window (``mujoco.viewer``, passive mode) showing a run.

Two modes:

- **replay** (a log, or a finished run): the run played at real time times the speed, with
  the keys of :data:`KEYS` to pause, change the speed and scrub;
- **live** (a scenario): the simulation runs with the controller in the loop and the window
  follows it at real time (an observer of ``simulate`` paces the run); pausing pauses the
  simulation. When the run ends the window stays, in replay mode, until it is closed;
  closing it earlier stops the run.

The window shows what :mod:`~veloce_mj.outputs.render.painter` draws offscreen: bodies posed
from the recorded X, the desired path and the trail
(:mod:`~veloce_mj.outputs.render.traces`, in the viewer's user scene) and the same text
blocks (``set_texts``). The mouse moves the free camera as in any MuJoCo viewer;
``--camera`` starts from a fixed one (Escape frees it).

Without a display (no ``DISPLAY``/``WAYLAND_DISPLAY``, or GLFW cannot open a window) the
viewer raises :class:`NoDisplayError` before any window thread starts (``mujoco.viewer``
would otherwise wait forever for a window that failed to open).
"""

from __future__ import annotations

import math
import os
import sys
import threading
import time as _time
import warnings
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from veloce_mj.errors import VeloceError
from veloce_mj.outputs.render import overlay, traces
from veloce_mj.outputs.render.painter import RunPose
from veloce_mj.outputs.render.stage import DEFAULT_CAMERA, camera_id, load_stage
from veloce_mj.outputs.render.track import Instant, RunTrack, simplify

if TYPE_CHECKING:
    from veloce_mj.engine.scenario import Scenario
    from veloce_mj.engine.simulation import SimulationResult

FloatArray = npt.NDArray[np.float64]

#: Display refresh of the viewer loop, Hz.
DISPLAY_HZ = 60.0
#: Scrub steps: arrows, s of run time; comma / period: one frame at 30 frames/s.
SCRUB_S = 0.5
FRAME_S = 1.0 / 30.0
#: Seconds to wait for the window's thread to end after closing it.
CLOSE_TIMEOUT_S = 5.0
#: Speed range (multiple of real time).
SPEED_RANGE = (1.0 / 64.0, 64.0)

# GLFW key codes (glfw.KEY_*), restated so that building the key map needs no window.
_SPACE, _COMMA, _PERIOD = 32, 44, 46
_RIGHT, _LEFT, _DOWN, _UP, _HOME, _END = 262, 263, 264, 265, 268, 269
_Q = 81

#: Keys of the viewer and what they do (also printed when it opens).
KEYS = {
    "space": "pause / resume (at the end: play again)",
    "left / right": f"scrub {SCRUB_S:g} s back / forward",
    "comma / period": "one frame back / forward",
    "up / down": "speed x2 / /2",
    "home / end": "go to the start / the end",
    "q": "quit (closes the window; so does its close button)",
}


class NoDisplayError(VeloceError):
    """No display to open the viewer's window on (exit 2)."""


def check_display() -> None:
    """Fail early, with one line, where no window can be opened.

    Raises
    ------
    NoDisplayError
        No ``DISPLAY`` (Linux), GLFW missing, or GLFW cannot open an
        OpenGL window there.
    """
    hint = "`veloce render` writes a video without one"
    if sys.platform.startswith("linux") and not (
        os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
    ):
        raise NoDisplayError(f"no display to open the viewer on (DISPLAY is not set); {hint}")
    try:
        import glfw
    except (ImportError, RuntimeError) as exc:
        raise NoDisplayError(f"the viewer needs GLFW ({exc}); {hint}") from None
    where = os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY") or "the desktop"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # GLFW reports its errors as warnings too
        if not glfw.init():
            raise NoDisplayError(f"cannot open a window on display {where}; {hint}")
        glfw.window_hint(glfw.VISIBLE, glfw.FALSE)
        window = glfw.create_window(64, 64, "veloce probe", None, None)
        glfw.default_window_hints()
        if not window:
            raise NoDisplayError(f"no OpenGL window can be opened on display {where}; {hint}")
        glfw.destroy_window(window)


class Clock:
    """The run time a viewer shows: real time times the speed, with pause and scrub.

    The key callback runs on the window's thread, the loop on the main one: every change is
    made under a lock.

    Parameters
    ----------
    start, end : float
        The run's time span, s.
    speed : float, optional
        Playback speed, multiple of real time.
    paused : bool, optional
        Start paused.
    at : float, optional
        Start time (default ``start``).
    scrub : bool, optional
        Whether scrubbing keys act (not in live mode: the run has not happened yet).
    """

    def __init__(
        self,
        start: float,
        end: float,
        speed: float = 1.0,
        paused: bool = False,
        at: float | None = None,
        scrub: bool = True,
    ) -> None:
        self.start, self.end = float(start), float(end)
        self.speed, self.paused, self.scrub = float(speed), bool(paused), scrub
        self.t = self._clamp(self.start if at is None else at)
        self.quit = False  # the quit key was pressed: the window closes
        self._lock = threading.Lock()
        self._wall = _time.perf_counter()

    def _clamp(self, t: float) -> float:
        return min(max(float(t), self.start), self.end)

    def tick(self) -> float:
        """Advance by the wall time since the last tick (unless paused); returns the time."""
        with self._lock:
            now = _time.perf_counter()
            if not self.paused:
                self.t = self._clamp(self.t + (now - self._wall) * self.speed)
            self._wall = now
            return self.t

    def key(self, keycode: int) -> None:
        """Act on a key (GLFW key code); unknown keys are ignored."""
        with self._lock:
            if keycode == _Q:
                self.quit = True
            elif keycode == _SPACE:
                if self.paused and self.t >= self.end and self.scrub:
                    self.t = self.start
                self.paused = not self.paused
            elif keycode in (_UP, _DOWN):
                factor = 2.0 if keycode == _UP else 0.5
                self.speed = min(max(self.speed * factor, SPEED_RANGE[0]), SPEED_RANGE[1])
            elif self.scrub and keycode in _STEPS:
                self.t = self._clamp(self.t + _STEPS[keycode])
            elif self.scrub and keycode in (_HOME, _END):
                self.t = self.start if keycode == _HOME else self.end
            self._wall = _time.perf_counter()


_STEPS = {_RIGHT: SCRUB_S, _LEFT: -SCRUB_S, _PERIOD: FRAME_S, _COMMA: -FRAME_S}


def _eye(cam: Any, model: Any, data: Any) -> FloatArray:
    """Position of the viewer's eye, m, for its ``mujoco.MjvCamera``: a fixed camera's
    position, or the free camera's (lookat minus distance along its heading)."""
    import mujoco

    if int(cam.type) == int(mujoco.mjtCamera.mjCAMERA_FIXED) and cam.fixedcamid >= 0:
        return np.asarray(data.cam_xpos[cam.fixedcamid], dtype=float)
    az, el = math.radians(float(cam.azimuth)), math.radians(float(cam.elevation))
    heading = np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])
    return np.asarray(cam.lookat, dtype=float) - float(cam.distance) * heading


def frame_like(cam: Any, model: Any, data: Any, camera: str = DEFAULT_CAMERA) -> None:
    """Set the free ``mujoco.MjvCamera`` ``cam`` where the scene's ``camera`` is, looking
    at the point of its line of sight nearest the robot's vertical axis."""
    import mujoco

    fixed = camera_id(model, camera)
    mujoco.mj_camlight(model, data)
    eye = np.asarray(data.cam_xpos[fixed], dtype=float)
    ahead = -np.asarray(data.cam_xmat[fixed], dtype=float).reshape(3, 3)[:, 2]
    flat = float(ahead[0] ** 2 + ahead[1] ** 2)
    reach = -(eye[0] * ahead[0] + eye[1] * ahead[1]) / flat if flat > 1e-9 else 1.0
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    cam.lookat[:] = eye + reach * ahead
    cam.distance = reach
    cam.azimuth = math.degrees(math.atan2(ahead[1], ahead[0]))
    cam.elevation = math.degrees(math.asin(max(-1.0, min(1.0, float(ahead[2])))))


class Window:
    """The viewer's window on a scene, posed by :class:`~veloce_mj.outputs.render.painter.RunPose`.

    Parameters
    ----------
    scene : str or Path or None
        MJCF scene (default: the shipped ``scene.xml``).
    camera : str or None
        A fixed camera to start from (None: the free camera, framed like ``front``).
    clock : Clock
        The clock whose keys the window forwards.
    ui : bool, optional
        Show MuJoCo's side panels (Tab and Shift+Tab toggle them anyway).
    """

    def __init__(
        self, scene: str | Path | None, camera: str | None, clock: Clock, ui: bool = False
    ) -> None:
        import mujoco
        import mujoco.viewer

        check_display()
        self.vm = load_stage(scene)
        self.posing = RunPose(self.vm)
        self.model, self.data = self.vm.mj, self.posing.data
        fixed = camera_id(self.model, camera) if camera else None
        self.clock = clock
        self.handle: Any = mujoco.viewer.launch_passive(
            self.model,
            self.data,
            key_callback=lambda key: self.clock.key(int(key)),
            show_left_ui=ui,
            show_right_ui=ui,
        )
        with self.handle.lock():
            if fixed is not None:
                self.handle.cam.type = mujoco.mjtCamera.mjCAMERA_FIXED
                self.handle.cam.fixedcamid = fixed
            else:
                frame_like(self.handle.cam, self.model, self.data)

    def running(self) -> bool:
        """Whether the window is still open."""
        return bool(self.handle.is_running()) and not self.clock.quit

    def show(
        self,
        name: str,
        now: Instant,
        path: FloatArray,
        trail: FloatArray,
    ) -> None:
        """Pose the robot at ``now`` with the desired ``path`` and the ``trail`` (k, 3) in the
        base frame, m, and the text blocks; then let the window draw it."""
        import mujoco

        height = int(self.handle.viewport.height) if self.handle.viewport is not None else 480
        with self.handle.lock():
            self.data.qpos[:] = self.posing.qpos(now)
            mujoco.mj_kinematics(self.model, self.data)
            mujoco.mj_camlight(self.model, self.data)
            self.data.time = now.t
            scn = self.handle.user_scn
            scn.ngeom = 0
            current = self.posing.world(now.X[:3])
            lifted = traces.toward(
                np.vstack([self.posing.world(trail), current]),
                _eye(self.handle.cam, self.model, self.data),
                traces.TRAIL_LIFT_M,
            )
            traces.add_polyline(
                scn,
                self.posing.world(path),
                traces.DESIRED_RGBA,
                traces.line_width(traces.DESIRED_WIDTH_PX, height),
            )
            traces.add_polyline(
                scn, lifted, traces.ACTUAL_RGBA, traces.line_width(traces.ACTUAL_WIDTH_PX, height)
            )
            traces.add_payload(scn, current[0], now.payload)
        self.handle.set_texts(
            [
                (None, getattr(mujoco.mjtGridPos, corner), left, right)
                for corner, left, right in overlay.blocks(
                    name, now, self.clock.speed, self.clock.paused
                )
            ]
        )
        self.handle.sync()

    def close(self) -> None:
        """Close the window and wait for its thread to finish (GLFW must not be shut down
        at exit while that thread still draws: Xlib then aborts or hangs)."""
        self.handle.close()
        for thread in threading.enumerate():
            if "_launch_internal" in thread.name:
                thread.join(timeout=CLOSE_TIMEOUT_S)


def _wait(period: float, since: float) -> float:
    """Sleep until ``period`` s after ``since`` (perf_counter); returns the new time."""
    delay = since + period - _time.perf_counter()
    if delay > 0:
        _time.sleep(delay)
    return _time.perf_counter()


def replay(
    result: SimulationResult,
    camera: str | None = None,
    speed: float = 1.0,
    paused: bool = False,
    at: float | None = None,
    scene: str | Path | None = None,
    window: Window | None = None,
    ready: Callable[[Window], None] | None = None,
) -> None:
    """Show a recorded run until the window is closed.

    Parameters
    ----------
    result : SimulationResult
        The run.
    camera : str, optional
        Fixed camera to start from (None: free camera).
    speed : float, optional
        Playback speed, multiple of real time.
    paused : bool, optional
        Start paused (at ``at``).
    at : float, optional
        Time to start at, s (default: the run's start).
    scene : str or Path, optional
        MJCF scene (default: the shipped ``scene.xml``).
    window : Window, optional
        An open window to reuse (live mode hands over its window).
    ready : callable, optional
        Called once the first picture is shown.

    Raises
    ------
    NoDisplayError
        No display.
    VeloceError
        Unknown camera, a run with fewer than two rows.
    """
    track = RunTrack(result)
    clock = Clock(track.start, track.end, speed, paused, at)
    if window is None:
        window = Window(scene, camera, clock)
    else:
        window.clock = clock
    path = track.desired_path()
    trail_t, trail_p = track.trail()
    wall = _time.perf_counter()
    try:
        first = True
        while window.running():
            now = track.at(clock.tick())
            shown = traces.trail_points(trail_t, trail_p, now.t, now.X[:3])[:-1]
            window.show(track.name, now, path, shown)
            if first and ready is not None:
                ready(window)
            first = False
            wall = _wait(1.0 / DISPLAY_HZ, wall)
    finally:
        window.close()


class LiveView:
    """Observer of ``simulate`` that shows the run in a window as it is computed, paced to
    real time times the clock's speed (the run waits for the clock; pausing pauses it).

    Closing the window stops the run (``KeyboardInterrupt`` inside ``simulate``: the result
    comes back ``interrupted``).

    Parameters
    ----------
    window : Window
        The open window.
    name : str
        The scenario's name (overlay).
    path : ndarray
        The desired path of the whole run (k, 3), base frame, m.
    """

    def __init__(self, window: Window, name: str, path: FloatArray) -> None:
        self.window, self.name, self.path = window, name, path
        self.trail: list[FloatArray] = []
        self._next = -math.inf  # run time of the next picture
        self.closed = False

    def on_record(
        self,
        columns: dict[str, FloatArray],
        signals: dict[str, FloatArray],
        i: int,
    ) -> None:
        """Row ``i`` is recorded: wait for the clock, then show it (at most 60 times per
        second of run time shown)."""
        t = float(columns["t"][i])
        clock = self.window.clock
        if t < self._next:
            return
        wall = _time.perf_counter()
        while True:  # wait until the clock reaches t (or stay while paused)
            if not self.window.running():
                self.closed = True
                raise KeyboardInterrupt  # the engine stops the run: status "interrupted"
            clock.end = max(clock.end, t)
            shown = clock.tick()
            if shown >= t and not clock.paused:
                break
            if clock.paused:
                self._show(columns, i, min(shown, t))
            wall = _wait(1.0 / DISPLAY_HZ, wall)
        self._show(columns, i, t)
        self._next = t + clock.speed / DISPLAY_HZ

    def _show(self, columns: dict[str, FloatArray], i: int, t: float) -> None:
        X, X_d = np.asarray(columns["X"][i], dtype=float), np.asarray(columns["X_d"][i])
        if not self.trail or float(np.sum((self.trail[-1] - X[:3]) ** 2)) > 1e-8:
            self.trail.append(X[:3].copy())
        now = Instant(
            t,
            X,
            np.asarray(X_d, dtype=float),
            np.asarray(columns["q"][i], dtype=float),
            float(columns["payload"][i]),
            float(np.linalg.norm(X[:3] - X_d[:3])),
        )
        self.window.show(self.name, now, self.path, np.asarray(self.trail[:-1]).reshape(-1, 3))


def live(
    scenario: Scenario,
    camera: str | None = None,
    speed: float = 1.0,
    scene: str | Path | None = None,
    ready: Callable[[Window], None] | None = None,
) -> SimulationResult | None:
    """Run ``scenario`` with the window following it, then replay it until the window is
    closed. Returns the result (None when the window was closed before the run ended).

    Raises
    ------
    NoDisplayError
        No display.
    VeloceError
        Unknown camera, an invalid scenario.
    """
    from veloce_mj.engine.simulation import build_trajectory, simulate

    desired = build_trajectory(scenario, 0.01).X[:, :3]
    path = desired[simplify(desired)]
    clock = Clock(0.0, 0.0, speed, scrub=False)
    window = Window(scene, camera, clock)
    view = LiveView(window, scenario.name, path)
    if ready is not None:
        ready(window)
    try:
        result = simulate(scenario, observer=view)
    except BaseException:
        window.close()
        raise
    if view.closed or not window.running():
        window.close()
        return None
    if result.status == "interrupted":  # Ctrl-C or SIGTERM during the run: stop here too
        window.close()
        raise KeyboardInterrupt
    if len(result.t) >= 2:  # held at the end, paused: space plays it again
        replay(result, speed=clock.speed, paused=True, at=float(result.t[-1]), window=window)
    else:
        window.close()
    return result


def key_help() -> Sequence[str]:
    """One line per key of the viewer."""
    return [f"{key:>15}: {action}" for key, action in KEYS.items()]
