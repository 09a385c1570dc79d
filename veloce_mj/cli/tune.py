"""``veloce tune SCENARIO``: tune controller gains by minimising J (thesis eq 5.8) with PSO.

Example (thesis Table 5.1 settings are the defaults)::

    veloce tune scenarios/mrac_pd_io.toml --params kp,kd,gamma1,gamma2 \\
        --bounds 100:1000,1:40,1000:30000,1000:30000 --seed 0 --workers 2 \\
        --set simulation.control_period=1e-3 --set simulation.timestep=5e-4

Without ``--params`` and ``--bounds`` the search covers the parameters the controller
declares tunable (``TUNABLE``: ranges and scales, :mod:`veloce_mj.control.tunable`);
``--bounds 100:1000:log`` searches a range on log10 of the value (gains spanning decades).
Each particle is one closed-loop run of the scenario with ``controller.params.<name>`` set
(``--duration`` shortens it). Writes, in ``--out`` (default ``runs/<name>_tune``):
``<name>_tuned.toml`` (a valid scenario: the original with the tuned parameters),
``convergence.png``, ``evaluations.csv``, ``tune.json`` and the checkpoint (rewritten after
each iteration). ``--set KEY=VALUE`` changes the scenario for the evaluations only (e.g. a
1 ms control period, ten times fewer control steps than the shipped 0.1 ms); the tuned file
keeps the scenario's own settings and, unless ``--no-verify``, one final run of the file as
written gives its J. ``--resume`` continues an interrupted search from the checkpoint with the
same seed, parameters and bounds (read from the checkpoint's ``.meta.json`` if omitted).
A progress line on stderr shows the iteration and the best J. ``--method cma`` runs CMA-ES
(``pip install 'veloce-mj[cma]'``) with the same budget and outputs.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import tomllib
from collections.abc import Iterable
from pathlib import Path
from typing import TYPE_CHECKING, Any, TextIO

from veloce_mj.cli import numbers
from veloce_mj.errors import ParameterError

if TYPE_CHECKING:
    from veloce_mj.design.tuning.tune import TuneResult


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Add the ``tune`` sub-command to the ``veloce`` parser."""
    p = sub.add_parser(
        "tune",
        help="tune controller gains by PSO on J (eq 5.8)",
        description="Tune controller parameters of a scenario by minimising "
        "J = int (alpha1 |e| + alpha2 |torque|) dt (thesis eq 5.8) with global-best "
        "PSO (appendix 5; defaults: Table 5.1) or CMA-ES.",
    )
    p.add_argument("scenario", help="scenario TOML file")
    p.add_argument(
        "--params",
        default=None,
        help="comma-separated controller parameters, e.g. kp,kd,gamma1,gamma2 "
        "(optional with --resume; without --params and --bounds: the parameters the "
        "controller declares tunable, with their ranges and scales)",
    )
    p.add_argument(
        "--bounds",
        default=None,
        help="lo:hi or lo:hi:log per parameter, comma-separated, in the parameters' "
        "units, e.g. 100:1000:log,1:40 (log: searched on log10 of the value; optional "
        "with --resume)",
    )
    p.add_argument(
        "--particles", type=numbers.count(1, 10_000), default=None, help="swarm size [12]"
    )
    p.add_argument(
        "--iterations",
        type=numbers.count(1, 1_000_000),
        default=None,
        help="iterations [80]; with --resume: the total to reach",
    )
    p.add_argument(
        "--inertia", type=numbers.nonnegative, default=None, help="inertia coefficient w [0.8]"
    )
    p.add_argument("--c1", type=numbers.nonnegative, default=None, help="cognitive factor [1.6]")
    p.add_argument("--c2", type=numbers.nonnegative, default=None, help="social factor [1.4]")
    p.add_argument(
        "--seed",
        type=numbers.count(0, 2**63 - 1),
        default=0,
        help="seed of the search [%(default)s]",
    )
    p.add_argument(
        "--checkpoint",
        type=numbers.file_path,
        default=None,
        help="checkpoint file [OUT/checkpoint.json, .pkl for CMA-ES]",
    )
    p.add_argument("--resume", action="store_true", help="continue from the checkpoint")
    numbers.add_workers_option(p, "worker processes [all cores]; 1 = evaluate in this process")
    p.add_argument(
        "--duration",
        type=numbers.positive,
        default=None,
        help="simulated time per evaluation, s [the scenario's]",
    )
    p.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="scenario override for the evaluations only (TOML value), e.g. "
        "--set simulation.control_period=1e-3 --set simulation.timestep=5e-4; "
        "repeatable",
    )
    p.add_argument(
        "--no-verify",
        action="store_true",
        help="skip the final run of the written tuned scenario as it is",
    )
    p.add_argument(
        "--method",
        choices=("pso", "cma"),
        default="pso",
        help="search method [%(default)s]; cma needs veloce-mj[cma]",
    )
    p.add_argument(
        "--alpha1", type=numbers.nonnegative, default=1.0, help="eq 5.8 error weight [1]"
    )
    p.add_argument(
        "--alpha2", type=numbers.nonnegative, default=0.02, help="eq 5.8 torque weight [0.02]"
    )
    p.add_argument("--out", default=None, help="output folder [runs/<name>_tune]")
    p.add_argument("--json", action="store_true", help="print the summary as JSON on stdout")
    p.add_argument("--quiet", action="store_true", help="no progress line")
    p.set_defaults(handler=tune_command)


