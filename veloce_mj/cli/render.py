"""`veloce render SOURCE`: a video or a still of a run, rendered offscreen.

``SOURCE`` is a run's log (``RUN.mcap``: the poses of every body come from its recorded X,
nothing is re-run) or a scenario (file or shipped name: simulated first, in memory). The
output's suffix picks the kind: ``.mp4`` or ``.gif`` (the whole run, ``--fps`` frames per
second at ``--speed`` times real time) or ``.png`` (one still at ``--time``, default the
run's end). Default output: ``render.mp4`` (``render.png`` with ``--time``) in the log's
folder, or in ``runs/<scenario name>`` for a scenario.

The picture: the shipped ``models/scene.xml`` from ``--camera`` (``front``, the default,
frames the whole workspace; ``side``, ``top``, ``plate``), the desired path as a green band,
the end-effector's trail as a magenta line, time, tracking error and payload (when on) in
the top-left corner. OpenGL backend: ``MUJOCO_GL`` when set, else EGL then OSMesa; with no
working backend the command prints one line and exits 2.
"""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from veloce_mj.errors import VeloceError

if TYPE_CHECKING:
    from veloce_mj.outputs.render.video import RenderStats

SIZE = re.compile(r"^\s*(\d+)\s*[xX]\s*(\d+)\s*$")


def parse_size(text: str) -> tuple[int, int]:
    """``"640x480"`` -> (640, 480)."""
    match = SIZE.match(text)
    if match is None:
        raise VeloceError(f"--size {text}: expected WIDTHxHEIGHT in pixels, e.g. 640x480")
    return int(match.group(1)), int(match.group(2))


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Add ``render`` to the ``veloce`` sub-commands."""
    p = sub.add_parser("render", help="render a video (.mp4, .gif) or a still (.png) of a run")
    p.add_argument("source", help="RUN.mcap (a run's log), or a scenario file or shipped name")
    p.add_argument(
        "--out",
        default=None,
        help="FILE.mp4, FILE.gif or FILE.png (default: render.mp4 next to the log, or in "
        "runs/<scenario name>; render.png with --time)",
    )
    p.add_argument("--camera", default=None, help="front (default), side, top or plate")
    p.add_argument("--size", default="640x480", help="WIDTHxHEIGHT in pixels (default 640x480)")
    p.add_argument("--fps", type=float, default=30.0, help="video frames per second (default 30)")
    p.add_argument(
        "--speed", type=float, default=1.0, help="video playback speed, x real time (default 1)"
    )
    p.add_argument("--time", type=float, default=None, help="time of the still (s)")
    p.add_argument(
        "--duration", type=float, default=None, help="scenario only: override its duration (s)"
    )
    p.add_argument("--quiet", action="store_true", help="no progress display")
    p.add_argument(
        "--json",
        action="store_true",
        help="print what was written as JSON (the file, kind, frames, size, camera, times)",
    )
    p.set_defaults(handler=render_command)


def default_output(source: str, name: str, still: bool) -> Path:
    """Where the render goes without ``--out``."""
    from veloce_mj.outputs.render.source import is_log

    folder = Path(source).parent if is_log(source) else Path("runs") / name
    return folder / ("render.png" if still else "render.mp4")


def render_command(args: argparse.Namespace) -> int:
    """Handler of ``veloce render``."""
    from veloce_mj.cli.progress import Progress
    from veloce_mj.outputs.render.backend import choose
    from veloce_mj.outputs.render.source import is_log, load_run
    from veloce_mj.outputs.render.stage import DEFAULT_CAMERA, camera_id, load_stage
    from veloce_mj.outputs.render.video import (
        check_frame_count,
        check_output,
        check_video_arguments,
        render_still,
        render_video,
    )

    size = parse_size(args.size)
    choose()  # a machine that cannot render says so before anything is simulated
    camera = args.camera or DEFAULT_CAMERA
    camera_id(load_stage().mj, camera)  # an unknown camera is refused before the run too
    kind = check_output(args.out) if args.out else ("still" if args.time is not None else "video")
    if kind == "video" and args.time is not None:
        raise VeloceError("--time selects the instant of a still: give --out FILE.png")
    if kind == "video":
        check_video_arguments(args.fps, args.speed, size)  # before anything is simulated
    overrides = {"duration": args.duration} if args.duration is not None else None
    if overrides and is_log(args.source):
        raise VeloceError("--duration applies to a scenario; a log is shown as recorded")
    if is_log(args.source):
        from veloce_mj.outputs.manifest import warn_if_changed

        warn_if_changed(args.source)
    bar = Progress("simulate", 100, "%", enabled=not args.quiet and not is_log(args.source))
    result = load_run(args.source, overrides, progress=lambda f: bar.update(int(100 * f)))
    bar.close()
    if result.status not in ("completed",):
        print(
            f"veloce: note: the run is {result.status} ({result.message}); rendering what it"
            " recorded",
            file=sys.stderr,
        )
    name = result.scenario.name if result.scenario is not None else "run"
    out = Path(args.out) if args.out else default_output(args.source, name, kind == "still")
    if kind == "still":
        stats = render_still(result, out, args.time, camera, size)
        if args.json:
            return _print_stats(stats, "still", camera, result.status)
        print(f"{out}: still at t = {stats.start:.3f} s, {size[0]}x{size[1]}, camera {camera}")
        return 0
    total = check_frame_count(result, args.fps, args.speed)
    frames = Progress("render", total, " frames", enabled=not args.quiet)
    stats = render_video(
        result,
        out,
        camera,
        size,
        args.fps,
        args.speed,
        progress=lambda done, _total: frames.update(done),
    )
    frames.close()
    if args.json:
        return _print_stats(stats, "video", camera, result.status)
    print(
        f"{out}: {stats.frames} frames ({stats.start:.3f} to {stats.end:.3f} s of the run at "
        f"{args.speed:g}x), {size[0]}x{size[1]} at {args.fps:g} fps, camera {camera}; "
        f"rendered in {stats.seconds:.1f} s ({stats.frames_per_second:.1f} frames/s)"
    )
    return 0


def _print_stats(stats: RenderStats, kind: str, camera: str, status: str) -> int:
    """``--json``: what the render wrote, one JSON document on stdout (exit code 0)."""
    import json

    document = {
        "out": str(stats.path),
        "kind": kind,
        "frames": stats.frames,
        "width_px": stats.width,
        "height_px": stats.height,
        "camera": camera,
        "start_s": stats.start,
        "end_s": stats.end,
        "render_wall_s": stats.seconds,
        "run_status": status,
    }
    print(json.dumps(document, indent=2))
    return 0
