"""Loading ``models/veloce.xml`` in MuJoCo and Pinocchio, with names resolved once.

:class:`VeloceModel` holds the ``mujoco.MjModel`` and the integer ids/addresses of every
element the engine touches (actuated joints, actuators, sites, plate bodies, loop
equalities), resolved by name (:mod:`veloce_mj.robot.names`) when it is built. Per-step code uses
these ids, never bare indices.

Quaternions: MuJoCo stores the plate's ball joint as (w, x, y, z), Pinocchio as
(x, y, z, w); :func:`mujoco_to_pinocchio_qpos` converts. Both engines order the joints the
same way (depth-first over the one root body), which ``tests/test_model.py`` checks.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from veloce_mj.errors import ModelError
from veloce_mj.jit import kernel
from veloce_mj.resources import model_path
from veloce_mj.robot import names
from veloce_mj.robot.kinematics import configuration
from veloce_mj.robot.params import DEFAULT_PARAMS, VeloceParams

# mujoco and pinocchio ship no type information: their objects (MjModel, MjData, pin.Model)
# are typed Any here.
#: An integer array of ids or addresses.
IdArray = npt.NDArray[np.int_]


@kernel
def loop_gap(site_xpos: npt.NDArray[np.float64], pairs: IdArray) -> float:
    """Largest distance (m) between the two sites of any pair: ``site_xpos`` (nsite, 3) m,
    ``pairs`` (n, 2) site ids (the loop ``connect`` equalities)."""
    gap = 0.0
    for p in range(pairs.shape[0]):
        a, b = pairs[p, 0], pairs[p, 1]
        dx = site_xpos[a, 0] - site_xpos[b, 0]
        dy = site_xpos[a, 1] - site_xpos[b, 1]
        dz = site_xpos[a, 2] - site_xpos[b, 2]
        gap = max(gap, math.sqrt(dx * dx + dy * dy + dz * dz))
    return gap


def integrates_whole(model: Any) -> bool:
    """Whether ``model`` (an ``MjModel``) integrates with ``RK4``, which only the whole
    ``mj_step`` runs: a step after the control point is then ``mj_step`` (its four stages
    with ``ctrl`` held), not ``mj_step2`` (which integrates with Euler).

    Parameters
    ----------
    model : mujoco.MjModel
        The model.

    Returns
    -------
    bool
        True under ``RK4``; False under the Euler-type integrators.
    """
    import mujoco

    return bool(model.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4)


def control_point_calls(model: Any) -> tuple[str, str]:
    """The names of MuJoCo's two calls around a control point: the first gives what the
    control reads and records, the second integrates one physics step with ``ctrl`` held.

    Under ``RK4`` (:func:`integrates_whole`): ``mj_kinematics`` (the site positions;
    ``qpos`` and ``qvel`` are current after ``mj_step``, which would compute ``mj_step1``'s
    position and velocity stages again) and ``mj_step``; else MuJoCo's documented split,
    ``mj_step1`` and ``mj_step2``.

    Parameters
    ----------
    model : mujoco.MjModel
        The model.

    Returns
    -------
    tuple of str
        ``("mj_kinematics", "mj_step")`` or ``("mj_step1", "mj_step2")``: names in
        ``mujoco`` and in its shared library.
    """
    return ("mj_kinematics", "mj_step") if integrates_whole(model) else ("mj_step1", "mj_step2")


@dataclass(frozen=True)
class ModelIds:
    """Ids and addresses resolved by name in one ``MjModel``."""

    qpos_q: IdArray  # (4,) qpos addresses of q1..q4
    dof_q: IdArray  # (4,) dof addresses of q1..q4
    actuators: IdArray  # (4,) actuator ids of motor1..4
    end_effector_site: int
    lower_plate_body: int
    upper_plate_body: int
    screw_body: int
    qpos_s: int
    qpos_alpha: int
    qpos_ball: int
    loop_site_pairs: IdArray  # (8, 2) site ids (rod end, plate) of each connect
    helical_eq: int
    loop_eqs: IdArray  # (8,) equality ids


#: MJCF file -> (its stat stamp, the model compiled from it), for this process: the
#: :data:`_MODELS_KEPT` files read most recently, in the order of their last read (a study
#: reading many generated files keeps no more).
_MODELS: dict[str, tuple[tuple[int, int, int], Any]] = {}
_MODELS_KEPT = 4


def _compiled_model(file: Path) -> Any:
    """A fresh ``MjModel`` of the MJCF ``file``: a copy (``mj_copyModel``) of the one compiled
    the last time the file was read in this process with the same size, modification time
    and inode (a command checks its run, then runs it: one compile, not two), else compiled.

    Raises
    ------
    OSError, ValueError
        As ``mujoco.MjModel.from_xml_path``.
    """
    import copy

    import mujoco

    st = file.stat()
    stamp = (st.st_size, st.st_mtime_ns, st.st_ino)
    key = str(file.resolve())
    found = _MODELS.pop(key, None)  # put back last: the dict's order is the order of reads
    if found is None or found[0] != stamp:
        found = (stamp, mujoco.MjModel.from_xml_path(str(file)))
        while len(_MODELS) >= _MODELS_KEPT:
            _MODELS.pop(next(iter(_MODELS)))  # the least recently read
    _MODELS[key] = found
    return copy.deepcopy(found[1])


def resolve_ids(model: Any) -> ModelIds:
    """Resolve every named element the package uses; raises ModelError naming a missing one.

    ``model`` is a ``mujoco.MjModel``.
    """
    import mujoco

    def one(kind: Any, name: str) -> int:
        idx: int = mujoco.mj_name2id(model, kind, name)
        if idx < 0:
            raise ModelError(f"model has no {kind.name.removeprefix('mjOBJ_').lower()} '{name}'")
        return idx

    J, S, B = mujoco.mjtObj.mjOBJ_JOINT, mujoco.mjtObj.mjOBJ_SITE, mujoco.mjtObj.mjOBJ_BODY
    E, A = mujoco.mjtObj.mjOBJ_EQUALITY, mujoco.mjtObj.mjOBJ_ACTUATOR
    jq = [one(J, n) for n in names.ACTUATED_JOINTS]
    pairs = [
        (one(S, names.rod_end_site(i, k)), one(S, names.plate_site(i, k)))
        for i in names.CHAINS
        for k in names.RODS
    ]
    return ModelIds(
        qpos_q=np.array([model.jnt_qposadr[j] for j in jq]),
        dof_q=np.array([model.jnt_dofadr[j] for j in jq]),
        actuators=np.array([one(A, n) for n in names.ACTUATORS]),
        end_effector_site=one(S, names.END_EFFECTOR_SITE),
        lower_plate_body=one(B, names.LOWER_PLATE),
        upper_plate_body=one(B, names.UPPER_PLATE),
        screw_body=one(B, names.SCREW),
        qpos_s=int(model.jnt_qposadr[one(J, names.SCREW_SLIDE)]),
        qpos_alpha=int(model.jnt_qposadr[one(J, names.SCREW_HINGE)]),
        qpos_ball=int(model.jnt_qposadr[one(J, names.PLATE_BALL)]),
        loop_site_pairs=np.array(pairs),
        helical_eq=one(E, names.HELICAL_EQUALITY),
        loop_eqs=np.array([one(E, n) for n in names.LOOP_EQUALITIES]),
    )


class VeloceModel:
    """The MuJoCo model of VELOCE with names resolved once.

    Parameters
    ----------
    path : str or Path or None, optional
        MJCF file (default: the shipped ``models/veloce.xml``).
    params : VeloceParams, optional
        Parameters the file was generated from (used by the kinematics).
    xml : str or None, optional
        MJCF text instead of a path (e.g. a generated variant).
    """

    def __init__(
        self,
        path: str | Path | None = None,
        params: VeloceParams = DEFAULT_PARAMS,
        xml: str | None = None,
    ) -> None:
        import mujoco

        file = Path(path) if path is not None else model_path()
        # An in-memory variant has no file: Pinocchio (which parses files) is then unavailable.
        self.path: Path | None = None if xml is not None else file
        self.params = params
        self.mj: Any  # mujoco.MjModel
        try:
            if xml is not None:
                self.mj = mujoco.MjModel.from_xml_string(xml)
            else:
                if not file.is_file():
                    raise ModelError(f"model file not found: {file}")
                self.mj = _compiled_model(file)
        except OSError as exc:  # unreadable (permissions, a name too long for the system)
            raise ModelError(f"cannot read model {file}: {exc.strerror or exc}") from None
        except ValueError as exc:  # mujoco reports XML errors as ValueError
            if isinstance(exc, ModelError):
                raise
            raise ModelError(f"cannot load model {self.path or '<xml>'}: {exc}") from None
        self.ids = resolve_ids(self.mj)

    def configuration(self, X: npt.ArrayLike) -> npt.NDArray[np.float64]:
        """qpos (nq,) with all loops closed at pose X = [x, y, z, s] (4,), m."""
        return configuration(self.mj, X, self.params)

    def make_data(self, X: npt.ArrayLike | None = None) -> Any:
        """A new ``MjData`` at pose X (4,), m (default: the ``home`` keyframe),
        forward-evaluated."""
        import mujoco

        data = mujoco.MjData(self.mj)
        if X is None:
            mujoco.mj_resetDataKeyframe(self.mj, data, self.mj.key("home").id)
        else:
            data.qpos[:] = self.configuration(X)
        mujoco.mj_forward(self.mj, data)
        return data

    def loop_gap(self, data: Any) -> float:
        """Largest distance between the two sites of any loop ``connect`` of ``data``
        (a ``mujoco.MjData``), m."""
        return float(loop_gap(data.site_xpos, self.ids.loop_site_pairs))

    def helical_error(self, data: Any) -> float:
        """|alpha - (pi/p) s|, rad."""
        q = data.qpos
        error: float = abs(q[self.ids.qpos_alpha] - self.params.screw_ratio * q[self.ids.qpos_s])
        return error

    def plate_tilt(self, data: Any) -> float:
        """Tilt of the lower plate (angle of its z axis from vertical), rad."""
        zz = data.xmat[self.ids.lower_plate_body][8]
        return float(np.arccos(np.clip(zz, -1.0, 1.0)))

    def pose(self, data: Any) -> npt.NDArray[np.float64]:
        """Measured pose X = [x, y, z, s] (4,), m: end-effector site and screw travel."""
        X = np.empty(4)
        X[:3] = data.site_xpos[self.ids.end_effector_site]
        X[3] = data.qpos[self.ids.qpos_s]
        return X

    @cached_property
    def pinocchio(self) -> tuple[Any, Any]:
        """(pin.Model, constraint models) parsed from the same file (loops as 3D contacts).

        Pinocchio's MJCF parser does not follow ``<include>`` (a scene file that includes the
        robot): such a file is parsed from MuJoCo's own flattened copy
        (``MjSpec.to_xml``, written next to the file so relative asset paths still resolve).
        """
        import pinocchio as pin

        if self.path is None:
            raise ModelError("Pinocchio needs the model as a file, not an in-memory MJCF")
        text = self.path.read_text(errors="replace")
        parsed: tuple[Any, Any]
        if "<include" not in text:
            parsed = pin.buildModelAndLegacyConstraintsFromMJCF(str(self.path))
            return parsed
        import os
        import tempfile

        import mujoco

        flat = mujoco.MjSpec.from_file(str(self.path)).to_xml()
        try:  # next to the file (relative asset paths), else a temporary folder
            fd, tmp = tempfile.mkstemp(suffix=".xml", prefix=".flat-", dir=self.path.parent)
        except OSError:  # a read-only install
            fd, tmp = tempfile.mkstemp(suffix=".xml", prefix="veloce-flat-")
        try:
            with os.fdopen(fd, "w") as f:
                f.write(flat)
            parsed = pin.buildModelAndLegacyConstraintsFromMJCF(tmp)
            return parsed
        except RuntimeError as exc:
            raise ModelError(f"{self.path}: Pinocchio cannot parse the model ({exc})") from None
        finally:
            os.unlink(tmp)


def mujoco_to_pinocchio_qpos(qpos: npt.ArrayLike, qpos_ball: int) -> npt.NDArray[np.float64]:
    """Convert a MuJoCo qpos (w, x, y, z ball quaternion) to Pinocchio's (x, y, z, w)."""
    q = np.array(qpos, dtype=float)
    w, x, y, z = q[qpos_ball : qpos_ball + 4].copy()
    q[qpos_ball : qpos_ball + 4] = (x, y, z, w)
    return q