class IterationProgress:
    """Tuning progress on the shared display: iteration k/N and the best J so far."""

    def __init__(
        self,
        total: int,
        start_iteration: int = 0,
        enabled: bool = True,
        stream: TextIO | None = None,
    ):
        from veloce_mj.cli.progress import Progress

        self.total = total
        self.progress = Progress(
            "tune",
            total,
            " iterations",
            enabled,
            stream,
            every_percent=100.0 / max(total, 1),
            initial=start_iteration,
        )

    def __call__(self, iteration: int, best: float) -> None:
        self.progress.update(iteration, f"iteration {iteration}/{self.total}, best J = {best:.9g}")


def parse_params(text: str) -> list[str]:
    """``--params``: ``"kp,kd,gamma1"`` -> ``["kp", "kd", "gamma1"]``."""
    names = [p.strip() for p in str(text).split(",") if p.strip()]
    if not names:
        raise ParameterError("--params: expected comma-separated controller parameter names")
    return names


def parse_bounds(text: str) -> tuple[list[tuple[float, float]], list[str]]:
    """``--bounds``: ``"100:2000:log,1:40"`` -> ``([(100.0, 2000.0), (1.0, 40.0)],
    ["log", "linear"])``: lo:hi per parameter, with an optional third field, the search
    scale (``linear`` by default; ``log`` needs lo > 0)."""
    out, scales = [], []
    for item in str(text).split(","):
        fields = item.split(":")
        scale = fields.pop().strip() if len(fields) == 3 else "linear"
        try:
            lo, hi = (float(v) for v in fields)
        except ValueError:
            raise ParameterError(
                f"--bounds: expected lo:hi or lo:hi:log separated by commas, got {item!r}"
            ) from None
        big = numbers.MAX_MAGNITUDE
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi and max(-lo, hi) <= big):
            raise ParameterError(f"--bounds: need finite lo < hi within +-{big:g}, got {item!r}")
        if scale not in ("linear", "log") or (scale == "log" and not lo > 0):
            raise ParameterError(
                f"--bounds: the scale after lo:hi is linear or log (with lo > 0), got {item!r}"
            )
        out.append((lo, hi))
        scales.append(scale)
    return out, scales


def parse_overrides(items: Iterable[str]) -> dict[str, Any]:
    """``["a.b=1e-3", "c=true"]`` -> ``{"a.b": 0.001, "c": True}`` (values read as TOML,
    else kept as strings)."""
    out: dict[str, Any] = {}
    for item in items:
        key, sep, text = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise ParameterError(f"--set: expected KEY=VALUE, got {item!r}")
        try:
            out[key] = tomllib.loads(f"v = {text.strip()}")["v"]
        except tomllib.TOMLDecodeError:
            out[key] = text.strip()
    return out


def _settings(args: argparse.Namespace) -> dict[str, Any]:
    """The PSO settings given on the command line (``PSOConfig`` fields)."""
    settings: dict[str, Any] = {
        k: getattr(args, k) for k in ("inertia", "c1", "c2") if getattr(args, k) is not None
    }
    if args.particles is not None:
        settings["n_particles"] = args.particles
    return settings


