"""Scenario files (TOML): parsing and validation into a frozen :class:`Scenario`.

Parsed with the standard library's ``tomllib``. Every problem (missing file, TOML syntax,
unknown key, wrong type, out-of-range value) raises :class:`~veloce_mj.errors.ScenarioError`
with one line naming the file and the dotted key and what was expected; the CLI turns it
into exit code 2. Every key, with its unit, is documented in ``scenarios/README.md``; the
``[plant]`` keys come from their one declaration, :mod:`veloce_mj.plant.settings`.
All values are SI (s, m, kg, rad, N m) except where the key name says otherwise.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, NoReturn, TypeAlias

from veloce_mj.errors import ScenarioError
from veloce_mj.files import read_toml
from veloce_mj.plant import settings
from veloce_mj.plant.settings import SETTING, SETTINGS, Setting
from veloce_mj.trajectory import MOVE_PERIOD_S

_NUM = (int, float)


@dataclass(frozen=True)
class Key:
    """Schema of one scalar key: accepted types, default, range, and choices.

    Attributes
    ----------
    types : tuple of type
        Accepted Python types (``bool`` only where listed).
    default : object
        Value when the key is absent (None: required or filled later).
    lo, hi : float or None
        Inclusive bounds, in the key's unit.
    lo_open : bool
        ``lo`` itself excluded.
    choices : tuple of str or None
        Accepted values, or None for any.
    doc : str
        Unit and meaning, for the reader.
    """

    types: tuple[type, ...]
    default: Any
    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    choices: tuple[str, ...] | None = None
    doc: str = ""


def _num(
    default: float | None,
    lo: float | None = None,
    hi: float | None = None,
    lo_open: bool = False,
    doc: str = "",
) -> Key:
    """A numeric key (int or float, stored as float)."""
    return Key(types=_NUM, default=default, lo=lo, hi=hi, lo_open=lo_open, doc=doc)


#: One entry of the schema: a scalar :class:`Key`, the name of a special kind ("free",
#: "points", "schedule", "window"), or a nested table.
SchemaNode: TypeAlias = "Key | str | dict[str, SchemaNode]"


def setting_key(setting: Setting) -> Key:
    """The schema :class:`Key` of a plant setting (:mod:`veloce_mj.plant.settings`)."""
    return Key(
        types=setting.types,
        default=setting.default,
        lo=setting.lo,
        hi=setting.hi,
        lo_open=setting.lo_open,
        choices=setting.choices,
        doc=f"{setting.unit}; {setting.doc}" if setting.unit else setting.doc,
    )


#: ``[plant] model`` values: MuJoCo's closed chain, the thesis model and Pinocchio's reduced
#: model integrated as ODEs (:mod:`veloce_mj.plant.interface`).
PLANT_MODELS = SETTING["model"].choices
#: ``[plant] preset = "hardware"``: the values a key takes when the file does not give it
#: (declared with each setting, :data:`veloce_mj.plant.settings.HARDWARE_PRESET`).
HARDWARE_PRESET = settings.HARDWARE_PRESET
PRESET_KEY = setting_key(SETTING["preset"])
#: Preset keys that do not apply to the ODE plants (they have no passive joints).
MULTIBODY_ONLY = tuple(s.name for s in SETTINGS if s.multibody_only)
#: ``[plant.payload]``: a point mass at the end-effector, changed over the run.
PAYLOAD_SCHEMA: dict[str, SchemaNode] = {
    "mass": _num(0.0, lo=0, hi=10.0, doc="kg, added at the end-effector"),
    "start": _num(0.0, lo=0, doc="s, first change"),
    "toggle_period": _num(0.0, lo=0, doc="s between on/off changes; 0 = stays"),
    "schedule": "schedule",  # list of [time s, mass kg]
}


def plant_schema() -> dict[str, SchemaNode]:
    """``[plant]``: a key per setting, in the declaration's order, with the payload table
    before the last setting (the key order of an unknown-key message)."""
    keys: dict[str, SchemaNode] = {s.name: setting_key(s) for s in SETTINGS[:-1]}
    last = SETTINGS[-1]
    return {**keys, "payload": PAYLOAD_SCHEMA, last.name: setting_key(last)}


SCHEMA: dict[str, SchemaNode] = {
    "name": Key((str,), None, doc="scenario name"),
    "description": Key((str,), ""),
    "seed": Key((int,), 0, lo=0, hi=2**63 - 1, doc="random seed (noise, parameter error)"),
    "duration": _num(None, lo=0, lo_open=True, doc="s; default: the trajectory's duration"),
    "controller": {
        "name": Key((str,), None),
        "params": "free",  # validated by the controller itself
        "feedforward_model": Key(
            (str,),
            "pinocchio",
            choices=("pinocchio", "analytical", "analytical_thesis", "mujoco", "identified"),
        ),
        "feedforward_params": Key(
            (str,), None, doc="parameters file of veloce identify (feedforward_model identified)"
        ),
    },
    "trajectory": {
        "name": Key((str,), None),
        "points": "points",  # list of [x, y, z, s] in m
        "period": _num(0.5, lo=MOVE_PERIOD_S[0], hi=MOVE_PERIOD_S[1], doc="s per move"),
    },
    "simulation": {
        "timestep": _num(None, lo=1e-6, hi=0.01, doc="s; default: the model's 0.5 ms"),
        "control_period": _num(1e-3, lo=1e-6, hi=0.1, doc="s; a multiple of the timestep"),
        "record_every": Key((int,), 1, lo=1, doc="record every n-th control tick"),
        "loop_gap_tolerance": _num(1e-3, lo=0, lo_open=True, doc="m; above it the run diverged"),
        "max_tracking_error": _num(
            0.05, lo=0, lo_open=True, doc="m; a Cartesian error above it stops the run (runaway)"
        ),
        "stop_on_warning": Key((bool,), True),
        "fast_path": Key((bool,), True, doc="use the compiled control path when available"),
    },
    "plant": plant_schema(),
    "output": {
        "dir": Key((str,), ""),
        "mcap": Key((bool,), True),
        "plots": Key((bool,), True),
        "log_every": Key((int,), 0, lo=0, doc="MCAP: log every n-th record; 0 = auto"),
        "mcap_compression": Key(
            (str,), "lz4", choices=("lz4", "zstd", "none"), doc="MCAP chunk compression"
        ),
        "plot_window": "window",  # [t1, t2] s
        "metrics_window": "window",
    },
}


@dataclass(frozen=True)
class Scenario:
    """A validated scenario: nested plain dicts, defaults filled (see :data:`SCHEMA`).

    Attributes
    ----------
    data : mapping
        The validated values, e.g. ``data["plant"]["torque_limit"]``.
    path : Path or None
        The file it came from (None for an in-memory scenario).
    text : str
        The file's text (kept for the run's log metadata).
    overrides : mapping
        The dotted-key overrides applied (:meth:`with_overrides`).
    raw : mapping
        The mapping as given, before defaults and presets.
    """

    data: Mapping[str, Any]
    path: Path | None = None
    text: str = ""
    overrides: Mapping[str, Any] = field(default_factory=dict)
    #: The mapping as given, before defaults and presets (overrides apply to it, so that a
    #: preset fills exactly the keys that neither the file nor an override gives).
    raw: Mapping[str, Any] = field(default_factory=dict)

    def __getitem__(self, key: str) -> Any:
        return self.data[key]

    @property
    def name(self) -> str:
        """The scenario's name."""
        name: str = self.data["name"]
        return name

    def with_overrides(self, overrides: Mapping[str, Any]) -> Scenario:
        """A new scenario with dotted-key overrides applied and validated again.

        Parameters
        ----------
        overrides : mapping
            Dotted key -> value, e.g. ``{"plant.payload.mass": 2.0}``; applied to the mapping
            as given (a preset still fills what neither the file nor an override gives). A
            dotted key sets exactly that value (``{"plant.payload": {...}}`` replaces the
            payload table); a top-level table given as a mapping is merged into the file's,
            key by key, so ``{"controller": {"params": {"kp": 300.0}}}`` changes ``kp``
            only.

        Returns
        -------
        Scenario
            The new scenario (same path and text, the overrides recorded).

        Raises
        ------
        ScenarioError
            An override makes the scenario invalid.
        """
        raw = copy.deepcopy(dict(self.raw or self.data))
        for dotted, value in overrides.items():
            node = raw
            *head, last = dotted.split(".")
            for part in head:
                node = node.setdefault(part, {})
            if not head and isinstance(value, Mapping) and isinstance(node.get(last), dict):
                _merge(node[last], value)
            else:
                node[last] = copy.deepcopy(value)
        src = str(self.path) if self.path else "<scenario>"
        out = validate(raw, src)
        return replace(
            out, path=self.path, text=self.text, overrides={**self.overrides, **overrides}
        )


