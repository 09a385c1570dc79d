"""The user cache folder of veloce-mj's precomputations, and how files get into it.

A run's precomputations that are pure functions of their inputs (the feed-forward torques,
:mod:`veloce_mj.feedforward_cache`; the desired trajectory, :mod:`veloce_mj.trajectory_cache`)
are kept in files named by a sha256 of those inputs, so that a later process reads them
instead of computing them. This module holds what the caches share:

* the folder (:func:`folder`): ``$VELOCE_CACHE_DIR/<kind>``, else
  ``$XDG_CACHE_HOME/veloce-mj/<kind>``, else ``~/.cache/veloce-mj/<kind>``;
* digests of inputs that are files (:func:`file_digest`: a model file's bytes) and of the
  code that computes a value (:func:`source_digest`: the modules' source bytes, so that an
  edited formula never reads a value the old one wrote);
* :func:`write`: atomic (temporary file, then rename: a reader sees the old file or the
  new one), False when the folder cannot be written (the run stays correct, uncached),
  then :func:`prune` (at most ``keep`` files, the oldest removed first).
"""

from __future__ import annotations

import functools
import hashlib
import os
import tempfile
from pathlib import Path

__all__ = ["file_digest", "folder", "library_versions", "prune", "source_digest", "write"]


def folder(kind: str) -> Path:
    """The cache folder of ``kind`` (module docstring)."""
    if os.environ.get("VELOCE_CACHE_DIR"):
        return Path(os.environ["VELOCE_CACHE_DIR"]) / kind
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "veloce-mj" / kind


def file_digest(path: Path) -> str:
    """sha256 (hex) of the bytes of the file ``path``."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def source_digest(*sources: Path) -> str:
    """sha256 (hex) of the code at ``sources`` (files, or folders: their ``*.py`` files, in
    name order), memoized per process (the code under a running process does not change)."""
    return _source_digest(tuple(str(p) for p in sources))


@functools.lru_cache(maxsize=32)
def _source_digest(sources: tuple[str, ...]) -> str:
    h = hashlib.sha256()
    for source in map(Path, sources):
        files = sorted(source.glob("*.py")) if source.is_dir() else [source]
        for file in files:
            h.update(file.name.encode() + b"\0")
            h.update((file_digest(file) if file.is_file() else "").encode())
    return h.hexdigest()


@functools.lru_cache(maxsize=1)
def library_versions() -> str:
    """The versions of the libraries the cached values come from: MuJoCo's and numpy's
    (imported by every run), and Pinocchio's installed build, identified by the size and
    modification time of its compiled module, found without importing it (a cache hit must
    not pay Pinocchio's import; ``importlib.metadata`` alone costs 60 ms)."""
    import importlib.util

    import mujoco
    import numpy

    pin = "absent"
    spec = importlib.util.find_spec("pinocchio")
    if spec is not None and spec.origin:
        builds = sorted(Path(spec.origin).parent.glob("pinocchio_pywrap*"))
        pin = ",".join(f"{p.name}:{p.stat().st_size}:{p.stat().st_mtime_ns}" for p in builds)
    return f"mujoco {mujoco.__version__}; numpy {numpy.__version__}; pinocchio {pin}"


def write(kind: str, name: str, data: bytes, keep: int, pattern: str) -> bool:
    """Write ``data`` as the file ``name`` of the cache ``kind`` atomically, then keep at
    most ``keep`` files matching ``pattern`` there; False (nothing written) when the folder
    cannot be written."""
    where = folder(kind)
    try:
        where.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=where, prefix=".tmp-", suffix=".part")  # not pruned
        try:
            with os.fdopen(fd, "wb") as f:
                f.write(data)
            os.replace(tmp, where / name)
        finally:
            if os.path.exists(tmp):
                os.unlink(tmp)
        prune(where, keep, pattern)
    except OSError:
        return False
    return True


def prune(where: Path, keep: int, pattern: str) -> None:
    """Remove the oldest files matching ``pattern`` in ``where`` beyond ``keep`` (a file
    being read stays readable)."""
    files = []
    for p in where.glob(pattern):
        try:
            files.append((p.stat().st_mtime, p))
        except FileNotFoundError:  # removed by another process meanwhile
            pass
    for _, old in sorted(files)[: max(len(files) - keep, 0)]:
        old.unlink(missing_ok=True)