def _resumed_budget(
    args: argparse.Namespace, out: Path, settings: dict[str, Any]
) -> tuple[int, int]:
    """(iterations already done, total to reach) of a resume, for the progress display.

    Raises
    ------
    ParameterError
        A PSO setting given that differs from the checkpoint's.
    """
    from veloce_mj.design.tuning import checkpoint

    ckpt = (
        Path(args.checkpoint)
        if args.checkpoint
        else checkpoint.default_checkpoint(out, args.method)
    )
    if not (args.method == "pso" and ckpt.exists()):
        return 0, args.iterations if args.iterations is not None else 80
    start_iteration = checkpoint.iterations_done(ckpt, "pso")
    cfg = checkpoint.stored_pso_config(ckpt)
    changed = [k for k, v in settings.items() if cfg.get(k) != v]
    if changed:
        raise ParameterError(
            f"--resume keeps the checkpoint's settings; "
            f"{', '.join(changed)} differ (only --iterations may change)"
        )
    return start_iteration, args.iterations if args.iterations is not None else cfg["n_iterations"]


def _print_result(result: TuneResult) -> None:
    """The human-readable outcome: best J and values, the start's, and the files."""
    values = ", ".join(f"{k} = {v:.6g}" for k, v in result.best.items())
    start = ", ".join(f"{k} = {v:.6g}" for k, v in result.initial.items())
    print(
        f"best J = {result.best_cost:.9g} ({values}) after {result.n_iterations} iterations, "
        f"{result.n_evaluations} evaluations; scenario's own J = {result.initial_cost:.9g} "
        f"({start}); {result.wall_time_s:.1f} s"
    )
    if result.verified_cost is not None:
        print(f"tuned scenario run as written: J = {result.verified_cost:.6g}")
    if not result.best_cost < result.initial_cost:
        print(
            "note: the search did not beat the scenario's own values within the bounds",
            file=sys.stderr,
        )
    print(
        f"tuned scenario: {result.scenario_path}\nconvergence plot: {result.plot_path}\n"
        f"checkpoint: {result.checkpoint}"
    )


def tune_command(args: argparse.Namespace) -> int:
    """Run ``veloce tune``; returns the exit code."""
    from veloce_mj.design.tuning import pso
    from veloce_mj.design.tuning import tune as tuning
    from veloce_mj.engine.scenario import load

    params = parse_params(args.params) if args.params is not None else None
    bounds, scales = parse_bounds(args.bounds) if args.bounds is not None else (None, None)
    if not args.resume and (params is None) != (bounds is None):
        raise ParameterError(
            "--params and --bounds go together (neither: the controller's declared tunable "
            "parameters)"
        )
    if params is not None and bounds is not None and len(params) != len(bounds):
        raise ParameterError(f"--params has {len(params)} names but --bounds {len(bounds)} pairs")
    if args.workers is not None and args.workers < 1:
        raise ParameterError(f"--workers must be >= 1, got {args.workers}")
    if args.method == "cma":  # an optional extra: checked before anything is written
        from veloce_mj.design.tuning.cma_search import check_available

        check_available()
    settings = _settings(args)
    from veloce_mj.resources import scenario_file

    args.scenario = str(scenario_file(args.scenario))  # a file, or a shipped scenario's name
    base = load(args.scenario)
    out = Path(args.out) if args.out else Path("runs") / f"{base.name}_tune"
    config = None
    if args.resume:
        start_iteration, total = _resumed_budget(args, out, settings)
    else:
        if args.iterations is not None:
            settings["n_iterations"] = args.iterations
        config = pso.PSOConfig(**settings)
        start_iteration, total = 0, config.n_iterations
    bar = IterationProgress(total, start_iteration, enabled=not args.quiet)
    from veloce_mj.files import folder_lock

    with folder_lock(out):  # one writer per folder: a second campaign into it is refused
        result = tuning.tune(
            args.scenario,
            params,
            bounds,
            config=config,
            seed=args.seed,
            checkpoint=args.checkpoint,
            workers=args.workers,
            progress=bar,
            out=out,
            duration=args.duration,
            resume=args.resume,
            overrides=parse_overrides(args.overrides) if args.overrides else None,
            verify=not args.no_verify,
            n_iterations=args.iterations if args.resume else None,
            method=args.method,
            alpha1=args.alpha1,
            alpha2=args.alpha2,
            scales=scales,
        )
    if args.json:
        print(json.dumps(result.to_dict(), indent=2))
        return 0
    _print_result(result)
    return 0
