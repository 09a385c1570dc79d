"""Thesis model vs multibody dynamics along a trajectory (``veloce dynamics compare``).

Along a trajectory (default: Appendix 6, T = 0.5 s, sampled at the model's physics step) the
four models (``thesis``, ``corrected``: eqs. 2.12-2.21 as printed / corrected; ``pinocchio``,
``mujoco``: the closed-chain multibody projections) are evaluated and compared pairwise
(thesis vs Pinocchio, corrected vs Pinocchio, Pinocchio vs MuJoCo):

* M: relative Frobenius difference ||M_a - M_b||_F / ||M_b||_F per sample; max and mean;
* G: absolute difference max |G_a - G_b| (N m, over samples and joints) and relative
  max_t ||G_a - G_b||_2 / ||G_b||_2 (G never vanishes: the rear arms' weight);
* inverse-dynamics torque Gamma = M q_ddot + C q_dot + G: absolute max (N m) and relative
  RMS(Gamma_a - Gamma_b) / RMS(Gamma_b) over the run (a per-sample ratio is meaningless where
  Gamma crosses zero).

Forward check: each model's feed-forward torque plus the thesis PD (Kp 600 N m/rad,
Kd 4 N m s/rad; ``Gamma = Gamma_ff + Kp (q_d - q) + Kd (q_dot_d - q_dot)``) drives the MuJoCo
model from rest at X_d(0), one control update per physics step (``mj_step1``: measure at
t_k; set ``ctrl``; ``mj_step``, the model's RK4 with ``ctrl`` held), and the Cartesian
tracking RMSE (mm, eq. 24 with the definitions of :mod:`veloce_mj.metrics`) is reported,
with a PD-only run (``none``) as the baseline. This stepping loop is deliberately minimal
(the full engine is :mod:`veloce_mj.engine.simulation`); it never calls Pinocchio: the
feed-forward is precomputed.

Outputs (:func:`write_report`): ``comparison.md`` (tables), ``torque.png`` (torque per joint
over time, all models), ``torque_difference.png`` (each model minus Pinocchio),
``comparison.json``.

Progress: :func:`compare` reports each finished stage (one model evaluated, one forward run)
to an optional callback, ``progress(done, total, stage)``; the CLI shows it on stderr.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from veloce_mj import metrics
from veloce_mj.errors import DivergenceError, OutputError, ParameterError
from veloce_mj.robot.params import DEFAULT_PARAMS, VeloceParams

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from veloce_mj.dynamics.base import Dynamics
    from veloce_mj.robot.model import VeloceModel
    from veloce_mj.trajectory import Trajectory

#: A float64 array (shapes and units in each docstring).
FloatArray = npt.NDArray[np.float64]
#: Progress callback of :func:`compare`: (stages done, total stages, the stage just done).
Progress = Callable[[int, int, str], None]

#: Models compared, in report order.
MODELS = ("thesis", "corrected", "pinocchio", "mujoco")
#: (model, reference) pairs of the comparison table.
PAIRS = (("thesis", "pinocchio"), ("corrected", "pinocchio"), ("pinocchio", "mujoco"))
#: Thesis PD gains (section 5.6): Kp in N m/rad, Kd in N m s/rad.
KP, KD = 600.0, 4.0


@dataclass
class Comparison:
    """Result of :func:`compare`.

    Attributes
    ----------
    summary : dict[str, Any]
        JSON-ready dict (trajectory, pairs, forward, timing).
    t : FloatArray
        (n,) sample times, s.
    torque : dict[str, FloatArray]
        Model name -> (n, 4) inverse-dynamics torque, N m.
    M : dict[str, FloatArray]
        Model name -> (n, 4, 4) mass matrices, kg m^2.
    G : dict[str, FloatArray]
        Model name -> (n, 4) gravity torques, N m.
    """

    summary: dict[str, Any]
    t: FloatArray
    torque: dict[str, FloatArray] = field(default_factory=dict)
    M: dict[str, FloatArray] = field(default_factory=dict)
    G: dict[str, FloatArray] = field(default_factory=dict)


def pair_metrics(
    M_a: FloatArray,
    G_a: FloatArray,
    tau_a: FloatArray,
    M_b: FloatArray,
    G_b: FloatArray,
    tau_b: FloatArray,
) -> dict[str, float]:
    """Differences of model a against reference b (arrays (n, 4, 4), (n, 4), (n, 4))."""
    dM = np.linalg.norm(M_a - M_b, axis=(1, 2)) / np.linalg.norm(M_b, axis=(1, 2))
    dG = np.abs(G_a - G_b)
    dGrel = np.linalg.norm(G_a - G_b, axis=1) / np.linalg.norm(G_b, axis=1)
    dtau = tau_a - tau_b
    return {
        "M_rel_frobenius_max": float(dM.max()),
        "M_rel_frobenius_mean": float(dM.mean()),
        "G_abs_max_Nm": float(dG.max()),
        "G_rel_max": float(dGrel.max()),
        "torque_abs_max_Nm": float(np.abs(dtau).max()),
        "torque_rel_rms": float(np.sqrt(np.mean(dtau**2)) / np.sqrt(np.mean(tau_b**2))),
    }


def track(
    vm: VeloceModel,
    trajectory: Trajectory,
    tau_ff: npt.ArrayLike,
    kp: float = KP,
    kd: float = KD,
) -> dict[str, float]:
    """Drive the MuJoCo model along ``trajectory`` with feed-forward + PD; tracking metrics.

    Parameters
    ----------
    vm : VeloceModel
        A :class:`~veloce_mj.robot.model.VeloceModel` (its ``mj`` is stepped in a fresh data).
    trajectory : Trajectory
        Desired trajectory sampled at the model's timestep (one control update per physics step).
    tau_ff : array_like
        (n, 4) feed-forward torque, N m (zeros for PD only).
    kp, kd : float, optional
        PD gains, N m/rad and N m s/rad.

    Returns
    -------
    dict[str, float]
        :func:`veloce_mj.metrics.tracking_metrics` of the run (``rmse_cartesian_mm``, ...).

    Raises
    ------
    ParameterError
        The trajectory is not sampled at the model timestep.
    DivergenceError
        The state became non-finite.
    """
    import mujoco

    from veloce_mj.robot.model import control_point_calls

    m = vm.mj
    dt = float(m.opt.timestep)
    t = trajectory.t
    if len(t) > 1 and abs(trajectory.dt - dt) > 1e-12:
        raise ParameterError(
            f"trajectory dt {trajectory.dt} s differs from the model timestep {dt} s"
        )
    ff = np.asarray(tau_ff, dtype=float)
    n = len(t)
    ids = vm.ids
    qa, da, act = ids.qpos_q, ids.dof_q, ids.actuators
    q_d, qd_d = trajectory.q, trajectory.q_dot
    q_meas = np.empty((n, 4))
    X_meas = np.empty((n, 4))
    torque = np.empty((n, 4))
    d = vm.make_data(trajectory.X[0])
    # mj_kinematics + mj_step under RK4 (ctrl held over its stages), or mj_step1 + mj_step2
    first, step = (getattr(mujoco, name) for name in control_point_calls(m))
    for k in range(n):
        first(m, d)  # the positions and velocities at t_k, the end effector's site
        q = d.qpos[qa]
        qd = d.qvel[da]
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(qd))):
            raise DivergenceError(float(t[k]), "non-finite joint state in the forward check")
        q_meas[k] = q
        X_meas[k, :3] = d.site_xpos[ids.end_effector_site]
        X_meas[k, 3] = d.qpos[ids.qpos_s]
        u = ff[k] + kp * (q_d[k] - q) + kd * (qd_d[k] - qd)
        d.ctrl[act] = u
        step(m, d)  # actuation (ctrlrange clamp), constraints, integration
        torque[k] = d.actuator_force[act]
    out = metrics.tracking_metrics(t, q_meas, q_d, X_meas, trajectory.X, torque)
    out["loop_gap_end_m"] = float(vm.loop_gap(d))
    return out


def compare(
    trajectory: str = "appendix6",
    period: float = 0.5,
    duration: float | None = None,
    forward: bool = True,
    model_path: str | Path | None = None,
    params: VeloceParams = DEFAULT_PARAMS,
    models: Mapping[str, Dynamics] | None = None,
    progress: Progress | None = None,
) -> Comparison:
    """Compare the dynamic models along a named trajectory.

    Parameters
    ----------
    trajectory : str, optional
        Name of a shipped trajectory (:data:`veloce_mj.trajectory.NAMED_POINTS`).
    period : float, optional
        Time per move T, s.
    duration : float or None, optional
        Total duration, s (default: the whole sequence).
    forward : bool, optional
        Also run the MuJoCo forward check (feed-forward + PD per model).
    model_path : str or Path or None, optional
        MJCF file (default: the shipped model).
    params : VeloceParams, optional
        Robot parameters.
    models : Mapping[str, Dynamics] or None, optional
        dict name -> :class:`~veloce_mj.dynamics.base.Dynamics` to reuse (defaults are built for the
        missing ones).
    progress : Progress or None, optional
        Called as ``progress(0, total, "")`` when the work starts, then as ``progress(done, total,
        stage)`` after each model's evaluation and each forward run (``total`` = 4 models + 5
        forward runs, or 4 without ``forward``).

    Returns
    -------
    Comparison
        :class:`Comparison`.
    """
    from veloce_mj.dynamics import make_dynamics
    from veloce_mj.robot.model import VeloceModel
    from veloce_mj.trajectory import named_trajectory

    vm = VeloceModel(model_path, params)
    dt = float(vm.mj.opt.timestep)
    traj = named_trajectory(trajectory, period, dt, duration, params)
    dyns = dict(models or {})
    for name in MODELS:
        if name not in dyns:
            dyns[name] = make_dynamics(name, model_path, params)
    total = len(MODELS) + (1 + len(MODELS) if forward else 0)
    done = 0
    if progress is not None:
        progress(0, total, "")

    def stage(what: str) -> None:
        nonlocal done
        done += 1
        if progress is not None:
            progress(done, total, what)

    result = Comparison(summary={}, t=traj.t)
    timing = {}
    for name in MODELS:
        dyn = dyns[name]
        start = time.perf_counter()
        result.M[name], result.G[name], result.torque[name] = dyn.terms_batch(
            traj.q, traj.q_dot, traj.q_ddot, traj.X
        )
        timing[name] = time.perf_counter() - start
        stage(f"{name} evaluated")
    pairs = {}
    for a, b in PAIRS:
        pairs[f"{a}_vs_{b}"] = pair_metrics(
            result.M[a], result.G[a], result.torque[a], result.M[b], result.G[b], result.torque[b]
        )
    fwd = {}
    if forward:
        fwd["none"] = track(vm, traj, np.zeros_like(traj.q))
        stage("forward check: PD only")
        for name in MODELS:
            fwd[name] = track(vm, traj, result.torque[name])
            stage(f"forward check: {name}")
    result.summary = {
        "trajectory": {
            "name": trajectory,
            "period_s": float(period),
            "dt_s": dt,
            "samples": len(traj.t),
            "duration_s": float(traj.t[-1]),
        },
        "pairs": pairs,
        "forward": {
            k: {
                "rmse_cartesian_mm": v["rmse_cartesian_mm"],
                "max_error_cartesian_mm": v["max_error_cartesian_mm"],
                "rmse_joint_deg": v["rmse_joint_deg"],
                "max_torque_Nm": v["max_torque_nm"],
            }
            for k, v in fwd.items()
        },
        "gains": {"kp_Nm_per_rad": KP, "kd_Nms_per_rad": KD},
        "max_abs_torque_Nm": {k: float(np.abs(v).max()) for k, v in result.torque.items()},
        "evaluation_time_s": timing,
    }
    return result


def markdown(summary: Mapping[str, Any]) -> str:
    """The comparison tables as Markdown."""
    tr = summary["trajectory"]
    lines = [
        f"# Dynamics comparison: {tr['name']}, T = {tr['period_s']} s, "
        f"{tr['samples']} samples at {tr['dt_s'] * 1e3:g} ms",
        "",
        "| pair | M rel. Frobenius max | M rel. mean | G abs max (N m) | G rel max | "
        "torque abs max (N m) | torque rel RMS |",
        "|---|---|---|---|---|---|---|",
    ]
    for pair, v in summary["pairs"].items():
        lines.append(
            f"| {pair.replace('_vs_', ' vs ')} | {v['M_rel_frobenius_max']:.3e} | "
            f"{v['M_rel_frobenius_mean']:.3e} | {v['G_abs_max_Nm']:.3e} | "
            f"{v['G_rel_max']:.3e} | {v['torque_abs_max_Nm']:.3e} | "
            f"{v['torque_rel_rms']:.3e} |"
        )
    if summary["forward"]:
        g = summary["gains"]
        lines += [
            "",
            "Forward check: MuJoCo driven by feed-forward + PD "
            f"(Kp {g['kp_Nm_per_rad']:g}, Kd {g['kd_Nms_per_rad']:g}), one update per "
            "physics step.",
            "",
            "| feed-forward | Cartesian RMSE (mm) | max Cartesian error (mm) | "
            "joint RMSE (deg) | max torque (N m) |",
            "|---|---|---|---|---|",
        ]
        for name, v in summary["forward"].items():
            lines.append(
                f"| {name} | {v['rmse_cartesian_mm']:.4f} | "
                f"{v['max_error_cartesian_mm']:.4f} | {v['rmse_joint_deg']:.5f} | "
                f"{v['max_torque_Nm']:.3f} |"
            )
    return "\n".join(lines) + "\n"


def _torque_figure(
    t: FloatArray, curves: Mapping[str, FloatArray], ylabel: str, title: str
) -> Figure:
    """Four stacked panels (one per joint) of ``curves`` name -> (n, 4) over t (n,), s."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(10, 8), layout="constrained")
    axes = fig.subplots(4, 1, sharex=True)
    styles = {"thesis": "-", "corrected": "-", "pinocchio": "-", "mujoco": "--"}
    for j, ax in enumerate(axes):
        for name, tau in curves.items():
            ax.plot(t, tau[:, j], styles.get(name, "-"), lw=1.0, label=name)
        ax.set_ylabel(f"{ylabel} {j + 1}")
        ax.grid(True, alpha=0.3)
    axes[0].legend(loc="upper right", ncols=len(curves))
    axes[0].set_title(title)
    axes[-1].set_xlabel("t (s)")
    return fig


