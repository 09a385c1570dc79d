"""An offscreen MuJoCo renderer: one OpenGL context, one scene, one fixed camera, RGB images.

Unlike ``mujoco.Renderer`` it takes its context from :mod:`veloce_mj.outputs.render.backend` (the
backend is chosen here, not by MuJoCo's import-time default, GLFW, which needs a display)
and draws text blocks with ``mjr_overlay`` before the pixels are read back.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import numpy.typing as npt

from veloce_mj.outputs.render.backend import RenderBackendError, offscreen_context
from veloce_mj.outputs.render.overlay import Block

#: Room for the robot's geoms plus the traces (one geom per drawn segment).
MAX_GEOM = 12000


def font_scale(height: int) -> int:
    """MuJoCo font scale (percent) readable in an image ``height`` pixels high."""
    return 50 if height < 300 else 100 if height < 700 else 150 if height < 1000 else 200


class OffscreenRenderer:
    """Renders a ``mujoco.MjModel`` from one of its cameras into RGB arrays.

    Parameters
    ----------
    model : mujoco.MjModel
        The model (its ``vis.global_.offwidth/offheight`` at least the image size).
    width, height : int
        Image size, pixels.
    camera : int
        Camera id.

    Raises
    ------
    RenderBackendError
        No OpenGL backend works, or MuJoCo cannot make its context.
    """

    def __init__(self, model: Any, width: int, height: int, camera: int) -> None:
        import mujoco

        self.model, self.width, self.height = model, int(width), int(height)
        self._gl = offscreen_context(self.width, self.height)
        self.scene = mujoco.MjvScene(model, maxgeom=MAX_GEOM)
        self.option = mujoco.MjvOption()
        self.camera = mujoco.MjvCamera()
        self.camera.type = mujoco.mjtCamera.mjCAMERA_FIXED
        self.camera.fixedcamid = int(camera)
        scale = getattr(mujoco.mjtFontScale, f"mjFONTSCALE_{font_scale(self.height)}")
        try:
            self.context = mujoco.MjrContext(model, scale)
        except Exception as exc:  # noqa: BLE001 - mujoco.FatalError and friends
            raise RenderBackendError(f"MuJoCo cannot create its render context: {exc}") from None
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self.context)
        self.viewport = mujoco.MjrRect(0, 0, self.width, self.height)
        self._pixels = np.empty((self.height, self.width, 3), dtype=np.uint8)

    def render(
        self,
        data: Any,
        decorate: Callable[[Any], None] | None = None,
        texts: Sequence[Block] = (),
    ) -> npt.NDArray[np.uint8]:
        """One image (height, width, 3) of ``data`` (a ``mujoco.MjData`` with its body and
        camera poses computed), with ``decorate(scene)`` adding geoms after the model's and
        ``texts`` drawn over it."""
        import mujoco

        self._gl.make_current()
        mujoco.mjv_updateScene(
            self.model,
            data,
            self.option,
            None,
            self.camera,
            mujoco.mjtCatBit.mjCAT_ALL,
            self.scene,
        )
        if decorate is not None:
            decorate(self.scene)
        mujoco.mjr_render(self.viewport, self.scene, self.context)
        for corner, left, right in texts:
            mujoco.mjr_overlay(
                mujoco.mjtFont.mjFONT_NORMAL,
                getattr(mujoco.mjtGridPos, corner),
                self.viewport,
                left,
                right,
                self.context,
            )
        mujoco.mjr_readPixels(self._pixels, None, self.viewport, self.context)
        return np.ascontiguousarray(self._pixels[::-1])  # OpenGL rows run bottom to top

    def close(self) -> None:
        """Free the MuJoCo and OpenGL contexts."""
        context, self.context = getattr(self, "context", None), None
        if context is not None:
            context.free()
        gl, self._gl = getattr(self, "_gl", None), None
        if gl is not None:
            gl.free()

    def __enter__(self) -> OffscreenRenderer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
