"""The plant's settings, declared once: every scalar key of a scenario's ``[plant]`` table.

Each :class:`Setting` gives a key's name, kind, unit, default (the ideal plant), value in the
hardware preset (with its source), allowed range and meaning. Everything else is derived
from :data:`SETTINGS`:

* the validation of ``[plant]`` (:data:`veloce_mj.engine.scenario.SCHEMA`, one
  :class:`~veloce_mj.engine.scenario.Key` per setting);
* the options object of a run (:class:`veloce_mj.plant.effects.PlantOptions`: one field per
  setting with an option, its default the setting's);
* the hardware preset (:data:`HARDWARE_PRESET`), grouped into the effects of
  :data:`EFFECTS`, which the Monte-Carlo comparison switches on one at a time
  (:data:`veloce_mj.report.conditions.EFFECTS`);
* the velocity estimator codes of the drive (:data:`veloce_mj.plant.drive.ESTIMATORS`);
* the two tables of ``scenarios/README.md`` (:func:`readme_tables`; ``python -m
  veloce_mj.plant.settings`` prints them, and a test checks that the README holds them).

A new plant effect is one more :class:`Setting` here (and an :class:`Effect` when the
hardware preset switches it on), and its use in the plant or the drive.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

#: Python types a scenario may give for each kind of setting (``whole``: a whole number
#: given as an int or a float, stored as an int).
KIND_TYPES: Mapping[str, tuple[type, ...]] = MappingProxyType(
    {
        "float": (int, float),
        "whole": (int, float),
        "int": (int,),
        "bool": (bool,),
        "choice": (str,),
    }
)
#: Type of the option field of each kind.
OPTION_TYPES: Mapping[str, type] = MappingProxyType(
    {"float": float, "whole": int, "int": int, "bool": bool, "choice": str}
)


def _same(value: Any) -> Any:
    """The scenario's value unchanged (the option's unit is the key's)."""
    return value


def rpm_to_rad_s(rpm: float) -> float:
    """A speed in rpm, in rad/s."""
    return rpm * 2 * math.pi / 60


@dataclass(frozen=True)
class Setting:
    """One scalar key of ``[plant]``.

    Attributes
    ----------
    name : str
        The scenario key (a contract: scenario files use it).
    kind : str
        ``"float"``, ``"whole"`` (a whole number, int or float in the file), ``"int"``,
        ``"bool"`` or ``"choice"`` (one of ``choices``).
    default : object
        Value when the file does not give the key: the ideal plant's.
    doc : str
        Meaning, for the reader (``scenarios/README.md``).
    unit : str
        Unit of the key's value ("" for a pure number).
    lo, hi : float or None
        Inclusive bounds, in the key's unit (``lo_open``: ``lo`` itself excluded).
    lo_open : bool
        Whether ``lo`` itself is refused.
    choices : tuple of str or None
        The accepted values of a ``choice``.
    default_note : str
        What the default means, when it switches the effect off (``"off"``, ``"exact"``).
    hardware : object or None
        Value in the hardware preset (``[plant] preset = "hardware"``); None: not in it.
    source : str
        Where the hardware value comes from, or the assumption behind it.
    option_unit : str
        Unit of the option, where it differs from the key's ("": the key's).
    option : str or None
        Field of :class:`~veloce_mj.plant.effects.PlantOptions` the key sets ("": the
        key's own name; None: no field, e.g. ``preset``).
    to_option : callable
        Conversion from the key's unit to the option's (e.g. rpm to rad/s).
    multibody_only : bool
        Applies to the multibody plant only (the ODE plants take the preset without it).
    seeded : bool
        A value other than the default draws from the scenario's seed (noise, parameter
        error, the encoder's phase).
    """

    name: str
    kind: str
    default: Any
    doc: str
    unit: str = ""
    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    choices: tuple[str, ...] | None = None
    default_note: str = ""
    hardware: Any = None
    source: str = ""
    option_unit: str = ""
    option: str | None = ""
    to_option: Callable[[Any], Any] = _same
    multibody_only: bool = False
    seeded: bool = False

    @property
    def types(self) -> tuple[type, ...]:
        """Python types a scenario may give."""
        return KIND_TYPES[self.kind]

    @property
    def field(self) -> str:
        """Name of the option field (meaningful where ``option`` is not None)."""
        return self.option or self.name

    @property
    def option_type(self) -> type:
        """Type of the option field."""
        return OPTION_TYPES[self.kind]

    @property
    def option_default(self) -> Any:
        """Default of the option field (the default, converted)."""
        return self.option_type(self.to_option(self.default))


