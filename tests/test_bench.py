"""`veloce bench --quick --json` runs and reports every field (errors fail, timing never)."""

import json
import subprocess
import sys


def test_bench_quick_json():
    proc = subprocess.run(
        [sys.executable, "-m", "veloce_mj.cli", "bench", "--quick", "--json"],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr
    report = json.loads(proc.stdout)
    assert report["quick"] is True and len(report["scenarios"]) >= 2
    for row in report["scenarios"]:
        for key in (
            "name",
            "bare_us_per_step",
            "closed_loop_us_per_step",
            "ratio",
            "realtime_factor",
            "share_physics",
            "share_logging",
            "peak_rss_mb",
        ):
            assert key in row and row[key] == row[key]  # present and not NaN
        assert row["status"] == "completed" and row["ratio"] > 0
    assert "plain_pd (guide)" in [r["name"] for r in report["scenarios"]]
    extra = report["extra"]
    assert extra["fractional_filter"]["numpy_us"] > 0
    assert extra["feedforward_precompute"]["samples"] == 10501
    assert "skipped" not in extra["pso_throughput"]
