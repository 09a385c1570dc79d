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

import pytest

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
        "manifest.json",
        "metrics.json",
        "results.npz",
        "run.mcap",
    ]
    cli_files = json.loads((cli_out / "manifest.json").read_text())["files"]
    assert sorted(cli_files) == ["metrics.json", "results.npz", "run.mcap"]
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


def test_the_manifest_lists_every_output_and_replay_warns_of_a_changed_log(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """``manifest.json``, written last, lists each output with its size and SHA-256 (an
    older file in the folder left out); replay, identify and render warn in one line when
    the log no longer matches it (another run's log copied over it, a log not listed) and
    say nothing when it matches."""
    import hashlib
    import os
    import shutil

    out, other = tmp_path / "o", tmp_path / "other"
    out.mkdir()
    stale = out / "old_plot.png"
    stale.write_bytes(b"from another run")
    os.utime(stale, ns=(0, 0))
    argv = ["run", "pd_ff", "--duration", str(DURATION), "--no-plots", "--quiet"]
    assert main([*argv, "--out", str(out)]) == 0
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["status"] == "completed" and "old_plot.png" not in manifest["files"]
    for name, entry in manifest["files"].items():
        data = (out / name).read_bytes()
        assert entry == {"bytes": len(data), "sha256": hashlib.sha256(data).hexdigest()}
    capsys.readouterr()
    assert main(["replay", str(out / "run.mcap"), "--no-plots", "--out", str(tmp_path / "r1")]) == 0
    assert "warning" not in capsys.readouterr().err
    assert main([*argv, "--seed", "3", "--preset", "hardware", "--out", str(other)]) == 0
    shutil.copyfile(other / "run.mcap", out / "run.mcap")  # another run's log, same name
    capsys.readouterr()
    for command, code in (
        (["replay", str(out / "run.mcap"), "--no-plots", "--out", str(tmp_path / "r2")], 0),
        (["render", str(out / "run.mcap"), "--time", "0.1", "--size", "64x48", "--quiet",
          "--out", str(tmp_path / "s.png")], 0),
        (["identify", str(out / "run.mcap"), "--out", str(tmp_path / "i")], 2),  # too short
    ):  # fmt: skip
        assert main(command) == code
        err = capsys.readouterr().err
        warnings = [ln for ln in err.splitlines() if ln.startswith("veloce: warning:")]
        assert len(warnings) == 1 and "does not match its folder's manifest.json" in warnings[0]
    from veloce_mj.outputs.manifest import manifest_warning

    (out / "copy.mcap").write_bytes((other / "run.mcap").read_bytes())
    assert "is not in its folder's manifest.json" in (manifest_warning(out / "copy.mcap") or "")
    assert manifest_warning(other / "run.mcap") is None
    (other / "manifest.json").write_text("{not json")
    assert "cannot be read" in (manifest_warning(other / "run.mcap") or "")
