"""Campaign specs: the TOML format of ``veloce sweep``, validated and expanded into runs.

The format is documented in :mod:`veloce_mj.design.campaigns.sweep`. :func:`load_spec` reads and
validates a file (every run's scenario is built once, so a bad key fails before anything
runs); :meth:`CampaignSpec.runs` expands variants x grid points x random samples x seeds into
:class:`RunSpec` items, each with a stable id (:func:`run_id_of`: a hash of its variant,
overrides and seed, so the same spec always yields the same ids, whatever the order).
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import os
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NoReturn

import numpy as np

from veloce_mj.engine.scenario import Scenario, check_plain_name, load
from veloce_mj.errors import ScenarioError, VeloceError
from veloce_mj.files import read_toml

#: A variant: (name, overrides of dotted scenario keys).
Variant = tuple[str, dict[str, Any]]

_TABLES = {"campaign", "overrides", "grid", "random", "variants"}
_CAMPAIGN_KEYS = {"name", "base", "seeds", "samples", "sample_seed", "description"}
#: Most runs a campaign may hold: every run is expanded, checked (its distinct scenarios
#: preflighted) and kept in memory before the first one starts, which at this size is
#: already minutes and about a GiB; a larger study is several campaigns (or a sample).
MAX_RUNS = 100_000
_RANDOM_FORMS = (
    "expected one of { uniform = [lo, hi] }, { loguniform = [lo, hi] }, { choice = [...] }"
)


@dataclass(frozen=True)
class RunSpec:
    """One run of a campaign.

    Attributes
    ----------
    run_id : str
        Stable id (hash of variant, overrides and seed).
    index : int
        Position in the expanded campaign (0-based).
    variant : str
        Variant name.
    sample : int
        Random-draw index within its grid point.
    seed : int
        Scenario seed.
    overrides : dict[str, Any]
        Every override of this run (dotted keys), including ``seed``.
    swept : dict[str, Any]
        The overrides that vary across the campaign (the CSV columns).
    """

    run_id: str
    index: int
    variant: str
    sample: int
    seed: int
    overrides: dict[str, Any]
    swept: dict[str, Any]


@dataclass(frozen=True)
class CampaignSpec:
    """A parsed campaign spec (format: :mod:`veloce_mj.design.campaigns.sweep`).

    Attributes
    ----------
    name : str
        Campaign name (default output folder ``runs/<name>``).
    base : Scenario
        The base scenario.
    seeds : tuple[int, ...]
        Scenario seeds.
    samples : int
        Random draws per grid point.
    sample_seed : int
        Seed of the random draws.
    fixed : dict[str, Any]
        Overrides applied to every run.
    grid : dict[str, list[Any]]
        Key -> list of values.
    random : dict[str, dict[str, Any]]
        Key -> {"uniform": [lo, hi]} | {"loguniform": [lo, hi]} | {"choice": [...]}.
    variants : tuple[Variant, ...]
        (name, overrides) pairs.
    path : Path or None
        The spec file.
    """

    name: str
    base: Scenario
    seeds: tuple[int, ...] = (0,)
    samples: int = 1
    sample_seed: int = 0
    fixed: dict[str, Any] = field(default_factory=dict)
    grid: dict[str, list[Any]] = field(default_factory=dict)
    random: dict[str, dict[str, Any]] = field(default_factory=dict)
    variants: tuple[Variant, ...] = (("base", {}),)
    path: Path | None = None

    def swept_keys(self) -> list[str]:
        """Override keys that vary across runs, in column order."""
        keys = list(self.grid) + [k for k in self.random if k not in self.grid]
        for _, ov in self.variants:
            keys += [k for k in ov if k not in keys]
        return keys

    @property
    def run_count(self) -> int:
        """Runs of the campaign (variants x grid points x samples x seeds), computed without
        expanding it."""
        return (
            len(self.variants)
            * math.prod(map(len, self.grid.values()))
            * self.samples
            * len(self.seeds)
        )

    def runs(self) -> list[RunSpec]:
        """The expanded campaign (variants x grid x samples x seeds), validated."""
        return list(_expand(self))


# --------------------------------------------------------------------------- parsing


def _fail(src: str, key: str, msg: str) -> NoReturn:
    raise ScenarioError(f"{src}: {key}: {msg}")


def _is_int(v: object) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _check_random(src: str, key: str, spec: object) -> dict[str, Any]:
    """One ``[random]`` entry, checked: ``{kind: argument}``."""
    if not (isinstance(spec, dict) and len(spec) == 1):
        _fail(src, f"random.{key}", _RANDOM_FORMS)
    ((kind, arg),) = spec.items()
    if kind in ("uniform", "loguniform"):
        ok = (
            isinstance(arg, list)
            and len(arg) == 2
            and all(isinstance(v, int | float) and not isinstance(v, bool) for v in arg)
            and arg[0] <= arg[1]
            and (kind == "uniform" or arg[0] > 0)
        )
        if not ok:
            _fail(
                src,
                f"random.{key}.{kind}",
                "expected [lo, hi] with lo <= hi" + (" and lo > 0" if kind == "loguniform" else ""),
            )
        return {kind: [float(arg[0]), float(arg[1])]}
    if kind == "choice":
        if not (isinstance(arg, list) and arg):
            _fail(src, f"random.{key}.choice", "expected a non-empty list")
        return {kind: list(arg)}
    _fail(src, f"random.{key}", f"unknown distribution {kind!r} (uniform, loguniform, choice)")


def _campaign_table(raw: Mapping[str, Any], src: str) -> dict[str, Any]:
    """The ``[campaign]`` table, after checking the table names and its keys."""
    unknown = sorted(set(raw) - _TABLES)
    if unknown:
        _fail(src, unknown[0], f"unknown table (expected: {', '.join(sorted(_TABLES))})")
    camp = raw.get("campaign")
    if not isinstance(camp, dict):
        _fail(src, "campaign", "missing table")
    bad = sorted(set(camp) - _CAMPAIGN_KEYS)
    if bad:
        _fail(
            src,
            f"campaign.{bad[0]}",
            f"unknown key (expected: {', '.join(sorted(_CAMPAIGN_KEYS))})",
        )
    if not isinstance(camp.get("base"), str):
        _fail(src, "campaign.base", "expected the base scenario's path (string)")
    return camp


def _seeds(camp: Mapping[str, Any], base: Scenario, src: str) -> list[int]:
    """``campaign.seeds`` (an int or a list of distinct ints >= 0; default the base's)."""
    seeds = camp.get("seeds", [base["seed"]])
    if _is_int(seeds):
        seeds = [seeds]
    if not (isinstance(seeds, list) and seeds and all(_is_int(s) and s >= 0 for s in seeds)):
        _fail(src, "campaign.seeds", "expected a non-empty list of integers >= 0")
    if len(set(seeds)) != len(seeds):
        _fail(src, "campaign.seeds", "repeated seed")
    return seeds


def _sampling(camp: Mapping[str, Any], src: str) -> tuple[int, int]:
    """(``campaign.samples``, ``campaign.sample_seed``)."""
    samples = camp.get("samples", 1)
    if not (_is_int(samples) and samples >= 1):
        _fail(src, "campaign.samples", "expected an integer >= 1")
    sample_seed = camp.get("sample_seed", 0)
    if not _is_int(sample_seed):
        _fail(src, "campaign.sample_seed", "expected an integer")
    return samples, sample_seed


def _override_tables(
    raw: Mapping[str, Any], src: str
) -> tuple[dict[str, Any], dict[str, list[Any]], dict[str, dict[str, Any]]]:
    """(``[overrides]``, ``[grid]``, ``[random]``), checked against each other."""
    fixed = raw.get("overrides", {})
    if not isinstance(fixed, dict):
        _fail(src, "overrides", "expected a table of dotted keys")
    grid = raw.get("grid", {})
    if not isinstance(grid, dict) or not all(isinstance(v, list) and v for v in grid.values()):
        _fail(src, "grid", "expected key = [values...] (non-empty lists)")
    random = raw.get("random", {})
    if not isinstance(random, dict):
        _fail(src, "random", "expected a table")
    random = {k: _check_random(src, k, v) for k, v in random.items()}
    both = sorted(set(grid) & set(random))
    if both:
        _fail(src, f"random.{both[0]}", "also in [grid]")
    if "seed" in grid or "seed" in random or "seed" in fixed:
        _fail(src, "seed", "use campaign.seeds to set the scenario seed")
    return dict(fixed), dict(grid), random


def _variants(raw: Mapping[str, Any], src: str) -> list[Variant]:
    """The ``[[variants]]`` tables as (name, overrides), names distinct."""
    variants_raw = raw.get("variants", [])
    if not isinstance(variants_raw, list):
        _fail(src, "variants", "expected [[variants]] tables")
    variants: list[Variant] = []
    for i, v in enumerate(variants_raw):
        if not (isinstance(v, dict) and isinstance(v.get("name"), str)):
            _fail(src, f"variants[{i}].name", "expected a string")
        bad = sorted(set(v) - {"name", "overrides"})
        if bad:
            _fail(src, f"variants[{i}].{bad[0]}", "unknown key (expected name, overrides)")
        check_plain_name(src, f"variants[{i}].name", v["name"])
        ov = v.get("overrides", {})
        if not isinstance(ov, dict):
            _fail(src, f"variants[{i}].overrides", "expected a table of dotted keys")
        variants.append((v["name"], dict(ov)))
    names = [n for n, _ in variants]
    if len(set(names)) != len(names):
        _fail(src, "variants", "repeated variant name")
    return variants


def parse_spec(
    raw: Mapping[str, Any], src: str = "<spec>", root: Path | None = None
) -> CampaignSpec:
    """Validate a parsed spec mapping; ``root`` is the folder ``campaign.base`` is relative to.

    Raises
    ------
    ScenarioError
        Unknown key, wrong type, missing base, or an invalid run scenario.
    """
    camp = _campaign_table(raw, src)
    base_path = Path(camp["base"])
    if not base_path.is_absolute() and root is not None and (root / base_path).exists():
        base_path = root / base_path  # beside the spec; else as given: a shipped name too
    base = load(base_path)
    name = camp.get("name", base.name + "_sweep")
    check_plain_name(src, "campaign.name", name)  # it names the campaign's folder and files
    seeds = _seeds(camp, base, src)
    samples, sample_seed = _sampling(camp, src)
    fixed, grid, random = _override_tables(raw, src)
    variants = _variants(raw, src)
    spec = CampaignSpec(
        name=name,
        base=base,
        seeds=tuple(seeds),
        samples=samples,
        sample_seed=sample_seed,
        fixed=fixed,
        grid=grid,
        random=random,
        variants=tuple(variants) or (("base", {}),),
        path=Path(src) if src != "<spec>" else None,
    )
    if spec.run_count > MAX_RUNS:  # before any expansion: its size is known from the spec
        raise ScenarioError(
            f"{src}: the campaign has {spec.run_count:,} runs (variants x grid points x "
            f"samples x seeds), more than {MAX_RUNS:,}: split it into campaigns, or sample the "
            "space ([random] with campaign.samples)"
        )
    spec.runs()  # validates every run's scenario now
    return spec


def load_spec(path: str | os.PathLike[str]) -> CampaignSpec:
    """Read and validate a campaign spec TOML file (paths relative to its folder).

    Raises
    ------
    ScenarioError
        Missing or unreadable file, TOML syntax error, or an invalid spec.
    """
    path = Path(path)
    _, raw = read_toml(path, "campaign spec")
    return parse_spec(raw, str(path), path.parent)


# --------------------------------------------------------------------------- expansion


def _draw(rng: np.random.Generator, spec: Mapping[str, Any]) -> Any:
    """One value of a ``[random]`` distribution."""
    ((kind, arg),) = spec.items()
    if kind == "uniform":
        return float(rng.uniform(arg[0], arg[1]))
    if kind == "loguniform":
        return float(math.exp(rng.uniform(math.log(arg[0]), math.log(arg[1]))))
    return arg[int(rng.integers(len(arg)))]


def canonical_json(obj: object) -> str:
    """Compact JSON with sorted keys (non-JSON values by ``str``): one text per value."""
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), default=str)


