"""models/veloce.xml against its sources and against the other engine.

References: the generator output and params.py (masses, lengths), the closed-form geometry of
kinematics.py (site positions), Pinocchio (placements), MuJoCo warnings (stepping).
"""

import mujoco
import numpy as np
import pinocchio as pin
import pytest
from helpers import workspace_poses

from veloce_mj import MODEL_PATH
from veloce_mj.robot import kinematics as k
from veloce_mj.robot import names
from veloce_mj.robot.builder import MODEL_DIR, SCENE_XML, generate
from veloce_mj.robot.check import check_model, pinocchio_site_max_error
from veloce_mj.robot.model import mujoco_to_pinocchio_qpos
from veloce_mj.robot.params import DEFAULT_PARAMS as P

LOOP_TOL = 1e-5  # m, loop-gap target at the default settings (model issue)


def test_shipped_file_is_the_generator_output():
    assert MODEL_PATH.read_text() == generate(), "run python -m veloce_mj.robot.builder"
    assert (MODEL_DIR / "scene.xml").read_text() == SCENE_XML


def test_scene_includes_robot():
    m = mujoco.MjModel.from_xml_path(str(MODEL_DIR / "scene.xml"))
    assert m.nq == 29 and m.ncam == 4  # front, side, top, plate


def test_masses_inertias_lengths_equal_params(vm):
    m = vm.mj
    for n in names.REAR_ARMS:
        b = m.body(n)
        assert b.mass[0] == pytest.approx(P.m_ra, abs=1e-12)
        np.testing.assert_allclose(b.ipos, [P.r_g, 0, 0], atol=1e-12)
        # Inertia about the actuated axis (body y) through the hinge = I_a (Table 2.1).
        assert b.inertia[1] + P.m_ra * P.r_g**2 == pytest.approx(P.I_a, rel=1e-10)
    for n in names.ROD_BODIES:
        b = m.body(n)
        assert b.mass[0] == pytest.approx(P.m_fa / 2, abs=1e-12)
        np.testing.assert_allclose(sorted(b.inertia), sorted(P.rod_inertia), rtol=1e-10)
    assert m.body(names.LOWER_PLATE).mass[0] + m.body(names.UPPER_PLATE).mass[0] == pytest.approx(
        P.m_tp, abs=1e-12
    )
    assert m.body(names.SCREW).mass[0] == pytest.approx(P.m_s, abs=1e-12)
    assert m.body(names.SCREW).inertia[2] == pytest.approx(P.I_s, rel=1e-10)
    d = vm.make_data()
    np.testing.assert_allclose(
        d.site_xpos[m.site("B1").id] - d.xpos[m.body("rear_arm1").id],
        P.L * np.array([np.cos(d.qpos[vm.ids.qpos_q[0]]), 0, np.sin(d.qpos[vm.ids.qpos_q[0]])]),
        atol=1e-12,
    )
    rod = m.body("rod1a")
    np.testing.assert_allclose(np.linalg.norm(m.site("rod1a_end").pos), P.l, atol=1e-12)
    assert rod.pos[0] == pytest.approx(P.L) and abs(rod.pos[1]) == pytest.approx(P.w / 2)
    np.testing.assert_allclose(m.body("rear_arm2").pos, [0, P.R, 0], atol=1e-12)
    assert m.eq(names.HELICAL_EQUALITY).data[1] == pytest.approx(np.pi / P.p, rel=1e-11)
    np.testing.assert_allclose(m.actuator_ctrlrange, [[-P.torque_limit, P.torque_limit]] * 4)


def test_home_keyframe_closes_loops(vm):
    d = vm.make_data()
    assert d.nefc == 25
    assert np.max(np.abs(d.efc_pos)) < 1e-9  # m
    assert vm.loop_gap(d) < 1e-9
    np.testing.assert_allclose(vm.pose(d), k.HOME_POSE, atol=1e-12)


@pytest.mark.parametrize("X", workspace_poses(5, seed=11))
def test_sites_equal_closed_form_geometry(vm, X):
    d = vm.make_data(X)
    q = k.ik(X)
    B, C = k.points_B(q), k.points_C(X)
    for n, i in enumerate(names.CHAINS):
        np.testing.assert_allclose(d.site_xpos[vm.mj.site(f"B{i}").id], B[n], atol=1e-12)
        np.testing.assert_allclose(d.site_xpos[vm.mj.site(f"C{i}").id], C[n], atol=1e-12)
    np.testing.assert_allclose(d.site_xpos[vm.ids.end_effector_site], X[:3], atol=1e-12)
    assert vm.loop_gap(d) < 1e-11
    np.testing.assert_allclose(d.qpos[vm.ids.qpos_q], q, atol=0)


