"""veloce_mj.bench.goals: the speed goals of ``veloce bench`` checked on results built by
hand (exact figures: every ratio and difference below is computed exactly in binary or
compared with a relative tolerance of 1e-12), the page's section, a saved result of an
earlier version (no round-by-round floor)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, cast

import pytest

from veloce_mj.bench import goals
from veloce_mj.bench import runner as bench

RESULTS = Path(__file__).resolve().parents[1] / "benchmarks" / "results"


def pt(*walls: float) -> list[bench.ProcessTime]:
    """Processes of these wall times (s), 100 MB, CPU time equal to the wall time."""
    return [bench.ProcessTime(w, 100.0, w) for w in walls]


def law_row(name: str, cold: list[float], warm: list[float], floors: list[float]) -> Any:
    """A whole-process row of three rounds, bare processes of 1 s."""
    bare = pt(1.0, 1.0, 1.0)
    measured = {
        "cold": (pt(*cold), bare),
        "warm": (pt(*warm), bare),
        "warm_no_outputs": (pt(1.1, 1.1, 1.1), bare),
    }
    return bench.process_row(name, 21000, 5e-4, 10.5, cast(Any, measured), (pt(*floors), bare))


def step_row(name: str, ratio: float, second: float, same_physics: bool = True) -> dict:
    return {
        "name": name,
        "ratio": ratio,
        "ratio_min": ratio - 0.01,
        "ratio_max": ratio + 0.01,
        "second_run_ratio": second,
        "second_run_ratio_min": second,
        "second_run_ratio_max": second,
        "same_physics": same_physics,
    }


def report(*laws: Any, rows: list[dict] | None = None, faults: list[str] | None = None) -> dict:
    return {
        "process_table": {"rows": list(laws)},
        "scenarios": rows or [],
        "measurement_faults": faults or [],
    }


def test_warm_over_the_floor_is_taken_round_by_round() -> None:
    # rounds: 2.6/2.0 = 1.3, 3.0/2.0 = 1.5, 2.4/2.0 = 1.2 -> median 1.3 (met at the bound);
    # the ratio of the medians would be 2.6/2.0 as well, so a second row tells them apart
    row = law_row("pd_ff", [4.0, 4.5, 4.4], [2.6, 3.0, 2.4], [2.0, 2.0, 2.0])
    assert goals.warm_over_floor(row) == pytest.approx((1.3, 1.2, 1.5), rel=1e-12)
    # rounds 3.0/2.0 = 1.5, 2.0/2.5 = 0.8, 2.5/2.0 = 1.25 -> median 1.25; medians 2.5/2.0
    row = law_row("pd_ff", [4.0, 4.5, 4.4], [3.0, 2.0, 2.5], [2.0, 2.5, 2.0])
    assert goals.warm_over_floor(row) == pytest.approx((1.25, 0.8, 1.5), rel=1e-12)
    old = json.loads(json.dumps(row))
    del old["numba_floor"]["floors_s"]  # a result saved before the rounds were kept
    assert goals.warm_over_floor(old) == pytest.approx((1.25,) * 3, rel=1e-12)
    old["numba_floor"] = None
    assert goals.warm_over_floor(old) is None


def test_each_goal_is_met_at_its_bound_and_missed_above_it() -> None:
    # cold - warm: rounds 4.5 - 2.0 = 2.5 (median of 2.5, 2.5, 3.0): met at the bound
    met = law_row("pd_ff", [4.5, 4.5, 5.0], [2.0, 2.0, 2.0], [2.0, 2.0, 2.0])
    # 2.75 s over warm; warm 2.75 / floor 2.0 = 1.375
    missed = law_row("l1_ff_io", [5.5, 5.5, 5.5], [2.75, 2.75, 2.75], [2.0, 2.0, 2.0])
    rows = [
        step_row("pd_ff", 1.25, 1.3),
        step_row("mrac_pd_io", 1.1, 1.2),
        step_row("pd_ff (reduced plant, 1 s)", 35.0, 35.0, same_physics=False),
    ]
    checked = goals.speed_goals(report(met, missed, rows=rows))
    verdicts = [(g["goal"], g["scenario"], g["value"], g["met"]) for g in checked]
    assert verdicts == [
        ("cold start over a warm run", "pd_ff", pytest.approx(2.5, rel=1e-12), True),
        ("cold start over a warm run", "l1_ff_io", pytest.approx(2.75, rel=1e-12), False),
        ("warm run (plots, MCAP) / numba floor", "pd_ff", 1.0, True),
        ("warm run (plots, MCAP) / numba floor", "l1_ff_io", 1.375, False),
        # the worst multibody rows: the reduced plant's ratio is against other physics
        ("per step, closed loop / bare physics (worst row)", "pd_ff", 1.25, True),
        ("second run in one process / bare steps (worst row)", "pd_ff", 1.3, True),
    ]
    worse = goals.speed_goals(report(rows=[step_row("x", 1.26, 1.31)]))
    assert [g["met"] for g in worse] == [False, False]
    assert (worse[0]["value_min"], worse[0]["value_max"]) == pytest.approx((1.25, 1.27))


def test_a_measurement_fault_meets_no_goal() -> None:
    row = law_row("pd_ff", [3.0, 3.0, 3.0], [2.0, 2.0, 2.0], [2.0, 2.0, 2.0])
    clean = goals.speed_goals(report(row))
    assert [g["met"] for g in clean] == [True, True]
    flagged = goals.speed_goals(report(row, faults=["pd_ff warm (process)"]))
    assert [g["met"] for g in flagged] == [False, False]
    flagged = goals.speed_goals(report(row, faults=["pd_ff cold (process)"]))
    assert [g["met"] for g in flagged] == [False, True]


def test_the_table_and_the_page_section() -> None:
    row = law_row("mrac_pd_io", [5.0, 5.0, 5.0], [2.6, 2.6, 2.6], [2.0, 2.0, 2.0])
    result = report(row, rows=[step_row("pd_ff", 1.1, 1.2)])
    table = goals.goals_markdown_table(result).splitlines()
    assert table[0] == "| goal | scenario | measured | bound | verdict |"
    assert table[2] == "| cold start over a warm run | mrac_pd_io | 2.40 s | <= 2.5 s | met |"
    assert table[3] == (
        "| warm run (plots, MCAP) / numba floor | mrac_pd_io | 1.300 | <= 1.3 | met |"
    )
    assert table[4].endswith("| pd_ff | 1.100 [1.090-1.110] | <= 1.25 | met |")
    assert goals.goals_markdown_table(report()) == ""
    section = bench._goal_lines(cast(Any, result))
    assert section[0] == "## The speed goals" and table[2] in section[4]
    assert bench._goal_lines(cast(Any, report())) == []


def test_a_saved_result_of_an_earlier_version_is_checked_from_its_medians() -> None:
    saved = json.loads((RESULTS / "bench_full_2026-12-24_s15.json").read_text())
    checked = {(g["goal"], g["scenario"]): g for g in goals.speed_goals(saved)}
    rows = {r["name"]: r for r in saved["process_table"]["rows"]}
    for name, r in rows.items():
        floor = checked[("warm run (plots, MCAP) / numba floor", name)]
        expected = r["variants"]["warm"]["run_s"] / r["numba_floor"]["floor_s"]
        assert floor["value"] == pytest.approx(expected, rel=1e-12)
        cold = checked[("cold start over a warm run", name)]
        assert cold["value"] == pytest.approx(r["cold_minus_warm_s"], rel=1e-12)
    assert len(checked) == 2 * len(rows) + 2


def test_veloce_bench_prints_the_goals(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    from veloce_mj.cli import main

    saved = RESULTS / "bench_full_2026-12-24_s15.json"
    assert main(["bench", "--from-json", str(saved)]) == 0
    out = capsys.readouterr().out
    assert "\nthe speed goals:\n" in out
    assert "| cold start over a warm run | pd_ff | 1.98 s | <= 2.5 s | met |" in out
    quick = tmp_path / "quick.json"
    quick.write_text(json.dumps({**json.loads(saved.read_text()), "quick": True}))
    assert main(["bench", "--from-json", str(quick)]) == 0
    assert "\nthe speed goals (shortened runs: a smoke test):\n" in capsys.readouterr().out
