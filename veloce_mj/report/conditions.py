"""What the Monte-Carlo comparison runs: its plants, the effects alone, the sensitivity
variants and the cases of every thesis table.

* :data:`PLANTS`: the ``--plant`` columns (``ideal``; ``hardware`` = ``plant.preset =
  "hardware"``; ``analytical`` / ``reduced`` = ``plant.model``), each with the control period
  and physics step its seeds run at (the converged 0.1 ms / 0.1 ms; the reduced plant, which
  calls Pinocchio four times per RK4 step, at 1 ms / 1 ms and without the studies).
* :data:`EFFECTS`: the gap attribution's conditions on the ideal plant: the thesis-model
  feed-forward, the analytical plant, and each effect of the hardware preset alone
  (:data:`veloce_mj.plant.settings.EFFECTS`, with the preset's values).
* :data:`VARIANTS`: the sensitivity of the thesis' conclusions: MRAC's epsilon and the Charef
  band of the fractional elements.
* :data:`ROBUSTNESS`: the robustness of the verdicts on the hardware plant: each assumption
  of the hardware preset moved over its plausible range (the velocity estimator and its
  cut-off, the torque-loop bandwidth, friction +-50 %, the control delay, the physics step
  halved, :data:`HALF_STEP`), grouped by assumption (:attr:`Variant.assumption`).
  :data:`HALF_STEP` alone also gives each report cell's numerical error.
* :data:`CASES`: the 14 runs behind the thesis tables (10 thesis cases and the PD-FF
  baseline on the first scenario of each table).

A condition draws from the scenario's seed only through the seeded settings (parameter error
and measurement noise, :func:`draws_from_seed`); one that draws nothing gives the same numbers for
every seed, so it runs once and its column says so.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

from veloce_mj.errors import ParameterError
from veloce_mj.plant.settings import EFFECTS as HARDWARE_EFFECTS
from veloce_mj.plant.settings import HARDWARE_PRESET, SETTINGS, Effect, effect_overrides

from .study import BASELINE, BASELINE_SUFFIX, COMPARISON_PERIOD, PHYSICS_STEP, file_stem
from .thesis import TABLES


def _frozen(d: Mapping[str, Any]) -> Mapping[str, Any]:
    return MappingProxyType(dict(d))


@dataclass(frozen=True)
class Condition:
    """A plant (a ``--plant`` column or one effect alone): scenario overrides and steps.

    Attributes
    ----------
    name : str
        Short name (the key of its runs; a ``--plant`` value for :data:`PLANTS`).
    label : str
        What it is, for the report's tables.
    overrides : mapping
        Dotted-key overrides (:meth:`Scenario.with_overrides`) on every case.
    period : float
        Control period of its seeds, s.
    timestep : float
        Physics (or RK4) step, s.
    studies : bool
        Also the control-period study, physics-step check, figures and sensitivity.
    """

    name: str
    label: str
    overrides: Mapping[str, Any] = field(default_factory=dict)
    period: float = COMPARISON_PERIOD
    timestep: float = PHYSICS_STEP
    studies: bool = True


#: The ``--plant`` columns.
PLANTS: dict[str, Condition] = {
    "ideal": Condition("ideal", "ideal multibody plant (MuJoCo), Pinocchio feed-forward"),
    "hardware": Condition(
        "hardware",
        'multibody plant, plant.preset = "hardware" (every effect below together)',
        _frozen({"plant.preset": "hardware"}),
    ),
    "analytical": Condition(
        "analytical",
        "analytical plant (thesis eqs 2.19-2.21, corrected; RK4), Pinocchio feed-forward",
        _frozen({"plant.model": "analytical"}),
    ),
    "reduced": Condition(
        "reduced",
        "reduced plant (Pinocchio closed-loop M, C, G; RK4), 1 ms control and RK4 step",
        _frozen({"plant.model": "reduced"}),
        period=1e-3,
        timestep=1e-3,
        studies=False,
    ),
}


def _alone(effect: Effect) -> Condition:
    """The ideal plant with one effect of the hardware preset switched on, at its value."""
    return Condition(
        name=effect.name,
        label=effect.label(HARDWARE_PRESET),
        overrides=_frozen(effect_overrides(effect)),
    )


#: The gap attribution: the ideal plant with one change each (``PLANTS["ideal"]`` is the base):
#: the feed-forward's model, the plant's model, then each effect of the hardware preset in
#: the order of its declaration, the speed limit (the drive's rating) last.
EFFECTS: tuple[Condition, ...] = (
    Condition(
        "thesis_ff",
        "thesis-model feed-forward (feedforward_model = analytical_thesis)",
        _frozen({"controller.feedforward_model": "analytical_thesis"}),
    ),
    PLANTS["analytical"],
    *(_alone(e) for e in sorted(HARDWARE_EFFECTS, key=lambda e: e.name == "speed_limit")),
)


@dataclass(frozen=True)
class TableCase:
    """One run behind a thesis table: a scenario file, possibly with the PD-FF baseline.

    Attributes
    ----------
    fname : str
        Scenario file name (``scenarios/``).
    baseline : bool
        The controller replaced by the PD-FF baseline (:data:`~veloce_mj.report.study.BASELINE`).
    """

    fname: str
    baseline: bool = False

    @property
    def stem(self) -> str:
        """The scenario's name without ``.toml``."""
        return file_stem(self.fname)

    @property
    def extra(self) -> str:
        """Key suffix: ``+pd_ff`` for the baseline."""
        return BASELINE_SUFFIX if self.baseline else ""

    @property
    def name(self) -> str:
        """``<stem><extra>``, e.g. ``mrac_pd_io+pd_ff``."""
        return self.stem + self.extra

    @property
    def controller(self) -> dict[str, Any] | None:
        """The controller override (the baseline's), or None."""
        return BASELINE if self.baseline else None

    @property
    def mrac(self) -> bool:
        """An MRAC-PD run (also evaluated against the reference-model output q_m)."""
        return not self.baseline and self.stem.startswith("mrac_pd")

    @property
    def fractional(self) -> bool:
        """A thesis case with a fractional element (FO adaptation or FO filter)."""
        return not self.baseline and "_fo" in self.stem


