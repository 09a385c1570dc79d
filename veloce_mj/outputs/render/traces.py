"""Marks drawn into a MuJoCo scene over the robot: the desired path, the end-effector's trail
and the payload.

- the **desired path** (the whole run's plan), green, a wide band;
- the **actual end-effector trail** (where the end-effector went up to the shown instant),
  magenta, a thin line over the band: where the two agree (sub-millimetre errors are below a
  pixel) the magenta line runs along the band's middle, and a deviation shows as the line
  leaving it. The trail is drawn a few millimetres toward the eye (:func:`toward`: along
  the line of sight, so every point keeps its pixel) so that it stays over the band it
  coincides with instead of fighting it in the depth buffer;
- the **payload**, when on, a steel-density sphere (radius from its mass) at the
  end-effector, dark red like the Foxglove scene's.

Lines are MuJoCo ``mjGEOM_LINE`` geoms (a width in pixels, unlit: flat colour), appended to
an ``mujoco.MjvScene`` after ``mjv_updateScene`` has filled it with the robot; a scene that
runs out of room (``maxgeom``) keeps what fits.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt

from veloce_mj.outputs.mcap.scene import PAYLOAD_RGBA, payload_radius

FloatArray = npt.NDArray[np.float64]

#: Colour of the desired path (RGBA, 0..1).
DESIRED_RGBA = (0.1, 0.8, 0.2, 1.0)
#: Colour of the end-effector's trail (RGBA, 0..1).
ACTUAL_RGBA = (0.95, 0.1, 0.8, 1.0)
#: Line widths, pixels at 480 rows (scaled with the image height).
DESIRED_WIDTH_PX = 8.0
ACTUAL_WIDTH_PX = 3.0
#: How far the trail is drawn toward the eye, m.
TRAIL_LIFT_M = 0.01


def line_width(base_px: float, height: int) -> float:
    """A line width of ``base_px`` pixels at 480 rows, scaled to an image ``height`` high
    (at least one pixel)."""
    return max(1.0, base_px * height / 480.0)


def add_polyline(scene: Any, points: npt.ArrayLike, rgba: tuple[float, ...], width: float) -> int:
    """Append the segments of a polyline to an ``mujoco.MjvScene``.

    Parameters
    ----------
    scene : mujoco.MjvScene
        The scene (its ``ngeom`` is advanced).
    points : array_like
        (k, 3) world positions, m; rows with NaN break the line.
    rgba : tuple
        Colour, 0..1.
    width : float
        Line width, pixels.

    Returns
    -------
    int
        The number of segments added.
    """
    import mujoco

    p = np.asarray(points, dtype=float)
    if len(p) < 2:
        return 0
    colour = np.asarray(rgba, dtype=np.float32)
    good = np.all(np.isfinite(p), axis=1)
    room = int(scene.maxgeom) - int(scene.ngeom)
    added = 0
    line = mujoco.mjtGeom.mjGEOM_LINE
    for i in range(len(p) - 1):
        if added >= room:
            break
        if not (good[i] and good[i + 1]):
            continue
        geom = scene.geoms[scene.ngeom]
        mujoco.mjv_initGeom(geom, line, np.zeros(3), np.zeros(3), np.eye(3).ravel(), colour)
        mujoco.mjv_connector(geom, line, width, p[i], p[i + 1])
        scene.ngeom += 1
        added += 1
    return added


def add_payload(scene: Any, position: npt.ArrayLike, mass: float) -> bool:
    """Append the payload sphere (steel of ``mass`` kg) at ``position`` (3,) m; False when the
    scene is full or there is no payload."""
    import mujoco

    if mass <= 0 or scene.ngeom >= scene.maxgeom:
        return False
    r = payload_radius(mass)
    geom = scene.geoms[scene.ngeom]
    mujoco.mjv_initGeom(
        geom,
        mujoco.mjtGeom.mjGEOM_SPHERE,
        np.array([r, r, r]),
        np.asarray(position, dtype=float),
        np.eye(3).ravel(),
        np.asarray(PAYLOAD_RGBA, dtype=np.float32),
    )
    scene.ngeom += 1
    return True


def toward(points: npt.ArrayLike, eye: npt.ArrayLike, distance: float) -> FloatArray:
    """``points`` (n, 3) moved ``distance`` m toward ``eye`` (3,) along their lines of sight
    (each keeps its pixel in a camera at ``eye``), m."""
    p = np.atleast_2d(np.asarray(points, dtype=float))
    ray = np.asarray(eye, dtype=float) - p
    length = np.linalg.norm(ray, axis=1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        step = np.where(length > distance, ray * (distance / length), 0.0)
    return np.asarray(p + step, dtype=float)


def trail_points(
    times: FloatArray, points: FloatArray, t: float, current: npt.ArrayLike
) -> FloatArray:
    """The trail shown at time ``t``: the kept points up to ``t``, then ``current`` (3,) m."""
    n = int(np.searchsorted(times, t, side="right"))
    return np.vstack([points[:n], np.asarray(current, dtype=float)[None]])
