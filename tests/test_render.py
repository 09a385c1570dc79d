"""`veloce render`: videos and stills of a run, offscreen (issue 18).

One short log of the main job (pd_ff, 1 s: a dwell, then a 0.3 m move) is written once; the
tests render it at small sizes. The trace check projects the forward-kinematics position of
recorded rows into the image with the camera's own pinhole model and looks for the trail's
colour there.
"""

from __future__ import annotations

import subprocess
import sys
import tracemalloc

import numpy as np
import pytest

from veloce_mj.cli import main
from veloce_mj.outputs.render import backend
from veloce_mj.outputs.render.camera import project
from veloce_mj.outputs.render.track import frame_count, frame_times, simplify
from veloce_mj.robot import kinematics

DURATION = 1.0  # s: 0.5 s at rest, then x from 0.15 m to -0.15 m


@pytest.fixture(scope="module")
def log(tmp_path_factory):
    out = tmp_path_factory.mktemp("render_run")
    code = main(
        ["run", "pd_ff", "--duration", str(DURATION), "--no-plots", "--quiet", "--out", str(out)]
    )
    assert code == 0
    return out / "run.mcap"


@pytest.fixture(scope="module")
def result(log):
    from veloce_mj.outputs.mcap import result_from_log

    return result_from_log(log)


def _frames(path):
    """(frames as (n, h, w, 3) uint8, (w, h)) of a video file, decoded by ffmpeg."""
    import imageio_ffmpeg

    reader = imageio_ffmpeg.read_frames(str(path))
    meta = next(reader)
    w, h = meta["size"]
    frames = [np.frombuffer(f, dtype=np.uint8).reshape(h, w, 3) for f in reader]
    return np.stack(frames), (w, h)


def _is_trail(pixels):
    """Pixels (..., 3) of the trail's magenta: red and blue high, green low."""
    p = pixels.astype(int)
    return (p[..., 0] > 150) & (p[..., 2] > 150) & (p[..., 1] < 110)


def test_frame_times_show_first_and_last_instant():
    assert frame_count(10.5, 30, 1.0) == 316  # the main job at 30 fps
    assert frame_count(10.5, 30, 2.0) == 158
    t = frame_times(0.0, 1.0, 10, 1.0)
    assert len(t) == 11 and t[0] == 0.0 and t[-1] == pytest.approx(1.0)


def test_simplify_keeps_corners_and_drops_straight_runs():
    s = np.linspace(0, 1, 101)[:, None]
    square = np.vstack([np.hstack([s, 0 * s, 0 * s]), np.hstack([1 + 0 * s, s, 0 * s])])
    kept = simplify(square, 1e-4)
    assert set(kept.tolist()) == {0, 100, 201}  # start, corner, end (corner once: 100 ~ 101)
    with_nan = square.copy()
    with_nan[50] = np.nan
    assert 50 not in simplify(with_nan, 1e-4)


def test_mp4_frame_count_size_and_motion(log, tmp_path):
    out = tmp_path / "clip.mp4"
    assert main(["render", str(log), "--out", str(out), "--size", "96x72", "--fps", "10"]) == 0
    frames, size = _frames(out)
    assert size == (96, 72)
    assert len(frames) == frame_count(DURATION, 10, 1.0) == 11
    still = np.abs(frames[1].astype(int) - frames[3].astype(int)).mean()  # at rest: text only
    moving = np.abs(frames[6].astype(int) - frames[10].astype(int)).mean()
    assert moving > 2 * still + 0.5, (still, moving)


def test_speed_shortens_the_video(log, tmp_path):
    out = tmp_path / "fast.gif"
    code = main(
        ["render", str(log), "--out", str(out), "--size", "64x48", "--fps", "10", "--speed", "2"]
    )
    assert code == 0
    from PIL import Image, ImageSequence

    gif = Image.open(out)
    assert gif.size == (64, 48)
    assert sum(1 for _ in ImageSequence.Iterator(gif)) == frame_count(DURATION, 10, 2.0) == 6


def test_still_at_time(log, tmp_path):
    from PIL import Image

    out = tmp_path / "still.png"
    assert main(["render", str(log), "--out", str(out), "--size", "80x60", "--time", "0.7"]) == 0
    assert Image.open(out).size == (80, 60)
    assert main(["render", str(log), "--out", str(out), "--time", "5"]) == 2  # outside the run


