"""`veloce run SCENARIO`: simulate a scenario and write metrics, plots and the MCAP log.

Outputs (in ``--out``, default ``runs/<scenario name>``, with the preset or plant appended
when the command line changes them, :func:`run_folder`; written by
:func:`veloce_mj.outputs.run_files.write_outputs`): ``metrics.json`` (units in the field
names), ``results.npz`` (every recorded array), PNG plots and ``run.mcap``. They are written
whatever the outcome: completed (exit 0), diverged (exit 3), interrupted (exit 130)
or failed (exit 1); the output folder is checked for writability before the run starts.

``run.mcap`` is written as the run goes (:class:`~veloce_mj.outputs.mcap.LogStream`: flushed at
least every second of simulated time and every 10 s of wall time) and finished with the
result, metrics and metadata at the end; a process killed meanwhile (SIGKILL, out of memory)
leaves a log that ``veloce replay`` reads up to its last flush, as "truncated".

``--convergence`` runs the scenario a second time at half its physics step (the control
period unchanged; :mod:`veloce_mj.engine.convergence`), prints each metric's relative change
and writes ``convergence.json`` beside ``metrics.json``; the outputs above are those of the
run at the scenario's own step. It is refused with ``--live`` (exit 2); the second run
diverging exits 3, interrupted 130.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

from veloce_mj.cli import garbage, numbers
from veloce_mj.errors import DivergenceError

if TYPE_CHECKING:
    from veloce_mj.engine.scenario import Scenario
    from veloce_mj.engine.simulation import RecordObserver, SimulationResult
    from veloce_mj.outputs.mcap import LiveServer, LogStream
    from veloce_mj.outputs.plot_worker import EarlyPlots, PlotWorker


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Add ``run`` to the ``veloce`` sub-commands."""
    p = sub.add_parser("run", help="simulate a scenario (metrics, plots, MCAP log)")
    p.add_argument(
        "scenario", help="scenario TOML file, or the name of a shipped scenario (veloce scenarios)"
    )
    p.add_argument("--model", default=None, help="MJCF file of the robot (default: shipped)")
    p.add_argument(
        "--out",
        default=None,
        help="output folder (default runs/<name>, with -<preset> and -<plant> appended when "
        "--preset or --plant change the scenario's own)",
    )
    p.add_argument("--seed", type=int, default=None, help="override the scenario's seed")
    p.add_argument(
        "--duration", type=numbers.positive, default=None, help="override the duration (s)"
    )
    p.add_argument("--control-period", type=numbers.positive, default=None, help="override (s)")
    p.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    p.add_argument("--no-mcap", action="store_true", help="skip the MCAP log")
    p.add_argument(
        "--no-cache",
        action="store_true",
        help="neither read nor fill any on-disk cache (feed-forward, trajectory, numba's "
        "compiled laws): compute and compile afresh",
    )
    p.add_argument(
        "--preset", choices=("ideal", "hardware"), default=None, help="override [plant] preset"
    )
    p.add_argument(
        "--plant",
        choices=("multibody", "analytical", "reduced"),
        default=None,
        help="override [plant] model",
    )
    p.add_argument("--live", action="store_true", help="serve the run on a Foxglove WebSocket")
    p.add_argument("--host", default="127.0.0.1", help="live server address")
    p.add_argument("--port", type=int, default=8765, help="live server port")
    p.add_argument(
        "--live-speed",
        type=numbers.nonnegative,
        default=1.0,
        help="pace the live run at this multiple of real time (0: as fast as possible)",
    )
    p.add_argument(
        "--convergence",
        action="store_true",
        help="run again at half the physics step; print each metric's relative change and"
        " write convergence.json",
    )
    p.add_argument(
        "--convergence-seeds",
        type=numbers.count(2, 1000),
        default=0,
        metavar="N",
        help="with --convergence: when the figure is not converged run by run, judge it over"
        " N seeds too (the scenario's and the next ones, each at h and h/2)",
    )
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument(
        "--json",
        action="store_true",
        help="print the metrics (metrics.json's content and the output folder) as JSON",
    )
    p.set_defaults(handler=run_command)


class ProgressBar:
    """A run's progress (fraction 0..1 from the engine) on the shared display, in percent,
    with the phase it is in (feed-forward, compile, simulate, write)."""

    def __init__(self, label: str, enabled: bool = True) -> None:
        from veloce_mj.cli.progress import Progress

        self.progress = Progress(label, 100, "%", enabled)
        self.current = ""

    def __call__(self, fraction: float) -> None:
        self.progress.update(int(100 * fraction), self.current)

    def phase(self, name: str) -> None:
        """The run enters phase ``name``."""
        self.current = name
        self.progress.status(name)


