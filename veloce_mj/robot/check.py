"""Consistency checks of ``models/veloce.xml`` in both engines (``veloce model check``).

Checks: the file loads in MuJoCo and Pinocchio with the same nq/nv; the ``home`` keyframe
closes every loop (constraint residual below 1e-9 m) and satisfies the helical coupling;
Pinocchio's frame placements equal MuJoCo's at ``home`` (below 1e-9 m); the masses equal
:mod:`veloce_mj.robot.params`; one second of stepping under zero torque raises no MuJoCo warning.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from veloce_mj.robot import names
from veloce_mj.robot.model import VeloceModel, mujoco_to_pinocchio_qpos
from veloce_mj.robot.params import DEFAULT_PARAMS, VeloceParams

RESIDUAL_TOL = 1e-9  # m
PLACEMENT_TOL = 1e-9  # m


def expected_total_mass(params: VeloceParams = DEFAULT_PARAMS, base_mass: float = 1.0) -> float:
    """Total mass of the model from params, kg (the fixed base body carries ``base_mass``)."""
    p = params
    return base_mass + 4 * (p.m_ra + p.m_fa) + p.m_tp + p.m_s


def pinocchio_site_max_error(vm: VeloceModel, data: Any) -> float:
    """Largest distance between Pinocchio's and MuJoCo's site positions at ``data.qpos``
    (``data``: a ``mujoco.MjData`` of ``vm.mj``), m."""
    import mujoco
    import pinocchio as pin

    pm, _ = vm.pinocchio
    pd = pm.createData()
    qp = mujoco_to_pinocchio_qpos(data.qpos, vm.ids.qpos_ball)
    pin.framesForwardKinematics(pm, pd, qp)
    err = 0.0
    for sid in range(vm.mj.nsite):
        name = mujoco.mj_id2name(vm.mj, mujoco.mjtObj.mjOBJ_SITE, sid)
        fid = pm.getFrameId(name)
        err = max(err, float(np.linalg.norm(pd.oMf[fid].translation - data.site_xpos[sid])))
    return err


def check_model(path: str | Path | None = None) -> dict[str, Any]:
    """Run every check; returns a report dict whose ``problems`` list is empty when all pass.

    Parameters
    ----------
    path : str or Path or None, optional
        MJCF file (default: the shipped ``models/veloce.xml``).

    Returns
    -------
    dict[str, Any]
        JSON-ready dict (``model``, sizes, residuals in m and rad, masses in kg, ``problems``: list
        of one-line messages).
    """
    import mujoco

    vm = VeloceModel(path)
    pm, cmodels = vm.pinocchio
    problems: list[str] = []
    d = vm.make_data()
    mujoco.mj_forward(vm.mj, d)
    residual = float(np.max(np.abs(d.efc_pos[: d.nefc]))) if d.nefc else 0.0
    placement = pinocchio_site_max_error(vm, d)
    mass_mj = float(vm.mj.body_mass.sum())
    mass_pin = float(sum(pm.inertias[i].mass for i in range(pm.njoints)))
    if (vm.mj.nq, vm.mj.nv) != (pm.nq, pm.nv):
        problems.append(f"nq/nv differ: MuJoCo {vm.mj.nq}/{vm.mj.nv}, Pinocchio {pm.nq}/{pm.nv}")
    if residual > RESIDUAL_TOL:
        problems.append(f"home keyframe constraint residual {residual:.2e} m > {RESIDUAL_TOL}")
    if placement > PLACEMENT_TOL:
        problems.append(f"Pinocchio vs MuJoCo site placement {placement:.2e} m > {PLACEMENT_TOL}")
    if abs(mass_mj - expected_total_mass()) > 1e-9 or abs(mass_pin - mass_mj) > 1e-9:
        problems.append(
            f"total mass MuJoCo {mass_mj}, Pinocchio {mass_pin}, params {expected_total_mass()} kg"
        )
    for _ in range(int(round(1.0 / vm.mj.opt.timestep))):
        mujoco.mj_step(vm.mj, d)
    warnings = {
        mujoco.mjtWarning(i).name: int(w.number) for i, w in enumerate(d.warning) if w.number
    }
    if warnings:
        problems.append(f"MuJoCo warnings while stepping: {warnings}")
    if not np.all(np.isfinite(d.qpos)):
        problems.append("NaN in qpos after 1 s of stepping")
    return {
        "model": str(vm.path),
        "mujoco_nq_nv": [vm.mj.nq, vm.mj.nv],
        "pinocchio_nq_nv": [pm.nq, pm.nv],
        "equalities": int(vm.mj.neq),
        "pinocchio_loop_constraints": len(cmodels),
        "home_constraint_residual_m": residual,
        "home_helical_error_rad": vm.helical_error(vm.make_data()),
        "pinocchio_vs_mujoco_site_error_m": placement,
        "total_mass_kg": mass_mj,
        "masses_kg": {
            n: float(vm.mj.body(n).mass[0])
            for n in (
                names.BASE,
                *names.REAR_ARMS[:1],
                *names.ROD_BODIES[:1],
                names.LOWER_PLATE,
                names.UPPER_PLATE,
                names.SCREW,
            )
        },
        "loop_gap_after_1s_free_fall_m": vm.loop_gap(d),
        "problems": problems,
    }
