"""A run as functions of time for pictures: pose, desired pose, error and payload at any
instant, the desired path and the end-effector's trail as polylines, and the frame times.

Frame ``k`` of a picture sequence at ``fps`` frames per second played at ``speed`` times
real time shows the run at ``t_0 + k * speed / fps``; a run of duration ``D`` gives
``floor(D * fps / speed) + 1`` frames (its first and last instants both shown), e.g. 316
frames for the 10.5 s main job at 30 fps. Between recorded rows, poses are interpolated
linearly (rows are one control period apart, 1 ms for the shipped scenarios); the payload
is the value of the last row at or before the instant.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from veloce_mj.errors import VeloceError

if TYPE_CHECKING:
    from veloce_mj.engine.simulation import SimulationResult

FloatArray = npt.NDArray[np.float64]

#: Largest distance between a drawn polyline and the recorded points it stands for, m (a
#: quarter of a pixel of the default 640x480 front view): the lines look the same, and the
#: straight moves of a trajectory need a few segments instead of one per row (each segment
#: is a geom, and every geom costs the software renderer time).
POLYLINE_TOLERANCE_M = 5e-4


def frame_count(duration: float, fps: float, speed: float) -> int:
    """Frames of a sequence showing ``duration`` s of a run at ``fps`` played at ``speed``."""
    return int(math.floor(max(duration, 0.0) * fps / speed + 1e-9)) + 1


def frame_times(t_start: float, t_end: float, fps: float, speed: float) -> FloatArray:
    """Run time (s) shown by each frame, (n,): ``t_start + k * speed / fps``."""
    n = frame_count(t_end - t_start, fps, speed)
    return np.asarray(t_start + np.arange(n) * (speed / fps), dtype=np.float64)


def simplify(points: FloatArray, tolerance: float = POLYLINE_TOLERANCE_M) -> npt.NDArray[np.int_]:
    """Indices of the points of a polyline (n, 3) kept by the Ramer-Douglas-Peucker rule:
    every dropped point lies within ``tolerance`` m of the kept polyline. Rows with NaN (a
    diverged run) are dropped; the first and last finite rows are kept.
    """
    index = np.flatnonzero(np.all(np.isfinite(points), axis=1))
    p = points[index]
    n = len(p)
    if n <= 2:
        return index
    keep = np.zeros(n, dtype=bool)
    keep[[0, n - 1]] = True
    spans = [(0, n - 1)]
    while spans:
        a, b = spans.pop()
        if b <= a + 1:
            continue
        seg = p[b] - p[a]
        rel = p[a + 1 : b] - p[a]
        length2 = float(seg @ seg)
        along = np.clip(rel @ seg / length2, 0.0, 1.0) if length2 > 0 else np.zeros(len(rel))
        dist = np.linalg.norm(rel - along[:, None] * seg, axis=1)
        k = int(np.argmax(dist))
        if dist[k] > tolerance:
            keep[a + 1 + k] = True
            spans += [(a, a + 1 + k), (a + 1 + k, b)]
    return index[keep]


@dataclass(frozen=True)
class Instant:
    """What a picture shows at one time.

    Attributes
    ----------
    t : float
        Run time, s.
    X, X_d : ndarray
        Measured and desired pose [x, y, z, s] (4,), m.
    q : ndarray
        Recorded actuated angles (4,), rad (the fallback of unreachable poses).
    payload : float
        Payload mass, kg (0: none).
    error : float
        Cartesian tracking error ||x - x_d|| over x, y, z, m.
    """

    t: float
    X: FloatArray
    X_d: FloatArray
    q: FloatArray
    payload: float
    error: float


class RunTrack:
    """A recorded run seen as functions of time.

    Parameters
    ----------
    result : SimulationResult
        The run (rows ``t`` with ``X``, ``X_d``, ``q``, ``payload``).

    Raises
    ------
    VeloceError
        The run has fewer than two rows (nothing moves).
    """

    def __init__(self, result: SimulationResult) -> None:
        t = np.asarray(result.t, dtype=float)
        if len(t) < 2:
            raise VeloceError("the run has fewer than two recorded rows: nothing to show")
        self.name = result.scenario.name if result.scenario is not None else ""
        self.t = t
        self.X = np.asarray(result.X, dtype=float)
        self.X_d = np.asarray(result.X_d, dtype=float)
        self.q = np.asarray(result.q, dtype=float)
        self.payload = np.asarray(result.payload, dtype=float)

    @property
    def start(self) -> float:
        """First recorded time, s."""
        return float(self.t[0])

    @property
    def end(self) -> float:
        """Last recorded time, s."""
        return float(self.t[-1])

    def _interp(self, values: FloatArray, t: float) -> FloatArray:
        return np.array([np.interp(t, self.t, values[:, k]) for k in range(values.shape[1])])

    def at(self, t: float) -> Instant:
        """The run at time ``t`` s (clamped to the recorded span)."""
        t = min(max(float(t), self.start), self.end)
        X, X_d = self._interp(self.X, t), self._interp(self.X_d, t)
        row = max(int(np.searchsorted(self.t, t, side="right")) - 1, 0)
        payload = float(self.payload[row]) if len(self.payload) else 0.0
        error = float(np.linalg.norm(X[:3] - X_d[:3]))
        return Instant(t, X, X_d, self._interp(self.q, t), payload, error)

    def desired_path(self) -> FloatArray:
        """The desired end-effector path over the whole run, simplified, (k, 3) m."""
        xyz = self.X_d[:, :3]
        return xyz[simplify(xyz)]

    def trail(self) -> tuple[FloatArray, FloatArray]:
        """The end-effector's path over the whole run, simplified: (times (k,) s,
        points (k, 3) m); a picture at time t draws the points up to t, then to the pose at t."""
        xyz = self.X[:, :3]
        kept = simplify(xyz)
        return self.t[kept], xyz[kept]
