"""The finished runs of a report, kept in its folder as they finish (``veloce report
--resume``).

Each run's result (its status, indices and returned arrays) is written to
``<report folder>/cells/<name>.npz`` the moment the run ends (atomically: a file there is
whole), so an interrupted report keeps every run it finished. The file holds, besides the
result, a SHA-256 of what the result depends on: the task itself (its scenario file's text,
overrides, controller, keep list, label) and the code (every ``*.py`` of ``veloce_mj``, and
the source folder of the task's controller: the shipped controllers', or a plug-in's).
``--resume`` takes a stored result only when that digest matches the task it would run now;
anything else (another option, an edited scenario or law, a damaged or foreign file) is run
again, so a resumed report is the report a fresh one would give. Runs that ended in
``"error"`` or ``"interrupted"`` are never kept. A report started without ``--resume``
clears the folder's cells first.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import inspect
import io
import json
import shutil
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from veloce_mj import files

#: The cells' folder inside a report's folder.
FOLDER = "cells"
#: Statuses whose results are kept (a failed or interrupted run is run again).
KEPT = frozenset({"completed", "diverged"})


def _folder_digest(folder: Path, pattern: str) -> str:
    h = hashlib.sha256()
    for path in sorted(folder.glob(pattern)):
        h.update(path.relative_to(folder).as_posix().encode() + b"\0")
        h.update(files.file_digest(path).encode())
    return h.hexdigest()


@functools.lru_cache(maxsize=1)
def code_digest() -> str:
    """SHA-256 of every ``*.py`` file of the package."""
    from veloce_mj.resources import package_dir

    return _folder_digest(package_dir(), "**/*.py")


@functools.lru_cache(maxsize=64)
def controller_digest(name: str) -> str:
    """SHA-256 of the source folder of the registered controller ``name`` (its ``*.py``: the
    shipped controllers', or a plug-in's folder), so an edited law is a changed task."""
    from veloce_mj.control import controller as ctl

    ctl.load_plugins()
    source = inspect.getsourcefile(ctl.REGISTRY[name]) if name in ctl.REGISTRY else None
    return _folder_digest(Path(source).parent, "*.py") if source else "unknown"


def task_digest(task: Any) -> str:
    """SHA-256 of what a task's result depends on (module docstring)."""
    from veloce_mj.engine import scenario as sc
    from veloce_mj.resources import scenario_file

    fields = dataclasses.asdict(task)
    fields.pop("plots", None)  # where its figures go, not what it computes
    path = scenario_file(task.scenario)
    text = path.read_bytes().decode("utf-8", "surrogateescape")
    name = task.controller["name"] if task.controller else sc.load(path)["controller"]["name"]
    parts = [fields, text, code_digest(), controller_digest(name)]
    document = json.dumps(parts, sort_keys=True, default=str)
    return hashlib.sha256(document.encode("utf-8", "surrogateescape")).hexdigest()


def _file_name(key: str) -> str:
    return hashlib.sha256(key.encode()).hexdigest()[:32] + ".npz"


class CellStore:
    """The cells of one report folder.

    Parameters
    ----------
    report_folder : Path
        The report's output folder (the cells go to its ``cells`` folder).
    resume : bool
        Keep the stored cells (``--resume``); otherwise they are cleared.
    """

    def __init__(self, report_folder: Path, resume: bool) -> None:
        self.folder = Path(report_folder) / FOLDER
        if not resume:
            shutil.rmtree(self.folder, ignore_errors=True)
        self._digests: dict[str, str] = {}

    def _digest(self, task: Any) -> str:
        if task.key not in self._digests:
            self._digests[task.key] = task_digest(task)
        return self._digests[task.key]

    def save(self, task: Any, result: Any) -> None:
        """Keep a finished run's result (only :data:`KEPT` statuses)."""
        if result.get("status") not in KEPT:
            return
        meta = {k: v for k, v in result.items() if k != "arrays"}
        arrays = dict(result.get("arrays", {}))
        entries: dict[str, Any] = {
            "__meta__": np.array(json.dumps(meta)),
            "__digest__": np.array(self._digest(task)),
            **{f"a_{name}": np.asarray(value) for name, value in arrays.items()},
        }
        buffer = io.BytesIO()
        np.savez(buffer, **entries)
        files.write_atomic(self.folder / _file_name(task.key), buffer.getvalue(), "report cell")

    def load(self, tasks: Sequence[Any]) -> dict[str, Any]:
        """The stored results of ``tasks`` whose digest matches (key -> result)."""
        out: dict[str, Any] = {}
        if not self.folder.is_dir():
            return out
        for task in tasks:
            result = self._read(task)
            if result is not None:
                out[task.key] = result
        return out

    def _read(self, task: Any) -> dict[str, Any] | None:
        path = self.folder / _file_name(task.key)
        if not path.is_file():
            return None
        try:
            with np.load(path, allow_pickle=False) as data:
                if str(data["__digest__"]) != self._digest(task):
                    return None
                meta: dict[str, Any] = json.loads(str(data["__meta__"]))
                arrays = {k[2:]: np.array(data[k]) for k in data.files if k.startswith("a_")}
        except Exception:  # noqa: BLE001 - damaged or foreign: run again
            return None
        if meta.get("key") != task.key or meta.get("status") not in KEPT:
            return None
        if arrays:
            meta["arrays"] = arrays
        return meta