def remove_if_empty(out: Path) -> None:
    """Remove the output folder a run created if nothing was written into it."""
    try:
        out.rmdir()  # only succeeds on an empty folder
    except OSError:
        pass


def load_scenario(args: argparse.Namespace) -> Scenario:
    """The scenario with the command-line overrides applied."""
    from veloce_mj.engine import scenario as sc
    from veloce_mj.resources import scenario_file

    s = sc.load(scenario_file(args.scenario))
    overrides: dict[str, Any] = {}
    if args.seed is not None:
        overrides["seed"] = args.seed
    if args.duration is not None:
        overrides["duration"] = args.duration
    if args.control_period is not None:
        overrides["simulation.control_period"] = args.control_period
    if args.preset is not None:
        overrides["plant.preset"] = args.preset
    if args.plant is not None:
        overrides["plant.model"] = args.plant
    return s.with_overrides(overrides) if overrides else s


def run_folder(args: argparse.Namespace, scenario: Scenario) -> str:
    """The default output folder's name: the scenario's, with the preset and the plant model
    appended when the command line changed them (``runs/l1_ff_io-hardware`` beside
    ``runs/l1_ff_io``: a variant never overwrites the scenario's own run)."""
    from veloce_mj.engine import scenario as sc
    from veloce_mj.resources import scenario_file

    own = sc.load(scenario_file(args.scenario))["plant"]
    parts = [scenario.name]
    parts += [scenario["plant"][k] for k in ("preset", "model") if scenario["plant"][k] != own[k]]
    return "-".join(parts)


def open_log(path: Path, scenario: Scenario, model_path: str | Path | None) -> LogStream:
    """The run's MCAP log, opened before the run and written as it goes."""
    from veloce_mj.outputs.mcap import LogStream

    return LogStream(
        path,
        scenario,
        model_path=model_path,
        log_every=scenario["output"]["log_every"] or None,
    )


def _observer(*observers: RecordObserver | None) -> RecordObserver | None:
    """The run's observer: the given ones that are not None (the streamed log, the live
    server, the early plots), all fed by one."""
    from veloce_mj.outputs.mcap import Fanout

    given = [o for o in observers if o is not None]
    if len(given) > 1:
        return Fanout(given)
    return given[0] if given else None


def _early_plots(worker: PlotWorker | None, scenario: Scenario, out: Path) -> EarlyPlots | None:
    """The observer handing the plot worker the plotted window as soon as it is recorded
    (:class:`~veloce_mj.outputs.plot_worker.EarlyPlots`), the worker told what to prepare;
    None without a worker."""
    from veloce_mj.outputs.plot_worker import EarlyPlots
    from veloce_mj.outputs.run_files import plot_settings

    if worker is None:
        return None
    window, title, units = plot_settings(scenario)
    worker.prepare(len(units))
    return EarlyPlots(worker, out, window, title, units)


def _drop_log(log: LogStream | None, exc: BaseException | None) -> None:
    """Close a streamed log the run leaves unfinished: removed when it holds no row (the
    run failed or stopped before recording two samples), else kept as it is, closed with
    ``log_end`` saying why (``veloce replay`` reads it as truncated)."""
    if log is None or log.closed:
        return
    reason = "no result" if exc is None else f"{type(exc).__name__}: {exc}"
    log.abort(reason, remove=log.file.written == 0)


def _finish_log(log: LogStream | None, result: SimulationResult) -> None:
    """Finish a streamed log with its result when writing the other outputs failed or was
    interrupted before it (Ctrl-C and SIGTERM held meanwhile; its own errors ignored: the
    first error is the one to report)."""
    from veloce_mj.interrupts import signals_deferred

    if log is None or log.closed:
        return
    try:
        with signals_deferred():
            log.finish(result)
    except BaseException:  # noqa: BLE001 - the caller re-raises the original error
        _drop_log(log, None)


def run_command(args: argparse.Namespace) -> int:
    """Handler of ``veloce run``."""
    from veloce_mj.outputs.plot_worker import PlotWorker

    garbage.defer()  # until the run steps: its set-up's heap lives to the end
    # started first: it prepares while this process loads and simulates (closed unused when
    # the scenario turns plots off or its input is refused)
    plot_worker = None if args.no_plots else PlotWorker.start()
    from veloce_mj.jit import use_disk_cache

    use_disk_cache(not args.no_cache)  # --no-cache reads nothing from any cache, numba's too
    try:
        return _checked_run(args, plot_worker)
    finally:
        garbage.settle()
        use_disk_cache(True)
        if plot_worker is not None:
            plot_worker.close()


