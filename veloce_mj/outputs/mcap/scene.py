"""The robot's 3D scene for Foxglove: MJCF geoms as primitives, body poses as frames.

Foxglove cannot load MJCF, so the log carries the robot itself:

- :class:`RobotGeometry` turns every geom of the MuJoCo model into Foxglove primitives in
  its body's frame (capsule -> cylinder + two end spheres, cylinder -> cylinder,
  box -> cube, sphere/ellipsoid -> sphere; planes, height fields and meshes are skipped),
  one :class:`foxglove.messages.SceneEntity` per body, ``frame_locked`` so the 3D panel
  moves it with that body's frame. The payload, when present, is a steel-density sphere at
  the end-effector point (the origin of the lower plate, where the engine puts it).
- :class:`BodyPoses` reconstructs the pose of every body, relative to the ``base`` frame,
  from the recorded pose X = [x, y, z, s]: inverse kinematics gives the actuated angles and
  the rods' universal-joint angles (so every loop is closed by construction), MuJoCo's
  ``mj_kinematics`` on a scratch ``MjData`` gives the body frames. The engine records X and
  q, not the full ``qpos``.
  Rows whose X is not reachable (a diverged run) fall back to the recorded q.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from veloce_mj.robot import names

if TYPE_CHECKING:
    from foxglove.messages import Color, Pose, SceneUpdate

    from veloce_mj.robot.model import VeloceModel

#: A 3-vector (position, m; extents, m) as plain floats.
Vec3 = tuple[float, float, float]
#: A quaternion (x, y, z, w) or a colour (r, g, b, a) as plain floats.
Vec4 = tuple[float, float, float, float]

#: Density used to size the payload sphere (steel), kg/m^3.
PAYLOAD_DENSITY = 7850.0
PAYLOAD_ENTITY = "payload"
PAYLOAD_RGBA = (0.75, 0.1, 0.1, 0.9)

# mjtGeom values (stable across MuJoCo versions).
_PLANE, _HFIELD, _SPHERE, _CAPSULE, _ELLIPSOID, _CYLINDER, _BOX, _MESH = range(8)


def _rotate(
    quat_wxyz: npt.NDArray[np.float64], v: npt.NDArray[np.float64]
) -> npt.NDArray[np.float64]:
    """Rotate vector v (3,) by a unit quaternion (w, x, y, z)."""
    w, u = quat_wxyz[0], quat_wxyz[1:]
    return v + 2.0 * np.cross(u, np.cross(u, v) + w * v)


@dataclass
class Primitive:
    """One Foxglove primitive in its body's frame.

    Attributes
    ----------
    kind : str
        "cylinder", "sphere" or "cube".
    position : Vec3
        (3,) m, in the body frame.
    orientation : Vec4
        (x, y, z, w) quaternion, in the body frame.
    size : Vec3
        (3,) full extents along the primitive's axes, m (Foxglove's convention).
    rgba : Vec4
        Colour, components in [0, 1].
    geom : str
        Name of the MJCF geom it comes from.
    """

    kind: str
    position: Vec3
    orientation: Vec4
    size: Vec3
    rgba: Vec4
    geom: str = ""


@dataclass
class BodyGeometry:
    """The primitives of one body (one scene entity)."""

    body: str
    primitives: list[Primitive] = field(default_factory=list)


def _vec3(v: npt.ArrayLike) -> Vec3:
    """The first 3 components of ``v`` as a tuple of floats."""
    a = np.asarray(v, dtype=float)
    return (float(a[0]), float(a[1]), float(a[2]))


def _vec4(v: npt.ArrayLike) -> Vec4:
    """The first 4 components of ``v`` as a tuple of floats."""
    a = np.asarray(v, dtype=float)
    return (float(a[0]), float(a[1]), float(a[2]), float(a[3]))


def geom_primitives(model: Any, g: int) -> list[Primitive]:
    """Foxglove primitives for geom ``g`` of a ``mujoco.MjModel`` (empty if unsupported).

    ``model`` is a ``mujoco.MjModel`` (mujoco ships no type hints: typed ``Any``).
    """
    kind = int(model.geom_type[g])
    size = np.asarray(model.geom_size[g], dtype=float)
    pos = np.asarray(model.geom_pos[g], dtype=float)
    quat = np.asarray(model.geom_quat[g], dtype=float)  # w, x, y, z
    rgba = np.asarray(model.geom_rgba[g], dtype=float)
    matid = int(model.geom_matid[g])
    if matid >= 0:
        rgba = np.asarray(model.mat_rgba[matid], dtype=float)
    xyzw = (float(quat[1]), float(quat[2]), float(quat[3]), float(quat[0]))
    col = _vec4(rgba)
    name = model.geom(g).name
    p = _vec3(pos)
    if kind == _CAPSULE:
        r, half = float(size[0]), float(size[1])
        axis = _rotate(quat, np.array([0.0, 0.0, half]))
        ends = [_vec3(pos + s * axis) for s in (1.0, -1.0)]
        return [Primitive("cylinder", p, xyzw, (2 * r, 2 * r, 2 * half), col, name)] + [
            Primitive("sphere", e, xyzw, (2 * r, 2 * r, 2 * r), col, name) for e in ends
        ]
    if kind == _CYLINDER:
        r, half = float(size[0]), float(size[1])
        return [Primitive("cylinder", p, xyzw, (2 * r, 2 * r, 2 * half), col, name)]
    if kind == _BOX:
        return [Primitive("cube", p, xyzw, _vec3(2 * size), col, name)]
    if kind == _SPHERE:
        r = float(size[0])
        return [Primitive("sphere", p, xyzw, (2 * r, 2 * r, 2 * r), col, name)]
    if kind == _ELLIPSOID:
        return [Primitive("sphere", p, xyzw, _vec3(2 * size), col, name)]
    return []  # plane, height field, mesh: not drawn


def payload_radius(mass: float) -> float:
    """Radius (m) of a steel sphere of ``mass`` kg."""
    return float((3.0 * max(mass, 0.0) / (4.0 * np.pi * PAYLOAD_DENSITY)) ** (1.0 / 3.0))


class RobotGeometry:
    """Every body's geoms as Foxglove primitives, read once from a ``mujoco.MjModel``.

    Parameters
    ----------
    model : mujoco.MjModel
        The MuJoCo model (``VeloceModel.mj``).
    payload_body : str, optional
        Name of the body the payload rides on (frame of the payload sphere).
    """

    def __init__(self, model: Any, payload_body: str = names.LOWER_PLATE) -> None:
        self.bodies: list[BodyGeometry] = []
        by_body: dict[int, BodyGeometry] = {}
        for g in range(model.ngeom):
            prims = geom_primitives(model, g)
            if not prims:
                continue
            b = int(model.geom_bodyid[g])
            if b not in by_body:
                by_body[b] = BodyGeometry(model.body(b).name)
                self.bodies.append(by_body[b])
            by_body[b].primitives.extend(prims)
        self.payload_body = payload_body

    def scene_update(self, payload_kg: float = 0.0, time_ns: int = 0) -> SceneUpdate:
        """A ``foxglove.messages.SceneUpdate`` with one frame-locked entity per body, plus
        the payload sphere when ``payload_kg`` > 0 (else a deletion of that entity).

        Parameters
        ----------
        payload_kg : float, optional
            Payload mass at this time, kg.
        time_ns : int, optional
            The entities' timestamp (log time), ns.
        """
        from foxglove import messages as fm

        ts = fm.Timestamp(sec=int(time_ns // 1_000_000_000), nsec=int(time_ns % 1_000_000_000))

        def pose(p: Sequence[float], o: Sequence[float]) -> Pose:
            return fm.Pose(
                position=fm.Vector3(x=p[0], y=p[1], z=p[2]),
                orientation=fm.Quaternion(x=o[0], y=o[1], z=o[2], w=o[3]),
            )

        def color(c: Sequence[float]) -> Color:
            return fm.Color(r=c[0], g=c[1], b=c[2], a=c[3])

        entities = []
        for body in self.bodies:
            cylinders: list[fm.CylinderPrimitive] = []
            spheres: list[fm.SpherePrimitive] = []
            cubes: list[fm.CubePrimitive] = []
            for pr in body.primitives:
                at = pose(pr.position, pr.orientation)
                size = fm.Vector3(x=pr.size[0], y=pr.size[1], z=pr.size[2])
                rgba = color(pr.rgba)
                if pr.kind == "cylinder":
                    cylinders.append(
                        fm.CylinderPrimitive(
                            bottom_scale=1.0, top_scale=1.0, pose=at, size=size, color=rgba
                        )
                    )
                elif pr.kind == "sphere":
                    spheres.append(fm.SpherePrimitive(pose=at, size=size, color=rgba))
                else:
                    cubes.append(fm.CubePrimitive(pose=at, size=size, color=rgba))
            entities.append(
                fm.SceneEntity(
                    timestamp=ts,
                    frame_id=body.body,
                    id=body.body,
                    frame_locked=True,
                    cylinders=cylinders,
                    spheres=spheres,
                    cubes=cubes,
                    metadata=[
                        fm.KeyValuePair(
                            key="geoms",
                            value=",".join(dict.fromkeys(p.geom for p in body.primitives)),
                        )
                    ],
                )
            )
        deletions = []
        if payload_kg > 0:
            r = payload_radius(payload_kg)
            entities.append(
                fm.SceneEntity(
                    timestamp=ts,
                    frame_id=self.payload_body,
                    id=PAYLOAD_ENTITY,
                    frame_locked=True,
                    spheres=[
                        fm.SpherePrimitive(
                            pose=pose((0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0)),
                            size=fm.Vector3(x=2 * r, y=2 * r, z=2 * r),
                            color=color(PAYLOAD_RGBA),
                        )
                    ],
                    texts=[
                        fm.TextPrimitive(
                            pose=pose((0.0, 0.0, -r - 0.01), (0.0, 0.0, 0.0, 1.0)),
                            billboard=True,
                            font_size=14.0,
                            scale_invariant=True,
                            color=color((1.0, 1.0, 1.0, 1.0)),
                            text=f"payload {payload_kg:g} kg",
                        )
                    ],
                    metadata=[fm.KeyValuePair(key="mass_kg", value=repr(float(payload_kg)))],
                )
            )
        else:
            deletions.append(
                fm.SceneEntityDeletion(
                    timestamp=ts, type=fm.SceneEntityDeletionType.MatchingId, id=PAYLOAD_ENTITY
                )
            )
        return fm.SceneUpdate(deletions=deletions, entities=entities)


class BodyPoses:
    """Poses of every body relative to the ``base`` frame, reconstructed from recorded X.

    Parameters
    ----------
    vm : VeloceModel
        The :class:`~veloce_mj.robot.model.VeloceModel` of the run.
    root : str, optional
        The frame every pose is expressed in (the fixed base).
    """

    def __init__(self, vm: VeloceModel, root: str = names.BASE) -> None:
        import mujoco

        m = vm.mj
        self.vm, self.model = vm, m
        self.data = mujoco.MjData(m)
        self.root = root
        root_id = m.body(root).id
        self.body_ids = np.array([b for b in range(1, m.nbody) if b != root_id], dtype=int)
        self.frames: list[str] = [m.body(int(b)).name for b in self.body_ids]

        def jadr(joint: str) -> int:
            return int(m.joint(joint).qposadr[0])

        self._adr_q = np.asarray(vm.ids.qpos_q)
        self._adr_rod = np.array(
            [[jadr(j) for j in names.rod_joints(i, k)] for i in names.CHAINS for k in names.RODS]
        )  # (8, 2)
        self._adr_slides = np.array([jadr(n) for n in names.PLATE_SLIDES])
        self._adr_s, self._adr_alpha = jadr(names.SCREW_SLIDE), jadr(names.SCREW_HINGE)
        self._adr_ball = jadr(names.PLATE_BALL)
        mujoco.mj_kinematics(m, self.data)
        self._root_pos = self.data.xpos[root_id].copy()
        self._root_quat = self.data.xquat[root_id].copy()
        self._root_identity = np.allclose(self._root_pos, 0.0) and np.allclose(
            self._root_quat, (1.0, 0.0, 0.0, 0.0)
        )

    def qpos(
        self, X: npt.ArrayLike, q: npt.NDArray[np.float64] | None = None
    ) -> npt.NDArray[np.float64]:
        """Configurations (n, nq) with every loop closed at poses X (n, 4), m.

        Parameters
        ----------
        X : array_like
            Recorded poses [x, y, z, s] (n, 4), m.
        q : ndarray, optional
            Recorded actuated angles (n, 4), rad: the fallback for unreachable rows.
        """
        from veloce_mj.errors import VeloceError
        from veloce_mj.robot import kinematics

        X = np.atleast_2d(np.asarray(X, dtype=float))
        n = len(X)
        p = self.vm.params
        qa = np.empty((n, 4))
        with np.errstate(invalid="ignore", divide="ignore"):
            try:
                qa[:] = kinematics.ik(X, p)
            except VeloceError:  # some row unreachable (diverged run): row by row
                for i in range(n):
                    try:
                        qa[i] = kinematics.ik(X[i], p)
                    except VeloceError:
                        qa[i] = q[i] if q is not None else np.nan
            ab = kinematics.rod_angles(X, qa, p) if n else np.zeros((0, 4, 2))  # (n, 4, 2)
        out = np.repeat(np.asarray(self.model.qpos0, dtype=float)[None], n, axis=0)
        out[:, self._adr_q] = qa
        ab_rods = np.repeat(ab, len(names.RODS), axis=1)  # (n, 8, 2): both rods share angles
        out[:, self._adr_rod[:, 0]] = ab_rods[..., 0]
        out[:, self._adr_rod[:, 1]] = ab_rods[..., 1]
        out[:, self._adr_slides] = X[:, :3]
        out[:, self._adr_s] = X[:, 3]
        out[:, self._adr_alpha] = X[:, 3] * p.screw_ratio
        out[:, self._adr_ball : self._adr_ball + 4] = (1.0, 0.0, 0.0, 0.0)
        return out

    def poses(
        self, X: npt.ArrayLike, q: npt.NDArray[np.float64] | None = None
    ) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
        """Body poses relative to the root for poses X (n, 4).

        Returns
        -------
        translation : ndarray
            (n, k, 3), m, k = len(frames).
        rotation : ndarray
            (n, k, 4) quaternions as x, y, z, w.
        """
        import mujoco

        qpos = self.qpos(X, q)
        m, d, ids = self.model, self.data, self.body_ids
        n = len(qpos)
        pos, quat = np.empty((n, m.nbody, 3)), np.empty((n, m.nbody, 4))
        for i in range(n):  # whole-array copies in the loop, one selection after it
            d.qpos[:] = qpos[i]
            mujoco.mj_kinematics(m, d)
            pos[i] = d.xpos
            quat[i] = d.xquat
        pos, quat = pos[:, ids], quat[:, ids]
        if not self._root_identity:
            pos, quat = self._relative(pos, quat)
        return pos, quat[..., [1, 2, 3, 0]]

    def _relative(
        self, pos: npt.NDArray[np.float64], quat: npt.NDArray[np.float64]
    ) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
        """Express world poses (w, x, y, z quaternions) in the root frame."""
        w0, u0 = self._root_quat[0], -self._root_quat[1:]  # conjugate of the root rotation
        v = pos - self._root_pos
        t = 2.0 * np.cross(u0, v)
        pos = v + w0 * t + np.cross(u0, t)
        w, u = quat[..., :1], quat[..., 1:]
        qw = w0 * w - np.sum(u0 * u, axis=-1, keepdims=True)
        qv = w0 * u + w * u0 + np.cross(u0, u)
        return pos, np.concatenate([qw, qv], axis=-1)