@dataclass(frozen=True)
class Effect:
    """A group of settings the hardware preset switches on together.

    Attributes
    ----------
    name : str
        Short name (the key of its runs in the Monte-Carlo comparison).
    keys : tuple of str
        Its settings, in the preset's order.
    label : callable
        ``label(values)``: what it is with the preset's ``values`` (key -> value).
    needs : tuple of str
        Effects whose settings it needs on too (an estimator needs the encoder).
    """

    name: str
    keys: tuple[str, ...]
    label: Callable[[Mapping[str, Any]], str]
    needs: tuple[str, ...] = ()


def _float(
    name: str, default: float, doc: str, unit: str = "", lo: float = 0, **kw: Any
) -> Setting:
    """A ``float`` setting, >= ``lo`` (0: an int, as the error messages print it)."""
    return Setting(name=name, kind="float", default=default, doc=doc, unit=unit, lo=lo, **kw)


#: Every scalar key of ``[plant]``, in the table's order (the order of the key list in an
#: unknown-key message; ``[plant.payload]`` sits before the last one, ``mass_scale``).
SETTINGS: tuple[Setting, ...] = (
    Setting(
        "model",
        "choice",
        "multibody",
        "the plant: MuJoCo's closed chain; the thesis' joint-space model (eqs 2.12-2.21) or "
        "Pinocchio's reduced closed-loop M, C, G of the same MJCF, integrated as ODEs by RK4 "
        "at the physics step (`veloce_mj/plant/interface.py`)",
        choices=("multibody", "analytical", "reduced"),
    ),
    Setting(
        "analytical_variant",
        "choice",
        "corrected",
        "the analytical plant's model: corrected (`docs/errata.md`) or as printed",
        choices=("corrected", "thesis"),
    ),
    Setting(
        "preset",
        "choice",
        "ideal",
        "a named set of effect values (below); keys given next to it override it",
        choices=("ideal", "hardware"),
        option=None,
    ),
    _float(
        "torque_limit",
        127.0,
        "actuator saturation (the actuators' `ctrlrange` follows it)",
        "N m",
        lo_open=True,
    ),
    _float(
        "speed_limit_rpm",
        0.0,
        "drive speed clamp: no torque pushing a joint faster (motor: 550 rpm)",
        "rpm",
        default_note="off",
        hardware=550.0,
        source="thesis section 2 (motor top speed)",
        option="speed_limit",
        option_unit="rad/s",
        to_option=rpm_to_rad_s,
    ),
    _float(
        "viscous_friction",
        0.0,
        "on each actuated joint",
        "N m s/rad",
        hardware=0.1,
        source="assumption: the order of magnitude of a direct drive's bearings; thesis "
        "Assumption 1 neglects friction and [38] identifies it without printing values",
    ),
    _float(
        "dry_friction",
        0.0,
        "Coulomb friction on each actuated joint, static level = sliding level: a joint "
        "whose net torque stays below it sticks (multibody: MuJoCo's `frictionloss` "
        "constraint, as stiff as the loop closures; ODE plants: stick-slip switching at "
        "the physics step; `docs/friction.md`)",
        "N m",
        hardware=0.2,
        source="assumption: as `viscous_friction`",
    ),
    _float(
        "screw_friction",
        0.0,
        "Coulomb friction of the travelling plate's screw, as a force on its slide s (a "
        "torque T on its rotation is T pi / p here); sticks below it like `dry_friction` "
        "(multibody only; `docs/friction.md`)",
        "N",
        default_note="off",
        multibody_only=True,
    ),
    _float(
        "cogging_torque",
        0.0,
        "cogging amplitude A of an iron-core direct drive on each actuated joint: torque "
        "-A sin(n q) added to the motor's (`docs/friction.md`)",
        "N m",
        default_note="off",
    ),
    Setting(
        "cogging_periods",
        "int",
        0,
        "cogging periods n per revolution (the motor's slot/pole count); the cogging acts "
        "when both it and `cogging_torque` are > 0",
        unit="1/rev",
        lo=0,
        default_note="off",
    ),
    Setting(
        "encoder_ppr",
        "int",
        0,
        "position quantization 2 pi / ppr (robot: 5000)",
        unit="pulses/rev",
        lo=0,
        hi=2**24,  # with quadrature and interpolation, counts stay exact float64 integers
        default_note="exact",
        hardware=5000,
        source="thesis section 2",
    ),
    _float(
        "position_noise",
        0.0,
        "std of Gaussian noise on measured q",
        "rad",
        seeded=True,
    ),
    _float(
        "velocity_noise",
        0.0,
        "std of Gaussian noise on measured q_dot",
        "rad/s",
        seeded=True,
    ),
    Setting(
        "encoder_quadrature",
        "bool",
        False,
        "4 counts per pulse (resolution 2 pi / (4 ppr)); needs `encoder_ppr`",
        hardware=True,
        source="assumption: x4 decoding is the standard for incremental optical encoders "
        "(resolution 3.1e-4 rad)",
    ),
    Setting(
        "encoder_phase",
        "choice",
        "aligned",
        "where the encoder's count grid sits on each joint angle: a count at the joint's "
        "zero (`aligned`), or shifted by a fraction of a count drawn per joint from the "
        "scenario's seed, uniform over one count (`random`: each run's quantization error "
        "is its own, as for a robot started at a rest pose known to a count); needs "
        "`encoder_ppr` (`docs/sensing.md`)",
        choices=("aligned", "random"),
        hardware="random",
        source="assumption: the start pose of a real run is repeatable to about a count, "
        "not to a fraction of one; the seed draws the sensor's share of each run",
        seeded=True,
    ),
    Setting(
        "encoder_interpolation",
        "int",
        1,
        "counts per pulse of a sin/cos encoder's interpolation: resolution 2 pi / (ppr "
        "interpolation), or 2 pi / (4 ppr interpolation) with `encoder_quadrature` "
        "(`docs/sensing.md`)",
        unit="counts/pulse",
        lo=1,
        hi=2**16,
        default_note="none",
    ),
    Setting(
        "velocity_estimator",
        "choice",
        "exact",
        "measured q_dot: the true one (+ noise); from the counts: their backward difference "
        "over one control period, that difference through a first-order low-pass (exact "
        "discretization), a second-order tracking observer (PI on the position error), or "
        "1/T: counts moved over the time between count edges (`docs/sensing.md`); all but "
        "`exact` need `encoder_ppr`",
        choices=("exact", "difference", "filtered", "tracking", "period"),
        hardware="filtered",
        source="assumption: a drive's velocity from counts, low-passed (a raw difference at "
        "1 ms steps by 0.31 rad/s); `period` measures better and is kept out of the preset "
        "for the stored results (`docs/sensing.md`)",
    ),
    _float(
        "velocity_filter_hz",
        0.0,
        "cut-off of the `filtered` estimator (> 0 required there)",
        "Hz",
        hardware=200.0,
        source="assumption: well above the trajectory's bandwidth",
    ),
    _float(
        "velocity_observer_hz",
        200.0,
        "bandwidth of the `tracking` estimator: its two poles at -2 pi f (critically "
        "damped), updated every control period (pole-matched discretization, `docs/sensing.md`)",
        "Hz",
        lo_open=True,
    ),
    _float(
        "encoder_clock_hz",
        0.0,
        "counter clock of the `period` estimator: edge times are whole ticks of it",
        "Hz",
        default_note="exact",
    ),
    _float(
        "actuator_bandwidth_hz",
        0.0,
        "first-order torque loop: the motor torque follows the command with this bandwidth, "
        "updated every physics step",
        "Hz",
        default_note="ideal",
        hardware=500.0,
        source="assumption: current loop of a direct-drive servo amplifier, typically "
        "0.5-2 kHz; the slow end",
    ),
    Setting(
        "control_delay",
        "whole",
        0,
        "periods between the measurement and the applied torque (the real loop computes on "
        "samples one period old)",
        unit="control periods",
        lo=0,
        hardware=1,
        source="assumption: the controller computes on samples one period old (a sampled "
        "loop's computation delay)",
    ),
    _float(
        "passive_damping",
        0.0,
        "on the passive joints (the rods' universal joints and the screw's rotation; "
        "multibody only)",
        "N m s/rad",
        hardware=0.002,
        source="assumption: lubricated passive hinges (multibody plant only; the ODE plants "
        "have no passive joints and take the rest of the preset)",
        multibody_only=True,
    ),
    _float(
        "parameter_error",
        0.0,
        "relative std of a per-seed error on every moving body's mass and inertia of the "
        "plant; the controller's feed-forward and the L1 bound keep the nominal model",
        hi=0.3,
        hardware=0.1,
        source="assumption: 10 % relative std on each body's mass and inertia, the spread of "
        "a CAD-based identification",
        seeded=True,
    ),
    _float(
        "mass_scale",
        1.0,
        "scales every moving body's mass and inertia of the plant (model error)",
        lo_open=True,
    ),
)
#: The settings by name.
SETTING: Mapping[str, Setting] = MappingProxyType({s.name: s for s in SETTINGS})