def _checked_run(args: argparse.Namespace, plot_worker: PlotWorker | None) -> int:
    """Load and check the inputs of ``veloce run``, then run it (:func:`_run`)."""
    from veloce_mj.control.controller import load_plugins

    load_plugins()  # the shipped controllers (entry point), and $VELOCE_PLUGINS
    scenario = load_scenario(args)
    if getattr(args, "convergence_seeds", 0) and not getattr(args, "convergence", False):
        from veloce_mj.errors import ParameterError

        raise ParameterError("--convergence-seeds: only with --convergence")
    if getattr(args, "convergence", False):
        _check_convergence_inputs(args, scenario)
    from veloce_mj.engine.simulation import preflight

    # every refusal the run could make, before the output folder is touched: a refused run
    # leaves a previous run's files there as they were
    duration = preflight(scenario, model_path=args.model, cache=not args.no_cache)
    if getattr(args, "live", False):
        _check_live_pace(args.live_speed, duration)
    out = Path(args.out or scenario["output"]["dir"] or Path("runs") / run_folder(args, scenario))
    from veloce_mj.files import folder_lock

    with folder_lock(out):  # one writer per folder (made and probed): a second run is refused
        plots = scenario["output"]["plots"] and not args.no_plots
        mcap = scenario["output"]["mcap"] and not args.no_mcap
        if mcap:
            from veloce_mj.outputs.mcap import check_writable

            check_writable(out / "run.mcap", scenario=scenario)
        return _run(args, scenario, out, plots, mcap, plot_worker if plots else None)


#: The longest wall time a paced live run may take, s: a pace that would keep the command
#: running longer than a day is a typo (``--live-speed 1e-9``), not a plan.
MAX_LIVE_WALL_S = 86400.0


def _check_live_pace(speed: float, duration: float) -> None:
    """Refuse a ``--live-speed`` whose pacing makes the run last more than
    :data:`MAX_LIVE_WALL_S` of wall time (``duration`` s simulated; speed 0: unpaced)."""
    from veloce_mj.errors import ParameterError

    if speed and duration / speed > MAX_LIVE_WALL_S:
        raise ParameterError(
            f"--live-speed {speed:g} paces this {duration:g} s run to "
            f"{duration / speed / 3600:.3g} h of wall time (at most "
            f"{MAX_LIVE_WALL_S / 3600:g} h): give a larger speed, or 0 for as fast as possible"
        )


def _check_convergence_inputs(args: argparse.Namespace, scenario: Scenario) -> None:
    """Refuse ``--convergence`` where it cannot run (exit 2): with ``--live``, or when the
    halved physics step is out of the scenario's range."""
    from veloce_mj.engine.convergence import halved, model_timestep
    from veloce_mj.errors import ScenarioError

    if args.live:
        raise ScenarioError("--convergence: not with --live (the second run is not served)")
    halved(scenario, model_timestep(args.model))


def _convergence(
    args: argparse.Namespace,
    scenario: Scenario,
    first: SimulationResult,
    out: Path,
    metrics: dict[str, Any],
) -> int:
    """The second run of ``--convergence``, its table printed and ``convergence.json``
    written (exit code: 0, 3 diverged, 130 interrupted)."""
    import json

    from veloce_mj.engine.convergence import check, format_report
    from veloce_mj.files import write_atomic

    bar = ProgressBar(f"{scenario.name} at h/2", not args.quiet)
    report, second = check(
        scenario,
        first,
        model_path=args.model,
        cache=not args.no_cache,
        progress=bar,
        seeds=getattr(args, "convergence_seeds", 0),
    )
    bar.progress.close()
    write_atomic(
        out / "convergence.json", (json.dumps(report, indent=1) + "\n").encode(), "convergence"
    )
    if getattr(args, "json", False):
        _print_json({"out": str(out), **metrics, "convergence": report})
    else:
        print("\n".join(format_report(report)))
        print(f"convergence -> {out / 'convergence.json'}")
    if second.status == "diverged":
        raise DivergenceError(second.stop_time or 0.0, second.message.split(": ", 1)[-1])
    return 130 if second.status == "interrupted" else 0


