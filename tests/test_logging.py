"""MCAP logging, reading, replay and the live Foxglove server (issue 7).

Runs use a small PD controller of this file (no feed-forward, so no dynamics model needed)
passed to ``simulate(controller=...)``; it reports tau_pd / tau_ff / tau_adaptive terms and
two non-torque signals, and can raise after N calls to kill a run mid-way.
"""

from __future__ import annotations

import argparse
import json
import struct
import threading
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from layout_paths import plot_paths
from live_wait import wait_for_subscribers

from veloce_mj.control.controller import Controller
from veloce_mj.engine import scenario
from veloce_mj.engine.simulation import simulate
from veloce_mj.errors import OutputError
from veloce_mj.outputs.mcap import (
    LogError,
    check_writable,
    load_layout,
    read,
    result_from_log,
    write_mcap,
)
from veloce_mj.outputs.mcap import channels as channels_mod
from veloce_mj.outputs.mcap import disk as disk_mod
from veloce_mj.outputs.mcap import timeline as timeline_mod
from veloce_mj.outputs.mcap.channels import SCHEMAS
from veloce_mj.outputs.mcap.foxglove_layout import build_layout
from veloce_mj.outputs.mcap.reader import read_metadata
from veloce_mj.robot import names

ROOT = Path(__file__).resolve().parent.parent
LOOP_TOLERANCE = 1e-5  # m
EVERY = 5


class TestPD(Controller):
    """PD on the desired joint trajectory, with made-up adaptive terms; may raise."""

    name = "test_pd"
    needs_feedforward = False
    __test__ = False  # not a pytest class

    def __init__(self, raise_after: int | None = None, exc: type[BaseException] = RuntimeError):
        self.raise_after, self.exc, self.calls = raise_after, exc, 0
        self.tau, self.pd, self.ff, self.ad = (np.zeros(4) for _ in range(4))
        self.theta, self.gain = np.zeros(3), np.zeros(1)

    def reset(self, context) -> None:
        self.ctx = context

    def __call__(self, t, q, q_dot):
        self.calls += 1
        if self.raise_after is not None and self.calls > self.raise_after:
            raise self.exc("test controller gives up")
        k = self.ctx.tick(t)
        tr = self.ctx.trajectory
        self.pd[:] = 600.0 * (tr.q[k] - q) + 4.0 * (tr.q_dot[k] - q_dot)
        self.ff[:] = 0.0
        self.ad[:] = 0.01 * self.pd
        self.theta[:] = (t, 2 * t, np.sin(t))
        self.gain[0] = 1.0 + t
        self.tau[:] = self.pd + self.ad
        return self.tau

    def signals(self):
        return {
            "tau_pd": self.pd,
            "tau_ff": self.ff,
            "tau_adaptive": self.ad,
            "theta": self.theta,
            "gain": self.gain,
        }


def make_scenario(duration: float = 1.0, **overrides):
    s = scenario.load(ROOT / "scenarios" / "pd_ff.toml")
    return s.with_overrides({"duration": duration, **overrides})


PAYLOAD = {
    "plant.payload.mass": 2.0,
    "plant.payload.start": 0.2,
    "plant.payload.toggle_period": 0.3,
}


@pytest.fixture(scope="module")
def run():
    return simulate(make_scenario(1.0, **PAYLOAD), controller=TestPD())


@pytest.fixture(scope="module")
def log(run, tmp_path_factory):
    path = tmp_path_factory.mktemp("log") / "run.mcap"
    write_mcap(run, path, log_every=EVERY)
    return path, read(path)