def _merge(table: dict[str, Any], overrides: Mapping[str, Any]) -> None:
    """Merge ``overrides`` into ``table`` in place, nested tables key by key."""
    for key, value in overrides.items():
        if isinstance(value, Mapping) and isinstance(table.get(key), dict):
            _merge(table[key], value)
        else:
            table[key] = copy.deepcopy(value)


def _fail(src: str, key: str, msg: str) -> NoReturn:
    raise ScenarioError(f"{src}: {key}: {msg}")


def _check_scalar(src: str, key: str, spec: Key, value: Any) -> Any:
    """``value`` checked against ``spec`` (a float if ``spec`` takes floats)."""
    ok_type = isinstance(value, spec.types) and not (
        isinstance(value, bool) and bool not in spec.types
    )
    if not ok_type:
        names = "/".join(t.__name__ for t in spec.types)
        _fail(src, key, f"expected {names}, got {type(value).__name__} {value!r}")
    if isinstance(value, float) and not math.isfinite(value):
        _fail(src, key, f"expected a finite number, got {value!r}")
    if spec.choices and value not in spec.choices:
        _fail(src, key, f"expected one of {', '.join(spec.choices)}, got {value!r}")
    if spec.lo is not None and (value < spec.lo or (spec.lo_open and value == spec.lo)):
        _fail(src, key, f"expected {'>' if spec.lo_open else '>='} {spec.lo}, got {value!r}")
    if spec.hi is not None and value > spec.hi:
        _fail(src, key, f"expected <= {spec.hi}, got {value!r}")
    return float(value) if float in spec.types and not isinstance(value, bool) else value


