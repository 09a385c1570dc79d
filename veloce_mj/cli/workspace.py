"""``veloce workspace``: reachability and singularity maps, and a trajectory's margins.

Grids the workspace (default x, y in [-0.55, 0.55] m, z in [-0.9, 0] m, 25 mm step,
s in {-0.02, 0, 0.02} m), computes reachability by IK, det J_x, det J_q, cond J and the
internal-singularity value of eq 2.23, and writes to ``--out`` (default ``runs/workspace``)
one PNG of slices per quantity, ``workspace.npz`` (every array) and ``workspace.json``
(summary). ``--trajectory NAME`` (a named trajectory such as ``appendix6``, or a scenario
TOML file) adds the minimum distance to singularity along that path (worst |det J_x|,
|det J_q|, cond J, |internal| and when) and overlays the path on the plots. ``--json``
prints the summary on stdout.
"""

from __future__ import annotations

import argparse
import json
import os
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from veloce_mj.cli import numbers

if TYPE_CHECKING:
    from veloce_mj.trajectory import Trajectory

#: The grid defaults of :mod:`veloce_mj.design.workspace` (``DEFAULT_X``, ``DEFAULT_Y``,
#: ``DEFAULT_Z`` m, ``DEFAULT_S`` m, ``DEFAULT_STEP`` m), repeated here so that building the
#: parser does not import that module (and numpy); tests/test_plots.py checks they agree.
DEFAULT_X = (-0.55, 0.55)
DEFAULT_Y = (-0.55, 0.55)
DEFAULT_Z = (-0.90, 0.0)
DEFAULT_S = (-0.02, 0.0, 0.02)
DEFAULT_STEP = 0.025


def _range(text: str, name: str) -> tuple[float, float]:
    from veloce_mj.errors import ParameterError

    try:
        lo, hi = (float(v) for v in text.split(":"))
    except ValueError:
        raise ParameterError(f"--{name}: expected LO:HI in m, got {text!r}") from None
    return lo, hi


def _format_range(r: Sequence[float]) -> str:
    """``(lo, hi)`` as the ``LO:HI`` text of a range flag."""
    return f"{r[0]:g}:{r[1]:g}"


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Add the ``workspace`` sub-command to the ``veloce`` parser."""
    p = sub.add_parser(
        "workspace",
        help="workspace and singularity maps (section 2.8)",
        description=__doc__.splitlines()[0].split(": ", 1)[-1],
    )
    fmt = _format_range
    p.add_argument("--x", default=fmt(DEFAULT_X), help="x range LO:HI, m [%(default)s]")
    p.add_argument("--y", default=fmt(DEFAULT_Y), help="y range LO:HI, m [%(default)s]")
    p.add_argument("--z", default=fmt(DEFAULT_Z), help="z range LO:HI, m [%(default)s]")
    p.add_argument(
        "--s",
        default=",".join(f"{v:g}" for v in DEFAULT_S),
        help="comma-separated s values, m [%(default)s]",
    )
    p.add_argument("--step", type=float, default=DEFAULT_STEP, help="grid step, m [%(default)s]")
    p.add_argument(
        "--trajectory",
        default=None,
        help="check a named trajectory (appendix6, appendix6_corrected, "
        "single_move) or a scenario file's trajectory",
    )
    p.add_argument(
        "--period",
        type=float,
        default=0.5,
        help="move period T for a named trajectory, s [%(default)s]",
    )
    p.add_argument(
        "--dt", type=float, default=1e-3, help="sampling of the checked trajectory, s [%(default)s]"
    )
    p.add_argument("--out", default=None, help="output folder [runs/workspace]")
    p.add_argument("--no-plots", action="store_true", help="skip the PNG slices")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.add_argument(
        "--jobs",
        type=numbers.workers,
        default=None,
        metavar="N",
        help="worker processes for the map [all cores, at most 8]; the map is the same",
    )
    p.add_argument("--quiet", action="store_true", help="no progress line")
    p.set_defaults(handler=workspace_command)


def _trajectory(args: argparse.Namespace) -> Trajectory:
    """The trajectory of ``--trajectory``: a named one, or a scenario file's."""
    from veloce_mj.trajectory import NAMED_POINTS, named_trajectory

    name = args.trajectory
    if name.endswith(".toml") or Path(name).is_file():
        from veloce_mj.engine.scenario import load
        from veloce_mj.engine.simulation import build_trajectory

        return build_trajectory(load(name), args.dt)
    if name not in NAMED_POINTS:
        from veloce_mj.errors import ParameterError

        raise ParameterError(
            f"--trajectory: unknown trajectory {name!r} (known: "
            f"{', '.join(NAMED_POINTS)}, or a scenario .toml file)"
        )
    return named_trajectory(name, args.period, args.dt)


