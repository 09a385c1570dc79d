"""Cost of the Pinocchio feed-forward precompute (dynamics issue: < 2 s for 10.5 s at 1 kHz).

The Appendix 6 trajectory (T = 0.5 s, 10.5 s) sampled at 1 kHz has 10501 samples; the engine
precomputes Gamma_ff = M q_ddot_d + C q_dot_d + G once per run with
:meth:`veloce_mj.dynamics.PinocchioDynamics.feedforward` (one Jacobian pass, one classical
acceleration + rnea pass per sample, batched QR solves). The model load and the trajectory
generation are timed separately; the figure of merit is the best of ``repeats`` runs.

Run: ``python benchmarks/bench_feedforward.py`` (a few seconds). ``bench_feedforward()``
returns the numbers as a dict (for ``veloce bench``).
"""

from __future__ import annotations

import json
import time

import numpy as np

#: Required total precompute time, s.
LIMIT_S = 2.0


def bench_feedforward(period: float = 0.5, dt: float = 1e-3, repeats: int = 3) -> dict:
    """Time the Pinocchio feed-forward over the Appendix 6 trajectory.

    Parameters
    ----------
    period
        time per move, s.
    dt
        sample period, s (1 kHz: 1e-3).
    repeats
        timed runs (the minimum is reported).

    Returns
    -------
    dict
        Keys ``samples``, ``total_s`` (best), ``per_sample_us``, ``runs_s``,
        ``load_s`` (model construction), ``trajectory_s``, ``limit_s``, ``ok``,
        ``analytical_total_s`` (the corrected analytical model, for scale) and
        ``max_abs_torque_Nm``.
    """
    from veloce_mj.dynamics import AnalyticalDynamics, PinocchioDynamics
    from veloce_mj.trajectory import named_trajectory

    start = time.perf_counter()
    traj = named_trajectory("appendix6", period, dt)
    trajectory_s = time.perf_counter() - start
    start = time.perf_counter()
    dyn = PinocchioDynamics()
    load_s = time.perf_counter() - start
    runs = []
    for _ in range(max(1, repeats)):
        start = time.perf_counter()
        tau = dyn.feedforward(traj)
        runs.append(time.perf_counter() - start)
    start = time.perf_counter()
    AnalyticalDynamics().feedforward(traj)
    analytical_s = time.perf_counter() - start
    best = min(runs)
    n = len(traj.t)
    return {
        "samples": n,
        "duration_s": float(traj.t[-1]),
        "total_s": best,
        "per_sample_us": 1e6 * best / n,
        "runs_s": runs,
        "load_s": load_s,
        "trajectory_s": trajectory_s,
        "limit_s": LIMIT_S,
        "ok": bool(best < LIMIT_S),
        "analytical_total_s": analytical_s,
        "max_abs_torque_Nm": float(np.abs(tau).max()),
    }


if __name__ == "__main__":
    print(json.dumps(bench_feedforward(), indent=2))
