"""The tuned scenario file: the original TOML with the tuned controller parameters written in.

The original document is edited with ``tomlkit`` (comments and layout kept): only the
controller parameters and the name (suffixed ``_tuned``) change, and the result is verified
by parsing it again; should that check fail (a layout tomlkit cannot edit in place, e.g. a
dotted ``controller.name`` key), the file is regenerated from the data (same content,
comments lost). A header comment says how it was tuned and gives J (:func:`tuned_header`).
"""

from __future__ import annotations

import copy
import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from veloce_mj.errors import ParameterError


def _drop_none(d: Any) -> Any:
    """``d`` with every None value of its mappings left out (TOML has no null)."""
    if isinstance(d, Mapping):
        return {k: _drop_none(v) for k, v in d.items() if v is not None}
    if isinstance(d, list | tuple):
        return [_drop_none(v) for v in d]
    return d


def _plain(v: Any) -> Any:
    """numpy scalars and arrays as Python numbers and lists (what TOML writers take)."""
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, np.generic):
        return v.item()
    return v


def dump_toml(data: Mapping[str, Any]) -> str:
    """TOML text of scenario data (``tomlkit``; ``None`` values are left out).

    Raises
    ------
    ParameterError
        A value TOML cannot hold.
    """
    import tomlkit

    try:
        return tomlkit.dumps(_drop_none(data))
    except (TypeError, ValueError) as exc:
        raise ParameterError(f"cannot write to TOML: {exc}") from None


def _edited_in_place(text: str, values: Mapping[str, float], new_name: str | None) -> str:
    """``text`` edited by tomlkit: ``controller.params`` updated, the name replaced."""
    import tomlkit

    doc = tomlkit.parse(text)
    table = doc.get("controller")
    if table is None:
        table = doc["controller"] = tomlkit.table()
    params = table.get("params")
    if params is None:
        params = table["params"] = tomlkit.inline_table()
    for k, v in values.items():
        params[k] = _plain(v)
    if new_name is not None:
        doc["name"] = new_name
    return tomlkit.dumps(doc)


def tuned_scenario_text(
    text: str, values: Mapping[str, float], *, header: str = "", suffix: str = "_tuned"
) -> str:
    """The scenario text with ``controller.params`` updated by ``values``.

    Parameters
    ----------
    text : str
        The original scenario TOML.
    values : Mapping[str, float]
        Controller parameters to set, {name: value}.
    header : str, optional
        Comment lines to put first ("# " is added to each).
    suffix : str, optional
        Appended to the scenario name ("" keeps it).

    Returns
    -------
    str
        The new TOML text (comments and layout kept where tomlkit can edit in place).
    """
    raw = tomllib.loads(text)
    expected = copy.deepcopy(raw)
    ctrl = expected.setdefault("controller", {})
    merged = dict(ctrl.get("params", {}))
    merged.update({k: _plain(v) for k, v in values.items()})
    ctrl["params"] = merged
    new_name = None
    if suffix and isinstance(raw.get("name"), str):
        new_name = raw["name"] + suffix
        expected["name"] = new_name
    try:
        out = _edited_in_place(text, values, new_name)
        ok = tomllib.loads(out) == expected
    except (ValueError, TypeError, KeyError, tomllib.TOMLDecodeError):
        ok = False
    if not ok:
        out = dump_toml(expected)
    head = "".join(f"# {line}".rstrip() + "\n" for line in header.splitlines())
    return head + out


def tuned_header(
    *,
    method: str,
    n_evaluations: int,
    seed: int | None,
    source: str | Path,
    alpha1: float,
    alpha2: float,
    duration: float,
    overrides: Mapping[str, Any],
    best: Mapping[str, float],
    best_cost: float,
    initial_cost: float,
) -> str:
    """The header comment of a tuned scenario: how it was tuned, J before and after.

    Parameters
    ----------
    method : str
        "pso" or "cma".
    n_evaluations : int
        Cost evaluations of the search.
    seed : int or None
        Seed of the search.
    source : str or Path
        The original scenario file (its name is written).
    alpha1, alpha2 : float
        Eq 5.8 weights.
    duration : float
        Simulated time of each evaluation, s.
    overrides : Mapping[str, Any]
        Scenario overrides of the evaluations (dotted keys).
    best : Mapping[str, float]
        The tuned parameter values.
    best_cost, initial_cost : float
        J of the tuned values and of the scenario's own.
    """
    settings = "".join(f", {k} = {v}" for k, v in overrides.items())
    return (
        f"Tuned by `veloce tune` ({method.upper()}, {n_evaluations} evaluations, "
        f"seed {seed}) from {Path(source).name}\n"
        f"J (eq 5.8, alpha1 = {alpha1:g}, alpha2 = {alpha2:g}; evaluated over {duration:g} s"
        f"{settings}) = {best_cost:.6g}\n(with the original parameters J = "
        f"{initial_cost:.6g}): " + ", ".join(f"{k} = {v:.6g}" for k, v in best.items())
    )
