"""The on-disk feed-forward cache (veloce_mj.cache.feedforward via
simulation.cached_feedforward): hit, invalidation, corrupt files, read-only folders."""

from __future__ import annotations

import os
import shutil

import numpy as np
import pytest

from veloce_mj.cache import feedforward as fc
from veloce_mj.engine import simulation
from veloce_mj.resources import model_path
from veloce_mj.robot.params import DEFAULT_PARAMS
from veloce_mj.trajectory import named_trajectory


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("VELOCE_CACHE_DIR", str(tmp_path / "cache"))
    simulation.clear_feedforward_cache()
    yield tmp_path / "cache" / "feedforward"
    simulation.clear_feedforward_cache()


def traj(period=0.5):
    return named_trajectory("single_move", period, 1e-3, 0.3)


def compute(tr, path=None, **kw):
    simulation.clear_feedforward_cache()  # the per-process memo must not hide the disk
    return simulation.cached_feedforward("analytical", DEFAULT_PARAMS, tr, path, **kw)


def count_builds(monkeypatch):
    calls = []
    real = simulation.feedforward_along

    def counting(dyn, tr):
        calls.append(1)
        return real(dyn, tr)

    monkeypatch.setattr(simulation, "feedforward_along", counting)
    return calls


def test_second_run_reads_the_cache_and_gets_the_same_bytes(cache, monkeypatch):
    calls = count_builds(monkeypatch)
    tr = traj()
    _, first = compute(tr)
    _, second = compute(tr)
    assert len(calls) == 1 and len(list(cache.glob("*.npy"))) == 1
    np.testing.assert_array_equal(first, second)
    # and the cached value is the model's: the analytical inverse dynamics along q_d
    ref = simulation.nominal_dynamics("analytical", DEFAULT_PARAMS).inverse_batch(
        tr.q, tr.q_dot, tr.q_ddot, X=tr.X
    )
    np.testing.assert_allclose(second, ref, rtol=0, atol=1e-12)


def test_a_changed_trajectory_or_model_file_misses(cache, monkeypatch, tmp_path):
    calls = count_builds(monkeypatch)
    compute(traj(0.5))
    compute(traj(0.4))  # another trajectory
    other = tmp_path / "veloce_copy.xml"
    shutil.copy(model_path(), other)
    compute(traj(0.5), other)  # same bytes: same key
    with open(other, "a") as f:
        f.write("<!-- edited -->\n")
    compute(traj(0.5), other)  # edited file: a new key
    assert len(calls) == 3 and len(list(cache.glob("*.npy"))) == 3


def test_a_corrupt_cache_file_is_ignored_and_rebuilt(cache, monkeypatch):
    calls = count_builds(monkeypatch)
    _, good = compute(traj())
    (file,) = cache.glob("*.npy")
    file.write_bytes(b"not a numpy file")
    _, again = compute(traj())
    assert len(calls) == 2
    np.testing.assert_array_equal(good, again)
    np.testing.assert_array_equal(fc.load(file.stem, len(good)), good)  # rewritten, sealed
    np.save(file, np.zeros((3, 4)))  # a plain numpy file of another shape: foreign
    compute(traj())
    assert len(calls) == 3


@pytest.mark.parametrize("where", ["magic", "key digest", "digest", "npy header", "a float"])
def test_a_flipped_bit_anywhere_is_a_miss_never_a_value(cache, monkeypatch, capsys, where):
    """One flipped bit in any part of a cache file (its seal, numpy's header, one float of
    the torques: exit 0 and RMSE 0.00745 -> 0.00809 mm before the seal) is a miss with a
    one-line note, then rebuilt: the run gets the cache-free value bit for bit."""
    calls = count_builds(monkeypatch)
    _, good = compute(traj())
    (file,) = cache.glob("*.npy")
    raw = bytearray(file.read_bytes())
    n = len(fc.files.CACHE_MAGIC)
    offset = {
        "magic": 3,
        "key digest": n + 5,
        "digest": n + 40,
        "npy header": n + 64 + 20,
        "a float": len(raw) - 8 * 37 + 6,
    }[where]
    raw[offset] ^= 0x10
    file.write_bytes(bytes(raw))
    _, again = compute(traj())
    assert len(calls) == 2
    np.testing.assert_array_equal(again, good)
    err = capsys.readouterr().err
    assert err.count("is damaged or foreign: rebuilt") == 1 and err.count("\n") == 1, err


def test_an_entry_of_another_key_is_never_returned(cache):
    """A sealed file copied under another key's name (or a key collision) is foreign."""
    fc.store("a" * 64, np.ones((2, 4)))
    (cache / ("a" * 64 + ".npy")).rename(cache / ("b" * 64 + ".npy"))
    assert fc.load("b" * 64, 2) is None


def test_a_read_only_cache_folder_falls_back_to_computing(cache, monkeypatch):
    """Runs stay correct and uncached where the folder cannot be written: a read-only
    folder (or, for root, whom modes do not stop, a file standing where the folder goes)."""
    calls = count_builds(monkeypatch)
    cache.parent.mkdir(parents=True)
    if os.geteuid() == 0:
        cache.write_text("not a folder")
    else:
        cache.parent.chmod(0o500)
    try:
        _, a = compute(traj())
        _, b = compute(traj())
    finally:
        cache.parent.chmod(0o700)
    assert len(calls) == 2 and not cache.is_dir()
    np.testing.assert_array_equal(a, b)


