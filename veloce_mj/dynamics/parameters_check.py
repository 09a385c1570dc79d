"""The engine's side of ``feedforward_model = "identified"``: the parameters file, checked.

The scenario names the file (``[controller] feedforward_params``, a path relative to the
working directory, like ``[output] dir``). Before any feed-forward is computed or read from
the cache the engine calls :func:`checked_parameters_digest`: the file must be a parameters
file of ``veloce identify`` (:mod:`~veloce_mj.dynamics.identified_parameters`) for this
model (same sha256, same standard-parameter count), else the run stops before it starts
(exit 2). Its content hash then names the model in the feed-forward caches, so an edited or
re-identified file never reuses a stale feed-forward.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

from veloce_mj.dynamics import identified_parameters as parameters_file
from veloce_mj.errors import ParameterError


def standard_parameter_count(model_path: str | Path) -> int:
    """10 per moving body (a body with at least one joint) of the MJCF, from MuJoCo's parse
    (Pinocchio merges a body's joints into one and welds joint-less bodies to their parent:
    the same count its regressor has)."""
    from veloce_mj.robot.model import VeloceModel

    mj = VeloceModel(model_path).mj
    return 10 * int(sum(1 for b in range(1, mj.nbody) if mj.body_jntnum[b] > 0))


def checked_parameters_digest(path: str | Path | None, model_path: str | Path) -> str:
    """sha256 (hex) of the parameters file ``path``, after checking it against the model.

    Raises
    ------
    ParameterError
        No file given, or a missing, unreadable or malformed file.
    ModelError
        Parameters of another model (sha256 or parameter count).
    """
    if path is None or not str(path):
        raise ParameterError(
            "controller.feedforward_params: feedforward_model 'identified' needs the "
            "parameters file of veloce identify"
        )
    params = parameters_file.read(path)
    parameters_file.check_model(params, model_path, standard_parameter_count(model_path), str(path))
    try:
        data = Path(path).read_bytes()
    except (OSError, ValueError) as exc:
        raise ParameterError(
            f"{path}: cannot read the identified parameters file ({exc})"
        ) from None
    return hashlib.sha256(data).hexdigest()
