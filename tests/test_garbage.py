"""The collector in the ``veloce`` program's own process (:mod:`veloce_mj.cli.garbage`):
collection off while a run sets itself up, the set-up's heap frozen when it steps, the heap
frozen at exit; nothing of it in a process that embeds the command line.

Each test leaves the collector as it found it (enabled, nothing frozen by the test)."""

from __future__ import annotations

import gc

import pytest

from veloce_mj.cli import garbage


@pytest.fixture
def collector(monkeypatch):
    """The module's state reset, the collector enabled, and both restored afterwards."""
    monkeypatch.setattr(garbage._State, "own", False)
    monkeypatch.setattr(garbage._State, "deferred", False)
    was_enabled, thresholds = gc.isenabled(), gc.get_threshold()
    gc.enable()
    gc.unfreeze()  # nothing frozen before the test counts in it
    gc.set_threshold(50, *thresholds[1:])  # a collection every 50 allocations: none missed
    yield
    gc.set_threshold(*thresholds)
    gc.unfreeze()  # what a test froze goes back to the collected generations
    (gc.enable if was_enabled else gc.disable)()


def test_nothing_changes_in_a_process_that_embeds_the_command_line(collector):
    garbage.defer()
    assert gc.isenabled()
    garbage.settle()
    garbage.freeze_for_exit()
    assert gc.isenabled() and gc.get_freeze_count() == 0


def test_defer_then_settle_freezes_the_heap_and_turns_collection_back_on(collector):
    garbage.own_process()
    garbage.defer()
    assert not gc.isenabled()
    garbage.settle()
    assert gc.isenabled()
    frozen = gc.get_freeze_count()
    assert frozen > 1000  # every tracked object of this process (pytest's alone are more)
    made_since = [[] for _ in range(100)]  # tracked objects a second freeze would take
    garbage.settle()  # a second call: nothing more (frozen objects may have been freed)
    assert gc.get_freeze_count() <= frozen
    del made_since


def test_a_collector_turned_off_by_its_owner_stays_off(collector):
    garbage.own_process()
    gc.disable()
    garbage.defer()
    garbage.settle()
    assert not gc.isenabled() and gc.get_freeze_count() == 0
    gc.enable()


def test_the_program_freezes_its_heap_before_exiting(collector, monkeypatch):
    """``veloce_mj.cli.entry``: the process declared the program's own, the heap frozen
    between the command's end and ``sys.exit``."""
    import veloce_mj.cli as cli

    seen: list[int] = []
    monkeypatch.setattr(cli, "main", lambda early=None: 0)
    monkeypatch.setattr(cli.sys, "exit", lambda code: seen.append(gc.get_freeze_count()))
    handlers = {s: cli.signal.getsignal(s) for s in (cli.signal.SIGINT, cli.signal.SIGTERM)}
    try:
        cli.entry()
    finally:
        for sig, handler in handlers.items():
            cli.signal.signal(sig, handler)
    assert garbage._State.own and len(seen) == 1 and seen[0] > 1000


def _collections_before_stepping(tmp_path, monkeypatch) -> tuple[int, bool]:
    """A short ``veloce run`` in this process: (collections between the run command's start
    (its :func:`~veloce_mj.cli.garbage.defer`) and its "simulate" phase, whether the
    collector is on when it starts stepping)."""
    import veloce_mj.cli.run as run
    from veloce_mj.cli import main

    events: list[str] = []
    enabled: dict[str, bool] = {}

    def on_gc(phase: str, info: dict[str, int]) -> None:
        if phase == "start":
            events.append("gc")

    original = run.ProgressBar.phase

    def phase(self, name: str) -> None:
        events.append(name)
        enabled[name] = gc.isenabled()
        original(self, name)

    def defer() -> None:
        events.append("defer")
        deferring()

    deferring = garbage.defer
    monkeypatch.setattr(run.ProgressBar, "phase", phase)
    monkeypatch.setattr(garbage, "defer", defer)
    tmp_path.mkdir()
    scenario = tmp_path / "s.toml"
    scenario.write_text(
        'name = "g"\nduration = 0.2\n[controller]\nname = "pd_ff"\n'
        'params = { kp = 600.0, kd = 4.0 }\n[trajectory]\nname = "appendix6"\n'
    )
    gc.collect()  # nothing pending from the tests before
    gc.callbacks.append(on_gc)
    try:
        args = ["run", str(scenario), "--out", str(tmp_path / "out"), "--no-plots", "--quiet"]
        assert main(args) == 0
    finally:
        gc.callbacks.remove(on_gc)
    start, stepping = events.index("defer"), events.index("simulate")
    return events[start:stepping].count("gc"), enabled["simulate"]


def test_a_run_collects_nothing_while_it_sets_itself_up(collector, tmp_path, monkeypatch):
    """The program's own process: no collection from the command's start to its first
    step, the collector on when it steps (the run's own objects are collected); the same run again
    in an embedding process (its caches warm: fewer allocations) collects during its set-up,
    as the first would without the deferral."""
    garbage.own_process()
    during_setup, stepping_collects = _collections_before_stepping(tmp_path / "a", monkeypatch)
    assert during_setup == 0 and stepping_collects
    frozen = gc.get_freeze_count()
    assert gc.isenabled() and frozen > 1000
    monkeypatch.setattr(garbage._State, "own", False)
    embedded, _ = _collections_before_stepping(tmp_path / "b", monkeypatch)
    assert embedded > 0 and gc.get_freeze_count() <= frozen  # frozen ones freed, none added
