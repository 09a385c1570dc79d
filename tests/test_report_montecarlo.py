"""The Monte-Carlo comparison of `veloce report --plant ... --seeds N` (issue 13, part 2).

Checked against independent computations, never against constants copied from the code:

* the spread of a cell against numpy on the per-seed values; the ratio's interval against
  the formula written out here (its coverage and the verdict rules: ``tests/test_verdicts.py``);
  the Fig 6.15 measures on a constructed exponential response;
* the effects alone against the hardware preset (the validated scenario), the thesis ratios
  against the thesis' RMSE_c typed from the thesis text;
* two small end-to-end studies (runs of 0.02 s, 2 seeds, in this process): every cell of
  ``report.json`` against numpy on its seeds' values and against the run results it holds,
  the printed cells of ``report.md`` against ``report.json``, every ratio and verdict
  recomputed, the seeds of each plant, the figures written, and ``report.md`` rewritten
  from ``report.json`` unchanged.
"""

from __future__ import annotations

import dataclasses
import json
import math
import re
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from veloce_mj import report
from veloce_mj.cli import main as cli_main
from veloce_mj.engine import scenario
from veloce_mj.errors import ParameterError
from veloce_mj.plant.settings import HARDWARE_PRESET
from veloce_mj.report import (
    claims,
    conditions,
    fig615,
    generate,
    montecarlo,
    runner,
    statistics,
    study,
)
from veloce_mj.report.montecarlo import StudyOptions, StudyPlan

DURATION = 0.02  # s: every run of the smoke studies
#: RMSE_c of the thesis' tables (thesis text: Tables 5.3, 5.4, 6.2, 6.3), mm.
THESIS_RMSE = {
    ("5.3", "IO"): 0.3984,
    ("5.3", "FO"): 0.3150,
    ("5.4", "IO"): 0.9854,
    ("5.4", "FO"): 0.7194,
    ("6.2", "IO adaptation"): 0.2487,
    ("6.2", "FO adaptation"): 0.2084,
    ("6.2", "FO filter"): 0.2380,
    ("6.3", "IO adaptation"): 0.4938,
    ("6.3", "FO adaptation"): 0.3759,
    ("6.3", "FO filter"): 0.4610,
}


# --------------------------------------------------------------------------- statistics


def test_describe_is_numpy() -> None:
    rng = np.random.default_rng(3)
    x = rng.lognormal(size=7)
    s = statistics.describe(list(x))
    assert s is not None
    assert (s.n, s.mean, s.min, s.max) == (7, float(np.mean(x)), float(np.min(x)), float(x.max()))
    assert s.std == pytest.approx(math.sqrt(np.sum((x - x.mean()) ** 2) / 6), rel=1e-12)
    one = statistics.describe([2.5])
    assert one is not None and (one.n, one.mean, one.std) == (1, 2.5, 0.0)
    assert statistics.describe([]) is None


def test_ratio_interval_is_the_log_ratio_t_interval() -> None:
    """The interval is exp(log R +- t se) with se from the linearized log ratio per seed."""
    from scipy import stats

    rng = np.random.default_rng(11)
    b = rng.normal(1.0, 0.1, 40)
    a = 0.9 * b + rng.normal(0.0, 0.05, 40)
    r = statistics.ratio_interval(list(a), list(b))
    assert r is not None
    assert r.n == 40 and r.value == pytest.approx(a.mean() / b.mean(), rel=1e-12)
    d = a / a.mean() - b / b.mean()
    se = d.std(ddof=1) / math.sqrt(40)
    t = stats.t.ppf(0.975, 39)
    assert (r.lo, r.hi) == pytest.approx((r.value * math.exp(-t * se), r.value * math.exp(t * se)))
    assert r.lo < r.value < r.hi


def test_ratio_interval_keeps_the_pairs() -> None:
    """b = 2 a seed by seed: every seed's linearized log ratio is 0, the interval the point."""
    a = np.array([1.0, 3.0, 2.0, 5.0, 4.0])
    r = statistics.ratio_interval(list(a), list(2 * a))
    assert r is not None
    assert (
        r.value == pytest.approx(0.5) and r.lo == pytest.approx(0.5) and r.hi == pytest.approx(0.5)
    )
    single = statistics.ratio_interval([1.0], [4.0])
    assert single is not None and (single.value, single.lo, single.hi) == (0.25, 0.25, 0.25)
    assert statistics.ratio_interval([], []) is None
    with pytest.raises(ValueError):
        statistics.ratio_interval([1.0, 2.0], [1.0])


# --------------------------------------------------------------------------- Fig 6.15


def decay(t: np.ndarray, t0: float, peak: float, tau: float) -> np.ndarray:
    return np.where(t >= t0, peak * np.exp(-(t - t0) / tau), 0.0)


