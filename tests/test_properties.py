"""Property-based tests (hypothesis): whatever a user feeds the workbench ends as promised.

* Scenario tables generated from the schema (``veloce_mj.engine.scenario.SCHEMA``), valid and
  mutated (wrong types, out-of-range and extreme values, unicode, huge tables): validation
  either accepts them or raises :class:`~veloce_mj.errors.ScenarioError` naming the file;
  nothing else escapes.
* Scenario files and command-line numbers (NaN, inf, negatives, huge, garbage) through the
  ``veloce`` entry point: every case ends in exit 0, 2 or 3, with no traceback, and writes
  nothing outside its output folder.

Budget: the default profile keeps this file to about half a minute on 2 cores; set
``HYPOTHESIS_PROFILE=long`` (a benchmark, not run by CI) for 10x the examples.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from veloce_mj.engine import scenario as sc
from veloce_mj.errors import ScenarioError

settings.register_profile(
    "default_budget",
    max_examples=60,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
)
settings.register_profile("long", parent=settings.get_profile("default_budget"), max_examples=600)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "default_budget"))

#: Values of every kind a TOML file can hold, extremes included.
ANY_VALUE = st.recursive(
    st.none()
    | st.booleans()
    | st.integers(min_value=-(2**70), max_value=2**70)
    | st.floats(allow_nan=True, allow_infinity=True)
    | st.text(max_size=30),
    lambda inner: (
        st.lists(inner, max_size=5) | st.dictionaries(st.text(max_size=8), inner, max_size=4)
    ),
    max_leaves=12,
)


def valid_value(key: sc.Key) -> st.SearchStrategy[Any]:
    """Values a key accepts (its type, range and choices)."""
    if key.choices:
        return st.sampled_from(key.choices)
    if bool in key.types:
        return st.booleans()
    if str in key.types:
        return st.text(
            alphabet=st.characters(min_codepoint=97, max_codepoint=122), min_size=1, max_size=12
        )
    lo = key.lo if key.lo is not None else -1e6
    hi = key.hi if key.hi is not None else 1e6
    if int in key.types and float not in key.types:
        return st.integers(min_value=int(lo), max_value=int(min(hi, 2**31)))
    return st.floats(min_value=lo, max_value=hi, exclude_min=key.lo_open, allow_nan=False)


def table_of(schema: dict[str, Any], valid: bool) -> st.SearchStrategy[dict[str, Any]]:
    """A table with a random subset of the schema's scalar keys (valid or any values)."""
    keys = {k: v for k, v in schema.items() if isinstance(v, sc.Key)}
    return st.fixed_dictionaries(
        {}, optional={k: (valid_value(v) if valid else ANY_VALUE) for k, v in keys.items()}
    )


BASE = {"name": "p", "controller": {"name": "pd_ff"}, "trajectory": {"name": "single_move"}}


@st.composite
def scenario_tables(draw: st.DrawFn, valid: bool) -> dict[str, Any]:
    raw: dict[str, Any] = {k: dict(v) if isinstance(v, dict) else v for k, v in BASE.items()}
    for section in ("simulation", "plant", "output"):
        schema = sc.SCHEMA[section]
        assert isinstance(schema, dict)
        raw[section] = draw(table_of(schema, valid))
    if not valid:  # unknown keys, unicode and huge tables at any level
        extra = draw(st.dictionaries(st.text(min_size=1, max_size=10), ANY_VALUE, max_size=3))
        raw[draw(st.sampled_from(["plant", "simulation", "output", "controller"]))].update(extra)
    return raw


@given(scenario_tables(valid=True))
def test_valid_tables_validate_or_name_a_cross_key_rule(raw):
    """Values within each key's spec pass, except cross-key rules, which name their key."""
    try:
        s = sc.validate(raw, "gen.toml")
    except ScenarioError as exc:
        assert str(exc).startswith("gen.toml: ") and "\n" not in str(exc)
        return
    for section in ("simulation", "plant", "output"):
        for key, value in raw[section].items():
            if key != "control_delay":  # normalized to an int
                assert s[section][key] == value or (value != value)


@given(scenario_tables(valid=False))
def test_mutated_tables_are_accepted_or_refused_in_one_line(raw):
    try:
        sc.validate(raw, "gen.toml")
    except ScenarioError as exc:
        assert str(exc).startswith("gen.toml: ") and "\n" not in str(exc)


@given(st.binary(max_size=600) | st.text(max_size=400))
def test_any_file_content_is_a_scenario_or_a_one_line_error(tmp_path_factory, content):
    f = tmp_path_factory.mktemp("f") / "x.toml"
    if isinstance(content, bytes):
        f.write_bytes(content)
    else:
        f.write_text(content, encoding="utf-8", errors="surrogatepass")
    try:
        sc.load(f)
    except ScenarioError as exc:
        assert str(exc).startswith(str(f)) and "\n" not in str(exc)


# ------------------------------------------------------------------- the entry point
NUMBERS = st.sampled_from(["nan", "inf", "-inf", "-1", "0", "1e300", "-6.5e-1", "abc", "1e-300"])