def _ceil(n: int, k: int) -> int:
    return -(-n // k)


# --------------------------------------------------------------------------- round trip


def test_every_topic_has_its_schema_and_count(run, log):
    _, data = log
    n = len(run.t)
    assert run.status == "completed" and n == 1001
    assert data["finalized"]
    for topic, schema in SCHEMAS.items():
        assert data["schemas"][topic] == schema, topic
        assert topic in data, topic
    for topic in channels_mod.ROW_TOPICS:
        assert data["message_counts"][topic] == _ceil(n, EVERY), topic
        assert len(data[topic]["log_time_ns"]) == _ceil(n, EVERY), topic
    block = int(data["metadata"]["log"]["record_block_rows"])
    assert data["message_counts"]["/record"] == _ceil(n, block)
    events = [e for e in run.payload_events if e[0] <= run.t[-1]]
    assert len(events) == 3  # on at 0.2, off at 0.5, on at 0.8
    assert data["message_counts"]["/payload"] == 1 + len(events)  # t = 0, then each change
    assert data["message_counts"]["/scene"] == 1 + len(events)


def test_timestamps_increase_and_messages_are_in_time_order(log):
    path, data = log
    for topic in SCHEMAS:
        lt = data[topic]["log_time_ns"]
        assert np.all(np.diff(lt) > 0), topic
    from mcap.reader import make_reader

    with open(path, "rb") as f:
        times = [m.log_time for _, _, m in make_reader(f).iter_messages(log_time_order=False)]
    assert times == sorted(times)
    assert data["/tf"]["log_time_ns"][0] == timeline_mod.EPOCH_NS


def test_values_equal_the_engine_arrays(run, log):
    _, data = log
    sel = slice(None, None, EVERY)
    np.testing.assert_allclose(data["/joint_states"]["t"], run.t[sel], rtol=0, atol=1e-9)
    js, jd = data["/joint_states"], data["/joint_states/desired"]
    assert list(js["name"]) == list(names.ACTUATED_JOINTS)
    np.testing.assert_array_equal(js["position"], run.q[sel])
    np.testing.assert_array_equal(js["velocity"], run.q_dot[sel])
    np.testing.assert_array_equal(js["effort"], run.torque[sel])
    np.testing.assert_array_equal(jd["position"], run.q_d[sel])
    np.testing.assert_array_equal(jd["velocity"], run.q_dot_d[sel])
    np.testing.assert_array_equal(js["timestamp_ns"], js["log_time_ns"])
    cart = data["/cartesian"]
    for j, a in enumerate("xyzs"):
        np.testing.assert_array_equal(cart[f"actual.{a}"], run.X[sel, j])
        np.testing.assert_array_equal(cart[f"desired.{a}"], run.X_d[sel, j])
        np.testing.assert_allclose(
            cart[f"error_mm.{a}"], 1e3 * (run.X_d - run.X)[sel, j], rtol=1e-12, atol=1e-15
        )
    np.testing.assert_array_equal(data["/pose/actual"]["position"], run.X[sel, :3])
    np.testing.assert_array_equal(data["/pose/desired"]["position"], run.X_d[sel, :3])
    tq = data["/torques"]
    for j, jn in enumerate(names.ACTUATED_JOINTS):
        np.testing.assert_array_equal(tq[f"applied.{jn}"], run.torque[sel, j])
        np.testing.assert_array_equal(tq[f"commanded.{jn}"], run.torque_cmd[sel, j])
        for term in ("tau_pd", "tau_ff", "tau_adaptive"):
            np.testing.assert_array_equal(tq[f"{term}.{jn}"], run.signals[term][sel, j])
        np.testing.assert_array_equal(data["/controller"][f"q_meas.{jn}"], run.q_meas[sel, j])
    np.testing.assert_array_equal(data["/controller"]["theta"], run.signals["theta"][sel])
    np.testing.assert_array_equal(data["/controller"]["gain"], run.signals["gain"][sel, 0])
    np.testing.assert_array_equal(data["/health"]["loop_gap_m"], run.loop_gap[sel])
    np.testing.assert_array_equal(data["/health"]["payload_kg"], run.payload[sel])
    pay = data["/payload"]
    events = [e for e in run.payload_events if e[0] <= run.t[-1]]
    np.testing.assert_array_equal(pay["mass_kg"], [0.0] + [m for _, m in events])
    np.testing.assert_allclose(pay["t"], [0.0] + [t for t, _ in events], atol=1e-9)
    record = data["/record"]
    for k in run.ARRAYS:
        np.testing.assert_array_equal(record[k], getattr(run, k), err_msg=k)
    for k, v in run.signals.items():
        np.testing.assert_array_equal(record[f"signals/{k}"].reshape(v.shape), v, err_msg=k)


def test_metadata_records(run, log):
    _, data = log
    meta = data["metadata"]
    assert meta["scenario"]["text"] == run.scenario.text
    assert json.loads(meta["parameters"]["scenario_json"])["plant"]["payload"]["mass"] == 2.0
    assert meta["parameters"]["controller.params.kp"] == "600.0"
    assert json.loads(meta["run"]["seed"]) == run.scenario["seed"]
    assert meta["run"]["status"] == "completed" and meta["run"]["interrupted"] == "false"
    for pkg in ("mujoco", "pinocchio", "foxglove-sdk", "mcap", "veloce-mj"):
        assert meta["versions"][pkg], pkg
    live = run.metrics(run.scenario["output"]["metrics_window"])
    logged = json.loads(meta["metrics"]["json"])
    assert logged["rmse_cartesian_mm"] == live["rmse_cartesian_mm"]
    assert meta["log"]["epoch_ns"] == "0" and meta["log"]["log_every"] == str(EVERY)
    assert meta["log_end"]["complete"] == "true"
    units = json.loads(meta["log"]["units"])  # fields whose names do not carry their unit
    assert units["/torques.applied"] == units["/torques.tau_adaptive"] == "N m"
    assert units["/cartesian.actual"] == "m" and units["/controller.q_meas"].startswith("rad")


def test_scene_has_every_body_and_the_payload(log):
    _, data = log
    scene = data["/scene"]
    bodies = {
        "base",
        *names.REAR_ARMS,
        *names.ROD_BODIES,
        names.LOWER_PLATE,
        names.UPPER_PLATE,
        names.SCREW,
    }
    first = scene["messages"][0]
    assert {e["id"] for e in first["entities"]} == bodies  # no payload at t = 0
    for e in first["entities"]:
        assert e["frame_locked"] and e["frame_id"] == e["id"]
        assert e.get("cylinders") or e.get("cubes") or e.get("spheres")
    rod = [e for e in first["entities"] if e["id"] == "rod1a"][0]
    (cyl,) = rod["cylinders"]  # the capsule: a cylinder along the rod, a sphere at each end
    assert len(rod["spheres"]) == 2
    assert cyl["size"]["z"] == pytest.approx(0.53) and cyl["size"]["x"] == pytest.approx(0.01)
    assert cyl["bottom_scale"] == cyl["top_scale"] == 1.0  # 0 would draw a cone
    np.testing.assert_array_equal(scene["payload_kg"], [0.0, 2.0, 0.0, 2.0])
    on = scene["messages"][1]
    pay = [e for e in on["entities"] if e["id"] == "payload"][0]
    assert pay["frame_id"] == names.LOWER_PLATE and pay["spheres"]
    off = scene["messages"][2]
    assert [d["id"] for d in off["deletions"]] == ["payload"]


def test_vectorized_encoding_matches_the_sdk_messages():
    """The per-row bytes decode to the same messages as foxglove-sdk's own encoding."""
    from foxglove import messages as fm
    from mcap.records import Schema
    from mcap_protobuf.decoder import DecoderFactory

    from veloce_mj.outputs.mcap import encode

    def decoder(cls):
        sc = cls.get_schema()
        return DecoderFactory().decoder_for(
            "protobuf", Schema(id=1, name=sc.name, encoding=sc.encoding, data=sc.data)
        )

    rng = np.random.default_rng(1)
    t_ns = np.array([0, 7, 999_999_999, 1_000_000_000, 12_345_678_901, 200 * 10**9])
    frames = ["a", "rod1a", "plate_lower"]
    vals = rng.standard_normal((len(t_ns), 7 * len(frames)))
    vals[0] = 0.0  # zeros are written explicitly and still decode as zeros
    got = encode.encode_rows(encode.frame_transforms("base", frames), vals, t_ns)
    jvals = rng.standard_normal((len(t_ns), 12))
    jgot = encode.encode_rows(encode.joint_states(["q1", "q2", "q3", "q4"], (2, 3, 5)), jvals, t_ns)
    pgot = encode.encode_rows(encode.pose_in_frame("base"), vals[:, :7], t_ns)
    dec_tf, dec_js = decoder(fm.FrameTransforms), decoder(fm.JointStates)
    dec_pose = decoder(fm.PoseInFrame)
    for i, t in enumerate(t_ns.tolist()):
        ts = fm.Timestamp(sec=t // 10**9, nsec=t % 10**9)
        v = vals[i].reshape(-1, 7).tolist()
        ref = fm.FrameTransforms(
            transforms=[
                fm.FrameTransform(
                    timestamp=ts,
                    parent_frame_id="base",
                    child_frame_id=f,
                    translation=fm.Vector3(x=r[0], y=r[1], z=r[2]),
                    rotation=fm.Quaternion(x=r[3], y=r[4], z=r[5], w=r[6]),
                )
                for f, r in zip(frames, v, strict=True)
            ]
        )
        assert dec_tf(got[i]) == dec_tf(ref.encode())
        jv = jvals[i].reshape(4, 3).tolist()
        jref = fm.JointStates(
            timestamp=ts,
            joints=[
                fm.JointState(name=n, position=a, velocity=b, effort=c)
                for n, (a, b, c) in zip(["q1", "q2", "q3", "q4"], jv, strict=True)
            ],
        )
        assert dec_js(jgot[i]) == dec_js(jref.encode())
        p = vals[i, :7].tolist()
        pref = fm.PoseInFrame(
            timestamp=ts,
            frame_id="base",
            pose=fm.Pose(
                position=fm.Vector3(x=p[0], y=p[1], z=p[2]),
                orientation=fm.Quaternion(x=p[3], y=p[4], z=p[5], w=p[6]),
            ),
        )
        assert dec_pose(pgot[i]) == dec_pose(pref.encode())


def test_numeric_messages_are_bytes_equal_to_the_protobuf_runtime():
    """The vectorized encoding of a ``veloce.*`` numeric message equals, byte for byte, what
    the protobuf runtime serializes from the same values with the message's own schema
    (nested doubles, packed repeated doubles, scalars; zeros, NaN and infinities kept)."""
    from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

    from veloce_mj.outputs.mcap.numeric_message import NumericMessage, field_name

    spec = {"actual": ["x", "y"], "theta": 3, "gain": None, "bad name": None, "9lives": ["q1"]}
    msg = NumericMessage("veloce.Probe", spec)
    assert msg.fields == ["actual", "theta", "gain", "bad_name", "_9lives"]
    clash = NumericMessage("veloce.Clash", {"error_mm": ["x"], "errorMm": ["x"], "x": ["x"]})
    descriptor_pool.DescriptorPool().Add(  # nested type names kept unique: a valid schema
        descriptor_pb2.FileDescriptorSet.FromString(clash.schema_data).file[0]
    )
    assert field_name("a.b-c") == "a_b_c" and msg.width == 2 + 3 + 1 + 1 + 1
    pool = descriptor_pool.DescriptorPool()
    for f in descriptor_pb2.FileDescriptorSet.FromString(msg.schema_data).file:
        pool.Add(f)
    cls = message_factory.GetMessageClass(pool.FindMessageTypeByName("veloce.Probe"))
    rows = np.random.default_rng(3).standard_normal((6, msg.width))
    rows[1, :] = 0.0
    rows[2, [0, 3, 6]] = [np.nan, np.inf, -np.inf]
    got = msg.encode_rows(rows)
    for r, data in zip(rows, got, strict=True):
        ref = cls()
        ref.actual.x, ref.actual.y = r[0], r[1]
        ref.theta.extend(r[2:5])
        ref.gain, ref.bad_name, ref._9lives.q1 = r[5], r[6], r[7]
        back = cls.FromString(data)
        np.testing.assert_array_equal(
            [back.actual.x, back.actual.y, *back.theta, back.gain, back.bad_name, back._9lives.q1],
            r,
        )
        if np.all(r != 0):  # proto3 omits zeros the runtime holds; ours writes them
            assert data == ref.SerializeToString()


# --------------------------------------------------------------------------- geometry


def _apply(pos, quat_xyzw, p):
    """pos + R(quat) p, for (m, 3) poses and a (3,) point."""
    u, w = quat_xyzw[..., :3], quat_xyzw[..., 3:]
    t = 2.0 * np.cross(u, p)
    return pos + p + w * t + np.cross(u, t)


def test_transforms_close_every_loop(log, vm):
    _, data = log
    tf = data["/tf"]
    frames = list(tf["child_frame_id"])
    assert set(tf["parent_frame_id"]) == {names.BASE}
    assert "base" not in frames and len(frames) == vm.mj.nbody - 2
    m = vm.mj

    def site_world(site: str):
        sid = m.site(site).id
        j = frames.index(m.body(int(m.site_bodyid[sid])).name)
        return _apply(tf["translation"][:, j], tf["rotation"][:, j], m.site_pos[sid])

    worst = 0.0
    for i in names.CHAINS:
        for k in names.RODS:
            gap = site_world(names.rod_end_site(i, k)) - site_world(names.plate_site(i, k))
            worst = max(worst, float(np.max(np.linalg.norm(gap, axis=1))))
    assert worst < LOOP_TOLERANCE, worst
    assert worst < 1e-9  # closed by construction (inverse kinematics of the recorded X)


def test_transforms_follow_the_run(run, log, vm):
    _, data = log
    tf = data["/tf"]
    frames = list(tf["child_frame_id"])
    sel = slice(None, None, EVERY)
    ee = _apply(
        tf["translation"][:, frames.index(names.SCREW)],
        tf["rotation"][:, frames.index(names.SCREW)],
        vm.mj.site_pos[vm.mj.site(names.END_EFFECTOR_SITE).id],
    )
    np.testing.assert_allclose(ee, run.X[sel, :3], atol=1e-12)
    for j, arm in enumerate(names.REAR_ARMS):  # rotation about the arm's axis = q_j
        rot = tf["rotation"][:, frames.index(arm)]
        ref = tf["rotation"][:1, frames.index(arm)]  # compare with the first logged row
        w = np.abs(np.sum(rot * ref, axis=1))
        angle = 2 * np.arccos(np.clip(w, -1, 1))
        dq = np.abs(run.q[sel, j] - run.q[0, j])
        np.testing.assert_allclose(angle, dq, atol=1e-4)


# --------------------------------------------------------------------------- replay


def test_replayed_metrics_equal_live_metrics(run, log):
    path, _ = log
    back = result_from_log(path)
    window = run.scenario["output"]["metrics_window"]
    assert back.metrics(window) == run.metrics(window)
    assert back.status == run.status and back.scenario.name == run.scenario.name
    assert back.scenario.text == run.scenario.text
    assert back.payload_events == [tuple(e) for e in run.payload_events]
    for k, v in run.signals.items():
        np.testing.assert_array_equal(back.signals[k], v)


def test_replay_command_writes_metrics_and_plots(run, log, tmp_path):
    from veloce_mj.cli import replay

    path, _ = log
    parser = argparse.ArgumentParser()
    replay.register(parser.add_subparsers())
    args = parser.parse_args(["replay", str(path), "--out", str(tmp_path / "rp")])
    assert args.handler(args) == 0
    metrics = json.loads((tmp_path / "rp" / "metrics.json").read_text())
    live = run.metrics(run.scenario["output"]["metrics_window"])
    live.update(message=run.message, wall_time_s=run.wall_time_s)
    assert metrics == json.loads(json.dumps(live))
    assert (tmp_path / "rp" / "cartesian_error.png").is_file()
    assert (tmp_path / "rp" / "adaptive_torques.png").is_file()


def test_replay_from_topics_alone_matches_at_full_rate(tmp_path):
    """Without /record, the per-row topics logged at every row give the same metrics."""
    r = simulate(make_scenario(0.3), controller=TestPD())
    path = write_mcap(r, tmp_path / "full.mcap", log_every=1)
    from veloce_mj.outputs.mcap import reader

    cols = reader._columns_from_topics(read(path))
    for k in r.ARRAYS:
        np.testing.assert_allclose(
            np.asarray(cols[k]).reshape(getattr(r, k).shape),
            getattr(r, k),
            rtol=0,
            atol=1e-9 if k == "t" else 0,
            err_msg=k,
        )


def test_default_rate(run, tmp_path):
    path = write_mcap(run, tmp_path / "auto.mcap")
    data = read(path, topics=["/tf"])
    every = timeline_mod.auto_log_every(run.control_period)
    assert every == int(round(1 / (timeline_mod.DEFAULT_LOG_RATE_HZ * 1e-3)))
    assert data["message_counts"]["/tf"] == _ceil(len(run.t), every)
    assert data["metadata"]["log"]["log_every"] == str(every)


# --------------------------------------------------------------------------- robustness


def test_run_killed_by_an_exception_leaves_a_readable_mcap(tmp_path):
    with pytest.raises(RuntimeError, match="gives up") as info:
        simulate(make_scenario(1.0), controller=TestPD(raise_after=300))
    partial = info.value.result
    assert partial.status == "error" and 0 < len(partial.t) < 1001
    path = write_mcap(partial, tmp_path / "error.mcap")
    data = read(path)
    assert data["finalized"] and data["metadata"]["run"]["status"] == "error"
    assert "gives up" in data["metadata"]["run"]["message"]
    back = result_from_log(path)
    np.testing.assert_array_equal(back.X, partial.X)
    assert back.metrics() == partial.metrics()


def test_run_interrupted_by_ctrl_c_leaves_a_readable_mcap(tmp_path):
    r = simulate(make_scenario(1.0), controller=TestPD(raise_after=400, exc=KeyboardInterrupt))
    assert r.status == "interrupted"
    path = write_mcap(r, tmp_path / "interrupted.mcap")
    meta = read_metadata(path)
    assert meta["run"]["status"] == "interrupted" and meta["run"]["interrupted"] == "true"
    assert "Ctrl-C" in meta["run"]["message"]
    back = result_from_log(path)
    assert back.status == "interrupted" and len(back.t) == len(r.t)


@pytest.mark.parametrize("exc", [KeyboardInterrupt, RuntimeError])
def test_interrupt_while_writing_still_finalizes(run, tmp_path, monkeypatch, exc):
    calls = {"n": 0}
    original = channels_mod.RunChannels.log_row

    def flaky(self, prep, j):
        calls["n"] += 1
        if calls["n"] > 30:
            raise exc("stop")
        original(self, prep, j)

    monkeypatch.setattr(channels_mod.RunChannels, "log_row", flaky)
    path = tmp_path / "cut.mcap"
    with pytest.raises(exc):
        write_mcap(run, path, log_every=EVERY)
    data = read(path)
    assert data["finalized"]
    assert data["message_counts"]["/tf"] == 30
    assert data["metadata"]["log_end"]["complete"] == "false"
    assert exc.__name__ in data["metadata"]["log_end"]["reason"]


def test_a_log_cut_short_still_reads_up_to_the_cut(run, tmp_path):
    """A process killed while writing leaves no summary: the complete chunks still read."""
    path = write_mcap(run, tmp_path / "full.mcap", log_every=1)  # ~3 chunks
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(path.read_bytes()[: int(0.7 * path.stat().st_size)])
    data = read(cut)
    assert data["truncated"] and not data["finalized"]
    assert data["metadata"]["run"]["status"] == "completed"
    n = len(data["/tf"]["log_time_ns"])
    assert 0 < n < len(run.t)
    # a row's messages may straddle the cut: each topic holds a prefix of the rows
    n_js = len(data["/joint_states"]["log_time_ns"])
    assert n - 1 <= n_js <= n
    np.testing.assert_array_equal(data["/joint_states"]["position"], run.q[:n_js])
    back = result_from_log(cut)
    assert 0 < len(back.t) < len(run.t)
    np.testing.assert_array_equal(back.X, run.X[: len(back.t)])


def test_empty_and_nan_results_are_written(run, tmp_path):
    empty = run.truncated(0)
    path = write_mcap(empty, tmp_path / "empty.mcap")
    back = result_from_log(path)
    assert len(back.t) == 0 and set(back.signals) == set(run.signals)
    bad_X = run.X.copy()
    bad_X[-50:] = np.nan
    diverged = replace(run, X=bad_X, status="diverged", message="NaN in the state")
    data = read(write_mcap(diverged, tmp_path / "nan.mcap", log_every=EVERY))
    assert np.isnan(data["/cartesian"]["actual.x"][-1])
    assert not np.isnan(data["/cartesian"]["actual.x"][0])
    assert data["metadata"]["run"]["status"] == "diverged"


def test_check_writable(tmp_path, monkeypatch):
    assert check_writable(tmp_path / "new" / "run.mcap") == tmp_path / "new" / "run.mcap"
    (tmp_path / "file").write_text("x")
    with pytest.raises(OutputError, match="cannot create the folder"):
        check_writable(tmp_path / "file" / "run.mcap")
    with pytest.raises(OutputError, match="is a folder"):
        check_writable(tmp_path)
    import shutil

    usage = shutil.disk_usage(tmp_path)
    monkeypatch.setattr(shutil, "disk_usage", lambda p: usage._replace(free=1024))
    with pytest.raises(OutputError, match="not enough free space"):
        check_writable(tmp_path / "run.mcap")


def test_unwritable_path_and_bad_logs(run, tmp_path):
    (tmp_path / "file").write_text("x")
    with pytest.raises(OutputError):
        write_mcap(run, tmp_path / "file" / "run.mcap")
    with pytest.raises(LogError, match="not found"):
        read(tmp_path / "missing.mcap")
    (tmp_path / "junk.mcap").write_bytes(b"not an mcap at all")
    with pytest.raises(LogError, match="not a readable MCAP"):
        read(tmp_path / "junk.mcap")


# --------------------------------------------------------------------------- layout


def test_shipped_layout_reads_the_logged_topics(log):
    _, data = log
    layout = load_layout()
    assert layout == build_layout()
    three_d = layout["configById"]["3D!robot"]
    assert {"/tf", "/scene"} <= set(three_d["topics"])
    paths = plot_paths(layout)
    assert any(p.startswith("/cartesian.error_mm") for p in paths)
    # the shipped layout plots what every controller logs (PD-FF fills it); the adaptive
    # families' layout adds their adaptive torque
    assert any("tau_pd" in p for p in paths) and not any("tau_adaptive" in p for p in paths)
    assert any("tau_adaptive" in p for p in plot_paths(build_layout("mrac_pd")))
    for p in paths:
        topic, field = p.split(".", 1)
        assert topic in data and field in data[topic], p


# --------------------------------------------------------------------------- live


def test_live_server_publishes_on_loopback():
    websockets = pytest.importorskip("websockets.sync.client")
    from veloce_mj.outputs.mcap import LiveServer

    server = LiveServer(port=0, max_wall_hz=None)  # every row due at 50 Hz of sim time
    try:
        assert server.host == "127.0.0.1" and server.port > 0
        with websockets.connect(
            f"ws://127.0.0.1:{server.port}",
            open_timeout=5,
            subprotocols=["foxglove.sdk.v1", "foxglove.websocket.v1"],
        ) as ws:
            channels = {}
            # /torques and /controller are advertised once the run gives its signals
            before_run = set(channels_mod.ROW_TOPICS) - {"/torques", "/controller"}
            while set(channels) < before_run | {"/scene"}:
                msg = json.loads(ws.recv(timeout=120))
                if msg["op"] == "advertise":
                    channels.update({c["topic"]: c for c in msg["channels"]})
            assert channels["/tf"]["schemaName"] == "foxglove.FrameTransforms"
            assert "/record" not in channels
            wanted = ["/tf", "/cartesian", "/scene", "/health"]
            ws.send(
                json.dumps(
                    {
                        "op": "subscribe",
                        "subscriptions": [
                            {"id": i, "channelId": channels[t]["id"]} for i, t in enumerate(wanted)
                        ],
                    }
                )
            )
            assert wait_for_subscribers(server, set(wanted), timeout=120)
            got: list[bytes] = []

            def receive():
                while True:
                    try:
                        got.append(ws.recv(timeout=1.0))
                    except Exception:
                        return

            rx = threading.Thread(target=receive)
            rx.start()
            r = simulate(make_scenario(0.3), controller=TestPD(), observer=server)
            rx.join(timeout=8)
        assert server.error is None and server.published > 5
        for m in got:
            if isinstance(m, str) and json.loads(m)["op"] == "advertise":
                channels.update({c["topic"]: c for c in json.loads(m)["channels"]})
        assert channels["/torques"]["schemaName"] == "veloce.Torques"
        assert channels["/controller"]["schemaName"] == "veloce.Controller"
        by_sub: dict[int, list[tuple[int, bytes]]] = {}
        for m in got:
            if isinstance(m, bytes) and m[0] == 0x01:
                sub, stamp = struct.unpack_from("<IQ", m, 1)
                by_sub.setdefault(sub, []).append((stamp, m[13:]))
        cart = by_sub[wanted.index("/cartesian")]
        assert len(cart) == server.published
        stamp, payload = cart[-1]
        row = int(np.argmin(np.abs(r.t - stamp / 1e9)))
        assert channels["/cartesian"]["encoding"] == "protobuf"
        assert _protobuf_decoder(channels["/cartesian"])(payload).actual.x == r.X[row, 0]
        assert len(by_sub[wanted.index("/tf")]) == server.published
        assert len(by_sub[wanted.index("/scene")]) >= 1
    finally:
        server.close()


def _protobuf_decoder(channel: dict):
    """Decoder of an advertised protobuf channel, from its schema alone (base64
    ``FileDescriptorSet``, as Foxglove receives it)."""
    import base64

    from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

    files = descriptor_pb2.FileDescriptorSet.FromString(base64.b64decode(channel["schema"]))
    pool = descriptor_pool.DescriptorPool()
    for f in files.file:
        pool.Add(f)
    return message_factory.GetMessageClass(
        pool.FindMessageTypeByName(channel["schemaName"])
    ).FromString


# --------------------------------------------------------------------------- benchmark


def _bench_module():
    import importlib.util

    path = ROOT / "benchmarks" / "bench_logging.py"
    spec = importlib.util.spec_from_file_location("bench_logging", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_bench_logging_reports_ratio_and_size(monkeypatch):
    """The bench's figures against references taken beside it: ``simulate`` and
    ``write_mcap`` timed on a clock the test advances by scripted durations (the bench's
    own clock, replaced: exact, whatever the machine's load), the log's size and per-topic
    message counts read from the file itself (with the ``mcap`` reader, not veloce's) just
    before the bench reads it back."""
    import types

    from mcap.reader import make_reader

    import veloce_mj.engine.simulation
    import veloce_mj.outputs.mcap

    clock = [0.0]
    # warm-up (untimed by the bench), then two timed pairs: the bench reports the best
    scripted = {"sim": iter([9.0, 0.041, 0.040]), "write": iter([9.0, 0.0051, 0.005])}
    seen = {}  # what the file holds when the bench reads it back

    def timed(fn, key):
        def wrapper(*args, **kwargs):
            out = fn(*args, **kwargs)
            clock[0] += next(scripted[key])
            return out

        return wrapper

    real_read = veloce_mj.outputs.mcap.read

    def read_after_counting(path, *args, **kwargs):
        seen["bytes"] = Path(path).stat().st_size
        with open(path, "rb") as f:
            summary = make_reader(f).get_summary()
        by_id = summary.statistics.channel_message_counts
        seen["counts"] = {ch.topic: by_id.get(cid, 0) for cid, ch in summary.channels.items()}
        return real_read(path, *args, **kwargs)

    bench = _bench_module()
    monkeypatch.setattr(bench, "time", types.SimpleNamespace(perf_counter=lambda: clock[0]))
    monkeypatch.setattr(veloce_mj.engine.simulation, "simulate", timed(simulate, "sim"))
    monkeypatch.setattr(veloce_mj.outputs.mcap, "write_mcap", timed(write_mcap, "write"))
    monkeypatch.setattr(veloce_mj.outputs.mcap, "read", read_after_counting)
    out = bench.bench_logging(duration=0.5, repeats=2, controller=TestPD)

    assert out["rows"] == 501 and out["log_every"] == 20
    assert next(scripted["sim"], None) is None and next(scripted["write"], None) is None
    # the best of the timed pairs, exact up to the rounding of the clock's sums (1e-12 s)
    assert out["write_s"] == pytest.approx(0.005, abs=1e-12)
    assert out["sim_s"] == pytest.approx(0.040, abs=1e-12)
    assert out["ratio"] == pytest.approx(0.005 / 0.040, rel=1e-9)
    # size: bytes of the file on disk, 10^6 bytes per MB, scaled to 10 s from the 0.5 s
    # simulated (exact up to float rounding)
    assert out["size_mb"] == pytest.approx(seen["bytes"] / 1e6, rel=1e-12)
    assert out["size_mb_per_10s"] == pytest.approx(seen["bytes"] / 1e6 * 20.0, rel=1e-9)
    # counts: the file's summary statistics (exact), and closed forms: the per-row topics
    # carry rows 0, 20, ..., 500 of 501 (ceil(501 / 20) = 26), /record blocks of 100 rows
    # (0.1 s at 1 kHz: ceil(501 / 100) = 6)
    assert out["message_counts"] == seen["counts"]
    assert out["message_counts"]["/tf"] == _ceil(501, 20)
    assert out["message_counts"]["/record"] == _ceil(501, 100)
    # 1 / (1 ms record period * 20), closed form
    assert out["log_rate_hz"] == pytest.approx(50.0, rel=1e-12)
    assert set(out) >= {
        "sim_s",
        "write_s",
        "ratio",
        "size_mb",
        "size_mb_per_10s",
        "ok",
        "limit_ratio",
        "limit_mb",
        "read_s",
        "log_rate_hz",
    }


@pytest.mark.benchmark
def test_logging_cost_and_size_limits():
    """Issue 7: writing < 20 % of the simulation time at the default rate, 10 s < 20 MB."""
    out = _bench_module().bench_logging(duration=10.0, repeats=3)
    assert out["ratio"] < 0.20, out
    assert out["size_mb_per_10s"] < 20.0, out


def test_size_estimate_bounds_the_log(run, log):
    path, _ = log
    est = disk_mod.estimated_size(run.scenario, duration=1.0)
    assert path.stat().st_size < est < 20 * 2**20


def test_live_server_port_in_use_is_a_clear_error():
    from veloce_mj.outputs.mcap import LiveServer

    with LiveServer(port=0) as first:
        with pytest.raises(OutputError, match="cannot start the live Foxglove server"):
            LiveServer(port=first.port)


def test_compression_follows_the_scenario_and_reads_back_alike(run, tmp_path):
    """``output.mcap_compression`` picks the chunk codec (checked in the chunk records); the
    messages read back identical whatever the codec."""
    from mcap.records import Chunk
    from mcap.stream_reader import StreamReader

    def codecs(path):
        with open(path, "rb") as f:
            return {
                r.compression
                for r in StreamReader(f, emit_chunks=True).records
                if isinstance(r, Chunk)
            }

    ref = read(write_mcap(run, tmp_path / "lz4.mcap"))
    assert codecs(tmp_path / "lz4.mcap") == {"lz4"}
    for codec, tag in (("none", ""), ("zstd", "zstd")):
        r = replace(run, scenario=run.scenario.with_overrides({"output.mcap_compression": codec}))
        path = write_mcap(r, tmp_path / f"{codec}.mcap")
        assert codecs(path) == {tag}, codec
        data = read(path)
        np.testing.assert_array_equal(
            data["/cartesian"]["error_mm.norm"], ref["/cartesian"]["error_mm.norm"]
        )
        np.testing.assert_array_equal(data["/record"]["torque"], ref["/record"]["torque"])
    with pytest.raises(scenario.ScenarioError, match="mcap_compression"):
        run.scenario.with_overrides({"output.mcap_compression": "gzip"})