def test_response_of_an_exponential() -> None:
    t = np.arange(0.0, 1.0 + 1e-9, 1e-4)
    tau, t0, t_end = 0.05, 0.2, 1.0
    r = fig615.response(t, decay(t, t0, 2e-3, tau), t0, t_end)
    assert r is not None
    assert r.peak_mm == pytest.approx(2.0)
    # |e| = peak exp(-s/tau) falls below 0.1 peak at s = tau ln 10 (to one sample)
    assert r.settle_s == pytest.approx(tau * math.log(10), abs=1.5e-4)
    iae = 2.0 * tau * (1 - math.exp(-(t_end - t0) / tau))  # mm s
    assert r.iae_mm_s == pytest.approx(iae, rel=1e-3)
    assert fig615.response(t, np.zeros_like(t), t0, t_end) is None


@pytest.mark.parametrize(
    "taus, expected",
    [
        ((0.09, 0.07, 0.05, 0.03), "reproduced"),
        ((0.03, 0.05, 0.07, 0.09), "reversed (slower for higher beta)"),
        ((0.05, 0.09, 0.03, 0.07), "not reproduced (no monotone trend)"),
    ],
)
def test_fig615_verdict(taus: tuple[float, ...], expected: str) -> None:
    t = np.arange(0.0, 2.0 + 1e-9, 1e-3)
    windows = ((0.0, 1.0), (1.0, 2.0))
    runs: dict[float, Any] = {}
    for beta, tau in zip((0.6, 0.7, 0.8, 0.9), taus, strict=True):
        tracking = 1e-4 * np.sin(7 * t)  # the same in a run and its twins: cancels
        first = decay(t, 0.2, 1e-3, tau)  # payload on at 0.2 s, for good in the hold twin
        run = tracking + first + decay(t, 1.2, -2e-3, 0.5 * tau)
        runs[beta] = (t, run, [tracking, tracking + first])
    out = fig615.analyse(runs, windows)
    assert out.verdict == expected
    for w, scale in ((0, 1.0), (1, 0.5)):
        decays = [out.responses[b][w].decay_s for b in runs]  # type: ignore[union-attr]
        # IAE / peak of peak exp(-t/tau) over 0.8 s: tau (1 - exp(-0.8/tau))
        want = [scale * tau * (1 - math.exp(-0.8 / (scale * tau))) for tau in taus]
        assert decays == pytest.approx(want, rel=2e-3)


def test_fig615_claim_needs_both_windows() -> None:
    assert fig615.claim_verdict([-0.9, -0.95]) == "reproduced"
    assert fig615.claim_verdict([-0.9, 0.2]).startswith("not reproduced")
    assert fig615.claim_verdict([-0.9, math.nan]).startswith("not reproduced")


# --------------------------------------------------------------------------- what runs


def test_parse_plants() -> None:
    assert conditions.parse_plants("hardware, ideal") == ("hardware", "ideal")
    for bad in ("", "ideal,", "mujoco", "ideal,ideal"):
        with pytest.raises(ParameterError):
            conditions.parse_plants(bad)


