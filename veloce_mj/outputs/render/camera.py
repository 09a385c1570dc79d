"""Where a point of the world lands in a camera's image: the pinhole model of a MuJoCo camera.

A MuJoCo camera sits at ``data.cam_xpos`` with axes the columns of ``data.cam_xmat``: x to
the image's right, y up, and it looks along -z. Its vertical field of view is
``model.cam_fovy`` (degrees) whatever the image's aspect, so the focal length in pixels is
``f = (H / 2) / tan(fovy / 2)`` for an image H pixels high, the same along both axes, and the
principal point is the image centre. Cameras given by ``sensorsize``/``focal`` instead of
``fovy`` are not handled (the shipped scene has none).

Used to check that a rendered frame draws the end-effector trace where the kinematics put
it, and to place labels.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt


def focal_length(model: Any, camera: int, height: int) -> float:
    """Focal length (pixels) of camera ``camera`` of a ``mujoco.MjModel`` in an image
    ``height`` pixels high."""
    fovy = np.radians(float(model.cam_fovy[camera]))
    return float(0.5 * height / np.tan(0.5 * fovy))


def project(
    model: Any,
    data: Any,
    camera: int,
    points: npt.ArrayLike,
    width: int,
    height: int,
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """Image coordinates of world points seen by a camera.

    Parameters
    ----------
    model : mujoco.MjModel
        The model.
    data : mujoco.MjData
        Its data, camera poses computed (``mj_kinematics`` then ``mj_camlight``, or
        ``mj_forward``).
    camera : int
        Camera id.
    points : array_like
        (n, 3) or (3,) world positions, m.
    width, height : int
        Image size, pixels.

    Returns
    -------
    pixels : ndarray
        (n, 2) as (column, row) from the top-left corner, the centre of pixel (i, j) at
        (i + 0.5, j + 0.5).
    depth : ndarray
        (n,) along the viewing direction, m, <= 0 for points behind the camera.
    """
    p = np.atleast_2d(np.asarray(points, dtype=float))
    origin = np.asarray(data.cam_xpos[camera], dtype=float)
    axes = np.asarray(data.cam_xmat[camera], dtype=float).reshape(3, 3)  # columns: x, y, z
    local = (p - origin) @ axes  # (n, 3) in the camera frame
    depth = -local[:, 2]
    f = focal_length(model, camera, height)
    with np.errstate(divide="ignore", invalid="ignore"):
        u = 0.5 * width + f * local[:, 0] / depth
        v = 0.5 * height - f * local[:, 1] / depth
    return np.column_stack([u, v]), depth
