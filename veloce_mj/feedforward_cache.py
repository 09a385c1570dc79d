"""On-disk cache of feed-forward torques, so a second run of a scenario skips the precompute.

The feed-forward M(q_d) q_ddot_d + C(q_d, q_dot_d) q_dot_d + G(q_d) (N m, (n, 4)) along a
desired trajectory costs ~0.9 s with Pinocchio for 10.5 s at 1 kHz, every process. It is a
pure function of

* the model file's bytes (sha256; the nominal model the controller believes),
* the robot parameters (their repr),
* the feed-forward model name (``pinocchio``, ``analytical``, ...),
* the trajectory's sample times, q_d, q_dot_d, q_ddot_d and X_d (bytes),
* the interpolation grid and the project version,

so its file is named by a sha256 of all of them: a change in any gives another name (the
old file is never read again). Files live in the user cache folder
(:func:`cache_folder`: ``$VELOCE_CACHE_DIR/feedforward``, else
``$XDG_CACHE_HOME/veloce-mj/feedforward``, else ``~/.cache/veloce-mj/feedforward``), are
written atomically (temporary file, then rename), and are read with ``allow_pickle=False``;
a file that cannot be read or has the wrong shape is ignored and rebuilt; a folder that
cannot be written leaves the run uncached, silently (the result is the same). At most
:data:`MAX_FILES` files are kept, the oldest removed first.
"""

from __future__ import annotations

import hashlib
import os
import tempfile
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:
    from veloce_mj.params import VeloceParams
    from veloce_mj.trajectory import Trajectory


def cache_folder() -> Path:
    """The folder of the feed-forward cache files."""
    if os.environ.get("VELOCE_CACHE_DIR"):
        return Path(os.environ["VELOCE_CACHE_DIR"]) / "feedforward"
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "veloce-mj" / "feedforward"


def _file_digest(path: Path | None) -> str:
    if path is None:
        return "shipped"
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def cache_key(
    model_path: Path | None,
    params: VeloceParams,
    model_name: str,
    traj: Trajectory,
    grid: float,
) -> str:
    """The sha256 (hex) naming the feed-forward of these inputs (module docstring)."""
    from veloce_mj import __version__

    h = hashlib.sha256()
    for part in (_file_digest(model_path), repr(params), model_name, repr(grid), __version__):
        h.update(part.encode())
        h.update(b"\0")
    for a in (traj.t, traj.q, traj.q_dot, traj.q_ddot, traj.X):
        arr = np.ascontiguousarray(a, dtype=np.float64)
        h.update(repr(arr.shape).encode())
        h.update(arr.tobytes())
    return h.hexdigest()


def load(key: str, n: int) -> NDArray[np.float64] | None:
    """The cached feed-forward (n, 4) of ``key``, or None (absent, unreadable, wrong shape)."""
    path = cache_folder() / f"{key}.npy"
    try:
        arr = np.load(path, allow_pickle=False)
    except (OSError, ValueError, EOFError):
        return None
    if arr.shape != (n, 4) or arr.dtype != np.float64 or not np.isfinite(arr).all():
        return None
    return np.asarray(arr, dtype=np.float64)


def store(key: str, ff: NDArray[np.float64]) -> bool:
    """Write ``ff`` under ``key`` atomically; False (and nothing written) when the folder
    cannot be written."""
    folder = cache_folder()
    try:
        folder.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=folder, prefix=".ff-", suffix=".npy")
        try:
            with os.fdopen(fd, "wb") as f:
                np.save(f, np.ascontiguousarray(ff, dtype=np.float64), allow_pickle=False)
            os.replace(tmp, folder / f"{key}.npy")
        finally:
            if os.path.exists(tmp):
                os.unlink(tmp)
        prune(folder)
    except OSError:
        return False
    return True


#: Most files the cache keeps (the oldest by modification time go first): 10.5 s at 1 kHz
#: is 336 kB, so the cache stays below ~100 MB for the shipped scenarios' sizes.
MAX_FILES = 256


def prune(folder: Path, keep: int = MAX_FILES) -> None:
    """Remove the oldest cache files beyond ``keep`` (a file being read stays readable)."""
    files = sorted(folder.glob("*.npy"), key=lambda p: p.stat().st_mtime)
    for old in files[: max(len(files) - keep, 0)]:
        old.unlink(missing_ok=True)
