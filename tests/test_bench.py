"""`veloce bench`: the suite's numbers are consistent and physically possible (issue 16).

One shortened run of the suite (``--quick --duration 0.3 --repeats 3``, the PSO throughput
skipped: its quick variant alone takes about 9 s), in a fresh process as a user runs it.
Timings are never compared with a goal, but the figures must agree with each other and with
what the run did:

* the physics steps counted are the duration over the scenario's timestep, the same number
  on both sides (the bare side is timed on the steps the closed loop made);
* real-time factor x closed-loop time per step x steps = the simulated duration;
* the shares of the closed-loop time add up to 1;
* the closed loop contains the physics of the same steps: a median ratio closed/bare below
  0.9 would be a measurement bug, not a fast controller;
* peak memory and step time are of a plausible size (MB, us), the compiled path was used;
* the Markdown table prints these numbers (the README's look).
"""

from __future__ import annotations

import json
import subprocess
import sys
import tomllib
from typing import Any

import pytest

from veloce_mj import bench
from veloce_mj.cli import bench as cli_bench
from veloce_mj.resources import scenario_dir

DURATION = 0.3  # s per benched scenario
REPEATS = 3
#: The model's own physics step (models/veloce.xml), s: scenarios without a timestep use it.
MODEL_TIMESTEP = 5e-4


@pytest.fixture(scope="module")
def suite() -> dict[str, Any]:
    cmd = [sys.executable, "-m", "veloce_mj.cli", "bench", "--quick", "--json"]
    cmd += ["--duration", f"{DURATION:g}", "--repeats", str(REPEATS)]
    cmd += ["--skip-extra", "pso_throughput"]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    out: dict[str, Any] = json.loads(proc.stdout)
    return out


def scenario_timestep(name: str) -> float:
    """The physics step a shipped scenario file asks for (the model's when it names none)."""
    fname = "pd_ff" if name == "plain_pd (guide)" else name
    data = tomllib.loads((scenario_dir() / f"{fname}.toml").read_text())
    return float(data.get("simulation", {}).get("timestep", MODEL_TIMESTEP))


def test_rows(suite: dict[str, Any]) -> None:
    assert suite["quick"] is True and suite["duration_s"] == DURATION
    names = [r["name"] for r in suite["scenarios"]]
    assert names[-1] == "plain_pd (guide)" and len(names) == 3  # two scenarios + the guide
    for row in suite["scenarios"]:
        name = row["name"]
        assert row["status"] == "completed", name
        assert row["compiled_path"] is True, name
        assert row["repeats"] == REPEATS
        assert row["timestep_s"] == scenario_timestep(name), name
        assert row["physics_steps"] == round(DURATION / row["timestep_s"]), name


def test_times_agree(suite: dict[str, Any]) -> None:
    for row in suite["scenarios"]:
        name = row["name"]
        closed_s = row["closed_loop_us_per_step"] * 1e-6 * row["physics_steps"]
        simulated = row["realtime_factor"] * closed_s
        # the last recorded tick is the duration within one control period
        assert abs(simulated - DURATION) <= row["control_period_s"] + 1e-9, name
        shares = row["share_physics"] + row["share_control_recording"] + row["share_logging"]
        if row["share_control_recording"] > 0:
            assert shares == pytest.approx(1.0, abs=1e-9), name
        else:  # the loop measured faster than bare physics: only the clamp adds up to more
            assert shares >= 1.0, name
        assert row["share_physics"] * row["closed_loop_us_per_step"] == pytest.approx(
            row["bare_us_per_step"], rel=1e-9
        )
        assert row["ratio_min"] <= row["ratio"] <= row["ratio_max"], name
        assert row["ratio"] >= 0.9, f"{name}: closed loop faster than its own physics"
        assert 1.0 < row["bare_us_per_step"] < 500.0, name  # the README: about 14 us
        assert 100.0 < row["peak_rss_mb"] < 4000.0, name  # MuJoCo + numba: about 200-300 MB
        assert row["setup_s"] >= 0.0, name


def test_extra(suite: dict[str, Any]) -> None:
    extra = suite["extra"]
    assert extra["pso_throughput"] == {"skipped": "not requested (--skip-extra)"}
    assert extra["fractional_filter"]["numpy_us"] > 0
    # the Appendix 6 trajectory: 10.5 s sampled at 1 ms, both ends included
    assert extra["feedforward_precompute"]["samples"] == 10501
    assert set(cli_bench.EXTRA_NAMES) == set(bench.EXTRA_BENCHMARKS)


def test_markdown_table_prints_the_numbers(suite: dict[str, Any]) -> None:
    lines = bench.markdown_table(suite).splitlines()
    assert lines[0] == (
        "| scenario | bare us/step | closed loop us/step | ratio (median [range]) | "
        "real-time x | physics | control+rec | logging | setup s | peak MB |"
    )
    assert lines[1] == "|---" * 10 + "|"
    for line, row in zip(lines[2:], suite["scenarios"], strict=True):
        cells = [c.strip() for c in line.strip("|").split("|")]
        assert cells[0] == row["name"]
        assert float(cells[1]) == pytest.approx(row["bare_us_per_step"], abs=0.05)
        ratio, spread = cells[3].split(" [")
        assert float(ratio) == pytest.approx(row["ratio"], abs=5e-4)
        lo, hi = spread.rstrip("]").split("-")
        assert float(lo) <= float(ratio) <= float(hi)
        assert float(cells[5].rstrip(" %")) == pytest.approx(100 * row["share_physics"], abs=0.5)
        assert float(cells[9]) == pytest.approx(row["peak_rss_mb"], abs=0.5)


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
        "realtime_factor": 6.7,
        "share_physics": 0.92,
        "share_control_recording": 0.06,
        "share_logging": 0.02,
        "setup_s": 0.22,
        "peak_rss_mb": 283.0,
    }
    # the README's speed table, header and first row as printed there
    assert bench.markdown_table({"scenarios": [row]}).splitlines() == [
        "| scenario | bare us/step | closed loop us/step | ratio (median [range]) | "
        "interpreted ratio | real-time x | physics | control+rec | logging | setup s | peak MB |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
        "| l1_ff_fo_adaptation | 13.6 | 14.8 | 1.089 [1.067-1.174] | 7.45 [7.35-7.54] | 6.7 "
        "| 92 % | 6 % | 2 % | 0.22 | 283 |",
    ]


def test_unknown_extra_is_refused() -> None:
    with pytest.raises(ValueError, match="unknown extra benchmark"):
        bench.extra_benchmarks(True, skip=["no_such_benchmark"])
