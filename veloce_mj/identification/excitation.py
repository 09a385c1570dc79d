"""Excitation trajectory for identification: point-to-point moves chosen for the condition
number of the observation matrix, within the workspace and the drive's limits.

Family: the scenario format's own (``[trajectory] points``, :mod:`veloce_mj.trajectory`):
quintic rest-to-rest moves of period T through waypoints X_0..X_N (m), starting and ending
at the workspace centre :data:`~veloce_mj.robot.kinematics.HOME_POSE`. A finite Fourier series in
joint space would need a trajectory type the scenario files do not have; rest-to-rest moves
also give the zero crossings of the velocity that separate Coulomb from viscous friction.

Cost: the 2-norm condition number of the observation matrix A (base regressor W_1 and the
friction columns viscous, Coulomb, passive; :mod:`~veloce_mj.identification.identify`) with
unit-norm columns (units differ), stacked over :attr:`ExcitationOptions.samples_per_move`
samples of every move. Constraints, checked on those samples: every pose reachable (IK), a
singularity margin |det J_x| >= :attr:`ExcitationOptions.min_det_fraction` of its value at
the centre, |torque| (the nominal model plus the hardware preset's friction) <=
:attr:`ExcitationOptions.torque_fraction` of the torque limit (the rest is left to the
feedback), |q_dot| <= :attr:`ExcitationOptions.speed_fraction` of the speed limit.

Search (seeded, deterministic): the best of :attr:`ExcitationOptions.candidates` random
waypoint sets uniform in :attr:`ExcitationOptions.box`, then a random local search: move one
interior waypoint by a Gaussian step (scale shrinking from 30 % to 3 % of the box), keep it
when the path stays feasible and the condition number drops. Only the two moves next to the
waypoint are recomputed in an iteration.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from veloce_mj.dynamics import friction
from veloce_mj.dynamics.base import FloatArray
from veloce_mj.errors import ParameterError, VeloceError
from veloce_mj.identification.identify import Identifier
from veloce_mj.identification.least_squares import normalized
from veloce_mj.robot import kinematics

#: Friction kinds of the design's observation matrix.
DESIGN_FRICTION = ("viscous", "coulomb", "passive")
#: Friction the torque check assumes (the hardware preset's values: N m s/rad, N m, N m s/rad).
DESIGN_FRICTION_VALUES = {"viscous": 0.1, "coulomb": 0.2, "passive": 0.002}


@dataclass(frozen=True)
class ExcitationOptions:
    """Settings of the excitation design (SI units).

    Attributes
    ----------
    moves : int
        Number of moves N (the run lasts N T).
    period : float
        T, s per move.
    box : tuple[tuple[float, ...], tuple[float, ...]]
        (lo, hi) corners [x, y, z, s] of the waypoint box, m.
    candidates : int
        Random waypoint sets tried first.
    iterations : int
        Local-search iterations.
    seed : int
        Random seed.
    samples_per_move : int
        Samples of each move in the cost.
    torque_limit : float
        Motor torque limit, N m.
    speed_limit : float
        Motor speed limit, rad/s (550 rpm).
    torque_fraction, speed_fraction : float
        Shares of the limits the path may use.
    min_det_fraction : float
        Smallest |det J_x| along the path, relative to the centre's.
    """

    moves: int = 40
    period: float = 0.5
    box: tuple[tuple[float, ...], tuple[float, ...]] = (
        (-0.14, -0.14, -0.72, -0.02),
        (0.14, 0.14, -0.58, 0.02),
    )
    candidates: int = 8
    iterations: int = 300
    seed: int = 0
    samples_per_move: int = 20
    torque_limit: float = 127.0
    speed_limit: float = 550.0 * 2 * math.pi / 60
    torque_fraction: float = 0.5
    speed_fraction: float = 0.5
    min_det_fraction: float = 0.25

    def check(self) -> None:
        """Raise :class:`ParameterError` for settings outside their range."""
        if self.moves < 2 or self.moves > 10_000:
            raise ParameterError(f"moves must be in [2, 10000], got {self.moves}")
        if not (0.05 <= self.period <= 60):
            raise ParameterError(f"period must be in [0.05, 60] s, got {self.period:g}")
        if self.candidates < 1 or self.iterations < 0 or self.samples_per_move < 2:
            raise ParameterError("candidates >= 1, iterations >= 0, samples_per_move >= 2")
        lo, hi = np.asarray(self.box[0], dtype=float), np.asarray(self.box[1], dtype=float)
        if lo.shape != (4,) or hi.shape != (4,) or not np.all(hi > lo):
            raise ParameterError("box must be two [x, y, z, s] corners with lo < hi")


@dataclass
class ExcitationDesign:
    """A designed excitation.

    Attributes
    ----------
    points : FloatArray
        (N + 1, 4) waypoints, m.
    period : float
        Time per move T, s.
    condition : float
        Condition number reached (design samples, normalized columns).
    initial_condition : float
        That of the best random start.
    peak_torque : float
        Largest joint torque along the path, N m.
    peak_speed : float
        Largest joint speed along the path, rad/s.
    min_det_ratio : float
        Smallest |det J_x| along the path / the centre's.
    accepted : int
        Local-search steps kept.
    evaluations : int
        Paths evaluated.
    """

    points: FloatArray
    period: float
    condition: float
    initial_condition: float
    peak_torque: float
    peak_speed: float
    min_det_ratio: float
    accepted: int = 0
    evaluations: int = 0
    options: ExcitationOptions = field(default_factory=ExcitationOptions)

    @property
    def duration(self) -> float:
        """Run length, s."""
        return float(self.period * (len(self.points) - 1))

    def to_json(self) -> dict[str, Any]:
        """The design's numbers (JSON-ready)."""
        return {
            "moves": len(self.points) - 1,
            "period_s": self.period,
            "duration_s": self.duration,
            "condition_number": self.condition,
            "initial_condition_number": self.initial_condition,
            "peak_torque_nm": self.peak_torque,
            "peak_speed_rad_s": self.peak_speed,
            "min_det_jx_ratio": self.min_det_ratio,
            "accepted_steps": self.accepted,
            "evaluations": self.evaluations,
            "points_m": self.points.tolist(),
        }


