"""Where and how veloce-mj writes files: atomically, and into its user cache folder.

* :func:`write_atomic`: the content goes to a hidden sibling first and replaces the target by
  a rename (atomic on POSIX within one file system), so a reader sees the old file or the new
  one, never a part. A full disk or a permission error becomes
  :class:`~veloce_mj.errors.OutputError` (exit 2) naming the file; the partial sibling is
  removed.
* :func:`cache_folder`: the one folder of every cache (compiled code, feed-forward torques,
  trajectories): ``$VELOCE_CACHE_DIR/<kind>``, else ``$XDG_CACHE_HOME/veloce-mj/<kind>``, else
  ``~/.cache/veloce-mj/<kind>``.
* The caches' files: named by a sha256 of what they depend on, with digests of inputs that
  are files (:func:`file_digest`) and of the code that computes a value
  (:func:`source_digest`: the modules' source bytes, so that an edited formula never reads a
  value the old one wrote); :func:`write_cache` writes atomically and returns False when the
  folder cannot be written (the run stays correct, uncached), then :func:`prune` keeps at most
  ``keep`` files, the oldest removed first.
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path

from veloce_mj.errors import OutputError, ScenarioError

__all__ = [
    "cache_folder",
    "file_digest",
    "library_versions",
    "prune",
    "source_digest",
    "write_atomic",
    "write_cache",
]


def _replace(path: Path, data: bytes) -> None:
    """Write ``data`` to a unique hidden sibling of ``path``, then rename it onto ``path``."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    os.close(fd)  # reopened by name: one open() for every file this package writes
    try:
        with open(tmp, "wb") as f:
            f.write(data)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def write_atomic(path: str | os.PathLike[str], data: bytes, what: str = "file") -> None:
    """Replace ``path`` by ``data`` atomically (its folder is created).

    Parameters
    ----------
    path : str or os.PathLike
        The file.
    data : bytes
        The new content.
    what : str
        What the file is, for the error message (e.g. ``"PSO checkpoint"``).

    Raises
    ------
    OutputError
        The file cannot be written (disk full, permissions, ...).
    """
    path = Path(path)
    try:
        _replace(path, data)
    except OSError as exc:
        raise OutputError(f"cannot write the {what} {path}: {exc.strerror or exc}") from None


def cache_folder(kind: str) -> Path:
    """The cache folder of ``kind`` (``"numba"``, ``"feedforward"``, ...; module docstring)."""
    if os.environ.get("VELOCE_CACHE_DIR"):
        return Path(os.environ["VELOCE_CACHE_DIR"]) / kind
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "veloce-mj" / kind


#: First bytes of a verified cache entry (:func:`write_cache`), then the sha256 of its key
#: and of its payload (32 bytes each), then the payload.
CACHE_MAGIC = b"veloce-mj cache 1\n"


def _sealed(key: str, data: bytes) -> bytes:
    key_digest = hashlib.sha256(key.encode()).digest()
    return CACHE_MAGIC + key_digest + hashlib.sha256(data).digest() + data


def write_cache(kind: str, name: str, data: bytes, keep: int, pattern: str, key: str) -> bool:
    """Write ``data`` as the entry ``name`` of the cache ``kind``, sealed with the digests
    of its key and of itself (:func:`read_cache` checks both), atomically; then keep at
    most ``keep`` files matching ``pattern`` there. False (nothing written) when the folder
    cannot be written."""
    where = cache_folder(kind)
    try:
        _replace(where / name, _sealed(key, data))
        prune(where, keep, pattern)
    except OSError:
        return False
    return True


#: Cache files already reported as damaged in this process (one note each).
_NOTED: set[Path] = set()


def read_cache(kind: str, name: str, key: str) -> bytes | None:
    """The payload of the entry ``name`` of the cache ``kind`` written under ``key``, or
    None: absent, unreadable, foreign (no seal, another key) or damaged (its bytes do not
    match their digest). A damaged or foreign file is reported once, as a one-line note on
    stderr, and is then rebuilt by the caller; it is never an error and never returned."""
    path = cache_folder(kind) / name
    try:
        raw = path.read_bytes()
    except OSError:
        return None
    n = len(CACHE_MAGIC)
    head, key_digest, digest, data = raw[:n], raw[n : n + 32], raw[n + 32 : n + 64], raw[n + 64 :]
    ok = head == CACHE_MAGIC and key_digest == hashlib.sha256(key.encode()).digest()
    if ok and hashlib.sha256(data).digest() == digest:
        return data
    if path not in _NOTED:
        _NOTED.add(path)
        import sys

        print(f"veloce: note: cache file {path} is damaged or foreign: rebuilt", file=sys.stderr)
    return None


