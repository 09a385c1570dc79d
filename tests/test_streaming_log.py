"""The MCAP log written as the run goes (issue 17): same content as a log written after the
run, readable up to the last flush when the process is killed (SIGKILL, out of memory),
marked "truncated" on replay, and a damaged chunk reported as exit 2 with its offset.

In-process runs use a small PD controller of this file (no feed-forward, no dynamics model);
the SIGKILL tests run ``veloce run`` / a short script in a subprocess and kill it.
"""

from __future__ import annotations

import contextlib
import io
import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader

from veloce_mj.cli import main
from veloce_mj.control.controller import Controller
from veloce_mj.engine import scenario
from veloce_mj.engine.simulation import simulate
from veloce_mj.errors import CorruptLogError, LogError
from veloce_mj.outputs.mcap import LogStream, read, result_from_log, write_mcap
from veloce_mj.outputs.mcap import logfile as logfile_mod
from veloce_mj.outputs.mcap import stream as stream_mod
from veloce_mj.outputs.mcap.channels import ROW_TOPICS

ROOT = Path(__file__).resolve().parent.parent
PAYLOAD = {
    "plant.payload.mass": 2.0,
    "plant.payload.start": 0.2,
    "plant.payload.toggle_period": 0.3,
}


class StreamPD(Controller):
    """PD on the desired joints, with torque terms and two other signals; may raise."""

    name = "stream_pd"
    needs_feedforward = False

    def __init__(self, raise_after: int | None = None, exc: type[BaseException] = RuntimeError):
        self.raise_after, self.exc, self.calls = raise_after, exc, 0
        self.tau, self.pd, self.ad = np.zeros(4), np.zeros(4), np.zeros(4)
        self.theta, self.gain = np.zeros(3), np.zeros(1)

    def reset(self, context) -> None:
        self.ctx = context

    def __call__(self, t, q, q_dot):
        self.calls += 1
        if self.raise_after is not None and self.calls > self.raise_after:
            raise self.exc("stream controller gives up")
        k = self.ctx.tick(t)
        tr = self.ctx.trajectory
        self.pd[:] = 600.0 * (tr.q[k] - q) + 4.0 * (tr.q_dot[k] - q_dot)
        self.ad[:] = 0.01 * self.pd
        self.theta[:] = (t, 2 * t, np.sin(t))
        self.gain[0] = 1.0 + t
        self.tau[:] = self.pd + self.ad
        return self.tau

    def signals(self):
        return {"tau_pd": self.pd, "tau_adaptive": self.ad, "theta": self.theta, "gain": self.gain}


def make_scenario(duration: float, **overrides: object) -> scenario.Scenario:
    s = scenario.load(ROOT / "scenarios" / "pd_ff.toml")
    return s.with_overrides({"duration": duration, **overrides})


def streamed(path: Path, s: scenario.Scenario, controller: Controller | None = None, **kw):
    """A run of ``s`` logged as it goes to ``path``: (result, the stream, finished). No
    wall-clock flush unless ``flush_wall_s`` is given (the flush counts are then exact)."""
    kw.setdefault("flush_wall_s", 1e9)
    log = LogStream(path, s, **kw)
    r = simulate(s, controller=controller or StreamPD(), observer=log)
    log.finish(r)
    return r, log


def messages(path: Path) -> list[tuple[str, int, bytes]]:
    """Every message of a finalized file, in file order: (topic, log time ns, payload)."""
    with open(path, "rb") as f:
        return [
            (ch.topic, m.log_time, bytes(m.data))
            for _, ch, m in make_reader(f).iter_messages(log_time_order=False)
        ]


def metadata(path: Path) -> dict[str, dict[str, str]]:
    """Every metadata record, without the wall-clock dates and the digest records (the
    chains of the two logs differ by the streamed log's ``log_start``)."""
    from veloce_mj.outputs.mcap.digest import is_digest

    with open(path, "rb") as f:
        records = make_reader(f).iter_metadata()
        meta = {m.name: dict(m.metadata) for m in records if not is_digest(m.name)}
    for record in meta.values():
        record.pop("written_at", None)
        record.pop("started_at", None)
    return meta


def chunk_offsets(path: Path) -> list[tuple[int, int]]:
    """(start offset, length) of every chunk, from the summary."""
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None
    return [(c.chunk_start_offset, c.chunk_length) for c in summary.chunk_indexes]


