"""On-disk cache of feed-forward torques, so a second run of a scenario skips the precompute.

The feed-forward M(q_d) q_ddot_d + C(q_d, q_dot_d) q_dot_d + G(q_d) (N m, (n, 4)) along a
desired trajectory is paid by every process (the Pinocchio precompute, timed by
``veloce bench``: ``docs/performance.md``). It is a pure function of

* the model file's bytes (sha256; the nominal model the controller believes),
* the robot parameters (their repr),
* the feed-forward model name (``pinocchio``, ``analytical``, ...),
* the trajectory's sample times, q_d, q_dot_d, q_ddot_d and X_d (bytes),
* the interpolation grid, the project version, the code that computes it (the source of
  ``veloce_mj/dynamics/`` (the identified model included), the kinematics, the parameters, the model
  wrapper and ``simulation.py``, where the feed-forward is interpolated) and the versions of
  MuJoCo, numpy and Pinocchio (:func:`veloce_mj.files.library_versions`),

so its file is named by a sha256 of all of them: a change in any gives another name (the
old file is never read again). Files live in the user cache folder
(:func:`cache_folder`: ``$VELOCE_CACHE_DIR/feedforward``, else
``$XDG_CACHE_HOME/veloce-mj/feedforward``, else ``~/.cache/veloce-mj/feedforward``;
:mod:`veloce_mj.files`), are written atomically (temporary file, then rename), and are
read with ``allow_pickle=False``; every file is sealed with the sha256 of its key and of
its bytes (:func:`veloce_mj.files.write_cache`), so a flipped bit, a truncated or foreign
file, or one that cannot be read or has the wrong shape is ignored (a one-line note) and
rebuilt, never returned; a folder that
cannot be written leaves the run uncached, silently (the result is the same). At most
:data:`MAX_FILES` files are kept, the oldest removed first.
"""

from __future__ import annotations

import hashlib
import io
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from veloce_mj import files

if TYPE_CHECKING:
    from veloce_mj.robot.params import VeloceParams
    from veloce_mj.trajectory import Trajectory


def cache_folder() -> Path:
    """The folder of the feed-forward cache files."""
    return files.cache_folder("feedforward")


def _file_digest(path: Path | None) -> str:
    return "shipped" if path is None else files.file_digest(path)


def code_digest() -> str:
    """Digest of the code the feed-forward comes from (module docstring)."""
    return files.source_digest(
        "veloce_mj.dynamics",
        "veloce_mj.robot.kinematics",
        "veloce_mj.robot.params",
        "veloce_mj.robot.model",
        "veloce_mj.engine.simulation",
    )


def cache_key(
    model_path: Path | None,
    params: VeloceParams,
    model_name: str,
    traj: Trajectory,
    grid: float,
) -> str:
    """The sha256 (hex) naming the feed-forward of these inputs (module docstring)."""
    from veloce_mj.resources import version

    h = hashlib.sha256()
    parts = (_file_digest(model_path), repr(params), model_name, repr(grid), version())
    for part in (*parts, code_digest(), files.library_versions()):
        h.update(part.encode())
        h.update(b"\0")
    for a in (traj.t, traj.q, traj.q_dot, traj.q_ddot, traj.X):
        arr = np.ascontiguousarray(a, dtype=np.float64)
        h.update(repr(arr.shape).encode())
        h.update(arr.tobytes())
    return h.hexdigest()


def load(key: str, n: int) -> NDArray[np.float64] | None:
    """The cached feed-forward (n, 4) of ``key``, or None (absent, unreadable, damaged,
    foreign, wrong shape: :func:`veloce_mj.files.read_cache` checks the entry's digests)."""
    data = files.read_cache("feedforward", f"{key}.npy", key)
    if data is None:
        return None
    try:
        arr = np.load(io.BytesIO(data), allow_pickle=False)
    except Exception:  # noqa: BLE001 - a sealed entry that numpy cannot read is a miss too
        return None
    if arr.shape != (n, 4) or arr.dtype != np.float64 or not np.isfinite(arr).all():
        return None
    return np.asarray(arr, dtype=np.float64)


def store(key: str, ff: NDArray[np.float64]) -> bool:
    """Write ``ff`` under ``key`` atomically; False (and nothing written) when the folder
    cannot be written."""
    buffer = io.BytesIO()
    np.save(buffer, np.ascontiguousarray(ff, dtype=np.float64), allow_pickle=False)
    data = buffer.getvalue()
    return files.write_cache("feedforward", f"{key}.npy", data, MAX_FILES, "*.npy", key)


#: Most files the cache keeps (the oldest by modification time go first): 10.5 s at 1 kHz
#: is 336 kB, so the cache stays below ~100 MB for the shipped scenarios' sizes.
MAX_FILES = 256


def prune(folder: Path, keep: int = MAX_FILES) -> None:
    """Remove the oldest cache files beyond ``keep`` (a file being read stays readable)."""
    files.prune(folder, keep, "*.npy")
