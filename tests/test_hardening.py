"""Issue 17's repros, each a regression test named after its case: bad input ends in exit 2
with one line, faults keep what was done, nothing is written outside the output folder."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest
from helpers import signal_cases, start, wait_for

from veloce_mj.engine import scenario as sc
from veloce_mj.errors import ScenarioError

SCENARIO = 'name = "{name}"\n[controller]\nname = "pd_ff"\n[trajectory]\nname = "appendix6"\n'


def veloce(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "veloce_mj.cli", *args],
        capture_output=True,
        text=True,
        cwd=cwd,
        timeout=300,
    )


def one_line_error(out: subprocess.CompletedProcess[str]) -> None:
    assert out.returncode == 2, out.stderr
    assert "Traceback" not in out.stderr
    assert len([ln for ln in out.stderr.splitlines() if ln.startswith("veloce: error")]) == 1


def test_binary_scenario_file_is_bad_input(tmp_path):
    f = tmp_path / "b.toml"
    f.write_bytes(bytes(np.random.default_rng(0).integers(0, 256, 2048, dtype=np.uint8)))
    out = veloce("run", str(f), "--out", str(tmp_path / "o"), cwd=tmp_path)
    one_line_error(out)
    assert "not a TOML text file" in out.stderr
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("name", ["../..", "a/b", "..", "x\\y", ""])
def test_scenario_name_with_a_path_is_rejected(name):
    with pytest.raises(ScenarioError, match="name: expected a plain name"):
        sc.validate(
            {"name": name, "controller": {"name": "pd_ff"}, "trajectory": {"name": "appendix6"}},
            "f.toml",
        )


def test_scenario_name_dotdot_writes_nothing_outside_runs(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text(SCENARIO.format(name="../.."))
    before = set(tmp_path.parent.iterdir())
    out = veloce("run", str(f), "--duration", "0.1", cwd=tmp_path)
    one_line_error(out)
    assert set(tmp_path.parent.iterdir()) == before and not (tmp_path / "runs").exists()


def test_early_failure_leaves_no_empty_output_folder(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text(SCENARIO.format(name="t") + "[output]\nmetrics_window = [20.0, 30.0]\n")
    out = veloce("run", str(f), "--out", str(tmp_path / "o"), cwd=tmp_path)
    one_line_error(out)
    assert "output.metrics_window" in out.stderr and not (tmp_path / "o").exists()


def test_model_check_on_the_shipped_scene_file(tmp_path):
    """models/scene.xml includes the robot: Pinocchio parses MuJoCo's flattened copy."""
    from veloce_mj.resources import model_dir

    out = veloce("model", "check", "--model", str(model_dir() / "scene.xml"), cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    assert "problems: []" in out.stdout
    assert not list(model_dir().glob(".flat-*"))  # the flattened copy is removed


def test_ctrl_c_during_compilation_keeps_the_first_chunk(monkeypatch):
    """A SIGINT that arrives inside the compiled call (compilation or the cache load) is held
    until the call returns: the run ends "interrupted" with the chunk's rows (50 at 1 ms),
    instead of the interrupt being swallowed inside numba or losing the rows. (A law without
    a feed-forward: its first chunk is the compiled call in any test order; one whose
    feed-forward is computed meanwhile compiles before its first chunk,
    tests/test_feedforward_cache.py.)"""
    from veloce_mj.engine import loop as control_loop
    from veloce_mj.engine.simulation import simulate
    from veloce_mj.jit import HAVE_NUMBA
    from veloce_mj.resources import scenario_file

    if not HAVE_NUMBA:
        pytest.skip("numba disabled (VELOCE_NO_NUMBA)")
    real = control_loop.loop_function

    def interrupted_compile(*a, **k):  # type: ignore[no-untyped-def]
        function = real(*a, **k)

        def call(*args):  # type: ignore[no-untyped-def]
            os.kill(os.getpid(), signal.SIGINT)  # as Ctrl-C during compilation
            time.sleep(0.05)
            return function(*args)

        return call

    monkeypatch.setattr(control_loop, "loop_function", interrupted_compile)
    r = simulate(sc.load(scenario_file("mrac_pd_io")).with_overrides({"duration": 1.0}))
    assert r.status == "interrupted"
    assert len(r.t) == 50 and r.t[-1] == pytest.approx(0.049)


def test_sweep_grid_value_the_controller_refuses_is_bad_input(tmp_path):
    """A grid with ``controller.params.kp = [-5.0]`` is exit 2 before any run (it used to
    make every run an error row and exit 0)."""
    from veloce_mj.resources import scenario_file

    spec = tmp_path / "s.toml"
    spec.write_text(
        f'[campaign]\nbase = "{scenario_file("pd_ff")}"\n[grid]\n"controller.params.kp" = [-5.0]\n'
    )
    out = veloce("sweep", str(spec), "--out", str(tmp_path / "o"), cwd=tmp_path)
    one_line_error(out)
    assert "run 0" in out.stderr and "kp" in out.stderr
    assert not (tmp_path / "o" / "runs.csv").exists()


def test_binary_sweep_spec_is_bad_input(tmp_path):
    spec = tmp_path / "b.toml"
    spec.write_bytes(b"\xff\xfe\x00" * 300)
    one_line_error(veloce("sweep", str(spec), cwd=tmp_path))


def test_tune_ctrl_c_with_workers_ends_promptly_and_leaves_no_process(tmp_path):
    """Ctrl-C while two workers evaluate: exit 130 promptly, the checkpoint kept, and no
    worker left (it used to hang in 1 of ~6 tries at the interpreter's exit)."""
    from veloce_mj.resources import scenario_file

    out = tmp_path / "tune_ctrl_c"
    cmd = [sys.executable, "-m", "veloce_mj.cli", "tune", str(scenario_file("mrac_pd_io"))]
    cmd += ["--params", "kp,kd", "--bounds", "100:1000,1:40", "--particles", "4"]
    cmd += ["--iterations", "30", "--workers", "2", "--duration", "1", "--quiet"]
    cmd += ["--out", str(out)]
    proc = subprocess.Popen(cmd, cwd=tmp_path, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 240
    while not (out / "checkpoint.json").exists() and time.monotonic() < deadline:
        time.sleep(0.2)  # the first iteration is done
    assert proc.poll() is None, proc.stderr.read() if proc.stderr else ""
    time.sleep(0.5)  # evaluations in flight in the workers
    proc.send_signal(signal.SIGINT)
    try:
        rc = proc.wait(timeout=180)  # generous: a machine at load 10 still meets it
    finally:
        proc.kill()
    assert rc == 130
    assert (out / "checkpoint.json").exists()

    def left() -> str:
        return subprocess.run(["pgrep", "-f", str(out)], capture_output=True, text=True).stdout

    deadline = time.monotonic() + 60.0  # a worker still exiting at load 10; a leak stays
    while left().strip() and time.monotonic() < deadline:
        time.sleep(0.1)
    assert left().strip() == "", left()


@pytest.mark.parametrize(
    "args,needle",
    [
        (("ik", "nan", "0", "-0.6", "0"), "is not finite"),
        (("ik", "inf", "0", "-0.6", "0"), "is not finite"),
        (("ik", "0", "0", "0.4", "0"), "above the base plane"),
        (("fk", "nan", "0", "0", "0"), "is not finite"),
    ],
)
def test_ik_fk_of_non_finite_or_above_base_input_is_one_line(args, needle, tmp_path):
    out = veloce(*args, cwd=tmp_path)
    one_line_error(out)
    assert needle in out.stderr and "Warning" not in out.stderr


def test_fractional_step_beyond_the_memory_is_refused_before_allocating(tmp_path):
    out = veloce("fractional", "step", "--out", str(tmp_path / "o"), "--t-end", "1e7", cwd=tmp_path)
    one_line_error(out)
    assert "samples" in out.stderr and "MemoryError" not in out.stderr


def test_negative_numbers_in_scientific_notation_are_values(tmp_path):
    out = veloce("ik", "0", "0", "-6.5e-1", "0", cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    assert "q (rad)" in out.stdout


@pytest.mark.slow
def test_sigterm_ends_a_run_with_143_and_keeps_its_outputs(tmp_path):
    """SIGTERM once the run simulates (its phase line on stderr): exit 143, outputs kept."""
    import json

    args = ["run", "pd_ff", "--duration", "120", "--no-plots", "--out", str(tmp_path / "o")]
    proc, lines = start(args, tmp_path)
    wait_for(lambda: any(": simulate" in ln for ln in lines))
    time.sleep(1.0)
    proc.send_signal(signal.SIGTERM)
    rc = proc.wait(timeout=60)
    assert rc == 143, "".join(lines)
    metrics = json.loads((tmp_path / "o" / "metrics.json").read_text())
    assert metrics["status"] == "interrupted" and 0 < metrics["duration_s"] < 120


def test_a_full_disk_mid_write_is_one_line_exit_2_and_leaves_no_partial_file(
    tmp_path, monkeypatch, capsys
):
    """ENOSPC while writing results.npz: exit 2 naming the file; metrics.json (written
    before) whole, no results.npz and no temporary sibling left."""
    import builtins
    import errno
    import json

    from veloce_mj.cli import main

    real_open = builtins.open

    def full_disk(file, mode="r", *args, **kwargs):  # type: ignore[no-untyped-def]
        if "w" in mode and "results.npz" in str(file):
            raise OSError(errno.ENOSPC, "No space left on device", str(file))
        return real_open(file, mode, *args, **kwargs)

    monkeypatch.setattr(builtins, "open", full_disk)
    out = tmp_path / "o"
    code = main(
        ["run", "pd_ff", "--duration", "0.2", "--no-plots", "--no-mcap", "--quiet"]
        + ["--out", str(out)]
    )
    err = capsys.readouterr().err
    assert code == 2 and "results.npz" in err and "No space left" in err, err
    assert json.loads((out / "metrics.json").read_text())["status"] == "completed"
    assert sorted(p.name for p in out.iterdir()) == ["metrics.json"]


def test_write_atomic_keeps_the_old_file_when_the_new_one_cannot_be_written(tmp_path):
    from veloce_mj.errors import OutputError
    from veloce_mj.files import write_atomic

    target = tmp_path / "f.json"
    write_atomic(target, b"old")
    (tmp_path / "blocker").mkdir()
    with pytest.raises(OutputError, match="cannot write the file"):
        write_atomic(tmp_path / "blocker", b"new")  # a folder stands where the file goes
    assert target.read_bytes() == b"old" and not list(tmp_path.glob(".*tmp*"))


def test_signals_are_held_within_held_blocks_only():
    """The engine's loop installs its handlers once and holds Ctrl-C only inside each
    compiled chunk (where a KeyboardInterrupt rose inside numba's dispatch and became a
    TypeError): held there until the chunk returns, raised at once elsewhere (a live run's
    pacing sleep stays interruptible)."""
    from veloce_mj.interrupts import signals_deferred

    reached = []
    with pytest.raises(KeyboardInterrupt):
        with signals_deferred(holding=False) as hold:
            with hold.held():
                os.kill(os.getpid(), signal.SIGINT)
                time.sleep(0.05)  # the handler has run: it kept the signal
                reached.append("inside the held block")
            reached.append("after the held block")
    assert reached == ["inside the held block"]
    with pytest.raises(KeyboardInterrupt):
        with signals_deferred(holding=False):
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(5.0)  # interrupted at once, not after 5 s
            reached.append("slept")
    assert reached == ["inside the held block"]
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # restored


def test_a_hold_nested_in_a_held_block_hands_its_signals_outwards():
    """compile_or_explain holds the first chunk itself, inside the engine's held block: its
    signal reaches the outer hold and is raised when the outer held block ends."""
    from veloce_mj.interrupts import signals_deferred

    reached = []
    with pytest.raises(KeyboardInterrupt):
        with signals_deferred(holding=False) as hold:
            with hold.held():
                with signals_deferred():
                    os.kill(os.getpid(), signal.SIGINT)
                    time.sleep(0.05)
                reached.append("after the inner hold")
            reached.append("after the held block")
    assert reached == ["after the inner hold"]


def _blocked_in_child(_: object) -> set[int]:
    """The signals blocked in this process's main thread (a worker task)."""
    return {int(s) for s in signal.pthread_sigmask(signal.SIG_BLOCK, [])}


def test_children_start_with_the_signals_blocked_and_workers_unblock_them():
    """A child started under blocked_for_children inherits SIGINT and SIGTERM blocked (it
    cannot run the parent's handlers before it has set its own); the parent's mask comes
    back after the block; a pool worker has set its dispositions and unblocked both."""
    from veloce_mj.design.worker_pool import WorkerPool
    from veloce_mj.interrupts import blocked_for_children

    mask = "import signal; print([int(s) for s in signal.pthread_sigmask(0, [])])"
    before = signal.pthread_sigmask(signal.SIG_BLOCK, [])
    with blocked_for_children():
        child = subprocess.run([sys.executable, "-c", mask], capture_output=True, text=True)
    assert signal.pthread_sigmask(signal.SIG_BLOCK, []) == before
    assert {int(signal.SIGINT), int(signal.SIGTERM)} <= set(json.loads(child.stdout))
    with WorkerPool(1) as pool:
        (worker_mask,) = pool.map(_blocked_in_child, [None])
    assert not {int(signal.SIGINT), int(signal.SIGTERM)} & worker_mask


class _InterruptsWhenCollected:
    """Sends this process a signal from ``__del__``, where Python swallows the exception
    that the signal's handler raises (as it does in the weakref callbacks of its imports)."""

    def __init__(self, sig: signal.Signals) -> None:
        self.sig = sig

    def __del__(self) -> None:
        os.kill(os.getpid(), self.sig)
        time.sleep(0.05)  # the handler runs here, its exception is swallowed


@pytest.mark.parametrize("sig,code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_a_signal_whose_exception_python_swallowed_is_not_lost(monkeypatch, capsys, sig, code):
    """The command runs on to its end, then exits 130 / 143 with its one line, and the
    swallowed exception is not printed."""
    import veloce_mj.cli as cli

    def command(argv: object, early: object) -> int:
        _InterruptsWhenCollected(sig)  # collected at once: __del__ runs here
        return 0

    printed: list[object] = []  # what Python would print as "Exception ignored in ..."
    monkeypatch.setattr(sys, "unraisablehook", printed.append)
    monkeypatch.setattr(cli, "_main", command)
    assert cli.main([]) == code
    assert printed == []
    err = capsys.readouterr().err
    assert err.strip() == ("veloce: interrupted" if code == 130 else "veloce: terminated"), err


@pytest.mark.parametrize(
    "bad",
    [
        "params = { kp = nan, kd = 4.0 }",  # a controller parameter refused at creation
        "metrics_window",  # a metrics window outside the run
        "unreachable",  # a trajectory point the robot cannot reach
    ],
)
def test_a_refused_run_leaves_the_previous_run_as_it_was(tmp_path, bad):
    """``veloce run base.toml --out X``, then a scenario refused with exit 2 into the same
    X: X's files are the first run's, byte for byte (run.mcap was deleted, metrics.json
    and the plots kept: a folder mixing two runs, or none)."""
    from veloce_mj.cli import main

    out = tmp_path / "X"
    base = tmp_path / "base.toml"
    base.write_text(
        'name = "b"\nduration = 0.05\n[controller]\nname = "pd_ff"\n'
        'params = { kp = 600.0, kd = 4.0 }\n[trajectory]\nname = "appendix6"\n'
    )
    assert main(["run", str(base), "--out", str(out), "--no-plots", "--quiet"]) == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    assert "run.mcap" in before and "metrics.json" in before
    text = base.read_text()
    if bad == "metrics_window":
        text += "[output]\nmetrics_window = [1.0, 2.0]\n"
    elif bad == "unreachable":
        text = text.replace('name = "appendix6"', "points = [[0, 0, -0.65, 0], [2, 0, -0.65, 0]]")
    else:
        text = text.replace("params = { kp = 600.0, kd = 4.0 }", bad)
    refused = tmp_path / "refused.toml"
    refused.write_text(text)
    assert main(["run", str(refused), "--out", str(out), "--no-plots", "--quiet"]) == 2
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before


def _start_run(out: Path, cwd: Path, duration: str) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [sys.executable, "-m", "veloce_mj.cli", "run", "pd_ff", "--duration", duration]
        + ["--no-plots", "--quiet", "--out", str(out)],
        cwd=cwd,
        stderr=subprocess.PIPE,
        text=True,
    )


def test_a_second_run_into_a_folder_being_written_is_refused(tmp_path):
    """One writer per output folder: while a run writes X, ``veloce run ... --out X`` is one
    line and exit 2 and touches nothing; the first run's log replays whole afterwards (two
    runs at once corrupted run.mcap in 5 of 6 tries). The first run is stopped (SIGSTOP)
    while it simulates, so it holds the folder whatever the machine's load."""
    out = tmp_path / "X"
    first, lines = start(
        ["run", "pd_ff", "--duration", "20", "--no-plots", "--out", str(out)], tmp_path
    )
    wait_for(lambda: any(": simulate" in ln for ln in lines))
    first.send_signal(signal.SIGSTOP)
    try:
        second = veloce(
            "run", "pd_ff", "--duration", "0.05", "--no-plots", "--out", str(out), cwd=tmp_path
        )
    finally:
        first.send_signal(signal.SIGCONT)
    one_line_error(second)
    assert "another veloce command is writing into" in second.stderr
    first.send_signal(signal.SIGINT)
    assert first.wait(timeout=120) == 130
    replay = veloce("replay", str(out / "run.mcap"), "--no-plots", cwd=tmp_path)
    assert replay.returncode == 0, replay.stderr


def test_a_command_refused_the_lock_leaves_the_holders_new_folder(tmp_path, monkeypatch):
    """The race of two runs started together: B sees no folder, A makes it and takes the
    lock, B is refused. B must not remove the (still empty) folder A writes into: A's files
    then had no folder (``run.mcap: No such file or directory``, 1 of 20 rounds in CI)."""
    import fcntl
    import os

    from veloce_mj import files
    from veloce_mj.errors import OutputError

    folder = tmp_path / "X"
    holder: list[int] = []
    probe = files.ensure_writable

    def made_and_taken_by_another_command(path):
        probe(path)
        if not holder:  # the other command, between this one's check and its lock
            holder.append(os.open(path, os.O_RDONLY))
            fcntl.flock(holder[0], fcntl.LOCK_EX | fcntl.LOCK_NB)

    monkeypatch.setattr(files, "ensure_writable", made_and_taken_by_another_command)
    try:
        with pytest.raises(OutputError, match="another veloce command"):
            with files.folder_lock(folder):
                pytest.fail("the lock was held twice")
        assert folder.is_dir()
    finally:
        os.close(holder[0])


def test_a_lock_on_a_folder_removed_meanwhile_is_taken_on_the_new_one(tmp_path, monkeypatch):
    """A command that opened the folder just before the previous holder removed it (an empty
    folder of a failed run) locks the folder the name leads to now, and writes there."""
    import os

    from veloce_mj import files

    folder = tmp_path / "X"
    first = files._lock_folder
    removed: list[bool] = []

    def removed_once_after_the_open(path):
        fd = first(path)
        if not removed:  # as _lock_folder finds it (its own test, below): let go, None
            removed.append(True)
            os.rename(path, tmp_path / "gone")  # the open descriptor now names "gone"
            assert fd is not None
            os.close(fd)
            return None
        return fd

    monkeypatch.setattr(files, "_lock_folder", removed_once_after_the_open)
    with files.folder_lock(folder):
        held = os.stat(folder).st_ino
        (folder / "f").write_bytes(b"1")
    assert removed and (folder / "f").read_bytes() == b"1"
    assert held != os.stat(tmp_path / "gone").st_ino


def test_a_folder_removed_after_the_lock_is_taken_is_not_held(tmp_path):
    """``_lock_folder`` itself: a descriptor whose folder no longer has the name is let go
    (None), and one whose folder has it is held."""
    import os

    from veloce_mj import files

    folder = tmp_path / "X"
    folder.mkdir()
    fd = files._lock_folder(folder)
    assert fd is not None and files._same_folder(fd, folder)
    os.rename(folder, tmp_path / "Y")
    assert not files._same_folder(fd, folder)
    os.close(fd)
    assert files._lock_folder(folder) is None


@pytest.mark.parametrize("command", ["tune", "sweep", "league"])
def test_a_campaign_into_a_held_folder_is_refused(tmp_path, capsys, command):
    """tune, sweep and league hold their output folder as run and report do: while another
    command holds it (here this process, by a descriptor of its own), each is one line and
    exit 2 and writes nothing there (two tunes into one folder interleaved their
    checkpoint)."""
    from helpers import small_sweep_spec

    from veloce_mj.cli import main
    from veloce_mj.files import folder_lock

    out = tmp_path / "held"
    args = {
        "tune": ["tune", "pd_ff", "--iterations", "1", "--workers", "1"],
        "sweep": ["sweep", str(small_sweep_spec(tmp_path)), "--workers", "1"],
        "league": ["league", "--quick"],
    }[command]
    with folder_lock(out):
        assert main([*args, "--quiet", "--out", str(out)]) == 2
        assert list(out.iterdir()) == []
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "another veloce command is writing into" in err[0], err


def test_a_process_forked_by_the_holder_does_not_keep_the_folder(tmp_path):
    """A lock lives as long as any descriptor of it: a child forked while the folder is
    held (a pool's worker) and orphaned by its parent's end would keep every later command
    out. The child closes its copy at the fork: the parent gone, the folder is free while
    the child still lives."""
    code = textwrap.dedent(
        f"""
        import os, sys, time
        from pathlib import Path
        from veloce_mj.files import folder_lock
        with folder_lock(Path({str(tmp_path / "X")!r})):
            pid = os.fork()
            if pid == 0:  # its output away from the test's pipes, which would wait for it
                quiet = os.open(os.devnull, os.O_WRONLY)
                os.dup2(quiet, 1)
                os.dup2(quiet, 2)
                time.sleep(60)
                os._exit(0)
            print(pid, flush=True)
            os._exit(0)  # ended as by a kill: no unwinding
        """
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    child = int(done.stdout.split()[0])
    try:
        os.kill(child, 0)  # the child lives on
        from veloce_mj.files import folder_lock

        with folder_lock(tmp_path / "X"):
            pass
    finally:
        os.kill(child, signal.SIGKILL)


@pytest.mark.slow  # 20 rounds of two or three runs
def test_runs_into_one_folder_at_random_staggers_leave_one_whole_run(tmp_path):
    """Two or three runs into one folder, started 0-0.3 s apart, 20 rounds: each exits 0 or
    is refused (exit 2, the lock's message); the folder holds one whole run (its log
    replays, its metrics say completed)."""
    import json
    import random

    rng = random.Random(31)
    for k in range(20):
        out = tmp_path / f"X{k}"
        procs = []
        for _ in range(2 + k % 2):
            procs.append(_start_run(out, tmp_path, "0.5"))
            time.sleep(rng.uniform(0.0, 0.3))
        codes = [p.wait(timeout=300) for p in procs]
        errs = [p.stderr.read() if p.stderr else "" for p in procs]
        assert set(codes) <= {0, 2} and 0 in codes, (codes, errs)
        assert all(
            "another veloce command" in e for c, e in zip(codes, errs, strict=True) if c == 2
        ), errs
        replay = veloce("replay", str(out / "run.mcap"), "--no-plots", cwd=tmp_path)
        assert replay.returncode == 0, replay.stderr
        assert json.loads((out / "metrics.json").read_text())["status"] == "completed"


@pytest.mark.parametrize("where, sig", signal_cases(["write"]))
def test_a_signal_at_the_start_of_the_write_phase_keeps_every_output(tmp_path, where, sig):
    """SIGINT or SIGTERM as soon as ``write`` appears: 130 / 143, and metrics.json,
    results.npz, the plots and the log are all written (only run.mcap survived, 4 of 4)."""
    import threading

    out = tmp_path / "o"
    proc = subprocess.Popen(
        [sys.executable, "-m", "veloce_mj.cli", "run", "pd_ff", "--duration", "0.3"]
        + ["--out", str(out)],
        cwd=tmp_path,
        stderr=subprocess.PIPE,
        text=True,
    )
    seen = threading.Event()
    lines: list[str] = []

    def read() -> None:
        assert proc.stderr is not None
        buffer = ""
        while chunk := proc.stderr.read(1):
            buffer += chunk
            if ": write" in buffer and not seen.is_set():
                proc.send_signal(sig)
                seen.set()
        lines.append(buffer)

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    rc = proc.wait(timeout=300)
    reader.join(10)
    assert seen.is_set(), "".join(lines)
    assert rc == {signal.SIGINT: 130, signal.SIGTERM: 143}[sig], "".join(lines)
    assert "Traceback" not in "".join(lines)
    for name in ("metrics.json", "results.npz", "run.mcap", "torques.png"):
        assert (out / name).exists(), name


@pytest.mark.parametrize("code", ["ENOSPC", "EDQUOT", "EROFS"])
def test_a_storage_that_refuses_an_output_is_exit_2_naming_the_file(
    tmp_path, monkeypatch, capsys, code
):
    """A full disk (or a quota, a read-only filesystem) under a command that writes with
    plain file calls (here `veloce fractional bode`'s figures) is one line naming the file
    and exit 2, not an internal error (exit 1, as `tune`, `sweep`, `fractional bode` and
    `workspace` gave)."""
    import errno

    import matplotlib.figure

    from veloce_mj.cli import main

    target = tmp_path / "bode" / "fig.png"

    def refuse(self, *args, **kwargs):
        raise OSError(getattr(errno, code), os.strerror(getattr(errno, code)), str(target))

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", refuse)
    assert main(["fractional", "bode", "--out", str(tmp_path / "bode")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"veloce: error: cannot write {target}: "), err


def test_a_live_pace_beyond_a_day_is_refused_before_the_server_starts(tmp_path, capsys):
    """``--live --live-speed 1e-9`` would pace a 10.5 s run over 2.9e6 h (the command ran
    until killed): one line naming the option and the wall time, exit 2, no folder, no
    server; the pace of a day still runs (checked by the bound, not run here)."""
    from veloce_mj.cli import main
    from veloce_mj.cli.run import MAX_LIVE_WALL_S, _check_live_pace
    from veloce_mj.errors import ParameterError

    out = tmp_path / "o"
    args = ["run", "pd_ff", "--live", "--live-speed", "1e-9", "--no-plots", "--out", str(out)]
    assert main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--live-speed" in err[0] and " h of wall time" in err[0], err
    assert not out.exists()
    _check_live_pace(10.5 / MAX_LIVE_WALL_S, 10.5)  # exactly a day: accepted
    with pytest.raises(ParameterError):
        _check_live_pace(10.5 / MAX_LIVE_WALL_S * 0.999, 10.5)
    _check_live_pace(0.0, 10.5)  # unpaced


def test_a_campaign_too_large_to_expand_is_refused_from_its_size(tmp_path, capsys):
    """A grid of 300 x 300 x 300 points (27 million runs; ``--dry-run`` ran for minutes and
    kept growing) is refused from the spec's arithmetic, before any expansion: one line
    with the count and the limit, exit 2. The count is the expansion's own (a small spec
    with variants, samples and seeds)."""
    from veloce_mj.cli import main
    from veloce_mj.design.campaigns.spec import MAX_RUNS, load_spec

    values = ", ".join(str(400 + i) for i in range(300))
    keys = ("controller.params.kp", "controller.params.kd", "plant.viscous_friction")
    spec = tmp_path / "big.toml"
    spec.write_text(
        '[campaign]\nbase = "pd_ff"\n[grid]\n' + "".join(f'"{k}" = [{values}]\n' for k in keys)
    )
    assert main(["sweep", str(spec), "--dry-run", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "27,000,000 runs" in err[0] and f"{MAX_RUNS:,}" in err[0], err
    small = tmp_path / "small.toml"
    small.write_text(
        '[campaign]\nbase = "pd_ff"\nseeds = [0, 1]\nsamples = 2\n[overrides]\nduration = 0.05\n'
        '[grid]\n"controller.params.kp" = [400.0, 500.0, 600.0]\n'
        '[random]\n"controller.params.kd" = {uniform = [3.0, 5.0]}\n'
        '[[variants]]\nname = "base"\n[[variants]]\nname = "soft"\n'
        'overrides = { "controller.params.kd" = 2.0 }\n'
    )
    loaded = load_spec(small)
    assert loaded.run_count == len(loaded.runs()) == 2 * 3 * 2 * 2


@pytest.mark.parametrize(
    "option, value, says",
    [
        ("--period", "inf", "time per move in [0.001, 10000] s"),
        ("--period", "1e300", "time per move"),  # was OverflowError, exit 1
        ("--period", "1e-9", "time per move"),  # was accepted: 1e17 rad/s^2
        ("--duration", "inf", "finite number > 0 s"),  # was OverflowError, exit 1
        ("--duration", "1e12", "needs about"),  # was MemoryError (14 PiB), exit 1
    ],
)
def test_a_trajectory_is_sized_and_its_period_bounded_before_it_is_sampled(
    option, value, says, tmp_path, capsys
):
    """The one trajectory generator (``trajectory.point_to_point``) refuses a time per move
    outside [1 ms, 1e4 s] and a duration that is not finite or whose samples would not fit
    in memory, before sampling: every command that builds one (here ``dynamics compare``)
    is one line, exit 2."""
    from veloce_mj.cli import main

    args = ["dynamics", "compare", "--no-forward", "--quiet", "--out", str(tmp_path / "o")]
    if option == "--period":
        args += ["--duration", "0.1"]
    assert main([*args, option, value]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and says in err[0], err


@pytest.mark.parametrize("command", ["report", "sweep"])
@pytest.mark.parametrize("address", ["nan", "", "host", "http://x:1", "a b:1"])
def test_a_ray_address_that_names_no_cluster_is_refused_before_any_work(
    command, address, tmp_path, capsys
):
    """``--ray-address nan`` reached ray.init (ValueError, internal error); it is one line
    naming the option, exit 2, before anything is read or written."""
    from veloce_mj.cli import main
    from veloce_mj.design.campaigns.backends import check_ray_address

    spec = tmp_path / "spec.toml"
    spec.write_text('[campaign]\nbase = "pd_ff"\n[grid]\n"controller.params.kp" = [400.0]\n')
    head = ["report", "--quick"] if command == "report" else ["sweep", str(spec)]
    out = tmp_path / "o"
    assert main([*head, "--ray-address", address, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--ray-address" in err[0], err
    assert not out.exists()
    for good in ("auto", "local", "127.0.0.1:6379", "ray://head.cluster:10001"):
        check_ray_address(good)


def test_a_bound_grid_beyond_two_million_poses_is_refused_before_allocating(tmp_path, capsys):
    """``dynamics bound --grid 2147483648`` allocated 23 GiB before the machine killed it:
    the grid's size is computed first, one line, exit 2."""
    from veloce_mj.cli import main

    assert main(["dynamics", "bound", "--grid", "2147483648", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "poses" in err[0] and "more than 2,000,000" in err[0], err


@pytest.mark.parametrize(
    "argv",
    [
        ["report", "--quick", "--jobs", "2147483648"],  # was OverflowError
        ["tune", "pd_ff", "--params", "kp", "--bounds", "1:2", "--particles", "2147483648"],
        ["tune", "pd_ff", "--params", "kp", "--bounds", "1:2", "--iterations", "2147483648"],
        ["sweep", "x.toml", "--workers", "2147483648"],
        ["workspace", "--jobs", "0"],
        ["design", "excitation", "--candidates", "2147483648"],
    ],
)
def test_counts_of_work_have_bounds_checked_by_the_parser(argv, tmp_path, capsys):
    """Worker, particle, iteration and start counts are whole numbers within bounds
    (workers at most 1024): argparse's one line, exit 2, before anything is read."""
    from veloce_mj.cli import main

    try:
        code = main([*argv, "--out", str(tmp_path / "o")])
    except SystemExit as exc:
        code = int(exc.code or 0)
    assert code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert "expected a whole number in [" in err[-1], err


@pytest.mark.parametrize(
    "argv, says",
    [
        (["tune", "pd_ff", "--params", "kp", "--bounds", "1:2", "--seed", "-1"], "whole number"),
        (["tune", "pd_ff", "--params", "kp", "--bounds", "1:2", "--checkpoint", "."], "file path"),
        (["workspace", "--step", "1e-300"], "grid points along it"),  # was MemoryError
    ],
)
def test_more_arguments_the_fuzz_found_are_refused_before_work(argv, says, tmp_path, capsys):
    """Found by tests/test_cli_fuzz.py's whole product: a negative seed (numpy's ValueError),
    a checkpoint naming no file (``Path('.').with_name``), a step of 1e-300 m (an axis of
    1e300 points): one line naming the argument, exit 2."""
    from veloce_mj.cli import main

    try:
        code = main([*argv, "--out", str(tmp_path / "o")])
    except SystemExit as exc:
        code = int(exc.code or 0)
    assert code == 2
    assert says in capsys.readouterr().err
