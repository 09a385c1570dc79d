"""`veloce bench`: the suite's numbers are consistent and physically possible (issues 15, 16).

One shortened run of the suite (``--quick --duration 0.3 --repeats 3``, the PSO throughput
skipped: slow even in its quick variant; the whole-process table skipped: its cold run
compiles), in a fresh process as a user runs it. The whole-process table
is checked on constructed inputs, its parts (the bare process, the launcher, the steps a run
makes) for real, and whole with ``-m benchmark``. Timings are never compared with a goal,
but the figures must agree with each other and with what the run did:

* the physics steps counted are the duration over the scenario's timestep, the same number
  on both sides (the bare side is timed on the steps the closed loop made);
* real-time factor x closed-loop time per step x steps = the simulated duration;
* the shares of the closed-loop time (physics, control + recording, metrics, logging) add
  up to 1;
* the ratio is the median of the pairs' ratios, one per pair; a ratio below 0.95 is flagged
  as a measurement fault, not given as a result (the flag logic on constructed inputs too);
* the whole-process table: one ratio per pair, each the run's wall time over its bare
  process's, goals met exactly when the ratio is within them, the bare process (MuJoCo
  only) lighter than a ``veloce run``, a cold run (it compiles) slower than a warm one
  without outputs;
* peak memory and step time are of a plausible size (MB, us), the compiled path was used;
* the Markdown tables print these numbers (``docs/performance.md``'s look), and the suite
  records the machine it ran on, which the page quotes.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tomllib
from pathlib import Path
from typing import Any, cast

import pytest

from veloce_mj import MODEL_PATH
from veloce_mj.bench import process as bench_process
from veloce_mj.bench import runner as bench
from veloce_mj.cli import bench as cli_bench
from veloce_mj.engine import scenario as sc
from veloce_mj.resources import scenario_dir

DURATION = 0.3  # s per benched scenario
REPEATS = 3
#: The model's own physics step (models/veloce.xml), s: scenarios without a timestep use it.
MODEL_TIMESTEP = 5e-4


@pytest.fixture(scope="module")
def suite() -> dict[str, Any]:
    cmd = [sys.executable, "-m", "veloce_mj.cli", "bench", "--quick", "--json"]
    cmd += ["--duration", f"{DURATION:g}", "--repeats", str(REPEATS)]
    cmd += ["--skip-extra", "pso_throughput", "--no-process-table"]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    out: dict[str, Any] = json.loads(proc.stdout)
    return out


def scenario_timestep(name: str) -> float:
    """The physics step a shipped scenario file asks for (the model's when it names none)."""
    fname = "pd_ff" if name == "plain_pd (guide)" else name
    data = tomllib.loads((scenario_dir() / f"{fname}.toml").read_text())
    return float(data.get("simulation", {}).get("timestep", MODEL_TIMESTEP))


@pytest.mark.slow
def test_rows(suite: dict[str, Any]) -> None:
    assert suite["quick"] is True and suite["duration_s"] == DURATION
    names = [r["name"] for r in suite["scenarios"]]
    assert names[-1] == "plain_pd (guide)" and len(names) == 3  # two scenarios + the guide
    for row in suite["scenarios"]:
        name = row["name"]
        assert row["status"] == "completed", name
        assert row["compiled_path"] is True, name
        assert row["repeats"] == REPEATS
        assert len(row["pair_ratios"]) == REPEATS, name
        assert row["same_physics"] is True, name  # every quick row steps the multibody model
        assert row["timestep_s"] == scenario_timestep(name), name
        assert row["physics_steps"] == round(DURATION / row["timestep_s"]), name
        second = (row["second_run_ratio_min"], row["second_run_ratio"], row["second_run_ratio_max"])
        assert 0 < second[0] <= second[1] <= second[2], name


@pytest.mark.slow
def test_times_agree(suite: dict[str, Any]) -> None:
    for row in suite["scenarios"]:
        name = row["name"]
        closed_s = row["closed_loop_us_per_step"] * 1e-6 * row["physics_steps"]
        simulated = row["realtime_factor"] * closed_s
        # the last recorded tick is the duration within one control period
        assert abs(simulated - DURATION) <= row["control_period_s"] + 1e-9, name
        parts = ("loop", "metrics", "logging")
        assert sum(row[f"{p}_us_per_step"] for p in parts) == pytest.approx(
            row["closed_loop_us_per_step"], rel=1e-9
        ), name
        assert row["metrics_us_per_step"] > 0 and row["logging_us_per_step"] > 0, name
        shares = sum(
            row[f"share_{k}"] for k in ("physics", "control_recording", "metrics", "logging")
        )
        if row["share_control_recording"] > 0:
            assert shares == pytest.approx(1.0, abs=1e-9), name
        else:  # the loop measured faster than bare physics: only the clamp adds up to more
            assert shares >= 1.0, name
        assert row["share_physics"] * row["closed_loop_us_per_step"] == pytest.approx(
            row["bare_us_per_step"], rel=1e-9
        )
        assert row["ratio_min"] <= row["ratio"] <= row["ratio_max"], name
        assert row["ratio"] == pytest.approx(statistics.median(row["pair_ratios"]), rel=1e-12)
        assert (row["ratio_min"], row["ratio_max"]) == (
            min(row["pair_ratios"]),
            max(row["pair_ratios"]),
        )
        # a ratio below 0.95 is a fault of the measurement (other load), flagged, not hidden
        assert row["measurement_fault"] is (row["ratio"] < bench.FAULT_RATIO), name
        assert row["fault_pairs"] == sum(r < bench.FAULT_RATIO for r in row["pair_ratios"])
        assert (name in suite["measurement_faults"]) is row["measurement_fault"], name
        assert 1.0 < row["bare_us_per_step"] < 500.0, name  # the README: about 14 us
        assert 100.0 < row["peak_rss_mb"] < 4000.0, name  # MuJoCo + numba: about 200-300 MB
        assert row["setup_s"] >= 0.0, name


@pytest.mark.slow
def test_machine_is_recorded(suite: dict[str, Any]) -> None:
    machine = suite["machine"]
    assert machine["cores"] >= 1 and machine["python"] == ".".join(
        str(v) for v in sys.version_info[:3]
    )
    assert set(machine["versions"]) == {"veloce-mj", "mujoco", "numba", "numpy", "pin"}
    assert machine["started_utc"] <= machine["finished_utc"]
    page = "\n".join(bench.performance_page(suite, "veloce bench --docs X"))
    assert machine["cpu"] in page and f"MuJoCo {machine['versions']['mujoco']}" in page
    assert bench.markdown_table(suite) in page


def check_load_fields(suite: dict[str, Any]) -> None:
    for key in ("load_average_before", "load_average_after"):
        assert len(suite[key]) == 3 and all(x >= 0.0 for x in suite[key]), key
    assert suite["machine_load_average"] == suite["load_average_after"]  # the old field
    assert suite["fault_ratio"] == bench.FAULT_RATIO


@pytest.mark.slow
def test_load_average_before_and_after(suite: dict[str, Any]) -> None:
    check_load_fields(suite)


def test_load_average_is_read_before_and_after_the_rows(monkeypatch: pytest.MonkeyPatch) -> None:
    """The suite reads the load average once before its first row and once after its last
    (a scripted ``os.getloadavg``; no row, no extra benchmark: the suite's frame alone)."""
    readings = iter([(1.0, 2.0, 3.0), (4.0, 5.0, 6.0)])
    monkeypatch.setattr(bench.os, "getloadavg", lambda: next(readings))
    monkeypatch.setattr(bench, "bench_cases", lambda quick: [])
    out = bench.run_suite(quick=True, skip_extra=tuple(bench.EXTRA_BENCHMARKS), process=False)
    check_load_fields(out)
    assert (out["load_average_before"], out["load_average_after"]) == ([1, 2, 3], [4, 5, 6])
    assert out["scenarios"] == [] and out["measurement_faults"] == []


@pytest.mark.slow
def test_process_table_skipped(suite: dict[str, Any]) -> None:
    assert suite["process_table"] == {"skipped": "not requested (--no-process-table)"}


@pytest.mark.slow
def test_step_plan_is_what_the_run_steps(suite: dict[str, Any]) -> None:
    """The bare process is given the steps, timestep and chunk the closed loop made."""
    rows = {r["name"]: r for r in suite["scenarios"]}
    first = suite["scenarios"][0]["name"]  # a shipped file with its own timestep (L1-FF)
    for stem, row in (("pd_ff", rows["plain_pd (guide)"]), (first, rows[first])):
        s = sc.load(scenario_dir() / f"{stem}.toml").with_overrides({"duration": DURATION})
        plan = bench.step_plan(s)
        assert (plan.steps, plan.timestep) == (row["physics_steps"], row["timestep_s"]), stem
        has_own = "timestep" in tomllib.loads((scenario_dir() / f"{stem}.toml").read_text()).get(
            "simulation", {}
        )
        assert plan.timestep_arg == (repr(row["timestep_s"]) if has_own else ""), stem
        ticks, n_sub = 0.05 / row["control_period_s"], row["control_period_s"] / row["timestep_s"]
        assert plan.chunk == round(ticks) * round(n_sub), stem
        assert len(plan.qpos) > 4 and plan.duration == pytest.approx(DURATION), stem


def test_bare_process_steps_the_steps_from_the_start_state() -> None:
    s = sc.load(scenario_dir() / "pd_ff.toml").with_overrides({"duration": 0.05})
    plan = bench.step_plan(s)
    code = bench.BARE_PROCESS + "print(d.time, *d.qpos[:4])"
    qpos = ",".join(repr(v) for v in plan.qpos)
    argv = [str(MODEL_PATH), plan.timestep_arg, str(plan.steps), "40", qpos]
    out = subprocess.run(
        [sys.executable, "-c", code, *argv], capture_output=True, text=True, check=True
    )
    t, *q = (float(x) for x in out.stdout.split())
    assert t == pytest.approx(plan.steps * plan.timestep, abs=1e-9)  # 100 steps of 0.5 ms
    # the robot is held by nothing: it moved, from the start pose
    assert max(abs(a - b) for a, b in zip(q, plan.qpos[:4], strict=True)) > 1e-6


def test_launcher_times_a_fresh_process(tmp_path: Path) -> None:
    env = dict(os.environ)
    code = "import time; x = bytearray(120 * 2**20); t = time.process_time() + 0.3\n"
    code += "while time.process_time() < t: pass"  # 0.3 s of CPU
    pt = bench_process._launch([sys.executable, "-c", code], env, tmp_path)
    assert 0.3 < pt.cpu_s < pt.wall_s + 0.05 and pt.wall_s < 60.0
    assert 120.0 < pt.peak_mb < 400.0  # the child's own peak, not the launcher's (~10 MB)
    small = bench_process._launch([sys.executable, "-c", "pass"], env, tmp_path)
    assert small.peak_mb < 60.0  # and not the test process's (hundreds of MB)
    with pytest.raises(RuntimeError, match="exited with 3") as err:
        bench_process._launch(
            [sys.executable, "-c", "print('why'); raise SystemExit(3)"], env, tmp_path
        )
    assert "why" in str(err.value)  # its output is shown


@pytest.mark.benchmark
def test_process_table() -> None:
    table = bench.process_table(quick=True, duration=DURATION)
    assert table["pairs"] == bench.QUICK_PROCESS_PAIRS and table["duration_s"] == DURATION
    assert table["goals"] == {"cold": 4.0, "warm": 2.5, "warm_no_outputs": 1.5, "peak_mb": 250.0}
    assert isinstance(table["no_cache_flag"], bool)
    assert ("--no-cache" in table["cold_method"]) is table["no_cache_flag"]
    [row] = table["rows"]  # quick: PD-FF only
    assert row["name"] == "pd_ff" and row["pairs"] == 1
    assert row["physics_steps"] == round(DURATION / row["timestep_s"])
    assert set(row["variants"]) == {"cold", "warm", "warm_no_outputs"}
    for key, f in row["variants"].items():
        assert len(f["runs_s"]) == len(f["bares_s"]) == len(f["ratios"]) == row["pairs"], key
        for run, bare, ratio in zip(f["runs_s"], f["bares_s"], f["ratios"], strict=True):
            assert ratio == pytest.approx(run / bare, rel=1e-12), key
        assert f["ratio"] == pytest.approx(statistics.median(f["ratios"]), rel=1e-12), key
        for run, bare, ratio in zip(
            f["runs_cpu_s"], f["bares_cpu_s"], f["cpu_ratios"], strict=True
        ):
            assert ratio == pytest.approx(run / bare, rel=1e-12) and 0.0 < bare < run, key
        assert f["measurement_fault"] is (f["ratio"] < bench.FAULT_RATIO), key
        assert f["meets_goal"] is (not f["measurement_fault"] and f["ratio"] <= f["goal_ratio"])
        # the bare process imports MuJoCo only: lighter than any `veloce run`
        assert 10.0 < f["bare_peak_mb"] < f["peak_mb"] < 4000.0, key
    v = row["variants"]
    assert row["warm_peak_mb"] == v["warm"]["peak_mb"]
    assert row["meets_peak_goal"] is (row["warm_peak_mb"] < 250.0)
    assert row["meets_goals"] is (
        row["meets_peak_goal"] and all(f["meets_goal"] for f in v.values())
    )
    # a cold run compiles the control law (seconds): slower than a warm one without outputs
    assert v["cold"]["run_s"] > v["warm_no_outputs"]["run_s"]
    check_process_markdown_table(table)


@pytest.mark.slow
def test_extra(suite: dict[str, Any]) -> None:
    extra = suite["extra"]
    assert extra["pso_throughput"] == {"skipped": "not requested (--skip-extra)"}
    assert extra["fractional_filter"]["numpy_us"] > 0
    # the Appendix 6 trajectory: 10.5 s sampled at 1 ms, both ends included
    assert extra["feedforward_precompute"]["samples"] == 10501
    assert set(cli_bench.EXTRA_NAMES) == set(bench.EXTRA_BENCHMARKS)


def cells_of(line: str) -> list[str]:
    """The stripped cells of one Markdown table line."""
    return [c.strip() for c in line.strip("|").split("|")]


@pytest.mark.slow
def test_markdown_table_prints_the_numbers(suite: dict[str, Any]) -> None:
    lines = bench.markdown_table(suite).splitlines()
    assert lines[0] == (
        "| scenario | bare us/step | closed loop us/step | ratio (median [range]) | "
        "second run in process ratio (goal <= 1.3) | real-time x | physics | control+rec | "
        "metrics | logging | setup s | peak MB |"
    )
    assert lines[1] == "|---" * 12 + "|"
    for line, row in zip(lines[2:], suite["scenarios"], strict=True):
        cells = cells_of(line)
        assert cells[0] == row["name"]
        assert float(cells[1]) == pytest.approx(row["bare_us_per_step"], abs=0.05)
        ratio_text = cells[3]
        if row["measurement_fault"]:
            assert ratio_text.startswith("fault (") and ratio_text.endswith(")")
            ratio_text = ratio_text[len("fault (") : -1]
        ratio, spread = ratio_text.split(" [")
        assert float(ratio) == pytest.approx(row["ratio"], abs=5e-4)
        lo, hi = spread.rstrip("]").split("-")
        assert float(lo) <= float(ratio) <= float(hi)
        assert cells[4] == bench.ratio_cell(
            row["second_run_ratio"],
            row["second_run_ratio_min"],
            row["second_run_ratio_max"],
            2,
            False,
        )
        assert float(cells[6].rstrip(" %")) == pytest.approx(100 * row["share_physics"], abs=0.5)
        assert float(cells[8].rstrip(" %")) == pytest.approx(100 * row["share_metrics"], abs=0.5)
        assert float(cells[11]) == pytest.approx(row["peak_rss_mb"], abs=0.5)


def check_process_markdown_table(table: dict[str, Any]) -> None:
    """The whole-process table prints the figures of its (only) row."""
    lines = bench.process_markdown_table(table).splitlines()
    assert cells_of(lines[0]) == [
        "scenario",
        "steps",
        "bare process s",
        "cold s",
        "cold ratio (goal <= 4)",
        "warm s",
        "warm ratio (goal <= 2.5)",
        "warm, no plots/MCAP s",
        "warm, no plots/MCAP ratio (goal <= 1.5)",
        "warm peak MB (goal < 250)",
        "goals",
    ]
    [line] = lines[2:]
    [row] = table["rows"]
    cells = cells_of(line)
    assert cells[:2] == [row["name"], str(row["physics_steps"])]
    for i, key in enumerate(("cold", "warm", "warm_no_outputs")):
        f = row["variants"][key]
        assert float(cells[3 + 2 * i]) == pytest.approx(f["run_s"], abs=5e-3)
        assert cells[4 + 2 * i] == bench.ratio_cell(
            f["ratio"], f["ratio_min"], f["ratio_max"], 2, f["measurement_fault"]
        )
    assert float(cells[9]) == pytest.approx(row["warm_peak_mb"], abs=0.5)
    assert (cells[10] == "met") is row["meets_goals"]


def test_markdown_table_with_interpreted_column() -> None:
    row = {
        "name": "l1_ff_fo_adaptation",
        "bare_us_per_step": 13.6,
        "closed_loop_us_per_step": 14.8,
        "ratio": 1.089,
        "ratio_min": 1.067,
        "ratio_max": 1.174,
        "interpreted_ratio": 7.45,
        "interpreted_ratio_min": 7.35,
        "interpreted_ratio_max": 7.54,
        "second_run_ratio": 1.21,
        "second_run_ratio_min": 1.18,
        "second_run_ratio_max": 1.3,
        "realtime_factor": 6.7,
        "share_physics": 0.92,
        "share_control_recording": 0.05,
        "share_metrics": 0.01,
        "share_logging": 0.02,
        "setup_s": 0.22,
        "peak_rss_mb": 283.0,
    }
    # the README's speed table, header and first row as printed there
    assert bench.markdown_table({"scenarios": [row]}).splitlines() == [
        "| scenario | bare us/step | closed loop us/step | ratio (median [range]) | "
        "interpreted ratio | second run in process ratio (goal <= 1.3) | real-time x | physics "
        "| control+rec | metrics | logging | setup s | peak MB |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
        "| l1_ff_fo_adaptation | 13.6 | 14.8 | 1.089 [1.067-1.174] | 7.45 [7.35-7.54] "
        "| 1.21 [1.18-1.30] | 6.7 | 92 % | 5 % | 1 % | 2 % | 0.22 | 283 |",
    ]


def test_unknown_extra_is_refused() -> None:
    with pytest.raises(ValueError, match="unknown extra benchmark"):
        bench.extra_benchmarks(True, skip=["no_such_benchmark"])


# ------------------------------------------------------------- constructed inputs


def test_pair_counts() -> None:
    assert bench.default_pairs(quick=False) == 7 and bench.default_pairs(quick=True) == 3
    assert bench.default_pairs(quick=True, repeats=5) == 5
    assert bench.PROCESS_PAIRS >= 5 and bench.QUICK_PROCESS_PAIRS == 1


def test_fault_threshold() -> None:
    assert bench.is_fault(0.949) and not bench.is_fault(0.95) and not bench.is_fault(1.3)
    assert bench.count_faults([0.80, 0.94, 0.95, 1.0, 1.2]) == 2


def fake_result(control_period: float = 1e-3) -> Any:
    """The fields of a SimulationResult that :func:`bench._row` reads."""
    return argparse.Namespace(
        control_period=control_period,
        timestep=5e-4,
        compiled=True,
        t=[0.0, 1.0],
        setup_time_s=0.1,
        status="completed",
    )


def test_fault_flag_only_where_the_loop_steps_the_same_physics() -> None:
    pd_ff = sc.load(scenario_dir() / "pd_ff.toml")
    times = ([1.0] * 3, [0.8] * 3, [0.02] * 3, [0.03] * 3)  # bare, loop, metrics, log
    ratios = [0.85, 0.90, 1.10]  # median 0.90: a fault on multibody physics
    row = bench._row(pd_ff, fake_result(), 2000, 3, *times, ratios)
    assert row["same_physics"] and row["measurement_fault"] and row["fault_pairs"] == 2
    assert row["ratio"] == 0.90 and (row["ratio_min"], row["ratio_max"]) == (0.85, 1.10)
    assert row["share_metrics"] == pytest.approx(0.02 / 0.85)
    assert row["share_logging"] == pytest.approx(0.03 / 0.85)
    assert bench.measurement_faults([row], []) == ["pd_ff"]
    # an ODE plant is cheaper than MuJoCo's closed chain: below 1 is a result there
    ode = pd_ff.with_overrides({"plant.model": "analytical"})
    row = bench._row(ode, fake_result(), 2000, 3, *times, ratios)
    assert not row["same_physics"] and not row["measurement_fault"] and row["fault_pairs"] == 0
    assert bench.measurement_faults([row], []) == []
    cells = cells_of(bench.markdown_table({"scenarios": [row]}).splitlines()[2])
    assert cells[3] == "0.900 [0.850-1.100]" and cells[6:8] == ["n/a", "n/a"]
    row = bench._row(pd_ff, fake_result(), 2000, 3, *times, ratios)
    cell = cells_of(bench.markdown_table({"scenarios": [row]}).splitlines()[2])[3]
    assert cell == "fault (0.900 [0.850-1.100])"


def pt(*pairs: tuple[float, float]) -> list[bench.ProcessTime]:
    """Processes of (wall s, peak MB), each with CPU time 0.8 x its wall time plus 0.1 s."""
    return [bench.ProcessTime(w, m, 0.8 * w + 0.1) for w, m in pairs]


def test_variant_figures_are_pairwise() -> None:
    # pairwise ratios 3.0, 2.0, 5.0: median 3.0; the ratio of the medians would be 4/1.5
    runs = pt((3.0, 240.0), (4.0, 260.0), (5.0, 250.0))
    bares = pt((1.0, 50.0), (2.0, 52.0), (1.0, 51.0))
    f = bench.variant_figures("cold", runs, bares)
    assert f["ratios"] == [3.0, 2.0, 5.0] and f["ratio"] == 3.0
    assert (f["ratio_min"], f["ratio_max"]) == (2.0, 5.0)
    assert (f["run_s"], f["bare_s"], f["peak_mb"], f["peak_mb_max"]) == (4.0, 1.0, 250.0, 260.0)
    assert f["bare_peak_mb"] == 51.0
    # CPU times 2.5, 3.3, 4.1 s over 0.9, 1.7, 0.9 s
    assert f["cpu_ratios"] == pytest.approx([2.5 / 0.9, 3.3 / 1.7, 4.1 / 0.9])
    assert f["cpu_ratio"] == pytest.approx(2.5 / 0.9) and f["run_cpu_s"] == pytest.approx(3.3)
    assert f["bare_cpu_s"] == pytest.approx(0.9)
    assert f["meets_goal"] and not f["measurement_fault"] and f["fault_pairs"] == 0
    f = bench.variant_figures("warm", runs, bares)  # goal 2.5: missed at 3.0
    assert f["goal_ratio"] == 2.5 and not f["meets_goal"]
    # a run faster than bare physics of its own steps: a fault, never a goal met
    f = bench.variant_figures("warm_no_outputs", pt((0.9, 200.0)), pt((1.0, 50.0)))
    assert f["measurement_fault"] and f["fault_pairs"] == 1 and not f["meets_goal"]
    with pytest.raises(ValueError, match="as many bare"):
        bench.variant_figures("warm", runs, bares[:2])


def test_process_row_goals() -> None:
    bare = pt((1.0, 50.0), (1.0, 50.0))
    measured = {
        "cold": (pt((3.5, 300.0), (3.9, 300.0)), bare),
        "warm": (pt((2.0, 240.0), (2.2, 244.0)), bare),
        "warm_no_outputs": (pt((1.2, 200.0), (1.4, 200.0)), bare),
    }
    row = bench.process_row("pd_ff", 21000, 5e-4, 10.5, cast(Any, measured))
    assert row["pairs"] == 2 and row["warm_peak_mb"] == 242.0
    assert row["cold_minus_warm_s"] == pytest.approx(1.6, rel=1e-12)  # median of 1.5 and 1.7
    assert row["meets_peak_goal"] and row["meets_goals"]
    check_process_markdown_table({"rows": [row]})
    cells = cells_of(bench.process_markdown_table({"rows": [row]}).splitlines()[2])
    assert cells[2:5] == ["1.00", "3.70", "3.70 [3.50-3.90]"] and cells[-1] == "met"
    lines = bench.process_markdown_table({"rows": [row]}, "cpu").splitlines()
    assert cells_of(lines[0])[2:5] == ["bare process CPU s", "cold CPU s", "cold cpu ratio"]
    assert len(cells_of(lines[0])) == 9  # no peak, no goals: the goals are on wall time
    # cold: CPU 2.9 and 3.22 s over 0.9 s each, the median of two ratios their mean
    assert cells_of(lines[2])[2:5] == ["0.90", "3.06", "3.40 [3.22-3.58]"]
    with pytest.raises(ValueError, match="measure"):
        bench.process_markdown_table({"rows": [row]}, "energy")
    assert bench.measurement_faults([], [row]) == []
    measured["warm"] = (pt((2.0, 260.0), (2.2, 270.0)), bare)  # peak over 250 MB
    row = bench.process_row("pd_ff", 21000, 5e-4, 10.5, cast(Any, measured))
    assert not row["meets_peak_goal"] and not row["meets_goals"]
    line = bench.process_markdown_table({"rows": [row]}).splitlines()[2]
    assert cells_of(line)[-1] == "missed: peak"
    measured["warm_no_outputs"] = (pt((0.5, 200.0), (0.6, 200.0)), bare)
    row = bench.process_row("pd_ff", 21000, 5e-4, 10.5, cast(Any, measured))
    assert bench.measurement_faults([], [row]) == ["pd_ff warm_no_outputs (process)"]
    cells = cells_of(bench.process_markdown_table({"rows": [row]}).splitlines()[2])
    assert cells[8] == "fault (0.55 [0.50-0.60])"
    assert cells[-1] == "missed: warm, no plots/MCAP, peak"
    measured["cold"] = (pt((3.5, 300.0)), bare[:1])
    with pytest.raises(ValueError, match="same number of pairs"):
        bench.process_row("pd_ff", 21000, 5e-4, 10.5, cast(Any, measured))


def test_cli_flags() -> None:
    parser = argparse.ArgumentParser()
    cli_bench.register(parser.add_subparsers())
    args = parser.parse_args(["bench", "--no-process-table", "--process-pairs", "6"])
    assert args.process_table is False and args.process_pairs == 6
    args = parser.parse_args(["bench"])
    assert args.process_table is True and args.process_pairs is None and args.repeats is None
    with pytest.raises(SystemExit):
        parser.parse_args(["bench", "--process-pairs", "0"])


def test_numba_floor_steps_the_steps_and_loads_from_the_cache(tmp_path: Path) -> None:
    """The floor process is the bare one (same final time) plus numba and a cached function:
    its first run fills numba's cache, the second loads from it (one cache hit)."""
    s = sc.load(scenario_dir() / "pd_ff.toml").with_overrides({"duration": 0.05})
    plan = bench.step_plan(s)
    script = tmp_path / "floor.py"
    script.write_text(bench.FLOOR_PROCESS + "print(d.time, sum(one.stats.cache_hits.values()))")
    qpos = ",".join(repr(v) for v in plan.qpos)
    argv = [sys.executable, str(script), str(MODEL_PATH), plan.timestep_arg]
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "numba")}
    hits = []
    for _ in range(2):
        out = subprocess.run(
            [*argv, str(plan.steps), "40", qpos], capture_output=True, text=True, check=True,
            env=env,
        )  # fmt: skip
        t, n = out.stdout.split()
        assert float(t) == pytest.approx(plan.steps * plan.timestep, abs=1e-9)
        hits.append(int(n))
    assert hits == [0, 1]