def _table_cases() -> tuple[TableCase, ...]:
    cases: list[TableCase] = []
    for table in TABLES:
        cases += [TableCase(fname) for _, fname in table.rows]
        cases.append(TableCase(table.rows[0][1], baseline=True))
    return tuple(cases)


#: Every run behind the thesis tables, in table order (each table's cases, then its baseline).
CASES = _table_cases()


@dataclass(frozen=True)
class Variant:
    """A change of the controllers for the sensitivity study.

    Attributes
    ----------
    name : str
        Short name (the key of its runs); ``"base"`` is the scenarios as shipped.
    label : str
        What changes, for the report.
    overrides : mapping
        Dotted-key overrides on the cases it changes.
    mrac_only, fractional_only : bool
        Which cases the overrides apply to (MRAC-PD cases; cases with a fractional element).
    period : float or None
        A control period (and physics step) for every case of the variant, s; None: the
        condition's. With a period every case runs in the variant (its IO twins too).
    first_seed_only : bool
        Runs seed 0 only (an expensive variant); its verdicts are a single draw.
    plant_wide : bool
        A change of the plant (or the integration): applies to every case, the PD-FF
        baseline included.
    timestep_scale : float or None
        Multiplies the condition's physics step (None: unchanged).
    assumption : str
        The assumption the variant moves (robustness table's groups; "" for the sensitivity).
    """

    name: str
    label: str
    overrides: Mapping[str, Any] = field(default_factory=dict)
    mrac_only: bool = False
    fractional_only: bool = False
    period: float | None = None
    first_seed_only: bool = False
    plant_wide: bool = False
    timestep_scale: float | None = None
    assumption: str = ""

    def changes(self, case: TableCase) -> bool:
        """Whether ``case`` runs in this variant (else its base run stands for it)."""
        if self.name == BASE.name or self.period is not None or self.plant_wide:
            return True
        return self.applies(case)

    def applies(self, case: TableCase) -> bool:
        """Whether the variant's overrides apply to ``case``."""
        if self.plant_wide:
            return True
        if case.baseline:
            return False
        if self.mrac_only and not case.mrac:
            return False
        return not (self.fractional_only and not case.fractional)