def _check_rows(src: str, key: str, value: Any, width: int, what: str) -> list[list[float]]:
    """A non-empty list of rows of ``width`` finite numbers, as floats."""
    if (
        not isinstance(value, list)
        or not value
        or not all(
            isinstance(r, list)
            and len(r) == width
            and all(isinstance(v, _NUM) and not isinstance(v, bool) and math.isfinite(v) for v in r)
            for r in value
        )
    ):
        _fail(src, key, f"expected a non-empty list of [{what}] rows of {width} numbers")
    return [[float(v) for v in r] for r in value]


def _special(
    src: str, key: str, kind: str, value: Any
) -> dict[str, Any] | list[list[float]] | list[float]:
    """A key of a special ``kind`` (see :data:`SchemaNode`), checked."""
    if kind == "free":
        if not isinstance(value, dict):
            _fail(src, key, f"expected a table, got {type(value).__name__}")
        return dict(value)
    if kind == "points":
        rows = _check_rows(src, key, value, width=4, what="x, y, z, s (m)")
        if len(rows) < 2:
            _fail(src, key, "expected at least 2 points")
        return rows
    if kind == "schedule":
        rows = _check_rows(src, key, value, width=2, what="time (s), mass (kg)")
        times = [r[0] for r in rows]
        if any(b <= a for a, b in zip(times, times[1:], strict=False)) or times[0] < 0:
            _fail(src, key, "expected strictly increasing times >= 0")
        if any(not 0 <= r[1] <= 10 for r in rows):
            _fail(src, key, "expected masses in [0, 10] kg (the robot's rated payload)")
        return rows
    if kind == "window":
        if not (
            isinstance(value, list)
            and len(value) == 2
            and all(isinstance(v, _NUM) and not isinstance(v, bool) for v in value)
            and 0 <= value[0] < value[1] < math.inf
        ):
            _fail(src, key, "expected [t1, t2] in s with 0 <= t1 < t2, both finite")
        return [float(v) for v in value]
    raise AssertionError(kind)


def _validate_table(
    src: str, prefix: str, schema: dict[str, SchemaNode], raw: Any
) -> dict[str, Any]:
    """The table ``raw`` checked against ``schema`` (keys under ``prefix``), defaults filled."""
    if not isinstance(raw, dict):
        _fail(src, prefix or "<root>", f"expected a table, got {type(raw).__name__}")
    unknown = sorted(set(raw) - set(schema))
    if unknown:
        key = unknown[0] if unknown[0].isprintable() else repr(unknown[0])  # one line
        _fail(src, f"{prefix}{key}", f"unknown key (expected one of: {', '.join(schema)})")
    out: dict[str, Any] = {}
    for key, spec in schema.items():
        dotted = prefix + key
        if isinstance(spec, dict):
            out[key] = _validate_table(src, dotted + ".", spec, raw.get(key, {}))
        elif raw.get(key) is None:  # absent (None: a default filled by an earlier pass)
            if key == "name" and not prefix:
                _fail(src, dotted, "missing (expected a string)")
            out[key] = spec.default if isinstance(spec, Key) else None
        elif isinstance(spec, str):
            out[key] = _special(src, dotted, spec, raw[key])
        else:
            out[key] = _check_scalar(src, dotted, spec, raw[key])
    return out


