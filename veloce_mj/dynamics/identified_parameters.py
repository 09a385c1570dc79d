"""The identified-model parameters file: what ``veloce identify`` writes and a scenario's
``[controller] feedforward_params`` reads.

A JSON object (UTF-8), version :data:`VERSION`::

    {
      "format": "veloce-mj identified model",
      "version": 1,
      "model": {"file": "veloce.xml", "sha256": "<hex of the MJCF's bytes>",
                "standard_parameters": 150},
      "base": {"columns": [...], "names": [...], "values": [...], "std": [...]},
      "friction": {"names": [...], "values": [...], "std": [...]},
      "identification": {...}           (how it was obtained: log, filter, residuals; free)
    }

``base.columns`` are the indices (0-based, into the model's standard parameters,
:attr:`ClosedChainRegressor.names`) of the independent standard parameters whose regressor
columns multiply ``base.values`` (kg, kg m, kg m^2 combinations, :mod:`base_parameters`);
``friction`` holds whole kinds of :mod:`~veloce_mj.dynamics.friction` (N m s/rad, N m).
A file is bound to its model: a run with another MJCF (another hash) or another parameter
count is refused (:func:`check_model`, exit 2).
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from veloce_mj.dynamics import friction
from veloce_mj.dynamics.base import FloatArray, IdArray
from veloce_mj.errors import ModelError, ParameterError

FORMAT = "veloce-mj identified model"
VERSION = 1
#: File name ``veloce identify`` writes in its output folder.
FILE_NAME = "identified_model.json"


@dataclass(frozen=True)
class IdentifiedParameters:
    """The content of a parameters file.

    Attributes
    ----------
    columns : IdArray
        (r,) independent standard-parameter indices.
    names : tuple[str, ...]
        (r,) their names.
    values, std : FloatArray
        (r,) base parameters and standard deviations.
    friction_names : tuple[str, ...]
        Friction parameter names (whole kinds).
    friction_values, friction_std : FloatArray
        Their values and standard deviations.
    n_standard : int
        The model's standard parameter count.
    model_sha256 : str
        sha256 (hex) of the MJCF file the parameters belong to.
    model_file : str
        That file's name (for messages).
    identification : dict[str, Any]
        Free record of how the values were obtained.
    """

    columns: IdArray
    names: tuple[str, ...]
    values: FloatArray
    std: FloatArray
    friction_names: tuple[str, ...]
    friction_values: FloatArray
    friction_std: FloatArray
    n_standard: int
    model_sha256: str
    model_file: str
    identification: dict[str, Any] = field(default_factory=dict)

    @property
    def friction_kinds(self) -> tuple[str, ...]:
        """The friction kinds of the file, in column order."""
        return friction.kinds_of(self.friction_names)

    def to_json(self) -> dict[str, Any]:
        """The file's JSON object."""

        def floats(a: FloatArray) -> list[float | None]:
            return [float(v) if math.isfinite(float(v)) else None for v in a]

        return {
            "format": FORMAT,
            "version": VERSION,
            "model": {
                "file": self.model_file,
                "sha256": self.model_sha256,
                "standard_parameters": self.n_standard,
            },
            "base": {
                "columns": [int(c) for c in self.columns],
                "names": list(self.names),
                "values": floats(self.values),
                "std": floats(self.std),
            },
            "friction": {
                "names": list(self.friction_names),
                "values": floats(self.friction_values),
                "std": floats(self.friction_std),
            },
            "identification": self.identification,
        }


def file_sha256(path: str | Path) -> str:
    """sha256 (hex) of a file's bytes.

    Raises
    ------
    ModelError
        The file cannot be read.
    """
    h = hashlib.sha256()
    try:
        with open(path, "rb") as f:
            for block in iter(lambda: f.read(1 << 20), b""):
                h.update(block)
    except (OSError, ValueError) as exc:
        raise ModelError(f"cannot read model file {path}: {exc}") from None
    return h.hexdigest()


def write(path: str | Path, parameters: IdentifiedParameters) -> Path:
    """Write ``parameters`` as JSON to ``path`` (its folder created); returns the path."""
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(parameters.to_json(), indent=1) + "\n")
    return out


def _numbers(src: str, key: str, value: Any, n: int | None = None) -> FloatArray:
    """A list of finite numbers (std may hold null: NaN), length n if given."""
    if not isinstance(value, list) or (n is not None and len(value) != n):
        want = f"{n} numbers" if n is not None else "a list of numbers"
        got = len(value) if isinstance(value, list) else type(value).__name__
        raise ParameterError(f"{src}: {key}: expected {want}, got {got}")
    out = []
    for v in value:
        if v is None and key.endswith("std"):
            out.append(math.nan)
        elif isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v):
            out.append(float(v))
        else:
            raise ParameterError(f"{src}: {key}: expected finite numbers, got {v!r}")
    return np.array(out, dtype=float)


