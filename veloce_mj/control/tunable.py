"""What a controller lets an optimizer change: its tunable parameters and named variants.

A controller class declares, next to the defaults of its ``__init__``,

* ``TUNABLE``: ``{name: Tunable(lo, hi, scale)}``, the scalar parameters a search may set,
  each with its range (in the parameter's own units) and the scale it is searched on:
  ``"linear"`` (the search variable is the value) or ``"log"`` (the search variable is
  ``log10(value)``, for a gain whose sensible values span decades; ``lo > 0``);
* ``VARIANTS``: ``{entry name: {parameter: value}}``, named parameter sets that enter a
  league as entries of their own (the thesis' integer- and fractional-order variants of one
  law); a parameter a variant sets is not tuned in that entry.

A class that declares no ``TUNABLE`` enters a league with its defaults, marked untuned; one
without ``VARIANTS`` enters once, under its registered name. :func:`check_declarations` is
what :func:`veloce_mj.control.controller.register` runs on both: every name must be one of
the class's parameters, every default of a tunable parameter a scalar inside its range (a
search is compared against it, and keeps it when it finds nothing better), every variant's
value accepted by the constructor.

Maps between a value ``v`` and its search variable ``u`` (:func:`to_search`,
:func:`from_search`; ``veloce tune --bounds lo:hi:log`` searches the same way)::

    linear:  u = v,           v = u
    log:     u = log10(v),    v = 10**u
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Literal

from veloce_mj.errors import ControllerDefinitionError

#: The scales a tunable parameter may be searched on.
SCALES = ("linear", "log")
Scale = Literal["linear", "log"]


@dataclass(frozen=True)
class Tunable:
    """The range and search scale of one tunable scalar parameter.

    Parameters
    ----------
    lo, hi : float
        The range, lo < hi, in the parameter's units (lo > 0 on a log scale).
    scale : {"linear", "log"}, optional
        The scale the search moves on.

    Raises
    ------
    ControllerDefinitionError
        A range that is not finite and increasing, an unknown scale, or lo <= 0 on a log
        scale.
    """

    lo: float
    hi: float
    scale: Scale = "linear"

    def __post_init__(self) -> None:
        lo, hi = float(self.lo), float(self.hi)
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            raise ControllerDefinitionError(
                f"tunable range [{self.lo}, {self.hi}]: expected finite lo < hi"
            )
        if self.scale not in SCALES:
            raise ControllerDefinitionError(
                f"tunable scale {self.scale!r}: expected one of {', '.join(SCALES)}"
            )
        if self.scale == "log" and lo <= 0:
            raise ControllerDefinitionError(
                f"tunable range [{self.lo}, {self.hi}] on a log scale: expected lo > 0"
            )
        object.__setattr__(self, "lo", lo)
        object.__setattr__(self, "hi", hi)

    def contains(self, value: float) -> bool:
        """Whether ``value`` lies in [lo, hi]."""
        return self.lo <= value <= self.hi


def to_search(value: float, scale: str) -> float:
    """The search variable of ``value`` on ``scale`` (module docstring)."""
    return math.log10(value) if scale == "log" else float(value)


def from_search(u: float, scale: str) -> float:
    """The value of search variable ``u`` on ``scale`` (module docstring)."""
    return float(10.0**u) if scale == "log" else float(u)


def scalar_default(value: Any) -> float | None:
    """A default as a float, or None if it is not one number (a vector, a string)."""
    if isinstance(value, bool):
        return None
    try:
        out = float(value)
    except (TypeError, ValueError):
        return None
    return out if math.isfinite(out) else None


def check_declarations(
    name: str,
    parameters: Mapping[str, Any],
    tunable: Mapping[str, Tunable],
    variants: Mapping[str, Mapping[str, Any]],
) -> None:
    """Refuse ``TUNABLE`` and ``VARIANTS`` that do not fit the class's parameters.

    Parameters
    ----------
    name : str
        The registered name (for the messages).
    parameters : Mapping[str, Any]
        The class's ``PARAMETERS`` (name -> default).
    tunable : Mapping[str, Tunable]
        Its ``TUNABLE``.
    variants : Mapping[str, Mapping[str, Any]]
        Its ``VARIANTS``.

    Raises
    ------
    ControllerDefinitionError
        A tunable or variant parameter that is not a parameter, a declaration that is not a
        :class:`Tunable`, a tunable default that is not a scalar inside its range, or a
        variant that is empty.
    """
    for key, spec in tunable.items():
        if key not in parameters:
            raise ControllerDefinitionError(
                f"controller '{name}': TUNABLE names {key!r}, which is not one of its "
                f"parameters ({', '.join(parameters)})"
            )
        if not isinstance(spec, Tunable):
            raise ControllerDefinitionError(
                f"controller '{name}': TUNABLE[{key!r}] must be a Tunable(lo, hi, scale)"
            )
        default = scalar_default(parameters[key])
        if default is None or not spec.contains(default):
            raise ControllerDefinitionError(
                f"controller '{name}': the default of tunable {key!r} ({parameters[key]!r}) "
                f"must be a number in [{spec.lo:g}, {spec.hi:g}] (a search is compared against it)"
            )
    for entry, values in variants.items():
        if not values:
            raise ControllerDefinitionError(
                f"controller '{name}': variant {entry!r} sets no parameter"
            )
        unknown = sorted(set(values) - set(parameters))
        if unknown:
            raise ControllerDefinitionError(
                f"controller '{name}': variant {entry!r} sets {', '.join(unknown)}, not "
                f"among its parameters ({', '.join(parameters)})"
            )
