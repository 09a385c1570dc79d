"""The trajectory caches (veloce_mj.cache.trajectory via simulation.build_trajectory): the
cached trajectory is the computed one bit for bit; a changed input misses; a corrupt or
inconsistent file is ignored and rebuilt; an unwritable folder falls back to computing;
``cache=False`` neither reads nor writes; callers get arrays of their own."""

from __future__ import annotations

import io
from dataclasses import fields

import numpy as np
import pytest

from veloce_mj import files
from veloce_mj.cache import trajectory as tc
from veloce_mj.engine import simulation
from veloce_mj.engine.scenario import Scenario
from veloce_mj.robot.params import DEFAULT_PARAMS
from veloce_mj.trajectory import MIN_DET_JX, named_points, point_to_point

SCENARIO = 'name = "t"\nduration = 0.4\n[controller]\nname = "pd_ff"\n[trajectory]\n{tr}\n'


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("VELOCE_CACHE_DIR", str(tmp_path / "cache"))
    simulation._TRAJECTORIES.clear()
    yield tmp_path / "cache" / "trajectory"
    simulation._TRAJECTORIES.clear()


def scenario(tmp_path, tr: str = 'name = "single_move"\nperiod = 0.5') -> Scenario:
    from veloce_mj.engine import scenario as sc

    f = tmp_path / "s.toml"
    f.write_text(SCENARIO.format(tr=tr))
    return sc.load(f)


def count_builds(monkeypatch):
    calls = []
    real = simulation.point_to_point

    def counting(*args, **kwargs):  # type: ignore[no-untyped-def]
        calls.append(1)
        return real(*args, **kwargs)

    monkeypatch.setattr(simulation, "point_to_point", counting)
    return calls


def build(s: Scenario, dt: float = 1e-3, **kw):  # type: ignore[no-untyped-def]
    simulation._TRAJECTORIES.clear()  # the per-process memo must not hide the disk
    return simulation.build_trajectory(s, dt, **kw)


def same(a, b) -> None:  # type: ignore[no-untyped-def]
    for f in fields(a):
        np.testing.assert_array_equal(getattr(a, f.name), getattr(b, f.name), err_msg=f.name)


def test_a_cached_trajectory_is_the_computed_one(cache, tmp_path, monkeypatch):
    calls = count_builds(monkeypatch)
    s = scenario(tmp_path)
    first, second = build(s), build(s)
    assert len(calls) == 1 and len(list(cache.glob("*.npz"))) == 1
    same(first, second)
    same(second, point_to_point(named_points("single_move"), 0.5, 1e-3, 0.4))


def test_changed_inputs_miss(cache, tmp_path, monkeypatch):
    calls = count_builds(monkeypatch)
    s = scenario(tmp_path)
    build(s)
    build(s, 5e-4)  # another sample period
    build(s.with_overrides({"duration": 0.3}))
    build(scenario(tmp_path, 'name = "single_move"\nperiod = 0.4'))
    points = "points = [[0.0, 0.0, -0.65, 0.0], [0.05, 0.0, -0.64, 0.005]]\nperiod = 0.5"
    build(scenario(tmp_path, points))
    assert len(calls) == 5 and len(list(cache.glob("*.npz"))) == 5
    key = tc.cache_key(named_points("single_move"), 0.5, 1e-3, 0.4, DEFAULT_PARAMS, MIN_DET_JX)
    assert (cache / f"{key}.npz").exists()
    other = tc.cache_key(named_points("single_move"), 0.5, 1e-3, 0.4, DEFAULT_PARAMS, 2e-3)
    assert other != key  # every input is in the key, the singularity margin too


def test_the_code_is_part_of_the_key(monkeypatch):
    args = (named_points("single_move"), 0.5, 1e-3, 0.4, DEFAULT_PARAMS, MIN_DET_JX)
    key = tc.cache_key(*args)
    monkeypatch.setattr(tc, "code_digest", lambda: "edited kinematics")
    assert tc.cache_key(*args) != key


def test_a_corrupt_or_inconsistent_file_is_ignored_and_rebuilt(cache, tmp_path, monkeypatch):
    calls = count_builds(monkeypatch)
    s = scenario(tmp_path)
    good = build(s)
    (file,) = cache.glob("*.npz")
    file.write_bytes(b"not an npz")
    same(build(s), good)
    assert len(calls) == 2
    key = file.stem
    with np.load(io.BytesIO(files.read_cache("trajectory", file.name, key))) as data:
        arrays = {k: data[k] for k in data.files}

    def sealed(**content):  # a well-sealed entry of this key with other content
        buffer = io.BytesIO()
        np.savez(buffer, **content)
        files.write_cache("trajectory", file.name, buffer.getvalue(), 10, "*.npz", key)

    sealed(**{**arrays, "q": arrays["q"][:-1]})  # one sample short
    same(build(s), good)
    sealed(**{k: v for k, v in arrays.items() if k != "X_dot"})  # a field missing
    same(build(s), good)
    assert len(calls) == 4
    raw = bytearray(file.read_bytes())
    raw[len(raw) // 2] ^= 1  # one flipped bit in the arrays
    file.write_bytes(bytes(raw))
    same(build(s), good)
    assert len(calls) == 5


def test_an_unwritable_folder_falls_back_to_computing(cache, tmp_path, monkeypatch):
    calls = count_builds(monkeypatch)
    cache.parent.mkdir(parents=True)
    cache.write_text("a file where the folder goes")  # as read-only, for root too
    s = scenario(tmp_path)
    same(build(s), build(s))
    assert len(calls) == 2 and not cache.is_dir()


def test_no_cache_neither_reads_nor_writes(cache, tmp_path, monkeypatch):
    calls = count_builds(monkeypatch)
    s = scenario(tmp_path)
    build(s, cache=False)
    build(s, cache=False)
    assert len(calls) == 2 and not cache.exists()


def test_the_memo_serves_a_process_with_arrays_of_its_own(cache, tmp_path, monkeypatch):
    s = scenario(tmp_path)
    first = simulation.build_trajectory(s, 1e-3)
    monkeypatch.setenv("VELOCE_CACHE_DIR", str(tmp_path / "elsewhere"))  # no disk: memo only
    calls = count_builds(monkeypatch)
    first.q[:] = 0.0  # a caller's edit
    second = simulation.build_trajectory(s, 1e-3)
    assert calls == [] and not (tmp_path / "elsewhere").exists()
    assert np.abs(second.q).max() > 0.1  # untouched by the first caller's edit
    for _ in range(simulation.TRAJECTORY_MEMO_SIZE + 1):  # bounded
        simulation.build_trajectory(s.with_overrides({"duration": 0.1 + 0.01 * _}), 1e-3)
    assert len(simulation._TRAJECTORIES) == simulation.TRAJECTORY_MEMO_SIZE
