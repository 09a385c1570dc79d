"""`veloce view SOURCE`: the interactive MuJoCo viewer on a run.

A log (``RUN.mcap``) is replayed at real time (space: pause, left/right: scrub, up/down:
speed; see :data:`veloce_mj.outputs.render.viewer.KEYS`); a scenario (file or shipped name) runs
live with the controller in the loop, paced to real time, then stays in the window for
replay. Where no display exists the command prints one line and exits 2.
"""

from __future__ import annotations

import argparse
import sys


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Add ``view`` to the ``veloce`` sub-commands."""
    p = sub.add_parser("view", help="interactive viewer: replay a log, or run a scenario live")
    p.add_argument("source", help="RUN.mcap (a run's log), or a scenario file or shipped name")
    p.add_argument(
        "--camera", default=None, help="start from a fixed camera (front, side, top, plate)"
    )
    p.add_argument("--speed", type=float, default=1.0, help="x real time (default 1)")
    p.add_argument("--time", type=float, default=None, help="log only: start at this time (s)")
    p.add_argument("--paused", action="store_true", help="log only: start paused")
    p.add_argument(
        "--duration", type=float, default=None, help="scenario only: override its duration (s)"
    )
    p.set_defaults(handler=view_command)


def view_command(args: argparse.Namespace) -> int:
    """Handler of ``veloce view``."""
    from veloce_mj.errors import VeloceError
    from veloce_mj.outputs.render import viewer
    from veloce_mj.outputs.render.source import is_log, load_run, load_scenario

    if not args.speed > 0:
        raise VeloceError(f"--speed: expected a positive number, got {args.speed:g}")
    viewer.check_display()  # before reading or simulating anything

    def ready(window: viewer.Window) -> None:
        port = window.handle.viewport
        size = f"{port.width}x{port.height}" if port is not None else "unknown size"
        print(f"veloce view: window open ({size}); keys:", file=sys.stderr)
        for line in viewer.key_help():
            print(line, file=sys.stderr)
        sys.stderr.flush()

    if is_log(args.source):
        if args.duration is not None:
            raise VeloceError("--duration applies to a scenario; a log is shown as recorded")
        result = load_run(args.source)
        viewer.replay(result, args.camera, args.speed, args.paused, args.time, ready=ready)
        return 0
    if args.time is not None or args.paused:
        raise VeloceError("--time and --paused apply to a log; a scenario runs live")
    overrides = {"duration": args.duration} if args.duration is not None else None
    scenario = load_scenario(args.source, overrides)
    viewer.live(scenario, args.camera, args.speed, ready=ready)
    return 0