def flip(path: Path, offset: int, out: Path, count: int = 4) -> Path:
    data = bytearray(path.read_bytes())
    for i in range(count):
        data[offset + i] ^= 0xFF
    out.write_bytes(bytes(data))
    return out


def cli(*args: str) -> tuple[int, str]:
    """``veloce ARGS`` in this process: (exit code, stderr)."""
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        code = main(list(args))
    return code, err.getvalue()


# --------------------------------------------------------------------------- same content


@pytest.mark.parametrize(
    "overrides",
    [{}, PAYLOAD, {"simulation.record_every": 3, "output.log_every": 7, **PAYLOAD}],
    ids=["plain", "payload", "decimated"],
)
def test_streamed_log_equals_the_log_written_after_the_run(tmp_path, overrides):
    """Same messages (bytes, log times, file order), schemas and records as write_mcap of
    the same result; the streamed file adds only its log_start record."""
    r, log = streamed(tmp_path / "stream.mcap", make_scenario(2.5, **overrides))
    assert log.flushes == 2 and log.error is None  # at t = 1 s and 2 s
    batch = write_mcap(r, tmp_path / "batch.mcap")
    assert messages(log.path) == messages(batch)
    got, ref = metadata(log.path), metadata(batch)
    assert set(got) == set(ref) | {"log_start"}
    for name, record in ref.items():
        assert got[name] == record, name
    assert got["log_end"]["complete"] == "true"
    assert json.loads(got["log_start"]["control_period_s"]) == r.control_period
    back = result_from_log(log.path)
    window = r.scenario["output"]["metrics_window"]
    assert back.status == "completed" and back.metrics(window) == r.metrics(window)
    assert back.payload_events == [tuple(e) for e in r.payload_events]


def test_interrupted_and_failed_runs_finish_the_streamed_log(tmp_path):
    s = make_scenario(2.0)
    r, log = streamed(tmp_path / "int.mcap", s, StreamPD(raise_after=1500, exc=KeyboardInterrupt))
    assert r.status == "interrupted" and log.flushes == 1
    back = result_from_log(log.path)
    assert back.status == "interrupted" and len(back.t) == len(r.t)
    assert messages(log.path) == messages(write_mcap(r, tmp_path / "int_batch.mcap"))
    log = LogStream(tmp_path / "err.mcap", s, flush_wall_s=1e9)
    with pytest.raises(RuntimeError, match="gives up") as info:
        simulate(s, controller=StreamPD(raise_after=1200), observer=log)
    partial = info.value.result
    log.finish(partial)
    assert result_from_log(log.path).status == "error"