BASE = Variant("base", "as shipped")
#: Charef band of the fractional elements at 0.1 ms: the widest round value below the
#: Nyquist frequency pi/0.1 ms = 31416 rad/s that the discretization admits.
CHAREF_WIDE_01MS = 3e4
#: The thesis' rule omega_max >= 100 omega_h, e.g. 1e5 rad/s: needs a control period below
#: pi/1e5 = 0.0314 ms; run at this period (control and physics), s.
CHAREF_1E5_PERIOD = 2.5e-5

#: Parts of the Monte-Carlo comparison besides the thesis tables (all by default).
PARTS = ("attribution", "sensitivity", "periods", "physics", "figures")

#: The sensitivity variants (``BASE`` first).
VARIANTS: tuple[Variant, ...] = (
    BASE,
    Variant(
        "eps_3.16e-5",
        "MRAC epsilon 3.16e-5 (edge of the stable window)",
        _frozen({"controller.params.epsilon": 3.16e-5}),
        mrac_only=True,
    ),
    Variant(
        "eps_1e-3",
        "MRAC epsilon 1e-3",
        _frozen({"controller.params.epsilon": 1e-3}),
        mrac_only=True,
    ),
    Variant(
        "charef_3e4",
        f"Charef band up to {CHAREF_WIDE_01MS:g} rad/s (widest below pi/0.1 ms)",
        _frozen({"controller.params.omega_max": CHAREF_WIDE_01MS}),
        fractional_only=True,
    ),
    Variant(
        "charef_1e5",
        f"Charef band up to 1e+05 rad/s at {CHAREF_1E5_PERIOD * 1e3:g} ms control and physics "
        "step (every case, seed 0)",
        _frozen({"controller.params.omega_max": 1e5}),
        fractional_only=True,
        period=CHAREF_1E5_PERIOD,
        first_seed_only=True,
    ),
)


#: The physics step halved on every case: the robustness table's "physics step" and the
#: numerical error of each report cell (``numerical_error_pct``).
HALF_STEP = Variant(
    "half_step",
    "physics step halved (h/2), every case",
    plant_wide=True,
    timestep_scale=0.5,
    assumption="physics step",
)


def _scaled_friction(factor: float) -> Variant:
    keys = ("viscous_friction", "dry_friction")
    over = {f"plant.{k}": round(HARDWARE_PRESET[k] * factor, 12) for k in keys}
    values = ", ".join(f"{k} {v:g}" for k, v in zip(keys, over.values(), strict=True))
    return Variant(
        f"friction_x{factor:g}",
        f"friction x {factor:g} ({values})",
        _frozen(over),
        plant_wide=True,
        assumption="friction",
    )


def _setting(name: str, assumption: str, key: str, value: Any, label: str) -> Variant:
    return Variant(
        name, label, _frozen({f"plant.{key}": value}), plant_wide=True, assumption=assumption
    )


#: The robustness variants on the hardware plant, grouped by :attr:`Variant.assumption`
#: (each moves one assumption of :data:`~veloce_mj.plant.settings.HARDWARE_PRESET` to an end
#: of its plausible range; the preset's own value is the base).
ROBUSTNESS: tuple[Variant, ...] = (
    _setting(
        "velocity_difference",
        "velocity estimator",
        "velocity_estimator",
        "difference",
        "velocity estimator: backward difference of the counts (no low-pass)",
    ),
    _setting(
        "velocity_period",
        "velocity estimator",
        "velocity_estimator",
        "period",
        "velocity estimator: 1/T, counts moved over the time between count edges",
    ),
    *(
        _setting(
            f"velocity_filter_{hz:g}hz",
            "velocity estimator",
            "velocity_filter_hz",
            hz,
            f"velocity estimator: filtered at {hz:g} Hz",
        )
        for hz in (50.0, 800.0)
    ),
    *(
        _setting(
            f"torque_loop_{hz:g}hz",
            "torque-loop bandwidth",
            "actuator_bandwidth_hz",
            hz,
            f"torque loop {hz:g} Hz",
        )
        for hz in (250.0, 2000.0)
    ),
    _scaled_friction(0.5),
    _scaled_friction(1.5),
    *(
        _setting(
            f"delay_{d}",
            "control delay",
            "control_delay",
            d,
            f"control delay {d} control period(s)",
        )
        for d in (0, 2)
    ),
    HALF_STEP,
)
#: The assumptions of :data:`ROBUSTNESS`, in order.
ASSUMPTIONS: tuple[str, ...] = tuple(dict.fromkeys(v.assumption for v in ROBUSTNESS))