def run_id_of(variant: str, overrides: Mapping[str, Any]) -> str:
    """Stable run id: 12 hex digits of the SHA-1 of the variant and its overrides."""
    return hashlib.sha1(canonical_json([variant, dict(overrides)]).encode()).hexdigest()[:12]


def check_run(scenario: Scenario, checked: set[str]) -> None:
    """Make every check the run's simulation would make before it runs
    (:func:`veloce_mj.engine.simulation.preflight`: its size, trajectory, windows and
    records, the controller's parameters), once per distinct scenario apart from the seed,
    so that a run the engine would refuse (a grid value its controller refuses, a duration
    beyond the memory, a metrics window outside the run) is bad input before any run, not
    an error row.

    Raises
    ------
    VeloceError
        The first refusal (the engine's or the controller's own message).
    """
    from veloce_mj.control import controller as ctl
    from veloce_mj.engine.simulation import preflight

    key = canonical_json({k: v for k, v in scenario.data.items() if k != "seed"})
    if key in checked:
        return
    ctl.load_plugins()
    preflight(scenario)
    checked.add(key)


def _expand(spec: CampaignSpec) -> Iterator[RunSpec]:
    rng = np.random.default_rng(spec.sample_seed)
    keys = list(spec.grid)
    points = list(itertools.product(*(spec.grid[k] for k in keys))) if keys else [()]
    swept = spec.swept_keys()
    seen: set[str] = set()
    checked: set[str] = set()
    index = 0
    src = str(spec.path) if spec.path else "<spec>"
    for vname, vover in spec.variants:
        for point in points:
            for sample in range(spec.samples):
                draw = {k: _draw(rng, d) for k, d in spec.random.items()}
                for seed in spec.seeds:
                    ov = {
                        **spec.fixed,
                        **vover,
                        **dict(zip(keys, point, strict=True)),
                        **draw,
                        "seed": int(seed),
                    }
                    rid = run_id_of(vname, ov)
                    if rid in seen:
                        raise ScenarioError(
                            f"{src}: two runs have the same variant, overrides "
                            f"and seed ({vname}, {ov}); remove the duplicate"
                        )
                    seen.add(rid)
                    try:
                        check_run(spec.base.with_overrides(ov), checked)
                    except VeloceError as exc:
                        raise ScenarioError(f"{src}: run {index} ({vname}): {exc}") from None
                    yield RunSpec(
                        run_id=rid,
                        index=index,
                        variant=vname,
                        sample=sample,
                        seed=int(seed),
                        overrides=ov,
                        swept={k: ov.get(k) for k in swept},
                    )
                    index += 1
