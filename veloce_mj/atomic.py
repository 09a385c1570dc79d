"""Files written atomically: a fault never leaves a 0-byte or half-written output.

The content goes to a hidden sibling first and replaces the target by a rename (atomic on
POSIX within one file system), so a reader sees the old file or the new one, never a part.
A full disk or a permission error becomes :class:`~veloce_mj.errors.OutputError` (exit 2)
naming the file, and the partial sibling is removed.
"""

from __future__ import annotations

import os
from pathlib import Path

from veloce_mj.errors import OutputError


def write_atomic(path: str | os.PathLike[str], data: bytes, what: str = "file") -> None:
    """Replace ``path`` by ``data`` atomically (its folder is created).

    Args:
        path: the file.
        data: the new content.
        what: what the file is, for the error message (e.g. ``"PSO checkpoint"``).

    Raises:
        OutputError: the file cannot be written (disk full, permissions, ...).
    """
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        with open(tmp, "wb") as f:
            f.write(data)
        os.replace(tmp, path)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise OutputError(f"cannot write the {what} {path}: {exc.strerror or exc}") from None