def write_report(result: Comparison, out_dir: str | Path) -> dict[str, str]:
    """Write ``comparison.md``, ``comparison.json``, ``torque.png``, ``torque_difference.png``.

    Returns
    -------
    dict[str, str]
        dict of file kind -> path (str).

    Raises
    ------
    OutputError
        The folder cannot be created or written.
    """
    out = Path(out_dir)
    try:
        out.mkdir(parents=True, exist_ok=True)
        paths = {
            "markdown": out / "comparison.md",
            "json": out / "comparison.json",
            "torque_png": out / "torque.png",
            "torque_difference_png": out / "torque_difference.png",
        }
        paths["markdown"].write_text(markdown(result.summary))
        tr = result.summary["trajectory"]
        fig = _torque_figure(
            result.t,
            result.torque,
            "torque (N m), joint",
            f"Inverse-dynamics torque along {tr['name']} (T = {tr['period_s']} s)",
        )
        fig.savefig(paths["torque_png"], dpi=110)
        ref = result.torque["pinocchio"]
        diffs = {k: v - ref for k, v in result.torque.items() if k != "pinocchio"}
        fig = _torque_figure(
            result.t,
            diffs,
            "torque - Pinocchio (N m), joint",
            "Torque difference to the Pinocchio multibody model",
        )
        fig.savefig(paths["torque_difference_png"], dpi=110)
        summary = dict(result.summary, files={k: str(v) for k, v in paths.items()})
        paths["json"].write_text(json.dumps(summary, indent=2))
    except OSError as exc:
        raise OutputError(f"cannot write the comparison to {out}: {exc}") from None
    return {k: str(v) for k, v in paths.items()}
