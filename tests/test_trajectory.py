"""Trajectories: the corrected quintic (closed forms), analytic joint rates (finite
differences), the Appendix 6 anomalies, reachability errors naming the point."""

import numpy as np
import pytest

from veloce_mj.errors import UnreachablePoseError, VeloceError
from veloce_mj.robot import kinematics as k
from veloce_mj.trajectory import APPENDIX6_POINTS, named_trajectory, point_to_point, quintic


def test_quintic_rest_to_rest_closed_form():
    r, dr, ddr = quintic(np.array([0.0, 0.5, 1.0]))
    np.testing.assert_allclose(r, [0, 0.5, 1], atol=1e-15)  # printed eq 2.25 gives r(1) = 19
    np.testing.assert_allclose(dr[[0, 2]], 0, atol=1e-15)
    np.testing.assert_allclose(ddr, 0, atol=1e-14)
    assert dr[1] == pytest.approx(15 / 8)  # peak velocity of the quintic


def test_cartesian_profile_and_joint_rates_against_finite_differences():
    tr = point_to_point(APPENDIX6_POINTS[1:4], period=0.5, dt=1e-4)
    h = tr.dt
    np.testing.assert_allclose(np.gradient(tr.X, h, axis=0)[2:-2], tr.X_dot[2:-2], atol=2e-6)
    # Central differences of q (FD error ~ h^2 q''' / 6, < 1e-5 rad/s here).
    qd_fd = (tr.q[2:] - tr.q[:-2]) / (2 * h)
    np.testing.assert_allclose(qd_fd, tr.q_dot[1:-1], atol=1e-5)
    qdd_fd = (tr.q_dot[2:] - tr.q_dot[:-2]) / (2 * h)
    # Away from the move boundaries, where the jerk jumps and a central difference of q_dot
    # is off by ~ jump * h / 2 (~0.02 rad/s^2 here).
    inner = np.abs(((tr.t[1:-1] + 0.25) % 0.5) - 0.25) > 2 * h
    np.testing.assert_allclose(qdd_fd[inner], tr.q_ddot[1:-1][inner], atol=2e-3)  # peak ~ 30
    np.testing.assert_allclose(tr.q, k.ik(tr.X), atol=0)


def test_appendix6_anomalies_handled():
    tr = named_trajectory("appendix6", 0.5, 1e-3)
    assert tr.duration == pytest.approx(10.5)  # thesis time axis: 21 moves of 0.5 s
    np.testing.assert_allclose(tr.X[0], APPENDIX6_POINTS[1])  # starts at X1 (X0 unreachable)
    np.testing.assert_allclose(tr.X[tr.t <= 0.5], np.tile(APPENDIX6_POINTS[1], (501, 1)))
    # X10 = X11 as printed: a dwell of one period from 5.0 to 5.5 s.
    dwell = (tr.t >= 5.0) & (tr.t <= 5.5)
    assert np.ptp(tr.X[dwell], axis=0).max() == 0
    corrected = named_trajectory("appendix6_corrected", 0.5, 1e-3)
    assert np.ptp(corrected.X[dwell], axis=0).max() > 0.1


def test_unreachable_point_fails_up_front_naming_index_and_chain():
    pts = np.array([[0, 0, -0.65, 0], [0, 0, -0.3, 0], [0, 0, -0.65, 0]])
    msg = r"point 1 X = \[0.0, 0.0, -300.0, 0.0\] mm.*chain"
    with pytest.raises(UnreachablePoseError, match=msg):
        point_to_point(pts, 0.5, 1e-3)


def test_bad_arguments():
    with pytest.raises(VeloceError, match="period"):
        point_to_point(APPENDIX6_POINTS[1:3], 0.0, 1e-3)
    with pytest.raises(VeloceError, match="unknown trajectory"):
        named_trajectory("nope", 0.5, 1e-3)


def test_blocked_kinematics_equal_one_block(monkeypatch):
    """The per-sample kinematics run in blocks (bounded memory): any block size gives the
    same samples, bit for bit."""
    from veloce_mj import trajectory

    one = point_to_point(APPENDIX6_POINTS[1:4], period=0.5, dt=1e-3)
    monkeypatch.setattr(trajectory, "KINEMATICS_BLOCK", 7)  # 1001 samples: 143 blocks
    blocked = point_to_point(APPENDIX6_POINTS[1:4], period=0.5, dt=1e-3)
    for name in ("X", "q", "q_dot", "q_ddot"):
        np.testing.assert_array_equal(getattr(blocked, name), getattr(one, name), err_msg=name)
