"""Per-step cost of the streaming fractional filter (issue 4 target), opt-in: -m benchmark."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

from veloce_mj.fractional import modal as kernels

pytestmark = pytest.mark.benchmark


def _bench_module():
    path = Path(__file__).resolve().parents[1] / "benchmarks" / "bench_fractional.py"
    spec = importlib.util.spec_from_file_location("bench_fractional", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.mark.skipif(not kernels.HAVE_NUMBA, reason="numba not importable")
def test_fast_path_under_five_microseconds_for_8_channels_15_sections():
    r = _bench_module().bench_filter_step(n_calls=20000, repeats=5)
    assert r["sections"] == 15 and r["channels"] == 8
    assert r["numba_us"] < r["target_us"]
