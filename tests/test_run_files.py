"""The one writer of a run's files (:mod:`veloce_mj.outputs.run_files`), from the API.

Checked: :func:`~veloce_mj.outputs.run_files.write_outputs` on a result of
:func:`~veloce_mj.engine.simulation.simulate` writes the very ``metrics.json`` (the wall
time aside) and ``results.npz`` that ``veloce run`` writes for the same scenario, and a
``run.mcap`` that ``veloce replay`` reads back to the same metrics; a result without an
``[output]`` table (as a foreign log may give) is written with the whole-run metrics.
"""

from __future__ import annotations

import json
from pathlib import Path

from veloce_mj.cli import main
from veloce_mj.cli.replay import replay
from veloce_mj.control.controller import load_plugins
from veloce_mj.engine import scenario as sc
from veloce_mj.engine.simulation import simulate
from veloce_mj.outputs.run_files import run_metrics, write_outputs
from veloce_mj.resources import scenario_file

DURATION = 0.2  # s


def _metrics(path: Path) -> dict[str, object]:
    metrics = json.loads(path.read_text())
    metrics.pop("wall_time_s")
    return metrics


def test_the_api_writes_the_files_of_veloce_run(tmp_path: Path) -> None:
    cli_out, api_out = tmp_path / "cli", tmp_path / "api"
    argv = ["run", "pd_ff", "--duration", str(DURATION), "--no-plots", "--quiet"]
    assert main([*argv, "--out", str(cli_out)]) == 0
    load_plugins()
    s = sc.load(scenario_file("pd_ff")).with_overrides({"duration": DURATION})
    metrics = write_outputs(simulate(s), api_out, plots=False)
    assert sorted(p.name for p in api_out.iterdir()) == [
        "metrics.json",
        "results.npz",
        "run.mcap",
    ]
    assert (api_out / "results.npz").read_bytes() == (cli_out / "results.npz").read_bytes()
    assert _metrics(api_out / "metrics.json") == _metrics(cli_out / "metrics.json")
    assert json.loads((api_out / "metrics.json").read_text()) == metrics
    replayed = replay(api_out / "run.mcap", tmp_path / "replay", plots=False)
    replayed.pop("wall_time_s")
    assert replayed == _metrics(cli_out / "metrics.json")


def test_a_scenario_without_an_output_table_gives_whole_run_metrics() -> None:
    load_plugins()
    s = sc.load(scenario_file("pd_ff")).with_overrides({"duration": DURATION})
    result = simulate(s)
    result.scenario = sc.Scenario({k: v for k, v in s.data.items() if k != "output"})
    metrics = run_metrics(result)
    assert metrics["message"] == result.message
    assert metrics["wall_time_s"] == result.wall_time_s
    whole = result.metrics(None)
    assert {k: metrics[k] for k in whole} == whole