@pytest.mark.parametrize("plant", ["", ",", " "])
def test_an_empty_plant_list_is_refused_before_any_run(
    plant: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """``--plant ""`` is an empty list (refused, exit 2), not "no --plant" (it ran the whole
    report)."""
    out = tmp_path / "r"
    assert cli_main(["report", "--quick", "--plant", plant, "--out", str(out)]) == 2
    assert "--plant" in capsys.readouterr().err
    assert not out.exists()


@pytest.mark.parametrize("monte_carlo", [False, True], ids=["thesis-report", "comparison"])
def test_a_duration_too_short_for_the_runs_is_refused_before_any_run(
    monte_carlo: bool, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """``--duration 1e-5`` leaves every run one recorded row: one line naming a run and the
    rule, exit 2, no folder (every run used to fail inside the report, exit 1)."""
    out = tmp_path / "r"
    args = ["report", "--duration", "1e-5", "--out", str(out)]
    args += ["--plant", "ideal", "--seeds", "2"] if monte_carlo else ["--quick"]
    assert cli_main(args) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "run " in err and "record_every" in err, err
    assert not out.exists()


def test_effects_alone_are_the_hardware_preset() -> None:
    """Each effect switches on its keys at the preset's values; together they are the preset."""
    path = study.scenario_dir() / "mrac_pd_io.toml"
    base = scenario.load(path)
    hardware = base.with_overrides({"plant.preset": "hardware"})["plant"]
    ideal = base["plant"]
    preset_keys = {k for k in hardware if hardware[k] != ideal[k]} - {"preset"}
    switched: set[str] = set()
    for effect in conditions.EFFECTS:
        if effect.name in ("thesis_ff", "analytical"):
            continue
        plant = base.with_overrides(dict(effect.overrides))["plant"]
        changed = {k for k in plant if plant[k] != ideal[k]}
        assert changed, effect.name
        for k in changed:
            assert plant[k] == hardware[k], (effect.name, k)
        switched |= changed
    assert switched == preset_keys


def test_which_conditions_draw_from_the_seed() -> None:
    plan = StudyPlan(StudyOptions(plants=("ideal", "hardware", "analytical"), seeds=3))
    assert plan.seeded["hardware"] and plan.seeded["parameter_error"]
    assert not any(plan.seeded[c] for c in ("ideal", "analytical", "friction", "control_delay"))
    assert plan.seeds("hardware") == (0, 1, 2) and plan.seeds("ideal") == (0,)


def test_thesis_ratios() -> None:
    fo = [r for r in claims.RATIOS if r.claim == claims.FO_BEATS_IO]
    # FO rows over IO: 5.3 and 5.4 against q_m and q_d, 6.2 and 6.3 two rows each
    assert len(fo) == 2 * 2 + 2 * 2
    got = {r.name: r.thesis for r in claims.RATIOS}
    io = {"5.3": "IO", "5.4": "IO", "6.2": "IO adaptation", "6.3": "IO adaptation"}
    for (number, label), v in THESIS_RMSE.items():
        if label == io[number]:
            continue
        for name, th in got.items():
            if name.startswith(f"{number} {label} / {io[number]}"):
                assert th == pytest.approx(v / THESIS_RMSE[(number, io[number])])
    l1 = got["6.2 IO adaptation / 5.3 IO (MRAC vs q_m)"]
    assert l1 == pytest.approx(0.2487 / 0.3984)
    assert got["6.3 FO adaptation / 5.4 FO (MRAC vs q_d)"] == pytest.approx(0.3759 / 0.7194)
    assert all(r.thesis is None for r in claims.RATIOS if r.claim == claims.ADAPTIVE_BEATS_PDFF)


def test_ideal_seeds_are_identical() -> None:
    """The rule 'a plant that draws nothing from the seed runs once' holds: two seeds of the
    ideal plant give the same numbers, two of the parameter error do not."""
    path = str(study.scenario_dir() / "l1_ff_io.toml")
    out = {}
    for name, over in (("ideal", {}), ("error", {"plant.parameter_error": 0.1})):
        for seed in (0, 1):
            o = {**study.period_overrides(1e-4), "duration": DURATION, "seed": seed, **over}
            res = runner.run_task(runner.Task(f"{name}{seed}", path, o))
            assert res["status"] == "completed", res.get("message")
            out[(name, seed)] = res["metrics"]
    assert out[("ideal", 0)] == out[("ideal", 1)]
    assert out[("error", 0)]["iue"] != out[("error", 1)]["iue"]


def test_reused_trajectory_changes_nothing() -> None:
    """The runner's per-process trajectory memo: a run from a reused trajectory is the run."""
    from veloce_mj.engine import simulation

    build = simulation.build_trajectory
    path = study.scenario_dir() / "mrac_pd_io_payload.toml"
    over = {**study.period_overrides(1e-4), "duration": 0.03, "plant.preset": "hardware"}
    task = runner.Task("memo", str(path), over, vs_qm=True)
    first, second = runner.run_task(task), runner.run_task(task)  # the second one reuses
    direct = simulation.simulate(scenario.load(path).with_overrides(over))
    assert first["metrics"] == second["metrics"] == runner.tracking_indices(direct)
    assert simulation.build_trajectory is build  # restored after each run


# --------------------------------------------------------------------------- end to end

#: The smoke study: the thesis tables of a few cases on two plants, and the attribution.
SMOKE_CASES = ("mrac_pd_io", "mrac_pd_fo", "mrac_pd_io+pd_ff", "l1_ff_io", "l1_ff_fo_adaptation")


@pytest.fixture(scope="module")
def smoke(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, Any], str]:
    out = tmp_path_factory.mktemp("montecarlo")
    options = StudyOptions(
        plants=("ideal", "hardware"),
        seeds=2,
        duration=DURATION,
        case_plots=False,
        parts=("attribution",),
        cases=SMOKE_CASES,
    )
    path, results, _ = generate.run_comparison(out, options, jobs=1)
    assert all(r["status"] == "completed" for r in results.values())
    return out, json.loads((out / "report.json").read_text()), path.read_text()


def run_rmse(doc: dict[str, Any], key: str, which: str = "metrics") -> float:
    return float(doc["runs"][key][which]["rmse_c"])


def test_cells_are_numpy_over_the_seeds(smoke: tuple[Path, dict[str, Any], str]) -> None:
    _, doc, _ = smoke
    assert doc["options"]["seeds"] == 2
    n_checked = 0
    for c in doc["cells"]:
        seeds = [0, 1] if c["plant"] == "hardware" else [0]
        assert c["seeds"] == seeds and not c["failed"]
        which = "metrics_qm" if c["reference"] == "q_m" else "metrics"
        key = c["case"] + "@0.1ms"
        for seed, v in zip(c["seeds"], c["values"], strict=True):
            run = doc["runs"][f"{c['plant']}|base|s{seed}|{key}"]
            assert run["seed"] == seed
            assert v == run[which][c["index"]]
        x = np.array(c["values"])
        s = c["stats"]
        assert s["n"] == len(x) and s["mean"] == pytest.approx(np.mean(x), rel=1e-12)
        assert s["std"] == pytest.approx(np.std(x, ddof=1) if len(x) > 1 else 0.0, rel=1e-12)
        assert (s["min"], s["max"]) == (np.min(x), np.max(x))
        n_checked += 1
    # 5 cases x 8 indices, MRAC-PD twice (q_d, q_m), on two plants
    assert n_checked == 2 * (5 + 2) * 8
    hw = [c for c in doc["cells"] if c["plant"] == "hardware" and c["index"] == "iue"]
    # parameter error per seed (in 0.02 s the preset's dry friction may hold a joint still
    # under a small torque, so that a case's two seeds agree; MRAC-PD's do not)
    mrac = [c for c in hw if c["case"].startswith("mrac_pd_") and "+" not in c["case"]]
    assert mrac and all(c["values"][0] != c["values"][1] for c in mrac)


def test_ratios_and_verdicts(smoke: tuple[Path, dict[str, Any], str]) -> None:
    _, doc, _ = smoke
    seen = set()
    assert doc["options"]["margin"] == statistics.MARGIN
    for r in doc["ratios"]:
        num, den = np.array(r["num"]), np.array(r["den"])
        n = len(r["seeds"])
        m = r["margin"]
        assert m == statistics.MARGIN
        if r["ratio"] is None:  # e.g. a 0.02 s run on the analytical plant: no error at all
            assert den.mean() == 0 and r["verdict"] == f"undecided at {n} seed{'s' * (n != 1)}"
            continue
        assert r["ratio"]["value"] == pytest.approx(num.mean() / den.mean(), rel=1e-12)
        lo, hi = r["ratio"]["lo"], r["ratio"]["hi"]
        assert lo <= r["ratio"]["value"] <= hi
        seeded = doc["conditions"][r["condition"]]["seed_dependent"]
        if seeded and n < 2:
            expected = f"undecided at {n} seed{'s' if n != 1 else ''}"
        elif hi < 1 - m:
            expected = "thesis claim holds"
        elif lo > 1 + m:
            expected = "does not hold"
        elif 1 - m <= lo and hi <= 1 + m:
            expected = "no difference"
        else:
            expected = f"undecided at {n} seed{'s' if n != 1 else ''}"
        assert r["verdict"] == expected
        seen.add((r["name"], r["condition"]))
    # FO over IO of 5.3 on every condition, from the runs themselves
    for cond in ("ideal", "hardware", "friction", "parameter_error"):
        assert ("5.3 FO / IO (vs q_m)", cond) in seen
    r = next(
        x
        for x in doc["ratios"]
        if (x["name"], x["condition"]) == ("5.3 FO / IO (vs q_m)", "hardware")
    )
    for seed, a, b in zip(r["seeds"], r["num"], r["den"], strict=True):
        assert a == run_rmse(doc, f"hardware|base|s{seed}|mrac_pd_fo@0.1ms", "metrics_qm")
        assert b == run_rmse(doc, f"hardware|base|s{seed}|mrac_pd_io@0.1ms", "metrics_qm")


NUMBER = r"\d+(?:\.\d+)?(?:e[-+]\d+)?"


def parse_cell(cell: str) -> list[str]:
    """``m +- s (a-b)`` -> [m, s, a, b] as printed; a lone number -> [m]."""
    return re.findall(NUMBER, cell)


def assert_printed(printed: str, value: float, what: object) -> None:
    """``printed`` is ``value`` to half a unit of its last printed digit."""
    mantissa, _, exponent = printed.partition("e")
    decimals = len(mantissa.split(".")[1]) if "." in mantissa else 0
    half = 0.5 * 10.0 ** (int(exponent or 0) - decimals)
    assert abs(float(printed) - value) <= half * (1 + 1e-9), (what, printed, value)


def test_printed_tables_are_report_json(smoke: tuple[Path, dict[str, Any], str]) -> None:
    _, doc, text = smoke
    section = text.split("## Table 5.3:", 1)[1].split("\n## ", 1)[0]
    rows = [ln for ln in section.splitlines() if ln.startswith("| ")][1:]
    header = [h.strip() for h in section.splitlines()[2].strip("|").split("|")]
    assert header[-2:] == ["ideal", "hardware"]
    cells = {
        (c["plant"], c["label"], c["reference"], c["index"]): c
        for c in doc["cells"]
        if c["table"] == "5.3"
    }
    index_of = {"RMSE_c mm": "rmse_c", "IUE N m s": "iue", "IAE_c mm s": "iae_c"}
    checked = 0
    for line in rows:
        label, ref, index, thesis, *plants = [c.strip() for c in line.strip("|").split("|")]
        if index not in index_of:
            continue
        for plant, printed in zip(("ideal", "hardware"), plants, strict=True):
            s = cells[(plant, label, ref, index_of[index])]["stats"]
            want = [s["mean"]] if s["n"] == 1 else [s["mean"], s["std"], s["min"], s["max"]]
            got = parse_cell(printed)
            assert len(got) == len(want), printed
            for g, w in zip(got, want, strict=True):
                assert_printed(g, w, (plant, label, index))
            checked += 1
    assert checked == 5 * 3 * 2  # IO, FO (each vs q_d, q_m), PD-FF; three indices; two plants


def test_attribution_and_tornado(smoke: tuple[Path, dict[str, Any], str]) -> None:
    out, doc, text = smoke
    names = [a["condition"] for a in doc["attribution"]]
    assert names[0] == "ideal" and names[-1] == "hardware"
    assert set(names[1:-1]) == {e.name for e in conditions.EFFECTS}
    for a in doc["attribution"]:
        s = a["samples"]["L1-FF IO"]
        assert s["values"] == [
            run_rmse(doc, f"{a['condition']}|base|s{seed}|l1_ff_io@0.1ms") for seed in s["seeds"]
        ]
        assert len(s["seeds"]) == (2 if a["seed_dependent"] else 1)
    assert (out / "plots" / "tornado_attribution.png").stat().st_size > 5000
    assert "## Gap attribution" in text


def test_rewrite_gives_the_same_report(smoke: tuple[Path, dict[str, Any], str]) -> None:
    out, _, text = smoke
    assert generate.rewrite_comparison(out).read_text() == text


def test_studies_and_sensitivity(tmp_path: Path) -> None:
    """Sensitivity variants, figures and the physics check on one plant (seed 0 and 1)."""
    options = StudyOptions(
        plants=("hardware",),
        seeds=2,
        duration=DURATION,
        case_plots=False,
        parts=("sensitivity", "figures", "physics"),
        cases=("mrac_pd_io", "mrac_pd_fo", "l1_ff_io", "l1_ff_fo_adaptation"),
    )
    path, results, found = generate.run_comparison(tmp_path, options, jobs=1)
    bad = {k: r.get("message") for k, r in results.items() if r["status"] != "completed"}
    assert not bad
    doc = json.loads((tmp_path / "report.json").read_text())
    runs = doc["runs"]
    # the epsilon variant changes MRAC-PD only, for both seeds; charef_1e5 every case, seed 0
    assert {k for k in runs if "|eps_1e-3|" in k} == {
        f"hardware|eps_1e-3|s{s}|{c}@0.1ms" for s in (0, 1) for c in ("mrac_pd_io", "mrac_pd_fo")
    }
    assert {k for k in runs if "|charef_1e5|" in k} == {
        f"hardware|charef_1e5|s0|{c}@0.025ms" for c in options.cases or ()
    }
    # a ratio a variant leaves alone is the base ratio
    base = found.ratio("6.2 FO adaptation / IO adaptation", "hardware")
    eps = found.ratio("6.2 FO adaptation / IO adaptation", "hardware", "eps_1e-3")
    assert base is not None and eps is not None and base.ratio == eps.ratio
    wide = found.ratio("6.2 FO adaptation / IO adaptation", "hardware", "charef_3e4")
    assert wide is not None and wide.num != base.num and wide.den == base.den
    for fig in ("fig5_3_single_moves.png", "fig6_15_beta.png", "fig6_15_disturbance.png"):
        assert (tmp_path / "plots" / "hardware" / fig).stat().st_size > 1000
    # the sensitivity's robust column: each variant's verdict against the base on its seeds
    assert doc["sensitivity"]
    for row in doc["sensitivity"]:
        assert "charef_1e5" not in row["variants"]  # a single draw
        base = row["base"]
        assert base["seeds"] == [0, 1] and base["verdict"] == verdict_of(base, True)
        flips = [
            name
            for name, r in row["variants"].items()
            if verdict_of(r, True).split(" at ")[0] != base["verdict"].split(" at ")[0]
        ]
        assert row["depends_on"] == flips
    text = path.read_text()
    assert "## hardware: physics-step check (seed 0)" in text
    assert "Fig 6.15's claim" in text


def test_cli_options(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    """The flags reach the comparison; bad ones are one line, exit 2, before any run."""
    seen: dict[str, Any] = {}

    def fake(out: Any, options: StudyOptions, jobs: Any, progress: Any, **kw: Any) -> Any:
        seen.update(options=options, jobs=jobs, **kw)
        return Path(out) / "report.md", {}, None

    monkeypatch.setattr(report, "run_comparison", fake)
    args = ["report", "--plant", "ideal,hardware", "--seeds", "4", "--quick", "--out"]
    assert cli_main([*args, str(tmp_path), "--jobs", "2"]) == 0
    o = seen["options"]
    assert (o.plants, o.seeds, o.quick, seen["jobs"], seen["backend"]) == (
        ("ideal", "hardware"),
        4,
        True,
        2,
        "process",
    )
    assert cli_main(["report", "--seeds", "3", "--out", str(tmp_path)]) == 0
    assert seen["options"].plants == ("ideal",)
    assert (seen["options"].margin, seen["options"].robustness) == (statistics.MARGIN, False)
    assert cli_main(["report", "--robustness", "--margin", "0.05", "--out", str(tmp_path)]) == 0
    o = seen["options"]
    assert (o.plants, o.margin, o.robustness, o.half_step) == (("hardware",), 0.05, True, True)
    args = ["report", "--cases", "l1_ff_io,l1_ff_io+pd_ff", "--parts", "none"]
    assert cli_main([*args, "--out", str(tmp_path)]) == 0
    o = seen["options"]
    assert (o.cases, o.parts) == (("l1_ff_io", "l1_ff_io+pd_ff"), ())
    assert cli_main(["report", "--numerical-error", "--out", str(tmp_path)]) == 0
    o = seen["options"]
    assert (o.plants, o.numerical_error, o.robustness) == (("ideal",), True, False)
    for bad in (
        ["--plant", "mujoco"],
        ["--seeds", "0"],
        ["--backend", "process", "--ray-address", "x"],
        ["--margin", "-0.1"],
        ["--robustness", "--plant", "ideal"],
        ["--cases", "l1_ff_io,nope"],
        ["--parts", "figures,figures"],
    ):
        seen.clear()
        try:
            code = cli_main(["report", *bad, "--out", str(tmp_path)])
        except SystemExit as exc:  # argparse's own refusal (a count out of its range)
            code = int(exc.code or 0)
        assert code == 2
        assert not seen


@pytest.mark.benchmark
def test_ray_backend_gives_the_pool_numbers() -> None:
    """``--backend ray`` (a local Ray instance, slow to start): the same numbers."""
    pytest.importorskip("ray")
    path = str(study.scenario_dir() / "l1_ff_io.toml")
    over = {**study.period_overrides(1e-4), "duration": DURATION}
    tasks = [runner.Task(f"s{s}", path, {**over, "seed": s}) for s in (0, 1)]
    ray = runner.run_tasks(tasks, jobs=2, backend="ray")
    local = runner.run_tasks(tasks, jobs=1)
    for t in tasks:
        assert ray[t.key]["metrics"] == local[t.key]["metrics"]


# --------------------------------------------------------------------------- robustness


def test_robustness_plan() -> None:
    """Which variants run where, at which step, with which overrides (no run)."""
    hw = conditions.PLANTS["hardware"]
    plan = StudyPlan(
        StudyOptions(plants=("ideal", "hardware"), seeds=10, parts=(), robustness=True)
    )
    assert plan.variants_of(hw) == (conditions.BASE, *conditions.ROBUSTNESS)
    assert plan.variants_of(conditions.PLANTS["ideal"]) == (conditions.BASE, conditions.HALF_STEP)
    assert plan.seeds("hardware", conditions.HALF_STEP) == tuple(range(5))
    tasks = {t.key: t for t in montecarlo.build_tasks(plan, Path("/tmp/unused"))}
    base = tasks["hardware|base|s3|mrac_pd_io+pd_ff@0.1ms"].overrides
    half = tasks["hardware|half_step|s3|mrac_pd_io+pd_ff@0.1ms"].overrides
    assert half["simulation.timestep"] == base["simulation.timestep"] / 2
    assert half["simulation.control_period"] == base["simulation.control_period"]
    fr = tasks["hardware|friction_x1.5|s0|l1_ff_io@0.1ms"].overrides
    assert fr["plant.viscous_friction"] == pytest.approx(1.5 * HARDWARE_PRESET["viscous_friction"])
    assert fr["plant.dry_friction"] == pytest.approx(1.5 * HARDWARE_PRESET["dry_friction"])
    assert tasks["hardware|delay_2|s0|l1_ff_io@0.1ms"].overrides["plant.control_delay"] == 2
    assert "hardware|delay_0|s5|l1_ff_io@0.1ms" not in tasks  # AUX_SEEDS seeds only
    # every variant moves an assumption of the preset, the validated scenario accepts it
    scn = scenario.load(study.scenario_dir() / "l1_ff_io.toml")
    for v in conditions.ROBUSTNESS:
        plant = scn.with_overrides({**hw.overrides, **v.overrides})["plant"]
        for key, value in v.overrides.items():
            assert plant[key.removeprefix("plant.")] == value
            assert HARDWARE_PRESET[key.removeprefix("plant.")] != value
    assert set(conditions.ASSUMPTIONS) == {
        "velocity estimator",
        "torque-loop bandwidth",
        "friction",
        "control delay",
        "physics step",
    }
    # the numerical error alone: the half step on every column, no robustness variant
    only = StudyPlan(StudyOptions(plants=("hardware",), seeds=3, parts=(), numerical_error=True))
    assert only.variants_of(hw) == (conditions.BASE, conditions.HALF_STEP)
    with pytest.raises(ParameterError):
        StudyOptions(plants=("ideal",), robustness=True)
    with pytest.raises(ParameterError):
        StudyOptions(margin=-0.01)


ROBUST_CASES = ("l1_ff_io", "l1_ff_fo_adaptation", "mrac_pd_io_payload", "mrac_pd_io_payload+pd_ff")


def verdict_of(r: dict[str, Any], seeded: bool) -> str:
    """The verdict rules of ``veloce_mj.report.statistics``, written out on a JSON ratio."""
    n, m = len(r["seeds"]), r["margin"]
    undecided = f"undecided at {n} seed{'s' if n != 1 else ''}"
    if r["ratio"] is None or (seeded and n < 2):
        return undecided
    lo, hi = r["ratio"]["lo"], r["ratio"]["hi"]
    if hi < 1 - m:
        return "thesis claim holds"
    if lo > 1 + m:
        return "does not hold"
    return "no difference" if 1 - m <= lo and hi <= 1 + m else undecided


@pytest.mark.slow  # the quick command-line test below runs the same study in small
def test_robustness_end_to_end(tmp_path: Path) -> None:
    """``--robustness --quick`` in small: every variant run, each row's flips recomputed, the
    numerical error recomputed from the runs, both in report.md."""
    options = StudyOptions(
        plants=("hardware",),
        seeds=2,
        duration=DURATION,
        case_plots=False,
        parts=(),
        cases=ROBUST_CASES,
        robustness=True,
        margin=0.05,
    )
    path, results, _ = generate.run_comparison(tmp_path, options, jobs=1)
    bad = {k: r.get("message") for k, r in results.items() if r["status"] != "completed"}
    assert not bad
    doc = json.loads((tmp_path / "report.json").read_text())
    runs = doc["runs"]
    for v in conditions.ROBUSTNESS:
        for case in ROBUST_CASES:
            for s in (0, 1):
                assert f"hardware|{v.name}|s{s}|{case}@0.1ms" in runs
    assert doc["options"]["robustness"] and doc["options"]["margin"] == 0.05
    assert doc["robustness"]
    for row in doc["robustness"]:
        base = row["base"]
        assert base["verdict"] == verdict_of(base, True) and base["margin"] == 0.05
        kinds = {name: verdict_of(r, True).split(" at ")[0] for name, r in row["variants"].items()}
        flips = {
            v.assumption
            for v in conditions.ROBUSTNESS
            if kinds[v.name] != base["verdict"].split(" at ")[0]
        }
        assert row["depends_on"] == [a for a in conditions.ASSUMPTIONS if a in flips]
        assert row["robust"] == (
            "robust" if not flips else "depends on " + ", ".join(row["depends_on"])
        )
    n_err = 0
    for c in doc["cells"]:
        which = "metrics_qm" if c["reference"] == "q_m" else "metrics"
        key = c["case"] + "@0.1ms"
        h = [runs[f"hardware|base|s{s}|{key}"][which][c["index"]] for s in (0, 1)]
        half = [runs[f"hardware|half_step|s{s}|{key}"][which][c["index"]] for s in (0, 1)]
        if np.mean(half) == 0:
            assert c["numerical_error_pct"] is None
            continue
        want = 100 * abs(np.mean(h) - np.mean(half)) / abs(np.mean(half))
        assert c["numerical_error_pct"] == pytest.approx(want, rel=1e-9)
        n_err += 1
    assert n_err > 0
    text = path.read_text()
    assert "## Robustness of the verdicts" in text and "h/2 err %" in text
    assert "veloce report --plant hardware --seeds 2 --duration 0.02" in text
    assert "--margin 0.05 --robustness" in text
    assert generate.rewrite_comparison(tmp_path).read_text() == text
    # the results page's claims table carries each verdict's robustness in its last column
    plan, _, found, _ = generate.load_comparison(tmp_path)
    page = generate.results_page(plan, found, command="c", n_runs=1, wall_s=1.0, generated="g")
    header = next(ln for ln in page if ln.startswith("| claim |"))
    assert header.rstrip().endswith("| robustness (hardware) |")
    by_name = {r["name"]: r["robust"] for r in doc["robustness"]}
    rows = [ln for ln in page if ln.startswith("| ") and any(f"| {n} |" in ln for n in by_name)]
    assert rows and all(ln.rstrip().endswith(f"| {by_name[ln.split(' | ')[1]]} |") for ln in rows)


def test_robustness_quick_from_the_command_line(tmp_path: Path) -> None:
    """``veloce report --robustness --quick`` on two cases, runs cut to 0.02 s: the command
    line runs, and report.json and report.md hold the robustness table and the margin."""
    args = ["report", "--robustness", "--quick", "--duration", str(DURATION), "--seeds", "2"]
    args += ["--cases", "l1_ff_io,l1_ff_fo_adaptation", "--parts", "none", "--no-case-plots"]
    assert (
        cli_main([*args, "--margin", "0.03", "--jobs", "1", "--quiet", "--out", str(tmp_path)]) == 0
    )
    doc = json.loads((tmp_path / "report.json").read_text())
    assert [r["name"] for r in doc["robustness"]] == ["6.2 FO adaptation / IO adaptation"]
    assert all(r["margin"] == 0.03 for r in doc["ratios"])
    assert doc["command"] == (
        "veloce report --plant hardware --seeds 2 --quick --duration 0.02 --no-case-plots "
        "--cases l1_ff_io,l1_ff_fo_adaptation --parts none --margin 0.03 --robustness"
    )
    assert "## Robustness of the verdicts" in (tmp_path / "report.md").read_text()


def test_report_json_prints_what_was_written(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """``veloce report --json``: one JSON document (no "wrote" line) naming the report, its
    comparison file, the runs, the failed ones and the comparison's headlines."""
    out = tmp_path / "r"
    argv = ["report", "--plant", "ideal", "--cases", "mrac_pd_io", "--parts", "none"]
    argv += ["--duration", "0.05", "--jobs", "1", "--quiet", "--json", "--out", str(out)]
    assert cli_main(argv) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["out"] == str(out) and Path(doc["report"]).exists()
    assert doc["report_json"] == str(out / "report.json") and doc["failed_runs"] == []
    assert doc["runs"] == len(json.loads((out / "report.json").read_text())["runs"])
    assert isinstance(doc["headlines"], list)


def test_an_interrupted_comparison_resumes_from_the_runs_it_finished(tmp_path: Path) -> None:
    """Interrupted (Ctrl-C) after 3 of its runs, a comparison keeps them in ``cells/``;
    ``--resume`` runs only the others and gives the uninterrupted comparison's results (the
    runs' wall times aside). A damaged cell, or a task that changed (another run length),
    is run again; without ``--resume`` the cells are cleared."""
    from veloce_mj.report import runner

    options = StudyOptions(
        plants=("ideal", "hardware"), seeds=2, duration=DURATION, case_plots=False, parts=(),
        cases=conditions.parse_cases("l1_ff_io,l1_ff_fo_adaptation"),
    )  # fmt: skip
    calls: list[str] = []
    real = runner.run_task

    def counted(task):  # type: ignore[no-untyped-def]
        calls.append(task.key)
        return real(task)

    def strip(results: dict[str, Any]) -> dict[str, Any]:
        return {k: {f: v for f, v in r.items() if f not in ("wall_s", "arrays")}
                for k, r in results.items()}  # fmt: skip

    _, whole, _ = generate.run_comparison(tmp_path / "whole", options, jobs=1)
    n = len(whole)
    assert n >= 5
    out = tmp_path / "cut"

    def interrupt(done: int, total: int, res: Any) -> None:
        if done == 3:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        generate.run_comparison(out, options, jobs=1, progress=interrupt)
    assert len(list((out / "cells").glob("*.npz"))) == 3
    runner_module = pytest.MonkeyPatch()
    runner_module.setattr(runner, "run_task", counted)
    try:
        _, resumed, _ = generate.run_comparison(out, options, jobs=1, resume=True)
        assert len(calls) == n - 3 and strip(resumed) == strip(whole)
        calls.clear()
        cell = sorted((out / "cells").glob("*.npz"))[0]
        cell.write_bytes(cell.read_bytes()[:100])  # damaged: run again
        generate.run_comparison(out, options, jobs=1, resume=True)
        assert len(calls) == 1
        calls.clear()
        longer = dataclasses.replace(options, duration=2 * DURATION)
        generate.run_comparison(out, longer, jobs=1, resume=True)  # another task: all again
        assert len(calls) == n
        calls.clear()
        generate.run_comparison(out, longer, jobs=1)  # no --resume: cleared, all again
        assert len(calls) == n
        calls.clear()
        args = ["report", "--plant", "ideal,hardware", "--seeds", "2", "--cases"]
        args += ["l1_ff_io,l1_ff_fo_adaptation", "--parts", "none", "--duration"]
        args += [f"{2 * DURATION:g}", "--no-case-plots", "--jobs", "1", "--quiet", "--resume"]
        assert cli_main([*args, "--out", str(out)]) == 0 and calls == []  # the CLI's flag
    finally:
        runner_module.undo()