@pytest.mark.parametrize("camera", ["front", "top"])
def test_the_trail_lies_where_the_kinematics_put_it(result, camera):
    from veloce_mj.outputs.render.painter import RunPainter

    width, height = 480, 360
    with RunPainter(result, camera, width, height) as painter:
        image = painter.picture(DURATION, texts=False)
        data = painter.data  # posed at t = 1 s: the plate at x = -0.15 m
        # rows of the move, at least 6 cm from where the plate is now (it hides the trail)
        rows = np.flatnonzero((result.t > 0.55) & (result.t < 0.8))[::25]
        X = kinematics.fk(result.q[rows])  # (k, 4): where the joint angles put the tool
        assert np.ptp(X[:, 0]) > 0.1 and np.all(X[:, 0] > -0.09)
        uv, depth = project(painter.vm.mj, data, painter.camera, painter.posing.world(X[:, :3]),
                            width, height)  # fmt: skip
    assert np.all(depth > 0)
    hits = []
    for u, v in uv:
        i, j = int(v), int(u)
        hits.append(bool(_is_trail(image[i - 1 : i + 2, j - 1 : j + 2]).any()))
    assert np.mean(hits) >= 0.8, (camera, hits, uv)
    # and the trail is not everywhere: a point 5 cm beside it is not magenta
    off = painter.posing.world(X[:, :3] + [0.0, -0.05, 0.0])
    uv_off, _ = project(painter.vm.mj, data, painter.camera, off, width, height)
    assert not any(_is_trail(image[int(v), int(u)]) for u, v in uv_off)


@pytest.mark.slow  # two videos rendered to compare their peak memory
def test_memory_does_not_grow_with_the_video_length(result, tmp_path):
    from veloce_mj.outputs.render.video import render_video

    peaks = []
    for speed in (1.0, 0.25):  # 11 frames, then 41
        tracemalloc.start()
        stats = render_video(result, tmp_path / f"m{speed}.mp4", size=(320, 240), fps=10,
                             speed=speed)  # fmt: skip
        peaks.append(tracemalloc.get_traced_memory()[1])
        tracemalloc.stop()
        assert stats.frames == frame_count(DURATION, 10, speed)
    frame_bytes = 320 * 240 * 3
    assert peaks[1] - peaks[0] < 10 * frame_bytes, peaks  # 30 more frames kept would be 30x


def test_unknown_camera_and_bad_arguments(log, tmp_path, capsys):
    assert main(["render", str(log), "--camera", "nope", "--out", str(tmp_path / "a.png")]) == 2
    err = capsys.readouterr().err
    assert "cameras: front, side, top, plate" in err and err.count("\n") == 1
    assert main(["render", str(log), "--size", "640by480"]) == 2
    assert main(["render", str(log), "--out", str(tmp_path / "a.avi")]) == 2
    assert main(["render", str(log), "--out", str(tmp_path / "a.mp4"), "--size", "65x48"]) == 2
    assert main(["render", str(log), "--out", str(tmp_path / "a.mp4"), "--time", "1"]) == 2


