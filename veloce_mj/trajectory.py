"""Point-to-point quintic trajectories in Cartesian space, mapped to joint space.

Each move from point X_k to X_{k+1} takes the period T (thesis section 2.9)::

    X_d(t)      = X_k + (X_{k+1} - X_k) r(tau),      tau = (t - t_k) / T in [0, 1]
    X_dot_d(t)  = (X_{k+1} - X_k) r'(tau) / T        (eq. 2.24, corrected)
    X_ddot_d(t) = (X_{k+1} - X_k) r''(tau) / T^2     (eq. 2.24, corrected)
    r(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5           (eq. 2.25, corrected: the thesis prints
                                                      10, -6, 15, which gives r(1) = 19)

Joint space (analytically, not by finite differences): q_d = IK(X_d),
q_dot_d = J^-1 X_dot_d, q_ddot_d = J^-1 (X_ddot_d - J_dot q_dot_d) (eqs. 2.8, 2.11).

Units: s, m, rad. The Appendix 6 sequence ships as :data:`APPENDIX6_POINTS` (m) with its
anomalies handled: X0 = (0, 0, 0, 0) lies in the base plane and is unreachable, so the
trajectory starts at X1 and holds it for one period (keeping the thesis' time axis: moves
happen when the thesis' do, a 21-move run lasts 10.5 s at T = 0.5 s); X10 = X11 is a
zero-length move, kept as printed (a dwell of one period) in ``"appendix6"`` and replaced by
the likely intended (-150, 150, -650, -20) mm in ``"appendix6_corrected"``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from veloce_mj.errors import UnreachablePoseError, VeloceError
from veloce_mj.memory import check_fits
from veloce_mj.robot import kinematics
from veloce_mj.robot.params import DEFAULT_PARAMS, VeloceParams

#: A float64 array (shapes and units in each docstring).
FloatArray = npt.NDArray[np.float64]

_MM = 1e-3
#: Appendix 6 (Table 0.4), X0..X21, converted to m. X0 is unreachable (see module docstring).
APPENDIX6_POINTS: FloatArray = _MM * np.array(
    [
        [0, 0, 0, 0],
        [150, 150, -650, -20],
        [-150, 150, -650, -20],
        [-150, -150, -650, -20],
        [150, -150, -650, -20],
        [150, 150, -650, -20],
        [-150, 150, -650, -20],
        [-150, -150, -650, -20],
        [150, -150, -650, -20],
        [150, 150, -650, -20],
        [-150, -150, -650, -20],
        [-150, -150, -650, -20],
        [150, -150, -650, -20],
        [0, 0, -650, 0],
        [0, 0, -600, 0],
        [0, 0, -700, 0],
        [0, 0, -600, 0],
        [0, 0, -700, 0],
        [0, 0, -650, 0],
        [0, 0, -650, 20],
        [0, 0, -650, -20],
        [0, 0, -650, 20],
    ],
    dtype=float,
)


def _appendix6(corrected: bool) -> FloatArray:
    pts = APPENDIX6_POINTS[1:].copy()
    if corrected:
        pts[9] = _MM * np.array([-150, 150, -650, -20])  # X10 (index 9 once X0 is dropped)
    return np.vstack([pts[:1], pts])  # hold X1 for one period in place of the X0 -> X1 move


#: Named point sequences (m): name -> function giving the (m, 4) waypoints, visited one
#: period apart.
NAMED_POINTS: dict[str, Callable[[], FloatArray]] = {
    "appendix6": lambda: _appendix6(corrected=False),
    "appendix6_corrected": lambda: _appendix6(corrected=True),
    "single_move": lambda: _MM * np.array([[0, 0, -650, 0], [100, 100, -620, 10]], dtype=float),
}


def quintic(tau: npt.ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
    """r, dr/dtau, d2r/dtau2 of the rest-to-rest quintic (corrected eq. 2.25), tau clipped
    to [0, 1]; each of the shape of ``tau`` (dimensionless)."""
    tau_c: FloatArray = np.clip(tau, 0.0, 1.0)
    r: FloatArray = tau_c**3 * (10 - 15 * tau_c + 6 * tau_c**2)
    dr: FloatArray = 30 * tau_c**2 * (1 - tau_c) ** 2
    ddr: FloatArray = 60 * tau_c * (1 - tau_c) * (1 - 2 * tau_c)
    return r, dr, ddr


@dataclass(frozen=True)
class Trajectory:
    """A desired trajectory sampled on a uniform grid.

    Attributes
    ----------
    t : FloatArray
        (n,) sample times, s.
    X, X_dot, X_ddot : FloatArray
        (n, 4) Cartesian pose [x, y, z, s] and derivatives, m, m/s, m/s^2.
    q, q_dot, q_ddot : FloatArray
        (n, 4) joint angles and derivatives, rad, rad/s, rad/s^2.
    points : FloatArray
        (m, 4) waypoints, m.
    period : float
        Time per move T, s.
    """

    t: FloatArray
    X: FloatArray
    X_dot: FloatArray
    X_ddot: FloatArray
    q: FloatArray
    q_dot: FloatArray
    q_ddot: FloatArray
    points: FloatArray
    period: float

    @property
    def dt(self) -> float:
        """Sample period, s (0 for a single sample)."""
        return float(self.t[1] - self.t[0]) if len(self.t) > 1 else 0.0

    @property
    def duration(self) -> float:
        """Time of the last sample, s."""
        return float(self.t[-1])


def cartesian_profile(
    points: npt.ArrayLike, period: float, t: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """X_d, X_dot_d, X_ddot_d (n, 4) at times t (n,), s, through ``points`` (m, 4), m, one per
    period; m, m/s, m/s^2.

    After the last point the pose is held.
    """
    points = np.asarray(points, dtype=float)
    k = np.clip(np.floor(t / period).astype(int), 0, len(points) - 2)
    tau = t / period - k
    r, dr, ddr = quintic(tau)
    done = t >= period * (len(points) - 1)
    dr[done] = ddr[done] = 0.0
    r[done] = 1.0
    delta = points[k + 1] - points[k]
    return (
        points[k] + delta * r[:, None],
        delta * dr[:, None] / period,
        delta * ddr[:, None] / period**2,
    )


def check_points(points: npt.ArrayLike, params: VeloceParams = DEFAULT_PARAMS) -> None:
    """Raise :class:`UnreachablePoseError` naming the first unreachable waypoint of ``points``
    (m, 4), m."""
    for idx, X in enumerate(np.asarray(points, dtype=float)):
        try:
            kinematics.ik(X, params)
        except UnreachablePoseError as exc:
            raise UnreachablePoseError(
                f"trajectory point {idx} X = {np.round(X * 1e3, 3).tolist()} mm is unreachable "
                f"by chain {exc.chain}",
                chain=exc.chain,
                pose=X,
            ) from None


#: The box that :func:`generated_points` draws from, (low, high) of [x, y, z, s], m: the
#: Appendix 6 path's extent (x, y +-150 mm, z -700..-600 mm, s +-20 mm).
GENERATED_BOX: tuple[tuple[float, ...], tuple[float, ...]] = (
    (-0.15, -0.15, -0.70, -0.02),
    (0.15, 0.15, -0.60, 0.02),
)


def generated_points(
    seed: int,
    n: int,
    box: tuple[tuple[float, ...], tuple[float, ...]] = GENERATED_BOX,
    params: VeloceParams = DEFAULT_PARAMS,
    min_det_jx: float | None = None,
) -> FloatArray:
    """A seeded path of n waypoints (n, 4), m, drawn uniformly in ``box``, each reachable
    and at least ``min_det_jx`` (m^4, default :data:`MIN_DET_JX`) from a singularity; the
    first is held for one period, as in the Appendix 6 path.

    The points come from ``numpy.random.default_rng(seed)`` in order, a draw that fails the
    checks replaced by the next one, so one seed gives one path on every machine.

    Raises
    ------
    VeloceError
        n < 2, or no reachable point in 1000 draws (a box outside the workspace).
    """
    if n < 2:
        raise VeloceError(f"a generated path needs at least 2 points, got {n}")
    low, high = (np.asarray(b, dtype=float) for b in box)
    rng = np.random.default_rng(seed)
    margin = MIN_DET_JX if min_det_jx is None else min_det_jx
    points: list[FloatArray] = []
    for _ in range(1000 * n):
        X = rng.uniform(low, high)
        try:
            q = kinematics.ik(X, params)
        except UnreachablePoseError:
            continue
        if singularity_margin(X[None, :], np.asarray(q)[None, :], params)[0] >= margin:
            points.append(X)
            if len(points) == n:
                return np.vstack([points[:1], points])
    raise VeloceError(f"no {n} reachable points in the box {low.tolist()}..{high.tolist()} m")


#: Smallest |det J_x| (m^4) a trajectory may reach by default (the workspace centre: ~0.04).
MIN_DET_JX = 1e-3

#: Samples per vectorized kinematics call along a trajectory: bounds the temporaries (the
#: Jacobians and their products take ~1.6 kB a sample; 120 000 samples at once peaked at
#: ~200 MB) at no cost in speed. Per-sample results do not depend on the blocking.
KINEMATICS_BLOCK = 8192


#: Accepted time per move T, s: below a millisecond no drive follows a move of this
#: workspace (the accelerations reach 1e6 rad/s^2 and beyond), above 1e4 s (2.8 h) a move
#: is no longer a trajectory to track; the scenario key ``trajectory.period`` and every
#: command's ``--period`` are held to it.
MOVE_PERIOD_S = (1e-3, 1e4)
#: Bytes a trajectory holds per sample: t and the pose, joint angles and their first two
#: derivatives ((1 + 6 x 4) doubles), twice over for the temporaries of their computation.
BYTES_PER_SAMPLE = 8 * (1 + 6 * 4) * 2


def check_period(period: float) -> None:
    """Refuse a time per move outside :data:`MOVE_PERIOD_S` (s; NaN and inf included).

    Raises
    ------
    VeloceError
        One line naming the range.
    """
    lo, hi = MOVE_PERIOD_S
    if not lo <= period <= hi:
        raise VeloceError(
            f"trajectory period: expected a time per move in [{lo:g}, {hi:g}] s, got {period}"
        )


def check_samples(duration: float, dt: float) -> None:
    """Refuse a duration that is not a finite positive number of seconds, or whose samples
    at ``dt`` would not fit in the available memory (before any is computed).

    Raises
    ------
    VeloceError
        One line naming the duration and the estimate.
    """
    if not (math.isfinite(duration) and duration > 0):
        raise VeloceError(f"trajectory duration: expected a finite number > 0 s, got {duration}")
    check_fits(
        (duration / dt + 1) * BYTES_PER_SAMPLE,
        f"a {duration:g} s trajectory sampled every {dt:g} s",
        "shorten it, or sample it more coarsely",
    )


def point_to_point(
    points: npt.ArrayLike,
    period: float,
    dt: float,
    duration: float | None = None,
    params: VeloceParams = DEFAULT_PARAMS,
    min_det_jx: float = MIN_DET_JX,
) -> Trajectory:
    """Quintic rest-to-rest trajectory through ``points``, sampled every ``dt``.

    Parameters
    ----------
    points : array_like
        (m, 4) waypoints [x, y, z, s], m (m >= 2).
    period : float
        Duration T of each move, s.
    dt : float
        Sample period, s.
    duration : float or None, optional
        Total duration, s (default: (m - 1) T).
    min_det_jx : float, optional
        Smallest |det J_x| (m^4) allowed along the path; the workspace centre has about 0.04, a
        parallel singularity 0.

    Raises
    ------
    UnreachablePoseError
        A waypoint or an intermediate sample cannot be reached.
    VeloceError
        Invalid arguments, or the path comes too close to a singularity.
    """
    pts = np.asarray(points, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != 4 or len(pts) < 2:
        raise VeloceError(f"trajectory points must have shape (m >= 2, 4), got {pts.shape}")
    if not dt > 0:
        raise VeloceError(f"trajectory dt must be > 0, got {dt}")
    check_period(period)
    check_points(pts, params)
    duration = period * (len(pts) - 1) if duration is None else duration
    check_samples(duration, dt)
    t = np.arange(int(round(duration / dt)) + 1, dtype=float) * dt
    X, Xd, Xdd = cartesian_profile(pts, period, t)
    q, q_dot, q_ddot = np.empty_like(X), np.empty_like(X), np.empty_like(X)
    det = np.empty(len(t))
    for a in range(0, len(t), KINEMATICS_BLOCK):
        b = slice(a, a + KINEMATICS_BLOCK)
        try:
            q[b] = kinematics.ik(X[b], params)
        except UnreachablePoseError as exc:
            pose = np.asarray(exc.pose, dtype=float)  # ik always names the pose
            n = a + int(np.argmin(np.abs(X[b] - pose).sum(axis=1)))
            raise UnreachablePoseError(
                f"trajectory leaves the workspace at t = {t[n]:.4f} s (chain {exc.chain}, "
                f"X = {np.round(pose * 1e3, 3).tolist()} mm)",
                chain=exc.chain,
                pose=exc.pose,
            ) from None
        det[b] = singularity_margin(X[b], q[b], params)
        q_dot[b], q_ddot[b] = kinematics.joint_rates(X[b], q[b], Xd[b], Xdd[b], params)
    if det.min() < min_det_jx:
        n = int(np.argmin(det))
        raise VeloceError(
            f"trajectory passes within |det J_x| = {det[n]:.2e} m^4 of a "
            f"singularity at t = {t[n]:.4f} s (limit {min_det_jx:.1e})"
        )
    return Trajectory(t, X, Xd, Xdd, q, q_dot, q_ddot, pts, float(period))


def singularity_margin(
    X: npt.ArrayLike, q: npt.ArrayLike, params: VeloceParams = DEFAULT_PARAMS
) -> FloatArray:
    """|det J_x| (n,) along a path of poses X (n, 4), m, joint angles q (n, 4), rad; m^4
    (0 at a parallel singularity)."""
    Jx, _ = kinematics.jacobians(X, q, params)
    margin: FloatArray = np.abs(np.linalg.det(Jx))
    return margin


def named_trajectory(
    name: str,
    period: float,
    dt: float,
    duration: float | None = None,
    params: VeloceParams = DEFAULT_PARAMS,
) -> Trajectory:
    """A shipped trajectory by name (see :data:`NAMED_POINTS`)."""
    return point_to_point(named_points(name), period, dt, duration, params)


def named_points(name: str) -> FloatArray:
    """The (m, 4) waypoints, m, of the shipped trajectory ``name`` (:data:`NAMED_POINTS`).

    Raises
    ------
    VeloceError
        An unknown name.
    """
    if name not in NAMED_POINTS:
        raise VeloceError(f"unknown trajectory '{name}' (known: {', '.join(NAMED_POINTS)})")
    return NAMED_POINTS[name]()
