"""Checkpoint files of a gain search: the atomic rewrite, the CMA-ES state, the tuning sidecar.

* :func:`write_atomic` rewrites a checkpoint through a temporary file and ``os.replace``, so
  a crash mid-write leaves the previous checkpoint intact (used by the PSO's JSON and the
  CMA-ES pickle alike).
* The CMA-ES checkpoint is a pickle of the search state (the ``cma`` strategy object, the
  bounds, the best so far): :func:`save_cma_state`, :func:`load_cma_state`. Load only files
  you wrote (a pickle can run code).
* The tuning writes, next to the checkpoint, a ``<checkpoint>.meta.json`` sidecar with what
  the checkpoint does not hold: method, scenario, parameters, bounds, duration, overrides,
  weights, seed, starting values and their J (:func:`meta_path`, :func:`read_meta`,
  :func:`write_meta`); a resume takes its settings from there and refuses different ones.
"""

from __future__ import annotations

import json
import pickle
from pathlib import Path
from typing import Any

from veloce_mj.errors import ParameterError
from veloce_mj.files import write_atomic


def default_checkpoint(out_dir: Path, method: str) -> Path:
    """The checkpoint of a tuning in ``out_dir``: ``checkpoint.json``, ``.pkl`` for CMA-ES."""
    return out_dir / ("checkpoint.pkl" if method == "cma" else "checkpoint.json")


# --------------------------------------------------------------------------- CMA-ES state


def save_cma_state(path: Path, state: dict[str, Any]) -> None:
    """Pickle a CMA-ES search state to ``path`` atomically."""
    write_atomic(path, pickle.dumps(state), "CMA-ES checkpoint")


def load_cma_state(path: Path) -> dict[str, Any]:
    """The CMA-ES search state stored in ``path``.

    Raises
    ------
    ParameterError
        The file cannot be read or is not a CMA-ES checkpoint.
    """
    try:
        state = pickle.loads(path.read_bytes())
    except (OSError, pickle.UnpicklingError, EOFError, ImportError, AttributeError) as exc:
        raise ParameterError(f"cannot read the CMA-ES checkpoint {path}: {exc}") from exc
    if not isinstance(state, dict) or state.get("method") != "cma":
        raise ParameterError(f"{path} is not a CMA-ES checkpoint")
    return state


# --------------------------------------------------------------------------- tuning sidecar


def meta_path(checkpoint: Path) -> Path:
    """The metadata sidecar of a checkpoint: ``<checkpoint>.meta.json``."""
    return checkpoint.with_name(checkpoint.name + ".meta.json")


def read_meta(checkpoint: Path, method: str) -> dict[str, Any]:
    """The sidecar of an existing checkpoint, checked to be of ``method``.

    Raises
    ------
    ParameterError
        No checkpoint, an unreadable sidecar, or one made with another method.
    """
    if not checkpoint.exists():
        raise ParameterError(f"--resume: checkpoint {checkpoint} not found")
    meta_file = meta_path(checkpoint)
    try:
        meta: dict[str, Any] = json.loads(meta_file.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise ParameterError(f"--resume: cannot read {meta_file}: {exc}") from None
    if meta.get("method") != method:
        raise ParameterError(
            f"--resume: the checkpoint was made with --method {meta.get('method')}, not {method}"
        )
    return meta


def write_meta(checkpoint: Path, meta: dict[str, Any]) -> None:
    """Write the sidecar of ``checkpoint`` (indented JSON)."""
    data = (json.dumps(meta, indent=2) + "\n").encode()
    write_atomic(meta_path(checkpoint), data, "checkpoint metadata")  # OutputError, one line


def iterations_done(checkpoint: Path, method: str) -> int:
    """Iterations a checkpoint of ``method`` ("pso" or "cma") holds."""
    if method == "pso":
        from veloce_mj.design.tuning import pso

        return pso.load_checkpoint(checkpoint).n_iterations
    return int(load_cma_state(checkpoint)["iteration"])


def stored_pso_config(checkpoint: Path) -> dict[str, Any]:
    """The PSO settings a PSO checkpoint was made with (``PSOConfig`` fields)."""
    config: dict[str, Any] = json.loads(checkpoint.read_text())["config"]
    return config