@pytest.mark.parametrize("X", workspace_poses(4, seed=12))
def test_pinocchio_placements_equal_mujoco(vm, X):
    d = vm.make_data(X)
    assert pinocchio_site_max_error(vm, d) < 1e-9  # m
    pm, _ = vm.pinocchio
    pd = pm.createData()
    pin.framesForwardKinematics(pm, pd, mujoco_to_pinocchio_qpos(d.qpos, vm.ids.qpos_ball))
    for body in (names.LOWER_PLATE, names.UPPER_PLATE, names.SCREW, "rod3b"):
        R_pin = pd.oMf[pm.getFrameId(body)].rotation
        np.testing.assert_allclose(R_pin, d.xmat[vm.mj.body(body).id].reshape(3, 3), atol=1e-12)


def test_helical_coupling_in_both_engines(vm):
    X = np.array([0.02, -0.03, -0.64, 0.015])
    d = vm.make_data(X)
    alpha = np.pi / P.p * X[3]
    R = d.xmat[vm.ids.screw_body].reshape(3, 3)
    assert np.arctan2(R[1, 0], R[0, 0]) == pytest.approx(alpha, abs=1e-12)
    pm, _ = vm.pinocchio
    pd = pm.createData()
    pin.framesForwardKinematics(pm, pd, mujoco_to_pinocchio_qpos(d.qpos, vm.ids.qpos_ball))
    Rp = pd.oMf[pm.getFrameId(names.SCREW)].rotation
    assert np.arctan2(Rp[1, 0], Rp[0, 0]) == pytest.approx(alpha, abs=1e-12)


def test_stepping_under_random_torques_no_warning_no_gap(vm):
    m = vm.mj
    d = vm.make_data()
    rng = np.random.default_rng(0)
    q0 = d.qpos[vm.ids.qpos_q].copy()
    worst_gap = worst_hel = 0.0
    for step in range(int(round(1.0 / m.opt.timestep))):
        if step % 20 == 0:
            noise = rng.uniform(-3.0, 3.0, 4)  # N m, bounded random torque
        q, qd = d.qpos[vm.ids.qpos_q], d.qvel[vm.ids.dof_q]
        d.ctrl[vm.ids.actuators] = 200 * (q0 - q) - 2 * qd + noise
        mujoco.mj_step(m, d)
        worst_gap = max(worst_gap, vm.loop_gap(d))
        worst_hel = max(worst_hel, vm.helical_error(d))
    assert all(w.number == 0 for w in d.warning)
    assert np.all(np.isfinite(d.qpos))
    assert worst_gap < LOOP_TOL
    assert worst_hel < 1e-6  # rad
    assert np.degrees(vm.plate_tilt(d)) < 1e-3


def test_model_check_reports_no_problem():
    report = check_model()
    assert report["problems"] == []
    assert report["mujoco_nq_nv"] == [29, 28] == report["pinocchio_nq_nv"]


def test_a_model_read_again_is_an_independent_copy_and_an_edited_file_is_read_anew(tmp_path):
    """A command checks its run and then runs it: the second VeloceModel of one file is a
    copy of the first compile (every array equal to a fresh compile's), not the same
    object (a run's payload change stays in its own model); an edited file is compiled
    again."""
    import shutil

    import mujoco

    from veloce_mj.resources import model_path
    from veloce_mj.robot.model import VeloceModel

    file = tmp_path / "veloce.xml"
    shutil.copy(model_path(), file)
    first, second = VeloceModel(file), VeloceModel(file)
    fresh = mujoco.MjModel.from_xml_path(str(file))
    assert first.mj is not second.mj
    for name in ("body_mass", "body_inertia", "eq_data", "jnt_range", "qpos0", "geom_size"):
        np.testing.assert_array_equal(getattr(second.mj, name), getattr(fresh, name))
    second.mj.body_mass[1] += 1.0
    assert VeloceModel(file).mj.body_mass[1] == first.mj.body_mass[1] == fresh.body_mass[1]
    heavier = file.read_text().replace('gravity="0 0 -9.81"', 'gravity="0 0 -19.62"', 1)
    file.write_text(heavier)
    assert VeloceModel(file).mj.opt.gravity[2] == pytest.approx(-19.62)
    from veloce_mj.robot import model

    for index in range(model._MODELS_KEPT + 2):  # many files read: the last few are kept
        shutil.copy(model_path(), tmp_path / f"copy{index}.xml")
        VeloceModel(tmp_path / f"copy{index}.xml")
    assert len(model._MODELS) == model._MODELS_KEPT
    assert str((tmp_path / f"copy{model._MODELS_KEPT + 1}.xml").resolve()) in model._MODELS
    oldest, next_oldest = (tmp_path / "copy2.xml").resolve(), (tmp_path / "copy3.xml").resolve()
    assert list(model._MODELS)[:2] == [str(oldest), str(next_oldest)]
    VeloceModel(oldest)  # read again: the least recently read is now the next one
    shutil.copy(model_path(), tmp_path / "new.xml")
    VeloceModel(tmp_path / "new.xml")
    assert str(oldest) in model._MODELS and str(next_oldest) not in model._MODELS