def _encoder_label(v: Mapping[str, Any]) -> str:
    quadrature = " quadrature" if v["encoder_quadrature"] else ""
    phase = ", phase per seed" if v["encoder_phase"] == "random" else ""
    return f"encoder {v['encoder_ppr']} ppr{quadrature}{phase} (positions; exact velocity)"


#: The hardware preset's effects, in the preset's order; each setting with a hardware value
#: belongs to exactly one.
EFFECTS: tuple[Effect, ...] = (
    Effect(
        "speed_limit",
        ("speed_limit_rpm",),
        lambda v: f"speed limit {v['speed_limit_rpm']:g} rpm",
    ),
    Effect(
        "friction",
        ("viscous_friction", "dry_friction"),
        lambda v: f"friction {v['viscous_friction']:g} N m s/rad + {v['dry_friction']:g} N m",
    ),
    Effect("encoder", ("encoder_ppr", "encoder_quadrature", "encoder_phase"), _encoder_label),
    Effect(
        "velocity_estimator",
        ("velocity_estimator", "velocity_filter_hz"),
        lambda v: (
            f"encoder + {v['velocity_estimator']} velocity estimator "
            f"({v['velocity_filter_hz']:g} Hz)"
        ),
        needs=("encoder",),
    ),
    Effect(
        "control_delay",
        ("control_delay",),
        lambda v: f"control delay {v['control_delay']} control period(s)",
    ),
    Effect(
        "actuator_bandwidth",
        ("actuator_bandwidth_hz",),
        lambda v: f"torque loop {v['actuator_bandwidth_hz']:g} Hz (first-order lag)",
    ),
    Effect(
        "passive_damping",
        ("passive_damping",),
        lambda v: f"passive-joint damping {v['passive_damping']:g} N m s/rad",
    ),
    Effect(
        "parameter_error",
        ("parameter_error",),
        lambda v: f"parameter error {v['parameter_error']:g} relative std (per seed)",
    ),
)
#: The effects by name.
EFFECT: Mapping[str, Effect] = MappingProxyType({e.name: e for e in EFFECTS})