def _table(src: str, data: dict[str, Any], key: str) -> dict[str, Any]:
    value = data.get(key)
    if not isinstance(value, dict):
        raise ParameterError(
            f"{src}: '{key}' table missing (not a parameters file of veloce identify)"
        )
    return value


def read(path: str | Path) -> IdentifiedParameters:
    """Read and check a parameters file (format, version, shapes; not yet the model).

    Raises
    ------
    ParameterError
        Missing or unreadable file, not JSON, or malformed content.
    """
    src = str(path)
    try:
        text = Path(path).read_text()
    except FileNotFoundError:
        raise ParameterError(f"{src}: identified parameters file not found") from None
    except (OSError, ValueError) as exc:
        raise ParameterError(f"{src}: cannot read the identified parameters file ({exc})") from None
    try:
        data = json.loads(text)
    except ValueError:
        raise ParameterError(f"{src}: not a JSON parameters file of veloce identify") from None
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise ParameterError(f"{src}: not a parameters file of veloce identify (format)")
    if data.get("version") != VERSION:
        raise ParameterError(
            f"{src}: parameters file version {data.get('version')!r}, expected {VERSION}"
        )
    model, base, fric = (_table(src, data, k) for k in ("model", "base", "friction"))
    n_standard = model.get("standard_parameters")
    sha = model.get("sha256")
    if not isinstance(n_standard, int) or isinstance(n_standard, bool) or n_standard < 1:
        raise ParameterError(f"{src}: model.standard_parameters: expected a positive integer")
    if not isinstance(sha, str) or len(sha) != 64:
        raise ParameterError(f"{src}: model.sha256: expected the model file's sha256 (64 hex)")
    columns = base.get("columns")
    if (
        not isinstance(columns, list)
        or not columns
        or not all(isinstance(c, int) and not isinstance(c, bool) for c in columns)
        or len(set(columns)) != len(columns)
        or min(columns) < 0
        or max(columns) >= n_standard
    ):
        raise ParameterError(f"{src}: base.columns: expected distinct indices in [0, {n_standard})")
    r = len(columns)
    names = base.get("names", [""] * r)
    if not isinstance(names, list) or len(names) != r:
        raise ParameterError(f"{src}: base.names: expected {r} names")
    fnames = fric.get("names", [])
    if not isinstance(fnames, list) or not all(isinstance(n, str) for n in fnames):
        raise ParameterError(f"{src}: friction.names: expected a list of names")
    friction.kinds_of(fnames)  # whole kinds only
    nf = len(fnames)
    ident = data.get("identification", {})
    return IdentifiedParameters(
        columns=np.array(columns, dtype=np.int_),
        names=tuple(str(n) for n in names),
        values=_numbers(src, "base.values", base.get("values"), r),
        std=_numbers(src, "base.std", base.get("std", [None] * r), r),
        friction_names=tuple(fnames),
        friction_values=_numbers(src, "friction.values", fric.get("values"), nf),
        friction_std=_numbers(src, "friction.std", fric.get("std", [None] * nf), nf),
        n_standard=n_standard,
        model_sha256=sha,
        model_file=str(model.get("file", "")),
        identification=ident if isinstance(ident, dict) else {},
    )


def check_model(
    parameters: IdentifiedParameters, model_path: str | Path, n_standard: int, src: str = ""
) -> None:
    """Refuse parameters identified on another model.

    Parameters
    ----------
    model_path : str or Path
        The MJCF file of the run.
    n_standard : int
        Its standard parameter count (10 per moving body).
    src : str, optional
        The parameters file, for the message.

    Raises
    ------
    ModelError
        Another parameter count, or another model file (sha256).
    """
    where = f"{src}: " if src else ""
    if parameters.n_standard != n_standard:
        raise ModelError(
            f"{where}identified for a model of {parameters.n_standard} standard parameters, "
            f"but {model_path} has {n_standard}"
        )
    digest = file_sha256(model_path)
    if digest != parameters.model_sha256:
        raise ModelError(
            f"{where}identified on another model ({parameters.model_file or 'unknown file'}, "
            f"sha256 {parameters.model_sha256[:12]}...) than {model_path} "
            f"(sha256 {digest[:12]}...)"
        )
