"""A damaged numba cache is never an error: removed, noted in one line, compiled afresh.

A truncated index file (``*.nbi``) or a data file of garbage (``*.nbc``) in numba's cache
folder made every later run exit 1 with ``UnpicklingError`` until the folder was deleted
by hand. Each case runs ``veloce run pd_ff`` in a fresh process with a cache folder of its
own: once to fill it, then after the damage; the second run exits 0, says so in one line
and gives the first run's metrics exactly.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow  # three cold compilations of PD-FF


def run(cache: Path, out: Path) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "VELOCE_CACHE_DIR": str(cache)}
    args = ["run", "pd_ff", "--duration", "0.05", "--no-plots", "--no-mcap", "--quiet"]
    return subprocess.run(
        [sys.executable, "-m", "veloce_mj.cli", *args, "--out", str(out)],
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )


def truncate_indexes(folder: Path) -> int:
    files = list(folder.rglob("*.nbi"))
    for f in files:
        f.write_bytes(f.read_bytes()[: len(f.read_bytes()) // 2])
    return len(files)


def garble_data(folder: Path) -> int:
    files = list(folder.rglob("*.nbc"))
    for f in files:
        f.write_bytes(b"garbage" * 100)
    return len(files)


@pytest.mark.parametrize("damage", [truncate_indexes, garble_data])
def test_a_damaged_numba_cache_is_rebuilt(tmp_path, damage):
    cache = tmp_path / "cache"
    first = run(cache, tmp_path / "a")
    assert first.returncode == 0, first.stderr
    assert damage(cache / "numba") > 0
    second = run(cache, tmp_path / "b")
    assert second.returncode == 0, second.stderr
    notes = [ln for ln in second.stderr.splitlines() if "numba's cache" in ln]
    assert len(notes) == 1 and "damaged" in notes[0] and "Traceback" not in second.stderr
    a = json.loads((tmp_path / "a" / "metrics.json").read_text())
    b = json.loads((tmp_path / "b" / "metrics.json").read_text())
    assert a["rmse_cartesian_mm"] == b["rmse_cartesian_mm"]
    third = run(cache, tmp_path / "c")  # and the rebuilt cache serves the next run
    assert third.returncode == 0 and "numba's cache" not in third.stderr


def test_no_cache_reads_nothing_from_numbas_cache(tmp_path):
    """``--no-cache`` compiles afresh: a numba cache of garbage is neither read (no note, no
    error) nor touched."""
    cache = tmp_path / "cache"
    assert run(cache, tmp_path / "a").returncode == 0
    garble_data(cache / "numba")
    before = {p: p.read_bytes() for p in (cache / "numba").rglob("*") if p.is_file()}
    env = {**os.environ, "VELOCE_CACHE_DIR": str(cache)}
    args = ["run", "pd_ff", "--duration", "0.05", "--no-plots", "--no-mcap", "--quiet"]
    done = subprocess.run(
        [sys.executable, "-m", "veloce_mj.cli", *args, "--no-cache", "--out", str(tmp_path / "b")],
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert done.returncode == 0, done.stderr
    assert "numba's cache" not in done.stderr
    after = {p: p.read_bytes() for p in (cache / "numba").rglob("*") if p.is_file()}
    assert after == before
