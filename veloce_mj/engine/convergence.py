"""Physics-step convergence of a scenario: the same run at the physics step h and at h / 2.

A run's figures should not depend on the physics step it was integrated with. The check is
the one ``veloce run SCENARIO --convergence`` prints: run the scenario at its physics step
``h`` (``[simulation] timestep``, else the model's), run it again at ``h / 2`` (the control
period unchanged), and compare every metric. The pure helpers come first
(:func:`halved`, :func:`metric_changes`, :func:`richardson`); :func:`convergence_report`
assembles the record written as ``convergence.json``. The study of the options behind the
model's choice is ``benchmarks/convergence_study.py``, its results ``docs/convergence.md``.

A run can be *sensitive* rather than unconverged: with a quantizing encoder, an adaptive law
and friction, a perturbation far below anything physical (a change of 5e-10 in the payload's
mass) moves RMSE_c by several percent, because it changes which encoder counts round which
way, and the run is then one draw of a noisy figure. When the step's change exceeds the
tolerance, :func:`check` measures that sensitivity at the same step: it runs the scenario
again with the viscous friction of every actuated joint raised by
:data:`SENSITIVITY_PERTURBATION` (1e-9 N m s/rad and twice that). If the step's change is
within :data:`SENSITIVITY_FACTOR` times the larger of those changes, the verdict is
``"sensitive"``: the step error is not distinguishable from the run's own sensitivity, and
such a figure is judged over seeds (means with their intervals), not run by run.

A run's sensitivity need not show under a perturbation that small (the 1e-9 probe can move
the figure by 0.1 % where halving the step moves it by 5 %: the step reorders every rounding
of the encoder at once, the probe only a few). So when the probe does not explain the
change, :func:`check` runs the scenario a third time, at h / 4. A step error shrinks when
the step does (by 2^p at order p: to half or less); a draw of a noisy figure does not. If
the primary metric's change from h / 2 to h / 4 has the opposite sign of the change from h
to h / 2 and at least :data:`NOISE_RATIO` (1/2) of its size, the figure does not converge
towards anything as the step shrinks, it scatters: the verdict is ``"sensitive"``.
Otherwise it is ``"not converged"``, and the record says whether h / 2 itself is
(``converged_at_half_h``: its change to h / 4 within the tolerance): then the scenario's
figure is the one at h / 2, and ``[simulation] timestep = h / 2`` is the step to run it at.

Over seeds (``seeds`` of :func:`check`, ``veloce run --convergence --convergence-seeds N``):
a figure that is not converged run by run is judged as a noisy figure is, by its mean. The
scenario runs at h and at h / 2 for N seeds (its own and the next N - 1; on the hardware
preset the seed draws the parameter errors, the encoder phase and the sensor noise), and
:func:`seed_judgement` records each seed's change and the change of the seed mean:
``converged_over_seeds`` when every run completed and the seed mean moves less than the
tolerance. A step error moves every seed the same way and so moves the mean; scatter
averages out, to within the seed mean's own standard error (given beside it).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from veloce_mj.engine.scenario import Scenario
from veloce_mj.errors import ScenarioError

if TYPE_CHECKING:
    from collections.abc import Callable

    from veloce_mj.engine.simulation import SimulationResult

#: The metric a convergence check is judged by (Cartesian RMSE, mm).
PRIMARY_METRIC = "rmse_cartesian_mm"

#: Metrics that describe the run rather than its physics: not compared.
NOT_COMPARED = frozenset({"t1_s", "t2_s", "duration_s", "wall_time_s"})

#: Relative change of :data:`PRIMARY_METRIC` under a halved physics step below which a
#: scenario counts as converged (fraction, not percent).
TOLERANCE = 0.02

#: The sensitivity runs' perturbation: added to every actuated joint's viscous friction,
#: N m s/rad (once and twice; a torque change of the order of 1e-8 N m).
SENSITIVITY_PERTURBATION = 1e-9

#: A step change within this factor of the larger sensitivity change is "sensitive".
SENSITIVITY_FACTOR = 2.0

#: The h / 4 run: a change from h / 2 to h / 4 of the opposite sign and at least this
#: fraction of the change from h to h / 2 is scatter, not a step error (which shrinks to
#: 2^-p of it at order p >= 1).
NOISE_RATIO = 0.5


def model_timestep(model_path: str | Path | None = None) -> float:
    """The physics step of an MJCF file.

    Read from ``<option timestep>`` without compiling the model (``veloce scenarios`` lists
    steps without importing MuJoCo); a file that does not set it there (MuJoCo's default
    applies, possibly through an include) is compiled by MuJoCo.

    Parameters
    ----------
    model_path : str or Path or None, optional
        MJCF file (default: the shipped ``models/veloce.xml``).

    Returns
    -------
    float
        The step, s.

    Raises
    ------
    ScenarioError
        The file cannot be read, parsed or compiled.
    """
    if model_path is None:
        from veloce_mj.resources import model_path as shipped

        model_path = shipped()
    try:
        root = ET.parse(model_path).getroot()
    except (OSError, ET.ParseError) as exc:
        raise ScenarioError(f"{model_path}: cannot read the model: {exc}") from None
    option = root.find("option")
    value = option.get("timestep") if option is not None else None
    if value is not None:
        return float(value)
    import mujoco

    try:
        return float(mujoco.MjModel.from_xml_path(str(model_path)).opt.timestep)
    except ValueError as exc:  # MuJoCo's compiler error
        raise ScenarioError(f"{model_path}: cannot read the model: {exc}") from None


def physics_step(scenario: Scenario, default: float) -> float:
    """The physics step a scenario runs at.

    Parameters
    ----------
    scenario : Scenario
        The scenario.
    default : float
        The model's step, s (used when the scenario sets no ``[simulation] timestep``).

    Returns
    -------
    float
        The step, s.
    """
    own = scenario["simulation"]["timestep"]
    return float(own) if own is not None else float(default)


def halved(scenario: Scenario, default: float | None = None) -> Scenario:
    """The same scenario with its physics step halved (control period unchanged).

    Parameters
    ----------
    scenario : Scenario
        The scenario.
    default : float or None, optional
        The model's step, s, used when the scenario sets none (default: the shipped model's,
        :func:`model_timestep`).

    Returns
    -------
    Scenario
        A new scenario with ``simulation.timestep`` = h / 2 (recorded as an override).

    Raises
    ------
    ScenarioError
        The halved step is out of the scenario schema's range.
    """
    h = physics_step(scenario, model_timestep() if default is None else default)
    return scenario.with_overrides({"simulation.timestep": h / 2})


def relative_change(a: float, b: float) -> float:
    """``(b - a) / |a|``: NaN when ``a`` is zero (and ``b`` is not) or either is not finite.

    Parameters
    ----------
    a, b : float
        The figure at h and at h / 2.

    Returns
    -------
    float
        The relative change, a fraction (0.01 is 1 %); 0.0 when both are zero.
    """
    if not (math.isfinite(a) and math.isfinite(b)):
        return math.nan
    if a == 0.0:
        return 0.0 if b == 0.0 else math.nan
    return (b - a) / abs(a)


def _numeric(x: Any) -> bool:
    return isinstance(x, int | float) and not isinstance(x, bool)


def metric_changes(a: Mapping[str, Any], b: Mapping[str, Any]) -> dict[str, float]:
    """The relative change of every numeric metric two runs share.

    Parameters
    ----------
    a, b : mapping
        Metrics of the run at h and at h / 2 (``SimulationResult.metrics()``: names carry
        their units).

    Returns
    -------
    dict of str to float
        Metric name -> ``(b - a) / |a|`` (:func:`relative_change`), in ``a``'s key order;
        keys that either mapping lacks, whose value is not a number, or that describe the
        run rather than its physics (:data:`NOT_COMPARED`), are left out.
    """
    return {
        key: relative_change(float(value), float(b[key]))
        for key, value in a.items()
        if key not in NOT_COMPARED and _numeric(value) and key in b and _numeric(b[key])
    }


def richardson(a: float, b: float, order: int = 1) -> float:
    """Richardson extrapolation to a zero step from figures at h (``a``) and h / 2 (``b``).

    Parameters
    ----------
    a, b : float
        The figure at h and at h / 2.
    order : int, optional
        Order p of the leading error term (1 for MuJoCo's Euler-type integrators).

    Returns
    -------
    float
        ``b + (b - a) / (2**p - 1)``.
    """
    return float(b + (b - a) / (2**order - 1))


def convergence_report(
    scenario: str,
    timestep: float,
    a: Mapping[str, Any],
    b: Mapping[str, Any],
    tolerance: float = TOLERANCE,
    status: tuple[str, str] = ("completed", "completed"),
    sensitivity: float | None = None,
    quarter: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """The record of a convergence check (written as ``convergence.json``).

    Parameters
    ----------
    scenario : str
        The scenario's name.
    timestep : float
        The physics step h of the first run, s.
    a, b : mapping
        Metrics of the run at h and at h / 2.
    tolerance : float, optional
        Largest accepted relative change of :data:`PRIMARY_METRIC` (fraction).
    status : tuple of str, optional
        How the two runs ended (``SimulationResult.status``); a check counts as converged
        only when both completed.
    sensitivity : float or None, optional
        The larger relative change of :data:`PRIMARY_METRIC` under the sensitivity
        perturbations at h (fraction; None: not measured).
    quarter : mapping or None, optional
        Metrics of the run at h / 4 (None: not run), with its ``status``.

    Returns
    -------
    dict
        ``scenario``, ``timestep_s``, ``half_timestep_s``, ``status_at_h``,
        ``status_at_half_h``, ``primary_metric``, ``primary_relative_change_fraction``,
        ``tolerance_fraction``, ``converged``, ``sensitivity_relative_change_fraction``
        (None when not measured), ``quarter_timestep_s``, ``status_at_quarter_h``,
        ``quarter_step_relative_change_fraction`` (the primary metric's change from h / 2
        to h / 4), ``converged_at_half_h`` (that change within the tolerance; the four None
        when the h / 4 run was not needed), ``verdict``
        (:func:`verdict`), and ``metrics``: name ->
        ``{"at_h", "at_half_h", "relative_change_fraction", "richardson"}`` (the figures in
        the metric's own unit, named by its key).
    """
    changes = metric_changes(a, b)
    metrics = {
        key: {
            "at_h": float(a[key]),
            "at_half_h": float(b[key]),
            "relative_change_fraction": change,
            "richardson": richardson(float(a[key]), float(b[key])),
        }
        for key, change in changes.items()
    }
    primary = changes.get(PRIMARY_METRIC, math.nan)
    completed = status == ("completed", "completed")
    converged = bool(abs(primary) < tolerance) and completed
    quarter_change = None
    if quarter is not None:
        completed = completed and quarter.get("status") == "completed"
        quarter_change = relative_change(
            float(b.get(PRIMARY_METRIC, math.nan)), float(quarter.get(PRIMARY_METRIC, math.nan))
        )
    return {
        "scenario": scenario,
        "timestep_s": timestep,
        "half_timestep_s": timestep / 2,
        "status_at_h": status[0],
        "status_at_half_h": status[1],
        "primary_metric": PRIMARY_METRIC,
        "primary_relative_change_fraction": primary,
        "tolerance_fraction": tolerance,
        "converged": converged,
        "sensitivity_relative_change_fraction": sensitivity,
        "quarter_timestep_s": None if quarter is None else timestep / 4,
        "status_at_quarter_h": None if quarter is None else quarter.get("status"),
        "quarter_step_relative_change_fraction": quarter_change,
        "converged_at_half_h": (
            None if quarter_change is None else bool(abs(quarter_change) < tolerance) and completed
        ),
        "verdict": verdict(primary, completed, tolerance, sensitivity, quarter_change),
        "metrics": metrics,
    }


def verdict(
    change: float,
    completed: bool,
    tolerance: float,
    sensitivity: float | None,
    quarter_change: float | None = None,
) -> str:
    """A convergence check's verdict (module docstring).

    Parameters
    ----------
    change : float
        Relative change of the primary metric at h / 2 (fraction).
    completed : bool
        Both runs completed.
    tolerance : float
        Largest accepted change (fraction).
    sensitivity : float or None
        The larger change under the sensitivity perturbations (fraction; None: not measured).
    quarter_change : float or None, optional
        Relative change of the primary metric from h / 2 to h / 4 (fraction; None: not run).

    Returns
    -------
    str
        ``"diverged"``, ``"converged"``, ``"sensitive"`` or ``"not converged"``.
    """
    if not completed:
        return "diverged"
    if abs(change) < tolerance:
        return "converged"
    if sensitivity is not None and abs(change) <= SENSITIVITY_FACTOR * abs(sensitivity):
        return "sensitive"
    if quarter_change is not None and scatters(change, quarter_change):
        return "sensitive"
    return "not converged"


def scatters(change: float, quarter_change: float) -> bool:
    """Whether the changes at h / 2 and at h / 4 scatter rather than converge.

    Parameters
    ----------
    change : float
        Relative change of the primary metric from h to h / 2 (fraction).
    quarter_change : float
        Its relative change from h / 2 to h / 4 (fraction).

    Returns
    -------
    bool
        True when the second change has the opposite sign of the first and at least
        :data:`NOISE_RATIO` of its size (a step error of order p shrinks to 2^-p of it,
        keeping its sign).
    """
    if not (math.isfinite(change) and math.isfinite(quarter_change)):
        return False
    opposite = change * quarter_change < 0.0
    return opposite and abs(quarter_change) >= NOISE_RATIO * abs(change)


def perturbed(scenario: Scenario, times: int = 1) -> Scenario:
    """``scenario`` with every actuated joint's viscous friction raised by ``times`` x
    :data:`SENSITIVITY_PERTURBATION` (the sensitivity runs of :func:`check`).

    Parameters
    ----------
    scenario : Scenario
        The scenario (its ``[plant]`` table with the preset's values filled in).
    times : int, optional
        Multiple of the perturbation.

    Returns
    -------
    Scenario
        The perturbed scenario.
    """
    viscous = float(scenario.data.get("plant", {}).get("viscous_friction", 0.0))
    return scenario.with_overrides(
        {"plant.viscous_friction": viscous + times * SENSITIVITY_PERTURBATION}
    )


def format_report(report: Mapping[str, Any]) -> list[str]:
    """The lines ``veloce run --convergence`` prints: one per metric, then the verdict.

    Parameters
    ----------
    report : mapping
        A record of :func:`convergence_report`.

    Returns
    -------
    list of str
        A header, one line per metric (value at h, at h / 2, relative change in percent),
        and a last line naming the primary metric's change against the tolerance.
    """
    h = report["timestep_s"]
    lines = [
        f"physics step h = {h:g} s -> h/2 = {report['half_timestep_s']:g} s "
        f"({report['scenario']}; runs {report['status_at_h']}, {report['status_at_half_h']})",
        f"  {'metric':28s} {'at h':>14s} {'at h/2':>14s} {'change':>10s}",
    ]
    for key, row in report["metrics"].items():
        change = row["relative_change_fraction"]
        pct = "n/a" if math.isnan(change) else f"{100 * change:+.3f} %"
        lines.append(f"  {key:28s} {row['at_h']:14.6g} {row['at_half_h']:14.6g} {pct:>10s}")
    primary = report["primary_relative_change_fraction"]
    said = report["verdict"]
    shown = "n/a" if math.isnan(primary) else f"{100 * primary:+.3f} %"
    lines.append(
        f"{report['primary_metric']} moves {shown} at h/2 "
        f"(tolerance {100 * report['tolerance_fraction']:g} %): "
        + ("NOT converged" if said == "not converged" else said)
    )
    sens = report.get("sensitivity_relative_change_fraction")
    quarter = report.get("quarter_step_relative_change_fraction")
    if sens is not None:
        lines.append(
            f"  a {SENSITIVITY_PERTURBATION:g} N m s/rad change of the viscous friction moves it "
            f"up to {100 * abs(sens):.3f} % at h"
            + (
                ": the step's change is within the run's own sensitivity; judge this figure "
                "over seeds (--convergence-seeds N, veloce report), not run by run"
                if said == "sensitive" and quarter is None
                else ""
            )
        )
    if quarter is not None:
        lines.append(_quarter_line(report, quarter))
    if report.get("over_seeds"):
        lines.append(_seeds_line(report["over_seeds"]))
    return lines


def _seeds_line(judged: Mapping[str, Any]) -> str:
    """The line of :func:`format_report` on the figure over seeds."""
    seeds = judged["seeds"]
    change = judged["seed_mean_relative_change_fraction"]
    shown = "n/a" if math.isnan(change) else f"{100 * change:+.3f} %"
    said = "converged over seeds" if judged["converged_over_seeds"] else "NOT converged over seeds"
    return (
        f"  over {len(seeds)} seeds ({seeds[0]}-{seeds[-1]}): the seed mean moves {shown} at "
        f"h/2 (standard error {100 * judged['seed_mean_standard_error_fraction']:.2f} %; "
        f"single seeds {100 * judged['mean_relative_change_fraction']:+.2f} % +- "
        f"{100 * judged['sd_relative_change_fraction']:.2f} %): {said}"
    )


def _quarter_line(report: Mapping[str, Any], quarter: float) -> str:
    """The h/4 run's line of :func:`format_report`: its change and what it says."""
    shown = "n/a" if math.isnan(quarter) else f"{100 * quarter:+.3f} %"
    line = f"  at h/4 = {report['quarter_timestep_s']:g} s it moves {shown} from h/2"
    if report["verdict"] == "sensitive":
        return line + (
            ": it scatters as the step shrinks (a step error would shrink, keeping its "
            "sign); judge this figure over seeds (--convergence-seeds N, veloce report), "
            "not run by run"
        )
    if report.get("converged_at_half_h"):
        return line + (
            f": h/2 is converged; run this scenario at timestep = {report['half_timestep_s']:g} s"
        )
    return line


def seed_judgement(
    seeds: Sequence[int],
    at_h: Sequence[float],
    at_half_h: Sequence[float],
    completed: bool,
    tolerance: float = TOLERANCE,
) -> dict[str, Any]:
    """The primary metric's convergence over seeds (module docstring).

    Parameters
    ----------
    seeds : sequence of int
        The seeds, in run order (at least two).
    at_h, at_half_h : sequence of float
        The primary metric of each seed's run at h and at h / 2 (its unit).
    completed : bool
        Every one of these runs completed.
    tolerance : float, optional
        Largest accepted relative change of the seed mean (fraction).

    Returns
    -------
    dict
        ``seeds``, ``at_h``, ``at_half_h``, ``relative_change_fractions`` (each seed's),
        their ``mean_relative_change_fraction`` and ``sd_relative_change_fraction`` (sample
        standard deviation), ``seed_mean_at_h``, ``seed_mean_at_half_h``,
        ``seed_mean_relative_change_fraction``, ``seed_mean_standard_error_fraction`` (the
        standard error of the seed mean at h, relative to it), ``tolerance_fraction`` and
        ``converged_over_seeds``.
    """
    import numpy as np

    if len(seeds) < 2 or not len(seeds) == len(at_h) == len(at_half_h):
        raise ValueError(f"seed_judgement: two or more seeds with a figure each, got {seeds}")
    a, b = np.asarray(at_h, float), np.asarray(at_half_h, float)
    changes = [relative_change(float(x), float(y)) for x, y in zip(a, b, strict=True)]
    change = relative_change(float(a.mean()), float(b.mean()))
    return {
        "seeds": [int(seed) for seed in seeds],
        "at_h": a.tolist(),
        "at_half_h": b.tolist(),
        "relative_change_fractions": changes,
        "mean_relative_change_fraction": float(np.mean(changes)),
        "sd_relative_change_fraction": float(np.std(changes, ddof=1)),
        "seed_mean_at_h": float(a.mean()),
        "seed_mean_at_half_h": float(b.mean()),
        "seed_mean_relative_change_fraction": change,
        "seed_mean_standard_error_fraction": float(a.std(ddof=1) / math.sqrt(len(a)) / a.mean()),
        "tolerance_fraction": tolerance,
        "converged_over_seeds": bool(completed and abs(change) < tolerance),
    }


def check(
    scenario: Scenario,
    first: SimulationResult,
    *,
    model_path: str | Path | None = None,
    cache: bool = True,
    progress: Callable[[float], None] | None = None,
    tolerance: float = TOLERANCE,
    seeds: int = 0,
) -> tuple[dict[str, Any], SimulationResult]:
    """Run ``scenario`` again at half its physics step and compare it with ``first``.

    Parameters
    ----------
    scenario : Scenario
        The scenario ``first`` ran.
    first : SimulationResult
        Its result at the physics step h.
    model_path : str or Path or None, optional
        The MJCF file both runs use (default: the shipped model).
    cache : bool, optional
        Read and fill the on-disk caches (:func:`~veloce_mj.engine.simulation.simulate`).
    progress : callable or None, optional
        The second run's progress (fraction 0..1).
    tolerance : float, optional
        Largest accepted relative change of :data:`PRIMARY_METRIC` (fraction).
    seeds : int, optional
        When 2 or more and the verdict is neither converged nor diverged, judge the figure
        over this many seeds too (the scenario's and the next ones; module docstring).

    Returns
    -------
    report : dict
        :func:`convergence_report` of the two runs, metrics over the scenario's
        ``output.metrics_window``, with ``over_seeds``: :func:`seed_judgement` (None when
        not run).
    second : SimulationResult
        The run at h / 2.

    Raises
    ------
    ScenarioError
        The halved step is out of range.
    """
    from veloce_mj.engine.simulation import simulate

    h = first.timestep or physics_step(scenario, model_timestep(model_path))
    half = scenario.with_overrides({"simulation.timestep": h / 2})
    second = simulate(half, model_path=model_path, progress=progress, cache=cache)
    window = scenario.data.get("output", {}).get("metrics_window")
    status = (first.status, second.status)
    a, b = first.metrics(window), second.metrics(window)
    report = convergence_report(scenario.name, h, a, b, tolerance, status)
    sensitivity = None
    if report["verdict"] == "not converged":  # is it the step, or the run's own sensitivity?
        sensitivity = _sensitivity(scenario, a, window, model_path, cache)
        report = convergence_report(scenario.name, h, a, b, tolerance, status, sensitivity)
    if report["verdict"] == "not converged":  # does the change shrink with the step?
        quarter_run = simulate(
            scenario.with_overrides({"simulation.timestep": h / 4}),
            model_path=model_path,
            cache=cache,
        )
        quarter = {**quarter_run.metrics(window), "status": quarter_run.status}
        report = convergence_report(
            scenario.name, h, a, b, tolerance, status, sensitivity, quarter=quarter
        )
    report["over_seeds"] = None
    if seeds >= 2 and report["verdict"] not in ("converged", "diverged"):
        report["over_seeds"] = _over_seeds(
            scenario, (a, b, status), h, seeds, tolerance, model_path, cache
        )
    return report, second


def _over_seeds(
    scenario: Scenario,
    first: tuple[Mapping[str, Any], Mapping[str, Any], tuple[str, str]],
    h: float,
    seeds: int,
    tolerance: float,
    model_path: str | Path | None,
    cache: bool,
) -> dict[str, Any]:
    """:func:`seed_judgement` of the scenario's seed (``first``: its metrics at h and h / 2
    and the runs' status) and the next ``seeds - 1``, each run at h and at h / 2."""
    from veloce_mj.engine.simulation import simulate

    window = scenario.data.get("output", {}).get("metrics_window")
    base = int(scenario.data.get("seed", 0))
    at_h, at_half = [float(first[0][PRIMARY_METRIC])], [float(first[1][PRIMARY_METRIC])]
    completed = first[2] == ("completed", "completed")
    for seed in range(base + 1, base + seeds):
        for step, figures in ((h, at_h), (h / 2, at_half)):
            run = simulate(
                scenario.with_overrides({"seed": seed, "simulation.timestep": step}),
                model_path=model_path,
                cache=cache,
            )
            completed = completed and run.status == "completed"
            figures.append(float(run.metrics(window).get(PRIMARY_METRIC, math.nan)))
    return seed_judgement(range(base, base + seeds), at_h, at_half, completed, tolerance)


def _sensitivity(
    scenario: Scenario,
    first: Mapping[str, Any],
    window: Any,
    model_path: str | Path | None,
    cache: bool,
) -> float:
    """The larger relative change of the primary metric under the two perturbations."""
    from veloce_mj.engine.simulation import simulate

    changes = []
    for times in (1, 2):
        run = simulate(perturbed(scenario, times), model_path=model_path, cache=cache)
        other = run.metrics(window).get(PRIMARY_METRIC, math.nan)
        changes.append(abs(relative_change(float(first[PRIMARY_METRIC]), float(other))))
    return max(changes)