def test_child_environment_caches_bytecode_and_leaves_numba_to_the_table(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("PYTHONDONTWRITEBYTECODE", "1")
    monkeypatch.setenv("NUMBA_CACHE_DIR", "/elsewhere")
    env = bench.child_environment(tmp_path)
    assert env["PYTHONPYCACHEPREFIX"] == str(tmp_path)
    assert "PYTHONDONTWRITEBYTECODE" not in env and "NUMBA_CACHE_DIR" not in env
    assert env["PATH"] == os.environ["PATH"]


def test_floor_figures_and_table_are_pairwise() -> None:
    # pairwise ratios 2.0, 1.5, 3.0: median 2.0 (the ratio of the medians would be 1.5)
    floors, bares = (
        pt((2.0, 90.0), (3.0, 90.0), (3.0, 90.0)),
        pt((1.0, 50.0), (2.0, 50.0), (1.0, 50.0)),
    )
    f = bench.floor_figures(floors, bares)
    assert f["ratios"] == [2.0, 1.5, 3.0] and (f["ratio"], f["ratio_min"], f["ratio_max"]) == (
        2.0,
        1.5,
        3.0,
    )
    assert f["floor_s"] == 3.0 and f["bare_s"] == 1.0
    assert f["cpu_ratios"][0] == pytest.approx(1.7 / 0.9)
    with pytest.raises(ValueError, match="as many"):
        bench.floor_figures(floors, bares[:2])
    bare = pt((1.0, 50.0), (1.0, 50.0), (1.0, 50.0))
    measured = {
        k: (pt((2.5, 240.0), (2.5, 240.0), (2.5, 240.0)), bare) for k in bench.PROCESS_GOALS
    }
    row = bench.process_row("pd_ff", 21000, 5e-4, 10.5, cast(Any, measured), (floors, bares))
    assert row["numba_floor"] == f
    lines = bench.floor_markdown_table({"rows": [row]}).splitlines()
    cells = cells_of(lines[2])
    assert cells[:4] == ["pd_ff", "1.00", "3.00", "2.00 [1.50-3.00]"]
    assert cells[-3:-1] == ["2.50 [2.50-2.50]"] * 2 and cells[-1] == "0.00"  # cold = warm
    no_floor = bench.process_row("pd_ff", 21000, 5e-4, 10.5, cast(Any, measured))
    assert no_floor["numba_floor"] is None
    assert (
        cells_of(bench.floor_markdown_table({"rows": [no_floor]}).splitlines()[2])[1:5] == ["-"] * 4
    )