#: ``[plant] preset = "hardware"``: the value each key takes when the file does not give it,
#: in the order of :data:`EFFECTS`.
HARDWARE_PRESET: Mapping[str, Any] = MappingProxyType(
    {key: SETTING[key].hardware for e in EFFECTS for key in e.keys}
)


def effect_overrides(effect: Effect) -> dict[str, Any]:
    """The overrides that switch one effect of the hardware preset on alone.

    Parameters
    ----------
    effect : Effect
        One of :data:`EFFECTS`.

    Returns
    -------
    dict
        Dotted key (``plant.<key>``) -> the preset's value, the keys of the effects it needs
        first.
    """
    keys = [k for need in effect.needs for k in EFFECT[need].keys] + list(effect.keys)
    return {f"plant.{k}": HARDWARE_PRESET[k] for k in keys}


def option_settings() -> tuple[Setting, ...]:
    """The settings that set a field of :class:`~veloce_mj.plant.effects.PlantOptions`."""
    return tuple(s for s in SETTINGS if s.option is not None)


def _number(value: float) -> str:
    return f"{value:g}"


def _value(setting: Setting, value: Any) -> str:
    """A value as the README writes it."""
    if setting.kind == "bool":
        return "true" if value else "false"
    if setting.kind == "choice":
        return f"`{value}`"
    return _number(value)


def _type(setting: Setting) -> str:
    """The README's type column: kind, range and unit."""
    if setting.kind == "choice":
        return ", ".join(f"`{c}`" for c in setting.choices or ())
    if setting.kind == "bool":
        return "bool"
    text = {"float": "float", "int": "int", "whole": "whole number"}[setting.kind]
    if setting.hi is not None:
        text += f" in [{_number(setting.lo or 0)}, {_number(setting.hi)}]"
    elif setting.lo is not None:
        text += f" {'>' if setting.lo_open else '>='} {_number(setting.lo)}"
    return f"{text}, {setting.unit}" if setting.unit else text


def _row(cells: list[str]) -> str:
    return "| " + " | ".join(cells) + " |"


def plant_table() -> str:
    """The ``[plant]`` table of ``scenarios/README.md`` (markdown)."""
    lines = [_row(["key", "type", "default", "meaning"]), _row(["---"] * 4)]
    for s in SETTINGS:
        default = _value(s, s.default) + (f" ({s.default_note})" if s.default_note else "")
        lines.append(_row([f"`{s.name}`", _type(s), default, s.doc]))
    return "\n".join(lines)


def preset_table() -> str:
    """The hardware preset's table of ``scenarios/README.md`` (markdown)."""
    lines = [_row(["key", "value", "source or assumption"]), _row(["---"] * 3)]
    for key, value in HARDWARE_PRESET.items():
        s = SETTING[key]
        unit = f" {s.unit}" if s.unit and s.kind == "float" else ""
        lines.append(_row([f"`{key}`", _value(s, value) + unit, s.source]))
    return "\n".join(lines)


def readme_tables() -> str:
    """Both generated tables of ``scenarios/README.md``, each after its heading's name."""
    return f"[plant]:\n\n{plant_table()}\n\nhardware preset:\n\n{preset_table()}\n"


if __name__ == "__main__":
    print(readme_tables(), end="")