@pytest.mark.parametrize(
    "args, message",
    [
        (["--fps", "1000000"], "--fps: expected a frame rate in (0, 1000]"),
        (["--fps", "0"], "--fps: expected a frame rate in (0, 1000]"),
        (["--speed", "inf"], "--speed: expected a positive number"),
        (["--speed", "1e-9"], "--speed 1e-09 at 30 fps asks for"),
    ],
)
def test_a_video_without_bound_is_refused_before_rendering(log, tmp_path, capsys, args, message):
    """A frame rate or playback speed that would render without end (``--fps 1e6`` ran
    until killed) or allocate without bound (``--speed 1e-9``: 2.3 TiB of frame times) is
    one line and exit 2; no file is written."""
    out = tmp_path / "v.mp4"
    assert main(["render", str(log), "--out", str(out), "--quiet", *args]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1, err
    assert not out.exists()


def test_no_working_backend_is_one_line_and_exit_2(log, tmp_path, monkeypatch, capsys):
    monkeypatch.delenv("MUJOCO_GL", raising=False)
    monkeypatch.setattr(backend, "_chosen", None)
    monkeypatch.setattr(backend, "probe", lambda name: f"lib{name} not found")
    assert main(["render", str(log), "--out", str(tmp_path / "x.png")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("veloce: error: no OpenGL backend") and err.count("\n") == 1
    assert "egl: libegl not found; osmesa: libosmesa not found" in err


def test_requested_backend_is_honoured(log, tmp_path):
    """MUJOCO_GL=osmesa is used as asked: where libOSMesa is absent (this machine), one line
    and exit 2, in a fresh process (the backend binds once per process)."""
    import ctypes.util

    if ctypes.util.find_library("OSMesa") is not None:
        pytest.skip("libOSMesa is installed here: the requested backend works")
    import os

    env = dict(os.environ, MUJOCO_GL="osmesa")
    env.pop("PYOPENGL_PLATFORM", None)
    done = subprocess.run(
        [sys.executable, "-m", "veloce_mj.cli", "render", str(log), "--out",
         str(tmp_path / "x.png")],
        env=env, capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert done.returncode == 2, done.stderr
    assert done.stderr.strip().count("\n") == 0
    assert "MUJOCO_GL=osmesa" in done.stderr and "libOSMesa not found" in done.stderr


def test_automatic_choice_finds_egl_here():
    import ctypes.util

    if ctypes.util.find_library("EGL") is None:
        pytest.skip("no libEGL on this machine")
    assert backend.probe("egl") is None


def test_render_json_prints_what_was_written(log, tmp_path, capsys):
    """``veloce render --json``: one JSON document naming the file, its kind, frames and
    size, the camera and the run times shown (a still: one frame at --time)."""
    import json

    still = tmp_path / "s.png"
    assert main(["render", str(log), "--out", str(still), "--time", "0.1", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["out"] == str(still) and still.exists()
    assert (doc["kind"], doc["frames"], doc["width_px"], doc["height_px"]) == ("still", 1, 640, 480)
    assert doc["camera"] == "front" and doc["start_s"] == pytest.approx(0.1, abs=1e-9)
    video = tmp_path / "v.gif"
    args = ["render", str(log), "--out", str(video), "--fps", "10", "--size", "64x48"]
    assert main([*args, "--json", "--quiet"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["kind"] == "video" and doc["frames"] == frame_count(DURATION, 10.0, 1.0)
    assert doc["run_status"] == "completed" and doc["end_s"] <= DURATION + 1e-9


def _robot_corners(vm, data):
    """World corners (n, 3) m of every geom of the robot (the bodies' bounding boxes)."""
    import itertools

    m = vm.mj
    out = []
    for g in range(m.ngeom):
        if m.geom_bodyid[g] == 0 and m.geom(g).name != "base_geom":
            continue  # the scene's floor
        c, h = m.geom_aabb[g, :3], m.geom_aabb[g, 3:]
        R = data.geom_xmat[g].reshape(3, 3)
        out += [data.geom_xpos[g] + R @ (c + np.array(s) * h)
                for s in itertools.product((-1, 1), repeat=3)]  # fmt: skip
    return np.array(out)


@pytest.mark.parametrize("camera", ["front", "side", "top"])
def test_each_camera_frames_the_whole_robot_over_the_path(camera):
    """Over the Appendix 6 path, every corner of every part of the robot is in front of the
    camera and inside the 640x480 frame, and the robot fills at least 70 % of the frame's
    height or width (front 77 %, side 82 %, top 79 % of the height: the robot, not the
    room). The old ``top`` camera, under the base, had the arms behind it."""
    import mujoco

    from veloce_mj.outputs.render.stage import camera_id, load_stage
    from veloce_mj.trajectory import named_trajectory

    vm = load_stage()
    data = mujoco.MjData(vm.mj)
    cam = camera_id(vm.mj, camera)
    corners = []
    for X in named_trajectory("appendix6", 0.5, 0.05).X[::8]:
        data.qpos[:] = vm.configuration(X)
        mujoco.mj_forward(vm.mj, data)
        corners.append(_robot_corners(vm, data))
    uv, depth = project(vm.mj, data, cam, np.vstack(corners), 640, 480)
    assert (depth > 0).all()
    assert (uv >= 0).all() and (uv[:, 0] <= 640).all() and (uv[:, 1] <= 480).all()
    spans = np.ptp(uv, axis=0) / [640, 480]
    assert spans.max() >= 0.7, spans