def _with_preset(src: str, raw: Mapping[str, Any]) -> dict[str, Any]:
    """``raw`` with the ``[plant]`` preset's values filled in where the file gives none."""
    out = dict(raw)
    plant = raw.get("plant")
    if not isinstance(plant, dict) or plant.get("preset", "ideal") == "ideal":
        return out
    preset = _check_scalar(src, "plant.preset", PRESET_KEY, plant["preset"])
    assert preset == "hardware"
    ode = plant.get("model", "multibody") != "multibody"
    values = {k: v for k, v in HARDWARE_PRESET.items() if not (ode and k in MULTIBODY_ONLY)}
    out["plant"] = {**values, **plant}
    return out


def _control_characters(text: str) -> bool:
    """Whether ``text`` holds a control character (NUL, newline, escape, ...)."""
    return any(ord(c) < 32 or ord(c) == 127 for c in text)


def check_plain_name(src: str, key: str, name: object) -> None:
    """Refuse a name that becomes a file or folder name (a scenario's ``runs/<name>``, a
    campaign's folder, a variant's rows) unless it is plain: a string, no path separator or
    control character, not ``.`` or ``..``, not blank, at most 100 characters.

    Parameters
    ----------
    src : str
        The file the name comes from (for the message).
    key : str
        Its dotted key.
    name : object
        The value.

    Raises
    ------
    ScenarioError
        One line naming ``src``, ``key`` and the value.
    """
    text = name if isinstance(name, str) else ""
    bad = {"/", "\\"} & set(text) or _control_characters(text)
    if not text.strip() or text in (".", "..") or bad or len(text) > 100:
        _fail(
            src,
            key,
            f"expected a plain name (no '/', '\\', control character, not '.' or '..', "
            f"1-100 characters), got {name!r}",
        )


def _check_against_the_period(
    src: str, plant: dict[str, Any], dt: float, duration: float | None
) -> None:
    """The plant keys whose sense depends on the control period dt (s): the velocity
    estimators' bandwidths below the Nyquist frequency 1 / (2 dt), a control delay shorter
    than the run (when its duration is given)."""
    nyquist = 0.5 / dt
    estimator = plant["velocity_estimator"]
    for name, used in (("velocity_filter_hz", "filtered"), ("velocity_observer_hz", "tracking")):
        if estimator == used and plant[name] >= nyquist:
            _fail(
                src,
                f"plant.{name}",
                f"expected below the Nyquist frequency of the control period "
                f"({nyquist:g} Hz at {dt:g} s), got {plant[name]:g} Hz",
            )
    delay = plant["control_delay"]
    if duration is not None and delay * dt >= duration:
        _fail(
            src,
            "plant.control_delay",
            f"expected a delay shorter than the run ({duration:g} s = "
            f"{duration / dt:.0f} control periods), got {delay} periods",
        )


def _check_plant(src: str, plant: dict[str, Any]) -> None:
    """Cross-key rules of ``[plant]`` (each effect's prerequisites); normalizes the delay."""
    for whole in (s for s in SETTINGS if s.kind == "whole"):
        value = plant[whole.name]
        if value != round(value):
            _fail(
                src,
                f"plant.{whole.name}",
                f"expected a whole number of {whole.unit}, got {value:g}",
            )
        plant[whole.name] = int(round(value))
    if plant["velocity_estimator"] != "exact" and plant["encoder_ppr"] == 0:
        _fail(
            src,
            "plant.velocity_estimator",
            f"'{plant['velocity_estimator']}' estimates velocity from encoder counts: "
            f"set plant.encoder_ppr",
        )
    if plant["encoder_quadrature"] and plant["encoder_ppr"] == 0:
        _fail(src, "plant.encoder_quadrature", "needs an encoder: set plant.encoder_ppr")
    if plant["encoder_phase"] != "aligned" and plant["encoder_ppr"] == 0:
        _fail(src, "plant.encoder_phase", "needs an encoder: set plant.encoder_ppr")
    if plant["velocity_estimator"] == "filtered" and plant["velocity_filter_hz"] <= 0:
        _fail(src, "plant.velocity_filter_hz", "expected > 0 Hz for the 'filtered' estimator")
    for name in MULTIBODY_ONLY:  # refused before the run, not when the plant is built
        if plant["model"] != "multibody" and plant[name]:
            _fail(
                src,
                f"plant.{name}",
                f"applies to the multibody plant only (the {plant['model']} plant has no "
                f"{_MULTIBODY_PARTS.get(name, 'such joints')})",
            )