@dataclass
class _Move:
    """The design samples of one move: observation rows and its limit figures."""

    A: FloatArray  # (s * 4, k)
    torque: float
    speed: float
    det: float


class _Evaluator:
    """Move blocks and the cost of a waypoint path."""

    def __init__(self, identifier: Identifier, options: ExcitationOptions) -> None:
        self.id, self.o = identifier, options
        s = options.samples_per_move
        self.tau = (np.arange(s) + 0.5) / s  # sample phases inside a move
        self.theta = identifier.regressor.standard_parameters()
        home = kinematics.HOME_POSE[None]
        q0 = kinematics.ik(home, identifier.regressor.params)
        Jx, _ = kinematics.jacobians(home, q0, identifier.regressor.params)
        self.det_home = float(abs(np.linalg.det(Jx[0])))
        self.evaluations = 0

    def move(self, a: FloatArray, b: FloatArray) -> _Move | None:
        """The samples of the move a -> b (4,) m, or None when it is infeasible."""
        from veloce_mj.trajectory import quintic, singularity_margin

        o, T, params = self.o, self.o.period, self.id.regressor.params
        r, dr, ddr = quintic(self.tau)
        delta = b - a
        X = a + delta * r[:, None]
        Xd, Xdd = delta * dr[:, None] / T, delta * ddr[:, None] / T**2
        self.evaluations += 1
        try:
            q = kinematics.ik(X, params)
            det = float(np.min(singularity_margin(X, q, params)))
            if det < o.min_det_fraction * self.det_home:
                return None
            qd, qdd = kinematics.joint_rates(X, q, Xd, Xdd, params)
            W, D = self.id.regressor.observation(q, qd, qdd, X, passive=True)
        except VeloceError:
            return None
        assert D is not None  # passive=True
        values = np.concatenate(
            [np.full(friction.WIDTH[k], DESIGN_FRICTION_VALUES[k]) for k in DESIGN_FRICTION]
        )
        F = friction.columns(qd, DESIGN_FRICTION, D)
        tau = W @ self.theta + F @ values
        A = np.concatenate([self.id.base.reduce(W), F], axis=2).reshape(
            -1, F.shape[2] + self.id.base.rank
        )
        return _Move(A, float(np.max(np.abs(tau))), float(np.max(np.abs(qd))), det)

    def feasible(self, m: _Move | None) -> bool:
        o = self.o
        return (
            m is not None
            and m.torque <= o.torque_fraction * o.torque_limit
            and m.speed <= o.speed_fraction * o.speed_limit
        )

    @staticmethod
    def condition(moves: list[_Move]) -> float:
        """Condition number of the stacked, column-normalized rows."""
        A, _ = normalized(np.concatenate([m.A for m in moves]))
        s = np.linalg.svd(A, compute_uv=False)
        return float(s[0] / s[-1]) if s[-1] > 0 else math.inf


