"""Shipped data found through the package (veloce_mj/resources.py) and run by name."""

import json
import os
import subprocess
import sys
from pathlib import Path

from veloce_mj import MODEL_PATH, resources

ROOT = Path(__file__).resolve().parent.parent


def test_shipped_files_are_the_repository_files():
    assert MODEL_PATH.samefile(ROOT / "models" / "veloce.xml")
    shipped = resources.shipped_scenarios()
    assert set(shipped) == {p.stem for p in (ROOT / "scenarios").glob("*.toml")}
    assert all(p.samefile(ROOT / "scenarios" / p.name) for p in shipped.values())


def test_scenario_file_resolves_names_and_keeps_paths(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # no scenarios/ here: names resolve to the shipped files
    assert resources.scenario_file("pd_ff").samefile(ROOT / "scenarios/pd_ff.toml")
    assert resources.scenario_file("pd_ff.toml").samefile(ROOT / "scenarios/pd_ff.toml")
    mine = tmp_path / "pd_ff.toml"
    mine.write_text("")
    assert resources.scenario_file(mine) == mine  # an existing file wins over the name
    assert resources.scenario_file("nope") == Path("nope")  # the loader reports it missing


def _cli(args, cwd):
    return subprocess.run(
        [sys.executable, "-m", "veloce_mj.cli", *args],
        cwd=cwd,
        env=dict(os.environ),
        capture_output=True,
        text=True,
        timeout=600,
    )


def test_run_a_shipped_scenario_by_name_from_another_folder(tmp_path):
    out = _cli(
        [
            "run",
            "pd_ff",
            "--duration",
            "0.2",
            "--no-plots",
            "--out",
            "r",
            "--model",
            str(MODEL_PATH),
        ],
        tmp_path,
    )
    assert out.returncode == 0, out.stderr
    metrics = json.loads((tmp_path / "r" / "metrics.json").read_text())
    assert metrics["status"] == "completed" and (tmp_path / "r" / "run.mcap").is_file()
    missing = _cli(["run", "no_such_scenario"], tmp_path)
    assert missing.returncode == 2 and "no_such_scenario" in missing.stderr
    bad_model = _cli(["run", "pd_ff", "--model", "nope.xml", "--duration", "0.1"], tmp_path)
    assert bad_model.returncode == 2 and "nope.xml" in bad_model.stderr


def test_scenarios_command_lists_every_shipped_scenario(tmp_path):
    out = _cli(["scenarios", "--json"], tmp_path)
    assert out.returncode == 0, out.stderr
    rows = json.loads(out.stdout)
    assert [r["name"] for r in rows] == sorted(resources.shipped_scenarios())
    row = {r["name"]: r for r in rows}["l1_ff_io"]
    assert row["controller"] == "l1_ff" and row["control_period_s"] == 1e-4


def test_every_package_folder_is_in_the_wheel():
    """pyproject lists packages explicitly (the shipped data folders are mapped): a new
    sub-package must be listed, or the wheel silently lacks it (veloce_mj.report once did)."""
    import tomllib
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    listed = set(
        tomllib.loads((root / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"]
    )
    found = {
        ".".join(init.parent.relative_to(root).parts)
        for init in (root / "veloce_mj").rglob("__init__.py")
    }
    assert found <= listed, sorted(found - listed)
