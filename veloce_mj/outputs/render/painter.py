"""Pictures of a run: the robot posed from the recorded pose at any instant, in the scene,
with the traces (:mod:`~veloce_mj.outputs.render.traces`) and the text overlay
(:mod:`~veloce_mj.outputs.render.overlay`).

Every body's pose comes from the recorded X alone, through
:class:`~veloce_mj.outputs.mcap.scene.BodyPoses` (inverse kinematics closes every loop; the
fallback for an unreachable X is the recorded q), the same reconstruction the Foxglove scene
uses. A log therefore renders without re-running anything.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from veloce_mj.outputs.render import overlay, traces
from veloce_mj.outputs.render.offscreen import OffscreenRenderer
from veloce_mj.outputs.render.stage import DEFAULT_CAMERA, camera_id, load_stage
from veloce_mj.outputs.render.track import Instant, RunTrack
from veloce_mj.robot import names

if TYPE_CHECKING:
    from veloce_mj.engine.simulation import SimulationResult

FloatArray = npt.NDArray[np.float64]


class RunPose:
    """Poses a scene's ``mujoco.MjData`` at an instant of a run (no renderer: the viewer
    uses it too).

    Parameters
    ----------
    vm : VeloceModel
        The scene (:func:`~veloce_mj.outputs.render.stage.load_stage`).
    """

    def __init__(self, vm: Any) -> None:
        import mujoco

        from veloce_mj.outputs.mcap.scene import BodyPoses

        self.vm, self.model = vm, vm.mj
        self.data = mujoco.MjData(vm.mj)
        self.poses = BodyPoses(vm)
        mujoco.mj_kinematics(self.model, self.data)
        base = self.model.body(names.BASE).id
        self._origin = np.asarray(self.data.xpos[base], dtype=float).copy()
        self._axes = np.asarray(self.data.xmat[base], dtype=float).reshape(3, 3).copy()

    def world(self, points: npt.ArrayLike) -> FloatArray:
        """Points (n, 3) given in the base frame (as X is), in the world frame, m."""
        p = np.atleast_2d(np.asarray(points, dtype=float))
        return np.asarray(p @ self._axes.T + self._origin, dtype=float)

    def qpos(self, now: Instant) -> FloatArray:
        """The configuration (nq,) with every loop closed at ``now.X``."""
        return np.asarray(self.poses.qpos(now.X[None], now.q[None])[0], dtype=float)

    def pose(self, now: Instant) -> Any:
        """``data`` posed at ``now`` (bodies and cameras computed); returns it."""
        import mujoco

        self.data.qpos[:] = self.qpos(now)
        mujoco.mj_kinematics(self.model, self.data)
        mujoco.mj_camlight(self.model, self.data)
        return self.data


class RunPainter:
    """Renders pictures of one run from one camera.

    Parameters
    ----------
    result : SimulationResult
        The run.
    camera : str, optional
        A camera of the scene (default ``front``: the whole workspace).
    width, height : int, optional
        Image size, pixels.
    scene : str or Path, optional
        MJCF scene including the robot (default: the shipped ``scene.xml``).
    speed : float, optional
        The playback speed shown in the overlay when not 1.
    samples : int, optional
        Multisamples per pixel (None: the scene's ``offsamples``; 0: none).

    Raises
    ------
    VeloceError
        Unknown camera, or a run with fewer than two rows.
    RenderBackendError
        No OpenGL backend works.
    """

    def __init__(
        self,
        result: SimulationResult,
        camera: str = DEFAULT_CAMERA,
        width: int = 640,
        height: int = 480,
        scene: str | Path | None = None,
        speed: float = 1.0,
        samples: int | None = None,
    ) -> None:
        self.track = RunTrack(result)
        self.vm = load_stage(scene, width, height)
        if samples is not None:
            self.vm.mj.vis.quality.offsamples = int(samples)
        self.camera = camera_id(self.vm.mj, camera)
        self.posing = RunPose(self.vm)
        self.speed = speed
        self.width, self.height = int(width), int(height)
        self.path = self.posing.world(self.track.desired_path())
        trail_t, trail_p = self.track.trail()
        self.trail_t, self.trail = trail_t, self.posing.world(trail_p)
        self.renderer = OffscreenRenderer(self.vm.mj, self.width, self.height, self.camera)

    @property
    def data(self) -> Any:
        """The ``mujoco.MjData`` of the last picture (bodies and cameras posed)."""
        return self.posing.data

    def decorate(self, now: Instant) -> Any:
        """The function adding the traces and the payload of ``now`` to a scene."""
        current = self.posing.world(now.X[:3])[0]
        trail = traces.trail_points(self.trail_t, self.trail, now.t, current)
        eye = np.asarray(self.data.cam_xpos[self.camera], dtype=float)
        trail = traces.toward(trail, eye, traces.TRAIL_LIFT_M)
        actual_w = traces.line_width(traces.ACTUAL_WIDTH_PX, self.height)
        desired_w = traces.line_width(traces.DESIRED_WIDTH_PX, self.height)

        def add(scene: Any) -> None:
            traces.add_polyline(scene, self.path, traces.DESIRED_RGBA, desired_w)
            traces.add_polyline(scene, trail, traces.ACTUAL_RGBA, actual_w)
            traces.add_payload(scene, current, now.payload)

        return add

    def picture(self, t: float, texts: bool = True) -> npt.NDArray[np.uint8]:
        """The image (height, width, 3) of the run at time ``t`` s."""
        now = self.track.at(t)
        data = self.posing.pose(now)
        blocks = overlay.blocks(self.track.name, now, self.speed) if texts else []
        return self.renderer.render(data, self.decorate(now), blocks)

    def close(self) -> None:
        """Free the renderer."""
        self.renderer.close()

    def __enter__(self) -> RunPainter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
