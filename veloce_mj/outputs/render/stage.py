"""The scene a run is shown in: ``models/scene.xml`` (the robot under a sky, over a floor,
with named cameras) loaded as a :class:`~veloce_mj.robot.model.VeloceModel`.

The scene includes the shipped robot unchanged, so the configuration layout (``qpos``) and
every name the package resolves are those of ``models/veloce.xml``. Two settings are changed
on the loaded copy, for the picture only:

- the robot's own overhead light (``top``, from ``veloce.xml``) casts no shadow: the base
  disc's shadow would cover the floor under the robot, and each shadow-casting light costs a
  shadow pass (a large part of a frame on the software renderer);
- the offscreen framebuffer is sized to the requested image.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from veloce_mj.errors import VeloceError
from veloce_mj.robot.model import VeloceModel

#: Camera that frames the whole workspace (the default of ``veloce render``).
DEFAULT_CAMERA = "front"
#: The robot's own light whose shadow is switched off in the picture.
OVERHEAD_LIGHT = "top"
#: The base disc, drawn translucent (this opacity) so that the ``top`` camera sees the plate
#: and the rods under it; the dynamics never read a colour.
BASE_GEOM, BASE_OPACITY = "base_geom", 0.3


def scene_path() -> Path:
    """The shipped ``scene.xml``."""
    from veloce_mj.resources import model_dir

    return model_dir() / "scene.xml"


def load_stage(path: str | Path | None = None, width: int = 640, height: int = 480) -> VeloceModel:
    """The scene as a :class:`~veloce_mj.robot.model.VeloceModel`, set up for images up to
    ``width`` x ``height`` pixels.

    Parameters
    ----------
    path : str or Path, optional
        MJCF scene including the robot (default: the shipped ``scene.xml``).
    width, height : int, optional
        The largest image it will render, pixels.
    """
    vm = VeloceModel(path or scene_path())
    m = vm.mj
    light = _find(m, "light", OVERHEAD_LIGHT)
    if light is not None:
        m.light_castshadow[light] = 0
    base = _find(m, "geom", BASE_GEOM)
    if base is not None:
        m.geom_rgba[base, 3] = BASE_OPACITY
    m.vis.global_.offwidth = max(int(m.vis.global_.offwidth), int(width))
    m.vis.global_.offheight = max(int(m.vis.global_.offheight), int(height))
    return vm


def _find(model: Any, kind: str, name: str) -> int | None:
    """Id of the ``kind`` element ``name`` of a ``mujoco.MjModel``, None when absent."""
    try:
        return int(getattr(model, kind)(name).id)
    except KeyError:
        return None


def camera_names(model: Any) -> list[str]:
    """The named cameras of a ``mujoco.MjModel``, in model order."""
    return [model.camera(i).name for i in range(model.ncam) if model.camera(i).name]


def camera_id(model: Any, name: str) -> int:
    """Id of camera ``name``; raises :class:`~veloce_mj.errors.VeloceError` listing the
    cameras when there is none of that name."""
    cam = _find(model, "camera", name)
    if cam is None:
        known = ", ".join(camera_names(model)) or "none"
        raise VeloceError(f"--camera {name}: the scene has no such camera (cameras: {known})")
    return cam