#: What an ODE plant lacks for each multibody-only setting, for the refusal's message.
_MULTIBODY_PARTS = {"passive_damping": "passive joints", "screw_friction": "screw joint"}


def validate(raw: Mapping[str, Any], src: str = "<scenario>") -> Scenario:
    """Validate a parsed scenario mapping.

    Parameters
    ----------
    raw : mapping
        The parsed TOML.
    src : str
        Where it came from, the first word of every error.

    Returns
    -------
    Scenario
        The scenario with defaults filled (the ``[plant]`` preset's values first, where the
        file gives none).

    Raises
    ------
    ScenarioError
        One line naming ``src``, the dotted key and what was expected.
    """
    data = _validate_table(src, "", SCHEMA, _with_preset(src, raw))
    check_plain_name(src, "name", data["name"])
    if _control_characters(data["output"]["dir"]):
        _fail(src, "output.dir", f"expected a folder path without control characters, got "
              f"{data['output']['dir']!r}")  # fmt: skip
    _check_plant(src, data["plant"])
    if data["controller"]["name"] is None:
        _fail(src, "controller.name", "missing (expected a registered controller name)")
    ctrl = data["controller"]
    if ctrl["feedforward_model"] == "identified" and not ctrl["feedforward_params"]:
        _fail(
            src,
            "controller.feedforward_params",
            "missing: feedforward_model 'identified' needs the parameters file of veloce identify",
        )
    traj = data["trajectory"]
    if (traj["name"] is None) == (traj["points"] is None):
        _fail(src, "trajectory", "expected exactly one of 'name' or 'points'")
    pay = data["plant"]["payload"]
    if pay["schedule"] is not None and (pay["mass"] or pay["toggle_period"]):
        _fail(src, "plant.payload", "give either 'schedule' or 'mass'/'toggle_period'")
    sim = data["simulation"]
    if 0 < pay["toggle_period"] < sim["control_period"]:
        _fail(
            src,
            "plant.payload.toggle_period",
            f"expected 0 (no toggling) or at least the control period "
            f"({sim['control_period']:g} s), got {pay['toggle_period']:g} s",
        )
    _check_against_the_period(src, data["plant"], sim["control_period"], data["duration"])
    if sim["timestep"] is not None:
        ratio = sim["control_period"] / sim["timestep"]
        if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
            _fail(
                src,
                "simulation.control_period",
                f"expected a multiple of simulation.timestep ({sim['timestep']} s), "
                f"got {sim['control_period']} s",
            )
    return Scenario(data=data, raw=copy.deepcopy(dict(raw)))


def load(path: str | Path) -> Scenario:
    """Read and validate a scenario file.

    Parameters
    ----------
    path : str or Path
        The TOML file, or the name of a shipped scenario (``"pd_ff"``, as ``veloce run``
        takes it; :func:`veloce_mj.resources.scenario_file`).

    Returns
    -------
    Scenario
        The validated scenario, with its path and text.

    Raises
    ------
    ScenarioError
        Missing or unreadable file, TOML syntax error, or invalid content.
    """
    from veloce_mj.resources import scenario_file

    path = scenario_file(path)
    text, raw = read_toml(path, "scenario file")
    return replace(validate(raw, str(path)), path=path, text=text)


def payload_schedule(scenario: Scenario, duration: float) -> list[tuple[float, float]]:
    """The payload's changes within the run.

    Parameters
    ----------
    scenario : Scenario
        The validated scenario (its ``[plant.payload]``).
    duration : float
        The run's length, s.

    Returns
    -------
    list of tuple
        (time s, mass kg) of every change, in time order.
    """
    pay = scenario["plant"]["payload"]
    if pay["schedule"] is not None:
        return [(r[0], r[1]) for r in pay["schedule"] if r[0] <= duration]
    if pay["mass"] == 0:
        return []
    if pay["toggle_period"] == 0:
        return [(pay["start"], pay["mass"])]
    out, t, on = [], pay["start"], True
    while t <= duration + 1e-12:
        out.append((t, pay["mass"] if on else 0.0))
        t, on = t + pay["toggle_period"], not on
    return out