def run_cli(argv: list[str], cwd: Path, capsys: pytest.CaptureFixture[str]) -> tuple[int, str]:
    from veloce_mj.cli import main

    old = Path.cwd()
    os.chdir(cwd)
    try:
        try:
            code = main(argv)
        except SystemExit as exc:  # argparse's own errors
            code = int(exc.code or 0)
    finally:
        os.chdir(old)
    return code, capsys.readouterr().err


def files_under(folder: Path) -> set[Path]:
    return {p for p in folder.rglob("*")}


COMMANDS = [
    ["run", "pd_ff", "--no-plots", "--no-mcap", "--out", "o", "--duration", "{x}"],
    ["run", "pd_ff", "--no-plots", "--no-mcap", "--out", "o", "--duration", "0.05",
     "--control-period", "{x}"],
    ["ik", "0", "0", "{x}", "0"],
    ["fk", "{x}", "0", "0", "0"],
    ["fractional", "step", "--out", "o", "--t-end", "{x}"],
    ["tune", "pd_ff", "--params", "kp", "--bounds", "1:2", "--alpha1", "{x}", "--out", "o",
     "--iterations", "1", "--particles", "2", "--workers", "1", "--duration", "0.05"],
]  # fmt: skip


@settings(max_examples=25)
@given(st.sampled_from(range(len(COMMANDS))), NUMBERS)
def test_cli_numbers_end_in_a_promised_exit_code(tmp_path_factory, capsys, which, x):
    folder = tmp_path_factory.mktemp("cli")
    argv = [a.replace("{x}", x) for a in COMMANDS[which]]
    code, err = run_cli(argv, folder, capsys)
    assert code in (0, 2, 3), (argv, code, err)
    assert "Traceback" not in err and "internal error" not in err, err
    outside = {p for p in files_under(folder) if not p.is_relative_to(folder / "o")}
    assert not outside, outside


@settings(max_examples=12)
@given(scenario_tables(valid=False))
def test_generated_scenario_files_run_or_fail_cleanly(tmp_path_factory, capsys, raw):
    import tomlkit

    folder = tmp_path_factory.mktemp("scn")
    raw = {**raw, "duration": 0.05}
    raw.setdefault("output", {})
    try:
        text = tomlkit.dumps(raw)
    except Exception:  # noqa: BLE001 - not representable in TOML: nothing to feed
        return
    (folder / "s.toml").write_text(text, encoding="utf-8", errors="surrogatepass")
    code, err = run_cli(["run", "s.toml", "--no-plots", "--out", "o"], folder, capsys)
    assert code in (0, 2, 3), (code, err)
    assert "Traceback" not in err and "internal error" not in err, err
    outside = {
        p for p in files_under(folder) if p.name != "s.toml" and not p.is_relative_to(folder / "o")
    }
    assert not outside, outside


# ------------------------------------------------------------------- declared ranges
def _ranged_keys(schema: dict[str, Any], prefix: str = "") -> list[tuple[str, sc.Key]]:
    out = []
    for k, v in schema.items():
        if isinstance(v, dict):
            out += _ranged_keys(v, f"{prefix}{k}.")
        elif isinstance(v, sc.Key) and (v.lo is not None or v.hi is not None):
            out.append((f"{prefix}{k}", v))
    return out


def _edges(key: sc.Key) -> list[tuple[float, bool]]:
    """(value, inside the declared range) at and just beyond each bound of ``key``: the
    neighbouring integer for an integer key, the neighbouring float otherwise."""
    import math

    integer = int in key.types and float not in key.types

    def step(x: float, up: bool) -> float:
        return (
            (x + (1 if up else -1)) if integer else math.nextafter(x, math.inf if up else -math.inf)
        )

    out: list[tuple[float, bool]] = []
    if key.lo is not None:
        out += [(step(key.lo, False), False), (key.lo, not key.lo_open)]
        if key.lo_open:
            out.append((step(key.lo, True), True))
    if key.hi is not None:
        out += [(key.hi, True), (step(key.hi, True), False)]
    return out


RANGED = [
    (name, value, inside) for name, key in _ranged_keys(sc.SCHEMA) for value, inside in _edges(key)
]
RANGE_WORDS = ("expected >", "expected <=", "expected masses in")


@pytest.mark.parametrize("name, value, inside", RANGED, ids=[f"{n}={v!r}" for n, v, _ in RANGED])
def test_every_key_at_and_beyond_its_declared_range(name, value, inside):
    """Every key with a declared range (``sc.SCHEMA``), at each bound and one step beyond
    it: beyond is refused in one line naming the key and its range; at a bound (or just
    inside an open one) no range rule refuses it (a cross-key rule may, naming its own)."""
    import copy

    raw: dict[str, Any] = copy.deepcopy(BASE)
    *tables, last = name.split(".")
    table = raw
    for t in tables:
        table = table.setdefault(t, {})
    table[last] = int(value) if isinstance(value, int) else value
    try:
        sc.validate(raw, "gen.toml")
    except ScenarioError as exc:
        message = str(exc)
        assert message.startswith("gen.toml: ") and "\n" not in message
        ranged = message.startswith(f"gen.toml: {name}: ") and any(
            w in message for w in RANGE_WORDS
        )
        assert ranged != inside, message
        return
    assert inside, (name, value)
