"""The league's entries: every registered controller, or each variant it declares.

An entry is a registered controller with fixed parameters and the parameters a search may
set (:mod:`veloce_mj.control.tunable`):

* a controller without ``VARIANTS`` enters once, under its registered name, with its
  defaults;
* a controller with ``VARIANTS`` enters once per variant, under the variant's name, with
  the variant's values (the thesis' ``mrac_pd_io`` and ``mrac_pd_fo`` are two entries of
  the registered ``mrac_pd``);
* the tuned parameters are its ``TUNABLE`` ones less those the variant sets; an entry with
  none is untuned (it runs with its defaults).

``--controllers`` names entries, or registered controllers (all their variants).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from veloce_mj.control import controller as ctl
from veloce_mj.control.tunable import Tunable
from veloce_mj.errors import ScenarioError


@dataclass(frozen=True)
class Entry:
    """One league entry.

    Attributes
    ----------
    name : str
        The entry's name (``league.json``'s ``controller``): the registered name, or the
        variant's.
    controller : str
        The registered controller.
    fixed : dict
        Parameters the entry sets (a variant's values); the rest keep their defaults.
    tunable : dict[str, Tunable]
        The parameters the search sets, with their ranges and scales.
    """

    name: str
    controller: str
    fixed: dict[str, Any] = field(default_factory=dict)
    tunable: dict[str, Tunable] = field(default_factory=dict)

    @property
    def tuned(self) -> bool:
        """Whether the entry has parameters to tune."""
        return bool(self.tunable)


def entries_of(name: str, cls: type[ctl.Controller]) -> list[Entry]:
    """The entries of the controller class registered as ``name``."""
    variants: Mapping[str, Mapping[str, Any]] = cls.VARIANTS or {name: {}}
    return [
        Entry(
            entry,
            name,
            dict(values),
            {k: t for k, t in cls.TUNABLE.items() if k not in values},
        )
        for entry, values in variants.items()
    ]


def all_entries() -> dict[str, Entry]:
    """Every entry of the registered controllers (plug-ins included), by name, in
    registration order."""
    ctl.load_plugins()
    out: dict[str, Entry] = {}
    for name, cls in ctl.REGISTRY.items():
        for entry in entries_of(name, cls):
            out.setdefault(entry.name, entry)
    return out


def select_entries(names: Sequence[str] | None) -> list[Entry]:
    """The entries named (entry or registered names; all when None), in registration order.

    Raises
    ------
    ScenarioError
        A name that is neither an entry nor a registered controller.
    """
    every = all_entries()
    if names is None:
        return list(every.values())
    unknown = [n for n in names if n not in every and n not in ctl.REGISTRY]
    if unknown:
        raise ScenarioError(
            f"--controllers: unknown controller(s) {', '.join(unknown)} "
            f"(known: {', '.join(every)}; a plug-in enters through VELOCE_PLUGINS)"
        )
    wanted = set(names)
    return [e for e in every.values() if e.name in wanted or e.controller in wanted]