def robust_column(condition: Condition) -> bool:
    """Whether the robustness variants run on ``condition``: a studied column on the
    hardware preset (the variants move the preset's values)."""
    return condition.studies and condition.overrides.get("plant.preset") == "hardware"


def parse_plants(text: str) -> tuple[str, ...]:
    """The ``--plant`` list: comma-separated names of :data:`PLANTS`, in the given order.

    Parameters
    ----------
    text : str
        The option's value.

    Returns
    -------
    tuple of str
        The plants' names.

    Raises
    ------
    ParameterError
        An empty list, an unknown name or a repeated one.
    """
    return _names("--plant", text, tuple(PLANTS), what="plant")


def _names(option: str, text: str, known: tuple[str, ...], what: str = "name") -> tuple[str, ...]:
    """A comma-separated list of ``known`` names, in the given order (one-line errors naming
    ``option``: empty, unknown or repeated names)."""
    names = tuple(p.strip() for p in text.split(","))
    if not names or any(not n for n in names):
        kind = f" of {what}s" if what != "name" else ""
        raise ParameterError(f"{option}: expected a comma-separated list{kind}, got {text!r}")
    unknown = [n for n in names if n not in known]
    if unknown:
        raise ParameterError(
            f"{option}: unknown {what} {unknown[0]!r} (expected one of {', '.join(known)})"
        )
    if len(set(names)) != len(names):
        raise ParameterError(f"{option}: a {what} is repeated in {text!r}")
    return names


def parse_cases(text: str) -> tuple[str, ...]:
    """The ``--cases`` list: comma-separated names of :data:`CASES` (``l1_ff_io``,
    ``l1_ff_io+pd_ff``, ...).

    Parameters
    ----------
    text : str
        The option's value.

    Returns
    -------
    tuple of str
        The cases' names.

    Raises
    ------
    ParameterError
        An empty list, an unknown name or a repeated one.
    """
    return _names("--cases", text, tuple(c.name for c in CASES))


def parse_parts(text: str) -> tuple[str, ...]:
    """The ``--parts`` list: comma-separated parts of the comparison, or ``none``.

    Parameters
    ----------
    text : str
        The option's value.

    Returns
    -------
    tuple of str
        The parts (:data:`PARTS`); empty for ``none``.

    Raises
    ------
    ParameterError
        An empty list, an unknown name or a repeated one.
    """
    if text.strip() == "none":
        return ()
    return _names("--parts", text, PARTS)


def conditions_by_name() -> dict[str, Condition]:
    """Every condition (plants and effects) by name."""
    out = dict(PLANTS)
    out.update({c.name: c for c in EFFECTS})
    return out


def draws_from_seed(condition: Condition) -> bool:
    """Whether runs of ``condition`` depend on the scenario's seed.

    Decided on the validated scenario (the preset's values filled in) by the seeded
    settings (:attr:`veloce_mj.plant.settings.Setting.seeded`: parameter error, noise, the
    encoder's phase) away from their defaults, so a preset that switches a seeded effect on
    counts.

    Parameters
    ----------
    condition : Condition
        A plant or an effect alone.

    Returns
    -------
    bool
        True when a seeded setting differs from its default.
    """
    from veloce_mj.engine import scenario as sc

    from .study import scenario_dir

    scn = sc.load(scenario_dir() / CASES[0].fname).with_overrides(dict(condition.overrides))
    plant = scn["plant"]
    return any(plant[s.name] != s.default for s in SETTINGS if s.seeded)