def _random_path(rng: np.random.Generator, options: ExcitationOptions) -> FloatArray:
    """Waypoints (N + 1, 4) m uniform in the box, the first and last at the centre."""
    lo, hi = np.asarray(options.box[0], dtype=float), np.asarray(options.box[1], dtype=float)
    pts: FloatArray = lo + (hi - lo) * rng.random((options.moves + 1, 4))
    pts[0] = pts[-1] = kinematics.HOME_POSE
    return pts


def _path_moves(ev: _Evaluator, pts: FloatArray) -> list[_Move] | None:
    """The move blocks of a whole path, or None when one of them is infeasible."""
    out: list[_Move] = []
    for i in range(len(pts) - 1):
        m = ev.move(pts[i], pts[i + 1])
        if m is None or not ev.feasible(m):
            return None
        out.append(m)
    return out


@functools.lru_cache(maxsize=1)
def _worker_evaluator(options: ExcitationOptions) -> _Evaluator:
    """A worker process's own evaluator (its Pinocchio model built once)."""
    return _Evaluator(Identifier(), options)


@dataclass(frozen=True)
class _StartTask:
    """A random start's move blocks and their condition number, in a worker (picklable)."""

    options: ExcitationOptions

    def __call__(self, start: FloatArray) -> tuple[int, tuple[float, list[_Move]] | None]:
        """(moves evaluated, (condition number, blocks) or None when infeasible)."""
        ev = _worker_evaluator(self.options)
        before = ev.evaluations
        blocks = _path_moves(ev, start)
        scored = None if blocks is None else (ev.condition(blocks), blocks)
        return ev.evaluations - before, scored


