"""The plant's settings are declared once (veloce_mj.plant.settings): the scenario schema, the
options, the hardware preset, the report's effects and the README's tables follow them."""

from __future__ import annotations

import subprocess
import sys
from dataclasses import fields
from pathlib import Path

import pytest

from veloce_mj.engine import scenario as sc
from veloce_mj.plant import drive, settings
from veloce_mj.plant.effects import PlantOptions
from veloce_mj.plant.settings import EFFECTS, HARDWARE_PRESET, SETTING, SETTINGS

README = Path(__file__).resolve().parent.parent / "scenarios" / "README.md"


def readme_table(after: str) -> str:
    """The first markdown table of the README after the line starting with ``after``."""
    lines = README.read_text().splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith(after))
    first = next(i for i in range(start, len(lines)) if lines[i].startswith("|"))
    last = next(i for i in range(first, len(lines)) if not lines[i].startswith("|"))
    return "\n".join(lines[first:last])


def test_the_readme_holds_the_generated_tables():
    """Regenerate with ``python -m veloce_mj.plant.settings`` when a setting changes."""
    assert readme_table("## `[plant]`") == settings.plant_table()
    assert readme_table("### The hardware preset") == settings.preset_table()


def test_the_module_prints_the_tables():
    out = subprocess.run(
        [sys.executable, "-m", "veloce_mj.plant.settings"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    assert settings.plant_table() in out and settings.preset_table() in out


def test_the_schema_has_one_key_per_setting_in_the_declared_order():
    plant = sc.SCHEMA["plant"]
    assert isinstance(plant, dict)
    assert [k for k in plant if k != "payload"] == [s.name for s in SETTINGS]
    assert list(plant)[-2:] == ["payload", SETTINGS[-1].name]
    for s in SETTINGS:
        key = plant[s.name]
        assert isinstance(key, sc.Key)
        assert (key.types, key.default, key.lo, key.hi, key.lo_open, key.choices) == (
            s.types,
            s.default,
            s.lo,
            s.hi,
            s.lo_open,
            s.choices,
        )


def test_a_validated_plant_gives_every_option():
    """Each option comes from its key (converted), the defaults from the declaration."""
    plant = sc.validate(
        {"name": "x", "controller": {"name": "pd_ff"}, "trajectory": {"name": "single_move"}}
    )["plant"]
    options = PlantOptions.from_scenario(plant, seed=3)
    assert options == PlantOptions(seed=3)
    names = [f.name for f in fields(PlantOptions)]
    assert names == [s.field for s in settings.option_settings()] + ["seed"]
    for s in settings.option_settings():
        assert getattr(options, s.field) == s.option_default
        assert type(getattr(options, s.field)) is s.option_type


def test_the_speed_limit_option_is_in_rad_per_s():
    plant = sc.validate(
        {
            "name": "x",
            "controller": {"name": "pd_ff"},
            "trajectory": {"name": "single_move"},
            "plant": {"speed_limit_rpm": 550},
        }
    )["plant"]
    assert PlantOptions.from_scenario(plant).speed_limit == 550 * 2 * 3.141592653589793 / 60


def test_every_hardware_value_is_in_one_effect_and_valid():
    grouped = [k for e in EFFECTS for k in e.keys]
    assert sorted(grouped) == sorted(s.name for s in SETTINGS if s.hardware is not None)
    assert len(set(grouped)) == len(grouped)
    assert list(HARDWARE_PRESET) == grouped
    for need in (n for e in EFFECTS for n in e.needs):
        assert need in settings.EFFECT
    for key, value in HARDWARE_PRESET.items():  # each value passes its key's checks
        sc.validate(
            {
                "name": "x",
                "controller": {"name": "pd_ff"},
                "trajectory": {"name": "single_move"},
                "plant": {key: value, "encoder_ppr": 5000, "velocity_filter_hz": 200.0},
            }
        )


def test_the_drive_estimators_follow_the_setting():
    assert list(drive.ESTIMATORS) == list(SETTING["velocity_estimator"].choices or ())
    assert drive.ESTIMATORS == {
        "exact": 0,
        "difference": 1,
        "filtered": 2,
        "tracking": 3,
        "period": 4,
    }


@pytest.mark.parametrize(
    "key,value,message",
    [
        ("control_delay", 0.5, "plant.control_delay: expected a whole number of control periods"),
        ("torque_limit", 0, "plant.torque_limit: expected > 0, got 0"),
        ("parameter_error", 0.5, "plant.parameter_error: expected <= 0.3, got 0.5"),
        ("encoder_ppr", -1, "plant.encoder_ppr: expected >= 0, got -1"),
        ("model", "x", "plant.model: expected one of multibody, analytical, reduced, got 'x'"),
    ],
)
def test_refusals_name_the_key_as_before(key, value, message):
    from veloce_mj.errors import ScenarioError

    raw = {
        "name": "x",
        "controller": {"name": "pd_ff"},
        "trajectory": {"name": "single_move"},
        "plant": {key: value},
    }
    with pytest.raises(ScenarioError, match="^x.toml: " + message.replace("(", r"\(")):
        sc.validate(raw, "x.toml")
