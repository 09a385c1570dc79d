"""Constraint-settings study behind ``models/veloce.xml``'s defaults (model issue).

A fast move (0.3 m in 0.2 s along x, then the full s range -0.02 -> 0.02 m in 0.2 s; quintic
profiles, peak accelerations ~ 14 m/s^2) is tracked by a stiff joint PD with gravity-free
feed-forward-less control (Kp 3000 N m/rad, Kd 60 N m s/rad, so the constraint forces see
realistic accelerations). For each setting the study reports the worst loop gap (m), helical
coupling error (rad), plate tilt (deg) and the cost of one mj_step (us).

Run: ``python benchmarks/bench_constraints.py`` (about a minute).
"""

from __future__ import annotations

import itertools
import math
import time

import mujoco
import numpy as np

from veloce_mj.robot.builder import ModelSettings, generate
from veloce_mj.robot.kinematics import ik
from veloce_mj.robot.model import VeloceModel


def _quintic(tau):
    tau = np.clip(tau, 0.0, 1.0)
    return 10 * tau**3 - 15 * tau**4 + 6 * tau**5


def fast_move(t: np.ndarray) -> np.ndarray:
    """Pose (n, 4) of the study's move: x -0.15 -> 0.15 m in 0.2 s, then s -0.02 -> 0.02 m."""
    X = np.zeros((len(t), 4))
    X[:, 0] = -0.15 + 0.3 * _quintic((t - 0.05) / 0.2)
    X[:, 2] = -0.65
    X[:, 3] = -0.02 + 0.04 * _quintic((t - 0.3) / 0.2)
    return X


def run_setting(settings: ModelSettings, duration: float = 0.6) -> dict:
    vm = VeloceModel(xml=generate(settings=settings))
    m = vm.mj
    steps = int(round(duration / m.opt.timestep))
    t = np.arange(steps + 1) * m.opt.timestep
    q_d = ik(fast_move(t))
    q_dot_d = np.gradient(q_d, m.opt.timestep, axis=0)
    d = vm.make_data(fast_move(t[:1])[0])
    ids = vm.ids
    gap = hel = tilt = 0.0
    warnings = 0
    start = time.perf_counter()
    for k in range(steps):
        q = d.qpos[ids.qpos_q]
        qd = d.qvel[ids.dof_q]
        d.ctrl[ids.actuators] = np.clip(3000 * (q_d[k] - q) + 60 * (q_dot_d[k] - qd), -127, 127)
        mujoco.mj_step(m, d)
        gap = max(gap, vm.loop_gap(d))
        hel = max(hel, vm.helical_error(d))
        tilt = max(tilt, vm.plate_tilt(d))
    elapsed = time.perf_counter() - start
    warnings = int(sum(w.number for w in d.warning))
    return {
        "loop_gap_m": gap,
        "helical_rad": hel,
        "tilt_deg": math.degrees(tilt),
        "us_per_step_incl_python": 1e6 * elapsed / steps,
        "warnings": warnings,
    }


def main() -> None:
    rows = []
    for dt, tc_mult, imp in itertools.product((1e-3, 5e-4, 2e-4), (2, 4), (0.99, 0.9999)):
        s = ModelSettings(timestep=dt, timeconst=tc_mult * dt, impedance=imp)
        r = run_setting(s)
        rows.append((dt, tc_mult, imp, r))
        print(
            f"dt={dt:.0e} timeconst={tc_mult}*dt solimp={imp}: gap {r['loop_gap_m']:.2e} m, "
            f"helical {r['helical_rad']:.2e} rad, tilt {r['tilt_deg']:.2e} deg, "
            f"{r['us_per_step_incl_python']:.1f} us/step, warnings {r['warnings']}"
        )


if __name__ == "__main__":
    main()
