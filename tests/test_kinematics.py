"""Kinematics against independent references: FK/IK round trip, finite differences, closed
forms of the geometry."""

import numpy as np
import pytest
from helpers import workspace_poses

from veloce_mj.errors import ConvergenceError, UnreachablePoseError, VeloceError
from veloce_mj.robot import kinematics as k
from veloce_mj.robot.params import DEFAULT_PARAMS as P


def test_ik_fk_round_trip_over_workspace_box():
    X = workspace_poses(500)
    q = k.ik(X)
    np.testing.assert_allclose(k.fk(q), X, atol=1e-10)  # tolerance: 1e-10 m


def test_ik_satisfies_sphere_equations_and_elbow_out():
    X = workspace_poses(200, seed=1)
    q = k.ik(X)
    B, C = k.points_B(q), k.points_C(X)
    np.testing.assert_allclose(np.linalg.norm(C - B, axis=-1), P.l, atol=1e-12)
    # Elbow-out: the elbow lies farther from the z axis than the hinge (radially outward).
    radial = np.einsum("nik,ik->ni", B - P.R * k.U, k.U)
    assert np.all(radial > 0)
    assert np.all((q < 0) & (q > -np.pi / 2))  # rear arms below the horizontal


def test_ik_single_and_batch_agree():
    X = workspace_poses(5, seed=2)
    np.testing.assert_array_equal(np.stack([k.ik(x) for x in X]), k.ik(X))


def test_unreachable_pose_names_chain():
    with pytest.raises(UnreachablePoseError, match="chain 1") as exc:
        k.ik([0.0, 0.0, 0.0, 0.0])
    assert isinstance(exc.value, VeloceError) and isinstance(exc.value, ValueError)
    assert exc.value.chain == 1


def test_fk_non_convergence_raises():
    q = k.ik(np.array([0.1, 0.1, -0.62, 0.01]))
    with pytest.raises(ConvergenceError, match="did not converge"):
        k.fk(q, max_iter=2)  # two Newton steps from the home guess are not enough


def test_geometry_closed_forms():
    # At q = 0 the elbow is R + L along u_i at z = 0; at q = pi/2 it is R u_i + L e_z.
    np.testing.assert_allclose(k.points_B(np.zeros(4))[0], [P.R + P.L, 0, 0], atol=1e-15)
    np.testing.assert_allclose(k.points_B(np.full(4, np.pi / 2))[1], [0, P.R, P.L], atol=1e-15)
    C = k.points_C(np.array([0.01, 0.02, -0.6, 0.005]))
    np.testing.assert_allclose(C[1], [0.01, 0.02 + P.r, -0.6 + P.h + 0.005], atol=1e-15)
    np.testing.assert_allclose(C[2], [0.01 - P.r, 0.02, -0.6 + P.h], atol=1e-15)


def test_jacobian_against_finite_differences_of_fk():
    for X in workspace_poses(10, seed=3):
        q = k.ik(X)
        eps = 1e-6
        fd = np.stack([(k.fk(q + eps * e) - k.fk(q - eps * e)) / (2 * eps) for e in np.eye(4)], 1)
        np.testing.assert_allclose(k.jacobian(X, q), fd, atol=1e-8)  # m/rad, FD error ~ eps^2


def test_jacobians_against_finite_differences_of_residual():
    X = workspace_poses(1, seed=4)[0]
    q = k.ik(X)
    Jx, Jq = k.jacobians(X, q)
    eps = 1e-7
    dfdX = np.stack(
        [
            (k.constraint_residual(X + eps * e, q) - k.constraint_residual(X - eps * e, q))
            / (2 * eps)
            for e in np.eye(4)
        ],
        1,
    )
    dfdq = np.stack(
        [
            (k.constraint_residual(X, q + eps * e) - k.constraint_residual(X, q - eps * e))
            / (2 * eps)
            for e in np.eye(4)
        ],
        1,
    )
    np.testing.assert_allclose(dfdX, 2 * Jx, atol=1e-9)
    np.testing.assert_allclose(dfdq, -2 * Jq, atol=1e-9)


def test_jacobian_dot_against_finite_differences():
    rng = np.random.default_rng(5)
    for X in workspace_poses(5, seed=5):
        X_dot = rng.normal(size=4) * np.array([1, 1, 1, 0.1])
        q = k.ik(X)
        h = 1e-6
        Jp = k.jacobian(X + h * X_dot, k.ik(X + h * X_dot))
        Jm = k.jacobian(X - h * X_dot, k.ik(X - h * X_dot))
        np.testing.assert_allclose(k.jacobian_dot(X, q, X_dot), (Jp - Jm) / (2 * h), atol=1e-6)


def test_joint_rates_against_ik_derivatives():
    X = workspace_poses(1, seed=6)[0]
    Xd, Xdd = np.array([0.3, -0.2, 0.1, 0.01]), np.array([2.0, 1.0, -3.0, 0.1])
    qd, qdd = k.joint_rates(X, k.ik(X), Xd, Xdd)
    h = 1e-4
    path = lambda t: k.ik(X + Xd * t + 0.5 * Xdd * t**2)  # noqa: E731
    np.testing.assert_allclose(qd, (path(h) - path(-h)) / (2 * h), atol=1e-6)
    np.testing.assert_allclose(qdd, (path(h) - 2 * path(0) + path(-h)) / h**2, atol=1e-4)


def test_singularity_measures_at_home_and_near_boundary():
    m = k.singularity_measures(k.HOME_POSE)
    assert m["det_Jx"] > 0.01 and m["det_Jq"] > 0 and 1 < m["cond_J"] < 10
    assert abs(m["internal"]) > 1e-5
    # Stretched forearms (plate far below): the serial Jacobian's determinant vanishes.
    far = np.array([0.0, 0.0, -0.7, 0.0])
    while True:
        try:
            k.ik(far + [0, 0, -0.001, 0])
        except UnreachablePoseError:
            break
        far = far + [0, 0, -0.001, 0]
    assert abs(k.singularity_measures(far)["det_Jq"]) < 0.1 * abs(m["det_Jq"])
