"""`veloce view`: the interactive viewer (issue 18).

Without a display: one line, exit 2. Under Xvfb (Debian's ``xvfb``; installed here with
apt-get when absent, the test skips only when that fails): the viewer replays a log paused
at a given time from the ``front`` camera, and a screenshot of its window (Xvfb's
framebuffer, read from the XWD file ``-fbdir`` keeps) matches a still rendered offscreen
at the same time and size, far better than a still of another time does.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from veloce_mj.cli import main
from veloce_mj.outputs.render import viewer

DURATION = 1.0
SHOWN_AT = 0.8  # s: the plate mid-move
SCREEN = (960, 720)  # the viewer's window is 2/3 of the screen: 640x480


def _install_xvfb() -> str | None:
    """Why Xvfb is missing after trying to install it (None: it is there)."""
    if shutil.which("Xvfb"):
        return None
    apt = shutil.which("apt-get")
    if apt is None or os.geteuid() != 0:
        return "Xvfb is not installed and apt-get cannot be run as root here"
    env = dict(os.environ, DEBIAN_FRONTEND="noninteractive")
    for command in (
        [apt, "install", "-y", "-qq", "xvfb"],
        [apt, "update", "-qq"],
        [apt, "install", "-y", "-qq", "xvfb"],
    ):
        try:
            subprocess.run(command, env=env, capture_output=True, timeout=600)
        except subprocess.TimeoutExpired:
            return "installing xvfb with apt-get took over 10 minutes"
        if shutil.which("Xvfb"):
            return None
    return "apt-get could not install xvfb"


@pytest.fixture(scope="module")
def xvfb(tmp_path_factory):
    """(DISPLAY, framebuffer file) of a private Xvfb server."""
    why = _install_xvfb()
    if why is not None:
        pytest.skip(why)
    fbdir = tmp_path_factory.mktemp("xvfb")
    for number in range(91, 120):
        if (
            not Path(f"/tmp/.X11-unix/X{number}").exists()
            and not Path(f"/tmp/.X{number}-lock").exists()
        ):
            break
    display = f":{number}"
    server = subprocess.Popen(
        ["Xvfb", display, "-screen", "0", f"{SCREEN[0]}x{SCREEN[1]}x24", "-fbdir", str(fbdir),
         "-nolisten", "tcp"],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )  # fmt: skip
    frame = fbdir / "Xvfb_screen0"
    deadline = time.monotonic() + 20
    while not frame.exists() and time.monotonic() < deadline:
        time.sleep(0.1)
    time.sleep(0.5)
    assert server.poll() is None, "Xvfb did not start"
    yield display, frame
    server.terminate()
    server.wait(timeout=10)


@pytest.fixture(scope="module")
def log(tmp_path_factory):
    out = tmp_path_factory.mktemp("view_run")
    code = main(
        ["run", "pd_ff", "--duration", str(DURATION), "--no-plots", "--quiet", "--out", str(out)]
    )
    assert code == 0
    return out / "run.mcap"


def read_xwd(path: Path) -> np.ndarray:
    """The screen (h, w, 3) uint8 of an XWD file (Xvfb's 24-bit framebuffer, 32 bits/pixel)."""
    raw = path.read_bytes()
    h = np.frombuffer(raw[:100], dtype=">u4")
    header, width, height = int(h[0]), int(h[4]), int(h[5])
    byte_order, bits, per_line, colours = int(h[7]), int(h[11]), int(h[12]), int(h[19])
    assert bits == 32, bits
    start = header + 12 * colours
    px = np.frombuffer(raw[start : start + per_line * height], dtype=np.uint8)
    px = px.reshape(height, per_line)[:, : 4 * width].reshape(height, width, 4)
    return np.ascontiguousarray(px[..., [2, 1, 0]] if byte_order == 0 else px[..., [1, 2, 3]])


def test_no_display_is_one_line_and_exit_2(monkeypatch, capsys):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert main(["view", "pd_ff"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("veloce: error: no display") and err.count("\n") == 1


def test_a_display_that_cannot_be_opened_is_one_line_and_exit_2(monkeypatch, capsys):
    monkeypatch.setenv("DISPLAY", ":9999")  # no server there
    assert main(["view", "pd_ff"]) == 2
    err = capsys.readouterr().err
    assert "cannot open a window on display :9999" in err and err.count("\n") == 1


def test_clock_keys(monkeypatch):
    now = [100.0]  # the viewer's wall clock, advanced by the test: exact at any load
    monkeypatch.setattr(viewer._time, "perf_counter", lambda: now[0])
    clock = viewer.Clock(0.0, 10.0, paused=True, at=2.0)
    clock.key(262)  # right: +0.5 s
    clock.key(46)  # period: one frame
    assert clock.tick() == pytest.approx(2.5 + 1 / 30)
    clock.key(265)  # up: faster
    assert clock.speed == 2.0
    clock.key(269)  # end
    clock.key(32)  # space at the end: plays again from the start
    assert not clock.paused and clock.t == 0.0
    now[0] += 0.05
    assert clock.tick() == pytest.approx(0.1, abs=1e-12)  # 0.05 s of wall time at 2x
    live = viewer.Clock(0.0, 0.0, scrub=False)
    live.key(263)
    assert live.t == 0.0  # no scrubbing into a run that has not happened


def test_the_quit_key_closes_the_window_and_is_listed():
    """q ends the viewer (the window's running() turns false); the key list says so."""
    clock = viewer.Clock(0.0, 10.0)
    assert not clock.quit
    clock.key(81)  # GLFW_KEY_Q
    assert clock.quit
    window = viewer.Window.__new__(viewer.Window)  # no display needed for running()
    window.clock = clock
    window.handle = type("Handle", (), {"is_running": lambda self: True})()
    assert not window.running()
    assert any(line.strip().startswith("q: quit") for line in viewer.key_help())


@pytest.mark.slow  # a GLFW window under Xvfb, drawn and read back (the still: test_render)
def test_viewer_window_matches_the_rendered_still(xvfb, log, tmp_path):
    from veloce_mj.outputs.mcap import result_from_log
    from veloce_mj.outputs.render.video import render_still

    display, frame = xvfb
    env = dict(os.environ, DISPLAY=display)
    env.pop("WAYLAND_DISPLAY", None)
    command = [sys.executable, "-m", "veloce_mj.cli", "view", str(log), "--camera", "front",
               "--time", str(SHOWN_AT), "--paused"]  # fmt: skip
    errors = tmp_path / "view.err"
    with errors.open("w") as err:
        process = subprocess.Popen(command, env=env, stdout=subprocess.DEVNULL, stderr=err)
    try:
        deadline = time.monotonic() + 120
        size = None
        while size is None and time.monotonic() < deadline and process.poll() is None:
            found = re.search(r"window open \((\d+)x(\d+)\)", errors.read_text())
            size = (int(found.group(1)), int(found.group(2))) if found else None
            time.sleep(0.2)
        assert size is not None, errors.read_text()
        w, h = size
        shot, previous = None, None
        while time.monotonic() < deadline:  # until two reads agree: the picture is drawn
            time.sleep(1.0)
            shot = read_xwd(frame)[:h, :w]  # the window sits at the top-left corner
            if previous is not None and shot.std() > 10 and np.array_equal(shot, previous):
                break
            previous = shot
        assert shot is not None
    finally:
        process.terminate()
        try:
            process.wait(timeout=20)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()
    result = result_from_log(log)
    same = tmp_path / "same.png"
    other = tmp_path / "other.png"
    render_still(result, same, SHOWN_AT, "front", (w, h))
    render_still(result, other, 0.3, "front", (w, h))
    from PIL import Image

    Image.fromarray(shot).save(tmp_path / "screenshot.png")
    a = shot.astype(float)
    d_same = np.abs(a - np.asarray(Image.open(same), dtype=float)).mean(axis=2)
    d_other = np.abs(a - np.asarray(Image.open(other), dtype=float)).mean(axis=2)
    # the same scene from the same camera: text, edge antialiasing and the "paused" line
    # differ; the robot 15 cm away differs a lot more
    assert d_same.mean() < 4.0, d_same.mean()
    assert (d_same > 40).mean() < 0.04, (d_same > 40).mean()
    assert (
        d_other.mean() > 1.3 * d_same.mean() and (d_other > 40).mean() > 1.5 * (d_same > 40).mean()
    ), (d_same.mean(), d_other.mean())