def workspace_command(args: argparse.Namespace) -> int:
    """Run ``veloce workspace``; returns the exit code."""
    from veloce_mj.design import workspace as ws
    from veloce_mj.errors import ParameterError
    from veloce_mj.files import ensure_writable

    try:
        s_values = [float(v) for v in args.s.split(",") if v.strip()]
    except ValueError:
        raise ParameterError(f"--s: expected comma-separated numbers, got {args.s!r}") from None
    out = Path(args.out) if args.out else Path("runs") / "workspace"
    jobs = args.jobs if args.jobs is not None else max(1, min(os.cpu_count() or 1, 8))
    if jobs < 1:
        raise ParameterError(f"--jobs must be >= 1, got {jobs}")
    ranges = _range(args.x, "x"), _range(args.y, "y"), _range(args.z, "z")
    # the trajectory first: a bad --trajectory is refused before the map's work (it was
    # refused after a minute of mapping), and before the folder is made
    traj = _trajectory(args) if args.trajectory else None
    ensure_writable(out)
    from veloce_mj.cli.progress import Progress

    bar: Progress | None = None

    def progress(done: int, total: int) -> None:
        nonlocal bar
        if bar is None:
            bar = Progress("workspace", total, " poses", enabled=not (args.quiet or args.json))
        bar.update(done)

    wmap = ws.map_workspace(*ranges, s_values, args.step, jobs=jobs, progress=progress)
    if bar is not None:
        bar.close()
    summary = wmap.summary()
    if traj is not None:
        summary["trajectory"] = {"name": args.trajectory, **ws.check_trajectory(traj).to_dict()}
    wmap.save(out / "workspace.npz")
    plots = (
        []
        if args.no_plots
        else ws.plot_workspace(wmap, out, trajectory_X=None if traj is None else traj.X)
    )
    summary["plots"] = [str(p) for p in plots]
    (out / "workspace.json").write_text(json.dumps(summary, indent=2) + "\n")
    if args.json:
        print(json.dumps(summary, indent=2))
        return 0
    print(
        f"{summary['reachable']} of {summary['grid_points']} grid poses reachable "
        f"({100 * summary['reachable_fraction']:.1f} %), step {args.step * 1e3:g} mm"
    )
    for m in ws.MEASURES:
        if m in summary:
            e = summary[m]
            print(
                f"  {m:9s} [{e['unit']}]: {e['min']:.4g} .. {e['max']:.4g} (home {e['home']:.4g})"
            )
    if traj is not None:
        c = summary["trajectory"]
        print(
            f"trajectory {args.trajectory}: "
            f"{'reachable' if c['reachable'] else 'LEAVES the workspace'}; "
            f"min |det J_x| = {c['min_abs_det_Jx']:.4g} m^4 at t = {c['t_min_abs_det_Jx']:g} s "
            f"({100 * c['margins']['det_Jx']:.0f} % of home); "
            f"min |det J_q| = {c['min_abs_det_Jq']:.4g} at t = {c['t_min_abs_det_Jq']:g} s; "
            f"max cond J = {c['max_cond_J']:.4g} at t = {c['t_max_cond_J']:g} s; "
            f"min |internal| = {c['min_abs_internal']:.4g} at t = "
            f"{c['t_min_abs_internal']:g} s"
        )
    print(f"outputs: {out}")
    return 0
