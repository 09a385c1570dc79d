"""On-disk cache of desired trajectories, so a second run of a scenario skips sampling it.

A scenario's desired trajectory (:func:`veloce_mj.trajectory.point_to_point`: the quintic
Cartesian profile, inverse kinematics, joint rates and the singularity check at every
control tick) is paid by every process (timed by ``veloce bench``: ``docs/performance.md``).
It is a pure function of

* the waypoints (m, 4) m, the move period s, the sample period s, the duration s,
* the robot parameters (their repr) and the singularity margin,
* the project version, the code that computes it (the source of ``trajectory.py``,
  ``kinematics.py``, ``params.py``) and the library versions
  (:func:`veloce_mj.files.library_versions`: numpy's linear algebra among them),

so its file is named by a sha256 of all of them (:mod:`veloce_mj.files`: the folder
``$VELOCE_CACHE_DIR/trajectory`` or the user cache, atomic writes, at most
:data:`MAX_FILES` files). Only trajectories that were computed without error are stored (a
waypoint out of reach is reported by the computation, every time). A file that cannot be
read, lacks a field or has inconsistent shapes is ignored and rebuilt; a folder that cannot
be written leaves runs uncached (the result is the same).
"""

from __future__ import annotations

import hashlib
import io
from dataclasses import fields
from typing import TYPE_CHECKING, Any

import numpy as np

from veloce_mj import files

if TYPE_CHECKING:
    from veloce_mj.robot.params import VeloceParams
    from veloce_mj.trajectory import Trajectory

#: Most files kept (10.5 s at 1 kHz is 2.4 MB, 42 001 samples 9.4 MB; the oldest go first).
MAX_FILES = 32
_KIND = "trajectory"


def code_digest() -> str:
    """Digest of the code the trajectory comes from (module docstring)."""
    return files.source_digest(
        "veloce_mj.trajectory", "veloce_mj.robot.kinematics", "veloce_mj.robot.params"
    )


def cache_key(
    points: np.ndarray,
    period: float,
    dt: float,
    duration: float | None,
    params: VeloceParams,
    min_det_jx: float,
) -> str:
    """The sha256 (hex) naming the trajectory of these inputs (module docstring)."""
    from veloce_mj.resources import version

    pts = np.ascontiguousarray(points, dtype=np.float64)
    h = hashlib.sha256()
    parts = (repr(pts.shape), repr((float(period), float(dt), duration, float(min_det_jx))))
    for part in (*parts, repr(params), version(), code_digest(), files.library_versions()):
        h.update(part.encode() + b"\0")
    h.update(pts.tobytes())
    return h.hexdigest()


def load(key: str) -> Trajectory | None:
    """The cached trajectory of ``key``, or None (absent, unreadable, inconsistent)."""
    from veloce_mj.trajectory import Trajectory

    sealed = files.read_cache(_KIND, f"{key}.npz", key)  # digests checked
    if sealed is None:
        return None
    try:
        with np.load(io.BytesIO(sealed), allow_pickle=False) as data:
            arrays = {f.name: data[f.name] for f in fields(Trajectory)}
    except Exception:  # noqa: BLE001 - a sealed entry that numpy cannot read is a miss too
        return None
    n = arrays["t"].shape
    series = ("X", "X_dot", "X_ddot", "q", "q_dot", "q_ddot")
    if len(n) != 1 or any(arrays[k].shape != (n[0], 4) for k in series):
        return None
    if arrays["period"].shape != () or not all(np.isfinite(a).all() for a in arrays.values()):
        return None
    period = float(arrays.pop("period"))
    return Trajectory(
        **{k: np.asarray(v, dtype=np.float64) for k, v in arrays.items()}, period=period
    )


def store(key: str, traj: Trajectory) -> bool:
    """Write ``traj`` under ``key`` atomically; False when the folder cannot be written."""
    buffer = io.BytesIO()
    arrays: dict[str, Any] = {f.name: np.asarray(getattr(traj, f.name)) for f in fields(traj)}
    np.savez(buffer, **arrays)
    return files.write_cache(_KIND, f"{key}.npz", buffer.getvalue(), MAX_FILES, "*.npz", key)