def test_store_reports_an_unwritable_folder(monkeypatch, tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")  # a file where the folder should be: mkdir fails, as read-only
    monkeypatch.setenv("VELOCE_CACHE_DIR", str(blocker))
    assert fc.store("k", np.zeros((2, 4))) is False
    assert fc.load("k", 2) is None


def test_no_cache_neither_reads_nor_writes(cache, monkeypatch):
    calls = count_builds(monkeypatch)
    compute(traj(), disk=False)
    compute(traj(), disk=False)
    assert len(calls) == 2 and not cache.exists()


def test_dynamics_of_a_cache_hit_is_built_on_first_use(cache):
    tr = traj()
    compute(tr)
    dyn, _ = compute(tr)
    assert isinstance(dyn, simulation.LazyDynamics) and dyn._dynamics is None
    q = tr.q[0]
    G = dyn.G(q)  # builds it
    np.testing.assert_allclose(G, simulation.nominal_dynamics("analytical", DEFAULT_PARAMS).G(q))


def test_the_cache_keeps_at_most_max_files(cache):
    cache.mkdir(parents=True)
    for i in range(5):
        p = cache / f"{i}.npy"
        np.save(p, np.zeros((2, 4)))
        os.utime(p, (1000 + i, 1000 + i))
    fc.prune(cache, keep=3)
    assert sorted(p.name for p in cache.glob("*.npy")) == ["2.npy", "3.npy", "4.npy"]


@pytest.mark.parametrize("name", ["pd_ff", "l1_ff_io"])
def test_a_run_computes_its_feedforward_in_a_copy_while_it_compiles(cache, monkeypatch, name):
    """Uncached, a compiled run's feed-forward comes from a forked copy (this process
    computes none) while the loop compiles; the run is the same, bit for bit, as one that
    computes it first; its phases are said once each, in order."""
    from veloce_mj.engine import forked
    from veloce_mj.engine import scenario as sc

    if not forked.can_fork():
        pytest.skip("the platform does not fork")
    scenario = sc.load(name).with_overrides({"duration": 0.3})
    calls = count_builds(monkeypatch)  # counts this process's calls only
    phases: list[str] = []
    copied = simulation.simulate(scenario, cache=False, phase=phases.append)
    assert calls == [] and phases == ["feed-forward", "compile", "simulate"]
    monkeypatch.setattr(forked, "can_fork", lambda: False)
    first = simulation.simulate(scenario, cache=False)
    assert calls == [1]
    for key in ("q", "q_dot", "q_meas", "X", "torque", "torque_cmd", "loop_gap"):
        np.testing.assert_array_equal(getattr(copied, key), getattr(first, key), err_msg=key)
    assert copied.signals["tau_ff"].any()  # the placeholder zeros are not what ran
    for key, signal in first.signals.items():
        np.testing.assert_array_equal(copied.signals[key], signal, err_msg=key)


def test_a_run_stopped_while_it_compiles_ends_as_before_and_leaves_no_copy(cache, monkeypatch):
    """A Ctrl-C while the loop compiles (the copy still computing) ends the run
    "interrupted" with its empty record, a law that does not compile raises with the partial
    result attached, as they did when the loop compiled at the first chunk; the copy is
    killed and reaped either way."""
    from veloce_mj.engine import forked
    from veloce_mj.engine import loop as loop_module
    from veloce_mj.engine import scenario as sc
    from veloce_mj.errors import ControllerDefinitionError

    if not forked.can_fork():
        pytest.skip("the platform does not fork")
    started: list[forked.ForkedArray] = []
    real_start = forked.ForkedArray._start

    copies: list[int] = []

    def slow_start(self):
        self._compute = lambda: (__import__("time").sleep(60), None)[1]
        real_start(self)
        started.append(self)
        copies.append(self._pid)

    monkeypatch.setattr(forked.ForkedArray, "_start", slow_start)
    scenario = sc.load("pd_ff").with_overrides({"duration": 0.3})

    def interrupted(self):
        raise KeyboardInterrupt

    monkeypatch.setattr(loop_module.ControlLoop, "precompile", interrupted)
    result = simulation.simulate(scenario, cache=False)
    assert result.status == "interrupted" and len(result.t) == 0
    assert len(started) == 1 and not started[0].forked  # killed and reaped
    with pytest.raises(ChildProcessError):
        os.waitpid(copies[0], os.WNOHANG)  # no child of that pid left, not even a zombie

    def refused(self):
        raise ControllerDefinitionError("controller 'pd_ff': its law does not compile (x)")

    monkeypatch.setattr(loop_module.ControlLoop, "precompile", refused)
    with pytest.raises(ControllerDefinitionError, match="does not compile") as info:
        simulation.simulate(scenario, cache=False)
    assert info.value.result.status == "error"  # type: ignore[attr-defined]
    assert len(started) == 2 and not started[1].forked
    with pytest.raises(ChildProcessError):
        os.waitpid(copies[1], os.WNOHANG)