def design_excitation(
    options: ExcitationOptions | None = None,
    identifier: Identifier | None = None,
    jobs: int = 1,
    progress: Callable[[int, int], None] | None = None,
) -> ExcitationDesign:
    """Design an excitation (module docstring).

    Parameters
    ----------
    options : ExcitationOptions, optional
        The search's settings.
    identifier : Identifier, optional
        The model whose regressor is conditioned (default: the shipped robot's).
    jobs : int, optional
        Worker processes for the random starts (drawn first, in order, so the design is
        the same for any number; the local search that follows is sequential: each step
        starts from the last). With ``identifier`` given, the starts run here.
    progress : callable (done, total), optional
        Called after each random start and each local-search step (total: candidates +
        iterations).

    Raises
    ------
    ParameterError
        Bad options, or no feasible random start (a box outside the workspace, or limits too tight
        for the period).
    """
    o = options or ExcitationOptions()
    o.check()
    ev = _Evaluator(identifier or Identifier(), o)
    rng = np.random.default_rng(o.seed)
    total = o.candidates + o.iterations
    tell = progress or (lambda done, total: None)
    starts = [_random_path(rng, o) for _ in range(o.candidates)]
    scored: list[tuple[float, list[_Move]] | None] = []
    if jobs > 1 and identifier is None and len(starts) > 1:
        from veloce_mj.design.worker_pool import WorkerPool

        with WorkerPool(min(jobs, len(starts))) as pool:
            counted = pool.map(_StartTask(o), starts)
        ev.evaluations += sum(n for n, _ in counted)
        scored = [result for _, result in counted]
        tell(len(starts), total)
    else:
        for i, start in enumerate(starts):
            blocks = _path_moves(ev, start)
            scored.append(None if blocks is None else (ev.condition(blocks), blocks))
            tell(i + 1, total)
    best: tuple[float, FloatArray, list[_Move]] | None = None
    for start, result in zip(starts, scored, strict=True):
        if result is not None and (best is None or result[0] < best[0]):
            best = (result[0], start, result[1])
    if best is None:
        raise ParameterError(
            f"no feasible excitation among {o.candidates} random starts: the box leaves the "
            f"workspace or the limits are too tight for T = {o.period:g} s"
        )
    cond, pts, moves = best
    initial, accepted = cond, 0
    lo, hi = np.asarray(o.box[0]), np.asarray(o.box[1])
    for it in range(o.iterations):
        tell(o.candidates + it + 1, total)
        scale = 0.3 * (0.1 ** (it / max(o.iterations - 1, 1)))
        k = int(rng.integers(1, o.moves))
        trial = pts[k] + rng.normal(0.0, scale, 4) * (hi - lo)
        trial = np.clip(trial, lo, hi)
        left, right = ev.move(pts[k - 1], trial), ev.move(trial, pts[k + 1])
        if not (ev.feasible(left) and ev.feasible(right)):
            continue
        assert left is not None and right is not None  # feasible
        candidate = moves[: k - 1] + [left, right] + moves[k + 1 :]
        c = ev.condition(candidate)
        if c < cond:
            pts = pts.copy()
            pts[k] = trial
            cond, moves, accepted = c, candidate, accepted + 1
    pts = np.round(pts, 4)  # 0.1 mm in the file; the figures below are those of the file
    final = [ev.move(pts[i], pts[i + 1]) for i in range(o.moves)]
    if not all(ev.feasible(m) for m in final):
        raise ParameterError(
            "the rounded excitation path is not feasible (rerun with another seed)"
        )
    done = [m for m in final if m is not None]
    return ExcitationDesign(
        points=pts,
        period=o.period,
        condition=ev.condition(done),
        initial_condition=initial,
        peak_torque=max(m.torque for m in done),
        peak_speed=max(m.speed for m in done),
        min_det_ratio=min(m.det for m in done) / ev.det_home,
        accepted=accepted,
        evaluations=ev.evaluations,
        options=o,
    )


def scenario_toml(design: ExcitationDesign, command: str, preset: str = "hardware") -> str:
    """The scenario file (TOML text) running the excitation with PD-FF (thesis gains)."""
    import textwrap

    d = design
    rows = ",\n".join("  [" + ", ".join(f"{v:.4f}" for v in p) + "]" for p in d.points)
    about = (
        f"{len(d.points) - 1} quintic rest-to-rest moves of {d.period:g} s ({d.duration:g} s) "
        f"through waypoints chosen for the condition number of the observation matrix (base "
        f"parameters and viscous, Coulomb and passive friction; unit-norm columns): "
        f"{d.condition:.4g} (best random start {d.initial_condition:.4g}). Along the path: "
        f"peak |torque| {d.peak_torque:.3g} N m (nominal model and the hardware preset's "
        f"friction; limit {d.options.torque_limit:g} N m), peak |q_dot| {d.peak_speed:.3g} "
        f"rad/s (limit {d.options.speed_limit:.3g} rad/s), smallest |det J_x| "
        f"{d.min_det_ratio:.2f} of the workspace centre's. See docs/identification.md."
    )
    comment = "\n".join("# " + line for line in textwrap.wrap(about, 88))
    description = (
        f"Excitation for identification: {len(d.points) - 1} moves of {d.period:g} s, PD-FF, "
        f"{preset} plant"
    )
    return f"""# Excitation trajectory for identification (veloce identify), written by
#   {command}
{comment}
name = "identification"
description = "{description}"
seed = 0

[controller]
name = "pd_ff"
params = {{ kp = 600.0, kd = 4.0 }}

[trajectory]
period = {d.period!r}
points = [
{rows},
]

[plant]
preset = "{preset}"

[simulation]
control_period = 1e-3
"""