def file_digest(path: Path) -> str:
    """sha256 (hex) of the bytes of the file ``path``."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def source_digest(*modules: str) -> str:
    """sha256 (hex) of the source of the modules and packages named ``modules`` (dotted names;
    a package's ``*.py`` files, in name order), memoized per process (the code under a running
    process does not change). A name that is not found is an error, never an empty digest: a
    digest that missed a moved module would let an edited formula read the old value."""
    import importlib.util

    paths = []
    for name in modules:
        spec = importlib.util.find_spec(name)
        if spec is None or spec.origin is None:
            raise ModuleNotFoundError(f"no module {name!r} to digest")
        origin = Path(spec.origin)
        paths.append(str(origin.parent if origin.name == "__init__.py" else origin))
    return _source_digest(tuple(paths))


@functools.lru_cache(maxsize=32)
def _source_digest(sources: tuple[str, ...]) -> str:
    h = hashlib.sha256()
    for source in map(Path, sources):
        for file in sorted(source.glob("*.py")) if source.is_dir() else [source]:
            h.update(file.name.encode() + b"\0")
            h.update(file_digest(file).encode())
    return h.hexdigest()


@functools.lru_cache(maxsize=1)
def library_versions() -> str:
    """The versions of the libraries the cached values come from: MuJoCo's and numpy's
    (imported by every run), and Pinocchio's installed build, identified by the size and
    modification time of its compiled module, found without importing it (a cache hit must
    not pay Pinocchio's import, nor that of ``importlib.metadata``)."""
    import importlib.util

    import mujoco
    import numpy

    pin = "absent"
    spec = importlib.util.find_spec("pinocchio")
    if spec is not None and spec.origin:
        builds = sorted(Path(spec.origin).parent.glob("pinocchio_pywrap*"))
        pin = ",".join(f"{p.name}:{p.stat().st_size}:{p.stat().st_mtime_ns}" for p in builds)
    return f"mujoco {mujoco.__version__}; numpy {numpy.__version__}; pinocchio {pin}"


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


def read_toml(path: Path, what: str) -> tuple[str, dict[str, object]]:
    """Read a TOML document: its text and its table, every failure one
    :class:`~veloce_mj.errors.ScenarioError` naming the file.

    A UTF-8 byte-order mark (as Windows editors write it) is accepted; a document nested
    too deeply for the parser (thousands of levels) is refused like a syntax error.

    Parameters
    ----------
    path : Path
        The file.
    what : str
        What the file is, for the messages ("scenario file", "campaign spec").

    Returns
    -------
    text : str
        The file's text, without a byte-order mark.
    table : dict
        The parsed document.

    Raises
    ------
    ScenarioError
        Missing or unreadable file, not UTF-8, TOML syntax error or too deep a nesting.
    """
    import tomllib

    try:
        text = path.read_text(encoding="utf-8-sig")
    except FileNotFoundError:
        raise ScenarioError(f"{path}: {what} not found") from None
    except OSError as exc:
        raise ScenarioError(f"{path}: cannot read {what} ({exc.strerror})") from None
    except UnicodeDecodeError as exc:
        raise ScenarioError(
            f"{path}: not a TOML text file (byte {exc.start} is not UTF-8)"
        ) from None
    try:
        return text, tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{path}: TOML syntax error: {exc}") from None
    except RecursionError:
        raise ScenarioError(f"{path}: TOML syntax error: nested too deeply") from None


def ensure_writable(folder: Path) -> None:
    """Create ``folder`` and check that a file can be written there, before any work.

    Raises
    ------
    OutputError
        The folder cannot be created or written, naming it and the cause.
    """
    try:
        folder.mkdir(parents=True, exist_ok=True)
        probe = folder / ".veloce_write_test"
        probe.write_bytes(b"0" * 4096)
        probe.unlink()
    except OSError as exc:
        raise OutputError(
            f"cannot write to output folder {folder}: {exc.strerror or exc}"
        ) from None


@contextlib.contextmanager
def folder_lock(folder: Path) -> Iterator[None]:
    """Hold ``folder`` (made and probed by :func:`ensure_writable`) for one writer: an
    exclusive, non-blocking lock on the folder itself, released when the block ends or the
    process does (a kill included). A second command writing into the same folder meanwhile
    is refused, so two runs never interleave their files (two ``veloce run --out X`` at once
    corrupted X/run.mcap). Where the platform has no ``fcntl`` (Windows), or the filesystem
    no locks, nothing is locked.

    Parameters
    ----------
    folder : Path
        The output folder.

    Raises
    ------
    OutputError
        The folder cannot be created or written, or another command holds it.

    Notes
    -----
    A folder the block made is removed again when the block ends in an error while the
    folder is still empty (a refused input leaves no empty folder behind). Only the lock's
    holder removes it, before it lets go: a command refused the lock never touches the
    folder (it would remove, from under the holder, the folder the holder had just made),
    and a lock taken on a folder removed meanwhile is taken again on the folder that now has
    the name. A process forked inside the block does not hold the lock: the folder is
    free once this process ends, whatever its children do.
    """
    made = not folder.exists()
    with _locked(folder):
        try:
            yield
        except BaseException:
            if made:
                with contextlib.suppress(OSError):  # not empty (outputs kept), or gone
                    folder.rmdir()
            raise


#: How many times :func:`_locked` takes the lock again on a folder removed meanwhile.
_LOCK_TRIES = 20

#: The descriptors holding this process's folder locks. A forked child closes its copies
#: at once (:func:`_forget_held_locks`): a lock lives as long as any descriptor of it, so
#: a child that outlives its parent (a worker of a pool, orphaned by a kill) would keep
#: the folder refused to every later command.
_HELD: set[int] = set()


def _forget_held_locks() -> None:
    """In a forked child: close the copies of the parent's lock descriptors (the parent's
    own keep the locks)."""
    for fd in _HELD:
        with contextlib.suppress(OSError):
            os.close(fd)
    _HELD.clear()


if hasattr(os, "register_at_fork"):  # POSIX
    os.register_at_fork(after_in_child=_forget_held_locks)


@contextlib.contextmanager
def _locked(folder: Path) -> Iterator[None]:
    """The exclusive lock of :func:`folder_lock`, on the folder that has the name while
    the lock is held."""
    try:
        import fcntl  # noqa: F401 - only where the platform has it
    except ImportError:  # pragma: no cover - Windows
        ensure_writable(folder)
        yield
        return
    for _ in range(_LOCK_TRIES):
        ensure_writable(folder)
        fd = _lock_folder(folder)
        if fd is None:  # removed between the probe and the lock: make it again
            continue
        _HELD.add(fd)
        try:
            yield
            return
        finally:
            if fd in _HELD:  # (a forked child closed its copy at the fork)
                _HELD.discard(fd)
                os.close(fd)  # releases the lock
    raise OutputError(f"cannot hold output folder {folder}: it is removed again and again")


def _lock_folder(folder: Path) -> int | None:
    """An open descriptor of ``folder`` holding its exclusive lock, or None when the name
    no longer leads to the folder locked (its holder removed it meanwhile)."""
    import fcntl

    try:
        fd = os.open(folder, os.O_RDONLY)
    except FileNotFoundError:
        return None
    except OSError as exc:
        raise OutputError(
            f"cannot write to output folder {folder}: {exc.strerror or exc}"
        ) from None
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        os.close(fd)
        raise OutputError(
            f"another veloce command is writing into {folder}: wait for it to end, or "
            "give another --out"
        ) from None
    except OSError:  # a filesystem without locks (ENOLCK, some network mounts): unheld
        pass
    if _same_folder(fd, folder):
        return fd
    os.close(fd)
    return None


def _same_folder(fd: int, folder: Path) -> bool:
    """Whether ``folder`` still names the directory open as ``fd``."""
    try:
        named = os.stat(folder)
    except FileNotFoundError:
        return False
    held = os.fstat(fd)
    return (named.st_dev, named.st_ino) == (held.st_dev, held.st_ino)