def _settling(phase: Callable[[str], None]) -> Callable[[str], None]:
    """``phase``, settling the collector (:func:`veloce_mj.cli.garbage.settle`) when the
    run starts stepping."""

    def on_phase(name: str) -> None:
        if name == "simulate":
            garbage.settle()
        phase(name)

    return on_phase


def _run(
    args: argparse.Namespace,
    scenario: Scenario,
    out: Path,
    plots: bool,
    mcap: bool,
    plot_worker: PlotWorker | None,
) -> int:
    """The run of ``veloce run`` once its inputs are checked (:func:`run_command`)."""
    from veloce_mj.engine.simulation import simulate
    from veloce_mj.outputs.run_files import write_outputs

    log = open_log(out / "run.mcap", scenario, args.model) if mcap else None
    live: LiveServer | None = None
    if args.live:
        from veloce_mj.outputs.mcap import LiveServer

        try:
            live = LiveServer(
                host=args.host,
                port=args.port,
                speed=args.live_speed or None,
                controller=scenario["controller"]["name"],  # every channel before it listens
            )
        except BaseException as exc:
            _drop_log(log, exc)
            raise
        print(live.announcement(), file=sys.stderr)
    bar = ProgressBar(scenario.name, not args.quiet)
    try:
        result = simulate(
            scenario,
            progress=bar,
            observer=_observer(log, live, _early_plots(plot_worker, scenario, out)),
            model_path=args.model,
            cache=not args.no_cache,
            phase=_settling(bar.phase),
        )
    except Exception as exc:
        partial = getattr(exc, "result", None)
        if partial is not None and len(partial.t) >= 2:  # something to keep
            try:
                write_outputs(partial, out, plots=False, mcap=mcap, model_path=args.model, log=log)
                print(f"partial outputs kept in {out}", file=sys.stderr)
            except Exception as write_exc:  # the run's own error is the one to report
                print(f"veloce: partial outputs could not be written: {write_exc}", file=sys.stderr)
                _finish_log(log, partial)
        _drop_log(log, exc)
        remove_if_empty(out)  # an early failure leaves no empty folder behind
        raise
    except BaseException as exc:  # Ctrl-C in setup (before the engine's own handling)
        _drop_log(log, exc)
        remove_if_empty(out)
        raise
    finally:
        if live is not None:
            live.close()
    if len(result.t) < 2:  # stopped before two samples were recorded: nothing to keep
        _drop_log(log, None)
        bar.progress.close()
        print(
            f"veloce: {result.status} at t = {result.stop_time or 0.0:.3f} s, before any "
            f"samples were recorded; nothing written ({result.message})",
            file=sys.stderr,
        )
        remove_if_empty(out)
        return 130 if result.status == "interrupted" else 3
    from veloce_mj.interrupts import signals_deferred

    try:
        # the write phase finishes: a Ctrl-C or SIGTERM in it is delivered once every output
        # is written (it lost metrics.json, results.npz and the plots in 4 of 4 tries)
        with signals_deferred():
            bar.phase("write")  # said once the signals are held
            metrics = write_outputs(
                result,
                out,
                plots=plots,
                mcap=mcap,
                model_path=args.model,
                log=log,
                plot_worker=plot_worker,
            )
    except BaseException:
        _finish_log(log, result)  # e.g. Ctrl-C while writing metrics.json: the log is done
        raise
    bar.progress.close()
    if getattr(args, "json", False):  # what metrics.json holds, and where it went
        if not getattr(args, "convergence", False):  # else printed with the second run's
            _print_json({"out": str(out), **metrics})
    else:
        print(
            f"{scenario.name}: {result.status}; RMSE {metrics['rmse_cartesian_mm']:.4f} mm "
            f"(Cartesian), {metrics['rmse_joint_deg']:.5f} deg (joint); max torque "
            f"{metrics['max_torque_nm']:.2f} N m; saturated "
            f"{metrics['saturation_time_s']:.3f} s; wall {result.wall_time_s:.2f} s -> {out}"
        )
    if result.status == "diverged":
        raise DivergenceError(result.stop_time or 0.0, result.message.split(": ", 1)[-1])
    if result.status == "interrupted":
        print(
            f"veloce: interrupted at t = {result.stop_time:.3f} s; outputs kept in {out}",
            file=sys.stderr,
        )
        return 130
    if getattr(args, "convergence", False):
        return _convergence(args, scenario, result, out, metrics)
    return 0


def _print_json(document: dict[str, Any]) -> None:
    """``--json``: one JSON document on stdout."""
    import json

    print(json.dumps(document, indent=2))