def test_flushes_follow_simulated_and_wall_time(tmp_path, monkeypatch):
    """At least every second of simulated time; every look at the wall clock (each 50 ms
    of simulated time) once flush_wall_s has passed; each flush leaves a readable file."""
    s = make_scenario(3.0)
    seen: list[float] = []
    real = stream_mod.LogStream._flush_rows

    def snapshot(self, columns, signals, n):
        real(self, columns, signals, n)
        copy = tmp_path / "snap.mcap"
        copy.write_bytes(self.path.read_bytes())  # the file as a SIGKILL now would leave it
        data = read(copy, topics=["/joint_states"])
        assert data["truncated"] and not data["finalized"]
        seen.append(float(data["/joint_states"]["t"][-1]))  # rows before row n - 1

    monkeypatch.setattr(stream_mod.LogStream, "_flush_rows", snapshot)
    _, log = streamed(tmp_path / "sim.mcap", s)
    assert log.flushes == 3 and seen == pytest.approx([0.98, 1.98, 2.98], abs=1e-9)
    seen.clear()
    _, log = streamed(tmp_path / "wall.mcap", s, flush_wall_s=0.0)
    assert log.flushes == 60  # 3 s / 50 ms
    # each flush at row 50 k: the rows logged at 50 Hz before it (every 20th row)
    assert seen == pytest.approx([(50 * k - 1) // 20 * 20 / 1000 for k in range(1, 61)])


def test_an_error_while_streaming_rewrites_the_whole_log(tmp_path, monkeypatch):
    s = make_scenario(2.5, **PAYLOAD)
    calls = {"n": 0}
    real = logfile_mod.LogFile.write_rows

    def failing(self, *args):
        calls["n"] += 1
        if calls["n"] == 2:
            raise OSError(28, "No space left on device")
        real(self, *args)

    monkeypatch.setattr(logfile_mod.LogFile, "write_rows", failing)
    r, log = streamed(tmp_path / "broken.mcap", s)
    assert isinstance(log.error, OSError) and log.flushes == 1
    monkeypatch.undo()
    assert messages(log.path) == messages(write_mcap(r, tmp_path / "batch.mcap"))
    assert result_from_log(log.path).status == "completed"


# --------------------------------------------------------------------------- cut short


def test_a_streamed_log_cut_anywhere_reads_as_truncated(tmp_path):
    """Every prefix of a streamed log past its first flush reads as truncated, with the
    rows of the complete chunks before the cut (never more rows for a shorter prefix)."""
    r, log = streamed(tmp_path / "full.mcap", make_scenario(3.0))
    data = log.path.read_bytes()
    first_chunk = chunk_offsets(log.path)[0][0]
    rows = []
    cut = tmp_path / "cut.mcap"
    for end in np.linspace(first_chunk, len(data) - 1, 25).astype(int):
        cut.write_bytes(data[:end])
        try:
            back = result_from_log(cut)
        except LogError as exc:  # before the first chunk is complete: nothing to replay
            assert "nothing to replay" in str(exc)
            rows.append(0)
            continue
        if back.status == "completed":  # cut after log_end: only the summary is lost
            assert len(back.t) == len(r.t) and end > chunk_offsets(log.path)[-1][0]
        else:
            assert back.status == "truncated" and "log truncated at t =" in back.message
        np.testing.assert_array_equal(back.X, r.X[: len(back.t)])
        assert back.torque_limit == r.torque_limit and back.control_period == r.control_period
        rows.append(len(back.t))
    assert rows == sorted(rows) and rows[-1] > rows[0] >= 0 and rows[-1] <= len(r.t)


def test_a_log_cut_short_replays_as_truncated(tmp_path):
    """Issue 17, minor: a cut log (here written after the run: its records say
    "completed") replays as "truncated", saying where it ends and how the run ended."""
    r = simulate(make_scenario(1.0), controller=StreamPD())
    path = write_mcap(r, tmp_path / "full.mcap", log_every=1)
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(path.read_bytes()[: int(0.7 * path.stat().st_size)])
    back = result_from_log(cut)
    assert back.status == "truncated" and back.metrics()["status"] == "truncated"
    assert "the run itself: completed" in back.message
    assert back.stop_time == back.t[-1] < r.t[-1]
    code, err = cli("replay", str(cut), "--no-plots", "--out", str(tmp_path / "rp"))
    assert code == 0 and "Traceback" not in err
    assert json.loads((tmp_path / "rp" / "metrics.json").read_text())["status"] == "truncated"


def test_a_log_killed_before_its_first_rows_is_nothing_to_replay(tmp_path):
    log = LogStream(tmp_path / "start.mcap", make_scenario(1.0))
    copy = tmp_path / "copy.mcap"
    copy.write_bytes(log.path.read_bytes())  # the file as the process left it when killed
    log.abort("test")
    meta = read(copy)["metadata"]
    assert {"scenario", "parameters", "versions", "log_start"} <= set(meta)
    with pytest.raises(LogError, match="nothing to replay"):
        result_from_log(copy)
    code, err = cli("replay", str(copy), "--no-plots", "--out", str(tmp_path / "rp"))
    assert code == 2 and err.count("\n") == 1 and "nothing to replay" in err


def complete_chunks(path: Path) -> int:
    """Chunk records of a file being written whose length is known (the writer fills it in
    when the chunk is complete), from the record headers alone."""
    import struct

    try:
        data = path.read_bytes()
    except FileNotFoundError:
        return 0
    offset, count = 8, 0
    while offset + 9 <= len(data):
        opcode, length = struct.unpack_from("<BQ", data, offset)
        if offset + 9 + length > len(data):
            break
        count += opcode == 0x06  # Chunk
        offset += 9 + length
    return count


def _veloce(*args: str, cwd: Path) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [sys.executable, "-m", "veloce_mj.cli", *args],
        cwd=cwd,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def test_sigkill_mid_run_leaves_a_log_replayed_up_to_the_last_flush(tmp_path):
    """``veloce run`` killed with SIGKILL once the log has had its first flush (about 1 s of
    simulated time): the log reads as truncated, every channel holds a prefix of the rows,
    and ``veloce replay`` ends with exit 0 and "truncated", without a traceback."""
    out = tmp_path / "run"
    log = out / "run.mcap"
    proc = _veloce(
        "run", "pd_ff", "--duration", "5", "--no-plots", "--quiet", "--out", str(out), cwd=tmp_path
    )
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and proc.poll() is None:
            if complete_chunks(log):  # the first flush: ~1 s of rows
                break
            time.sleep(0.005)
        assert proc.poll() is None, f"the run ended before it was killed: {proc.communicate()}"
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == -signal.SIGKILL
    data = read(log)
    assert data["truncated"] and not data["finalized"]
    assert "log_start" in data["metadata"] and "run" not in data["metadata"]
    back = result_from_log(log)
    assert back.status == "truncated" and 0.9 < back.t[-1] < 5.0
    assert len(back.t) == round(back.t[-1] / 1e-3) + 1 and np.all(np.diff(back.t) > 0)
    every = int(data["metadata"]["log_start"]["log_every"])
    js = data["/joint_states"]
    n_rows = len(js["log_time_ns"])
    for topic in ROW_TOPICS:  # each per-row topic: the same logged rows
        assert len(data[topic]["log_time_ns"]) == n_rows, topic
    logged = back.t[::every]  # the per-row topics run up to a /record block further
    common = min(n_rows, len(logged))
    assert n_rows - common <= 100 // every and common > 0
    np.testing.assert_allclose(js["t"][:common], logged[:common], rtol=0, atol=1e-9)
    np.testing.assert_array_equal(js["position"][:common], back.q[::every][:common])
    np.testing.assert_array_equal(
        data["/cartesian"]["actual.x"][:common], back.X[::every][:common, 0]
    )
    assert data["/scene"]["payload_kg"].tolist() == [0.0]
    rp = _veloce("replay", str(log), "--no-plots", cwd=tmp_path)
    stdout, stderr = rp.communicate(timeout=120)
    assert rp.returncode == 0, stderr
    assert "Traceback" not in stderr and ": truncated;" in stdout
    assert json.loads((out / "replay" / "metrics.json").read_text())["status"] == "truncated"


_KILL_AT_ROW = """
import os, signal, sys
from veloce_mj.engine import scenario
from veloce_mj.outputs.mcap import LogStream
from veloce_mj.engine.simulation import simulate

row = int(sys.argv[2])
s = scenario.load(sys.argv[3]).with_overrides({"duration": 3.0})
log = LogStream(sys.argv[1], s, flush_wall_s=1e9)  # flushes at t = 1 s, 2 s only

class Killer:
    def on_record(self, columns, signals, i):
        log.on_record(columns, signals, i)
        if i == row:
            os.kill(os.getpid(), signal.SIGKILL)

simulate(s, observer=Killer())
"""


@pytest.mark.parametrize(
    "row",
    [pytest.param(1001, marks=pytest.mark.slow), 1730],  # the slow step runs both
    ids=["right-after-a-flush", "mid-chunk"],
)
def test_sigkill_at_a_given_row_keeps_the_rows_of_the_last_flush(tmp_path, row):
    """Killed at row 1001 (just after the flush of t = 1 s) or 1730 (its messages since the
    flush are in a chunk still being written): the log holds rows [0, 1000) exactly."""
    path = tmp_path / "run.mcap"
    proc = subprocess.run(
        [
            sys.executable,
            "-c",
            _KILL_AT_ROW,
            str(path),
            str(row),
            str(ROOT / "scenarios" / "pd_ff.toml"),
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == -signal.SIGKILL, proc.stderr
    back = result_from_log(path)
    assert back.status == "truncated" and len(back.t) == 1000
    assert back.t[-1] == pytest.approx(0.999)
    ref = simulate(make_scenario(3.0))  # the same run, in this process
    np.testing.assert_array_equal(back.q, ref.q[:1000])


# --------------------------------------------------------------------------- damaged chunk


@pytest.mark.parametrize("codec", ["lz4", "zstd", "none"])
def test_a_flipped_chunk_is_exit_2_naming_the_file_and_its_offset(tmp_path, codec):
    """Issue 17: 4 bytes flipped in the middle of a chunk (LZ4/zstd: checksum or
    decompression error; uncompressed: the chunk's CRC) -> CorruptLogError naming the file
    and the chunk's byte offset; ``veloce replay`` exit 2 with that one line."""
    s = make_scenario(2.5, **{"output.mcap_compression": codec})
    _, log = streamed(tmp_path / "run.mcap", s)
    start, length = chunk_offsets(log.path)[1]
    bad = flip(log.path, start + length // 2, tmp_path / "bad.mcap")
    with pytest.raises(CorruptLogError) as info:
        read(bad)
    assert info.value.offset == start and info.value.record == "chunk"
    assert f"byte offset {start}" in str(info.value) and str(bad) in str(info.value)
    code, err = cli("replay", str(bad), "--no-plots", "--out", str(tmp_path / "rp"))
    assert code == 2 and "Traceback" not in err
    assert err.count("\n") == 1 and f"corrupted chunk at byte offset {start}" in err
    assert str(bad) in err


def test_a_flipped_chunk_before_the_cut_of_a_killed_log_is_damage_not_a_cut(tmp_path):
    _, log = streamed(tmp_path / "run.mcap", make_scenario(3.0))
    (a, _), (b, length) = chunk_offsets(log.path)[:2]
    data = flip(log.path, b + length // 2, tmp_path / "bad.mcap").read_bytes()
    killed = tmp_path / "killed.mcap"
    killed.write_bytes(data[: b + length + 100])  # cut after the damaged chunk
    with pytest.raises(CorruptLogError, match=f"byte offset {b}"):
        read(killed)
    killed.write_bytes(data[: b + length // 3])  # cut inside it: a cut, not damage
    assert read(killed)["truncated"]


def metadata_spans(path: Path) -> list[tuple[int, int]]:
    """(offset, length) of every metadata record of a finalized file, from the summary."""
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None
    return [(ix.offset, ix.length) for ix in summary.metadata_indexes]


def test_a_flipped_bit_in_any_metadata_record_is_damage(tmp_path):
    """MCAP's CRCs do not cover metadata records: the digest chain does. One bit flipped
    anywhere in any metadata record (its opcode, length, name, keys, values, of the start
    and end records, ``log_end`` and the digests themselves) -> LogError (CorruptLogError
    where a record is read and disagrees), or the same metadata replayed (a flip the reader
    never reads: a record length the summary's index overrides, a digest record dropped
    whole); never a replay of different metadata. Counted: most flips are refused. The
    same flips in a log cut after its start records: damage too."""
    from veloce_mj.errors import LogError

    _, log = streamed(tmp_path / "run.mcap", make_scenario(0.3))
    spans = metadata_spans(log.path)
    assert len(spans) >= 8
    data = log.path.read_bytes()
    original = read(log.path, topics=[])["metadata"]
    bad = tmp_path / "bad.mcap"
    refused = same = 0
    for offset, length in spans:
        for at in sorted({0, 1, 9, 13, length // 2, length - 1}):
            for bit in (0, 5):
                flipped = bytearray(data)
                flipped[offset + at] ^= 1 << bit
                bad.write_bytes(bytes(flipped))
                try:
                    back = read(bad, topics=[])["metadata"]
                except LogError:
                    refused += 1
                    continue
                assert back == original, (offset, at, bit)
                same += 1
    assert refused >= 3 * same and refused + same >= 8 * 10, (refused, same)
    code, err = cli("replay", str(bad), "--no-plots", "--out", str(tmp_path / "rp"))
    assert code == 2 and err.count("\n") == 1 and "Traceback" not in err
    first, length = spans[1]  # a start record, in a log cut before the end records
    assert first + length < spans[-3][0]
    cut = bytearray(data[: spans[-3][0] - 50])
    cut[first + length // 2] ^= 1
    bad.write_bytes(bytes(cut))
    with pytest.raises(CorruptLogError, match="metadata"):
        read(bad, topics=[])


def test_a_record_length_past_the_end_of_a_finalized_file_is_damage(tmp_path):
    """Read record by record (what read does when the indexes fail), a length running past
    the end of a file that ends with the MCAP magic is damage; without the magic, a cut."""
    from veloce_mj.outputs.mcap import reader

    _, log = streamed(tmp_path / "run.mcap", make_scenario(1.5))
    start, _ = chunk_offsets(log.path)[0]
    data = bytearray(log.path.read_bytes())
    data[start + 1 : start + 9] = (2**40).to_bytes(8, "little")  # the chunk's record length
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(bytes(data))
    with pytest.raises(CorruptLogError, match=f"chunk at byte offset {start}.*past the end"):
        reader._scan(bad, None, ValueError("index"))
    bad.write_bytes(bytes(data[:-1]))
    assert reader._scan(bad, None, ValueError("index"))[3]  # truncated


# --------------------------------------------------------------------------- veloce run


def test_veloce_run_streams_its_log_and_finishes_it(tmp_path, monkeypatch):
    """``veloce run`` writes run.mcap through a LogStream: the finished file has the
    log_start record and the run's records, and replays to the run's metrics."""
    opened: list[LogStream] = []
    real = stream_mod.LogStream.__init__

    def spy(self, *args, **kwargs):
        real(self, *args, **kwargs)
        opened.append(self)

    monkeypatch.setattr(stream_mod.LogStream, "__init__", spy)
    out = tmp_path / "o"
    code, err = cli("run", "pd_ff", "--duration", "2.5", "--no-plots", "--quiet", "--out", str(out))
    assert code == 0, err
    assert len(opened) == 1 and opened[0].flushes >= 2 and opened[0].closed
    meta = read(out / "run.mcap", topics=[])["metadata"]
    assert meta["run"]["status"] == "completed" and "log_start" in meta
    live = json.loads((out / "metrics.json").read_text())
    code, err = cli("replay", str(out / "run.mcap"), "--no-plots", "--out", str(tmp_path / "rp"))
    assert code == 0, err
    assert json.loads((tmp_path / "rp" / "metrics.json").read_text()) == live


def test_fanout_feeds_every_observer():
    from veloce_mj.outputs.mcap import Fanout

    class Count:
        def __init__(self) -> None:
            self.rows: list[int] = []

        def on_record(self, columns, signals, i):
            self.rows.append(i)

    a, b = Count(), Count()
    r = simulate(make_scenario(0.2), controller=StreamPD(), observer=Fanout([a, b]))
    assert a.rows == b.rows == list(range(len(r.t)))


_FULL_DISK_WRITER = """
import sys
import foxglove
from foxglove.channels import LogChannel
from foxglove.messages import Log
import logging
root = logging.getLogger()
before = (list(root.handlers), root.level)
if sys.argv[1] == "quiet":
    from veloce_mj.outputs.mcap.logfile import quiet_sdk_logging
    quiet_sdk_logging()
print("root logger kept" if (list(root.handlers), root.level) == before else "changed")
ctx = foxglove.Context()
w = foxglove.open_mcap("/dev/full", allow_overwrite=True, context=ctx)
ch = LogChannel("/log", context=ctx)
for _ in range(500):
    ch.log(Log(message="x" * 200))
try:
    w.close()
except Exception:
    pass
"""


@pytest.mark.skipif(not Path("/dev/full").exists(), reason="no /dev/full on this system")
def test_a_writer_on_a_full_disk_prints_nothing_of_its_own():
    """foxglove-sdk printed one ``error logging message: McapError(...)`` line per message
    once its file's disk was full (1,459 lines in a 6 s run); with the SDK's logging kept
    quiet (``LogFile`` does it), none. /dev/full fails every write with ENOSPC; the same
    writer without it prints one line per message (the control)."""
    counts = {}
    for mode in ("loud", "quiet"):
        proc = subprocess.run(
            [sys.executable, "-W", "ignore", "-c", _FULL_DISK_WRITER, mode],
            capture_output=True,
            text=True,
            timeout=120,
        )
        counts[mode] = proc.stderr.count("error logging message")
        assert "root logger kept" in proc.stdout  # Python's logging left as it was
    assert counts == {"loud": 500, "quiet": 0}, counts


def test_a_stream_stops_while_its_file_is_whole_when_its_disk_runs_low(tmp_path, monkeypatch):
    """Less room on the log's disk than two batches and the margin after a flush: the
    stream stops (an OutputError kept, naming the file and the time) instead of writing on
    into a full disk, and ``finish`` writes the log whole (here the room was an illusion:
    the disk check is patched)."""
    from veloce_mj.errors import OutputError
    from veloce_mj.outputs.mcap import disk

    monkeypatch.setattr(disk, "free_bytes", lambda folder: 1024)
    r, log = streamed(tmp_path / "run.mcap", make_scenario(2.5))
    assert isinstance(log.error, OutputError) and "left on its disk at t = " in str(log.error)
    assert str(log.path) in str(log.error) and log.flushes == 0
    back = result_from_log(log.path)
    assert back.status == "completed" and len(back.t) == len(r.t)
