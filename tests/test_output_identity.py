"""The byte-for-byte comparison of two versions' outputs (benchmarks/output_identity.py):
it masks exactly the wall clock and the package version, nothing else."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import pytest

TOOL = Path(__file__).resolve().parent.parent / "benchmarks" / "output_identity.py"


@pytest.fixture(scope="module")
def tool():
    spec = importlib.util.spec_from_file_location("output_identity", TOOL)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def write_side(root: Path, side: str, metrics: dict, stdout: str) -> None:
    out = root / side / "run-x"
    out.mkdir(parents=True)
    (out / "metrics.json").write_text(json.dumps(metrics, indent=2))
    (out / "_stdout").write_text(stdout.replace("SIDE", str(root / side)))
    (out / "plot.png").write_bytes(b"\x89PNG" + bytes(range(8)))


def test_only_the_clock_and_the_folders_are_masked(tool, tmp_path):
    base = {"rmse_cartesian_mm": 0.0065, "wall_time_s": 1.75}
    write_side(tmp_path, "base", base, "pd_ff: RMSE 0.0065 mm; wall 1.75 s -> SIDE/run-x\n")
    new = {"rmse_cartesian_mm": 0.0065, "wall_time_s": 2.5}
    write_side(tmp_path, "new", new, "pd_ff: RMSE 0.0065 mm; wall 2.50 s -> SIDE/run-x\n")
    assert tool.compare(tmp_path) == []


def test_a_changed_digit_is_found(tool, tmp_path):
    """One digit of a metric (last place) and one byte of a binary file: both found."""
    write_side(tmp_path, "base", {"rmse_cartesian_mm": 0.0065}, "RMSE 0.0065 mm\n")
    write_side(tmp_path, "new", {"rmse_cartesian_mm": 0.0066}, "RMSE 0.0065 mm\n")
    (tmp_path / "new" / "run-x" / "plot.png").write_bytes(b"\x89PNG" + bytes(range(1, 9)))
    assert tool.compare(tmp_path) == ["run-x/metrics.json", "run-x/plot.png"]
    diff = tool.explain(tmp_path, "run-x/metrics.json")
    assert '-  "rmse_cartesian_mm": 0.0065' in diff and '+  "rmse_cartesian_mm": 0.0066' in diff
