"""The manifest of a run's folder: what was written there, written last.

``manifest.json`` lists every file a run's outputs left in the folder (``metrics.json``,
``results.npz``, the plots, ``run.mcap``), each with its size (bytes) and SHA-256, with the
run's status and the time it was written. It is written atomically after every other
output (:func:`write_manifest`, called by :func:`~veloce_mj.outputs.run_files.write_outputs`),
so a folder whose manifest is missing was not finished, and a file whose bytes no longer
match its entry changed after the run (edited, copied over from another run, damaged).
``veloce replay``, ``veloce identify`` and ``veloce render`` read a log and warn, in one
line, when its folder's manifest says otherwise (:func:`manifest_warning`); they still
read it (the log's own checksums decide whether it can be read).
"""

from __future__ import annotations

import datetime as _dt
import json
from pathlib import Path
from typing import Any

from veloce_mj import files

#: The manifest's file name.
MANIFEST = "manifest.json"
#: Its format version.
FORMAT = 1
#: Files of a folder that are not outputs (the folder's write probe).
_NOT_OUTPUTS = frozenset({MANIFEST, ".veloce_write_test"})


def _entry(path: Path) -> dict[str, Any]:
    return {"bytes": path.stat().st_size, "sha256": files.file_digest(path)}


def write_manifest(folder: Path, status: str, since_ns: int = 0) -> Path:
    """Write ``folder/manifest.json`` over the files of the folder (recursively) written
    since ``since_ns``, last.

    Parameters
    ----------
    folder : Path
        The run's output folder.
    status : str
        The run's status ("completed", "diverged", "interrupted", ...).
    since_ns : int
        Files last modified before this time (``time.time_ns()``) are left out: an older
        run's files in the same folder are not this run's outputs.

    Returns
    -------
    Path
        The manifest.
    """
    outputs = sorted(
        p
        for p in folder.rglob("*")
        if p.is_file()
        and p.name not in _NOT_OUTPUTS
        and not p.name.endswith(".tmp")
        and p.stat().st_mtime_ns >= since_ns
    )
    document = {
        "format": FORMAT,
        "status": status,
        "written_at": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
        "files": {p.relative_to(folder).as_posix(): _entry(p) for p in outputs},
    }
    path = folder / MANIFEST
    files.write_atomic(path, (json.dumps(document, indent=2) + "\n").encode(), "manifest")
    return path


def manifest_warning(path: str | Path) -> str | None:
    """What the manifest of ``path``'s folder says against the file, if anything.

    Parameters
    ----------
    path : str or Path
        A file read from a run's folder (its log).

    Returns
    -------
    str or None
        One line naming the file and the difference (not listed, another size or digest,
        an unreadable manifest), or None when the folder has no manifest or the file
        matches its entry.
    """
    path = Path(path)
    manifest = path.parent / MANIFEST
    if not manifest.is_file():
        return None
    try:
        listed = json.loads(manifest.read_text(encoding="utf-8"))["files"]
        entry = listed.get(path.name)
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        return f"{manifest} cannot be read: {path} is not checked against it"
    if entry is None:
        return f"{path} is not in its folder's {MANIFEST}: it was not written by that run"
    try:
        now = _entry(path)
    except OSError:  # the reader reports the file itself
        return None
    if now != {"bytes": entry.get("bytes"), "sha256": entry.get("sha256")}:
        return (
            f"{path} does not match its folder's {MANIFEST} ({now['bytes']} bytes now, "
            f"{entry.get('bytes')} written): it changed after the run"
        )
    return None


def warn_if_changed(*paths: str | Path | None) -> None:
    """Print :func:`manifest_warning`'s line for each log given, on stderr
    (``veloce: warning: ...``); None entries are skipped."""
    import sys

    for path in paths:
        if path is None:
            continue
        warning = manifest_warning(path)
        if warning is not None:
            print(f"veloce: warning: {warning}", file=sys.stderr)
