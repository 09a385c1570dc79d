"""Workspace and singularity maps (thesis section 2.8, eqs 2.22-2.23) and trajectory checks.

A Cartesian grid of poses X = [x, y, z, s] (m) is classified and measured:

* **reachable**: :func:`veloce_mj.robot.kinematics.ik` (elbow-out branch) finds joint angles for the
  pose, i.e. every chain's elbow circle meets its forearm sphere. This is the geometric
  workspace: joint ranges and collisions are not modelled (the thesis gives none). The
  grid is classified in one vectorised pass by the closed-form IK's solvability test, then
  ``ik`` is run on every pose found reachable (and must solve it); see :func:`reachable`.
* at reachable poses, from :func:`veloce_mj.robot.kinematics.singularity_measures`:
  ``det_Jx`` (m^4; 0 at a parallel singularity, eq 2.22), ``det_Jq`` (m^8/rad^4; 0 at a
  serial singularity), ``cond_J`` (2-norm condition number
  of J = J_x^-1 J_q, mixed m/rad units: compare between poses only) and ``internal`` (eq 2.23,
  dimensionless, 0 at an internal singularity of the two-part plate). Unreachable poses hold
  NaN.

"Distance to singularity" along a trajectory (:func:`check_trajectory`) is reported, for each
measure, as its worst value along the path (min |det J_x|, min |det J_q|, max cond J,
min |internal|), the time it occurs and its ratio to the value at the workspace centre
``HOME`` (0, 0, -0.65, 0) m, where the robot is well conditioned. The engine's trajectory
builder refuses paths with |det J_x| below 1e-3 m^4 (:func:`veloce_mj.trajectory.
point_to_point`); the centre has about 0.056.

Plots (:func:`plot_workspace`): for each measure one PNG of slices: x-y maps at several
heights z (s = the slice value closest to 0) and the x-z map at y = 0, unreachable poses
grey; a checked trajectory is overlaid (its x-y and x-z projections).
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType
from typing import Any, Protocol, runtime_checkable

import numpy as np
import numpy.typing as npt

from veloce_mj.errors import ParameterError, UnreachablePoseError
from veloce_mj.memory import MAX_GRID_POINTS
from veloce_mj.robot import kinematics
from veloce_mj.robot.params import DEFAULT_PARAMS, VeloceParams

#: Workspace centre used as the reference of the relative margins, m.
HOME = np.array([0.0, 0.0, -0.65, 0.0])
#: Default grid: x, y, z ranges (m) and step, and the s values (m).
DEFAULT_X = (-0.55, 0.55)
DEFAULT_Y = (-0.55, 0.55)
DEFAULT_Z = (-0.90, 0.0)
DEFAULT_STEP = 0.025
DEFAULT_S = (-0.02, 0.0, 0.02)
MEASURES = ("det_Jx", "det_Jq", "cond_J", "internal")
UNITS = {"det_Jx": "m^4", "det_Jq": "m^8 rad^-4", "cond_J": "-", "internal": "-"}

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]


@runtime_checkable
class SampledPath(Protocol):
    """A sampled path, e.g. a :class:`~veloce_mj.trajectory.Trajectory`: times ``t`` (n,) s
    and poses ``X`` (n, 4) m."""

    @property
    def t(self) -> npt.ArrayLike: ...

    @property
    def X(self) -> npt.ArrayLike: ...


def _ik_ratio(Xb: FloatArray, params: VeloceParams) -> FloatArray:
    """|K / rho| per pose and chain (n, 4): the closed-form IK's solvability ratio (<= 1).

    The same quantity :func:`veloce_mj.robot.kinematics.ik` tests (kinematics module docstring:
    c_u cos q + c_z sin q = K has a solution iff |K| <= rho = sqrt(c_u^2 + c_z^2)).
    """
    c = kinematics.points_C(Xb, params) - params.R * kinematics.U
    cu = np.einsum("nik,ik->ni", c, kinematics.U)
    rho = np.hypot(cu, c[..., 2])
    K = (params.L**2 + np.einsum("nik,nik->ni", c, c) - params.l**2) / (2 * params.L)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(rho > 0, np.abs(K) / rho, np.inf)


def _bisect(Xb: FloatArray, idx: npt.NDArray[np.intp], ok: BoolArray, params: VeloceParams) -> None:
    """Classify poses by calling ik on halves until each batch solves or is one pose."""
    if idx.size == 0:
        return
    try:
        kinematics.ik(Xb[idx], params)
    except UnreachablePoseError:
        if idx.size > 1:
            half = idx.size // 2
            _bisect(Xb, idx[:half], ok, params)
            _bisect(Xb, idx[half:], ok, params)
        return
    ok[idx] = True


def reachable(X: npt.ArrayLike, params: VeloceParams = DEFAULT_PARAMS) -> bool | BoolArray:
    """Which poses :func:`~veloce_mj.robot.kinematics.ik` can solve.

    Fast path: the IK solvability ratio |K/rho| <= 1 for every chain, evaluated in one
    vectorised pass; then ``ik`` itself is run on all the poses found reachable, and must
    solve them. Should it not (an ``ik`` with further limits than the closed form), every
    pose is settled by ``ik`` alone, bisecting the batch.

    Parameters
    ----------
    X : array_like
        Poses, shape (n, 4) (or (4,)), m.
    params : VeloceParams, optional
        Robot parameters.

    Returns
    -------
    bool or BoolArray
        Boolean array, shape (n,) (a bool for one pose).
    """
    Xa = np.asarray(X, dtype=float)
    ok = _reachable_rows(np.atleast_2d(Xa), params, Xa.shape)
    return bool(ok[0]) if Xa.ndim == 1 else ok


def _reachable_rows(
    Xb: FloatArray, params: VeloceParams, shape: tuple[int, ...] | None = None
) -> BoolArray:
    """:func:`reachable` of poses (n, 4) m, always as an array (n,); ``shape`` is the
    caller's input shape, for the error message."""
    if Xb.ndim != 2 or Xb.shape[1] != 4:
        raise ParameterError(f"poses must have shape (n, 4), got {shape or Xb.shape}")
    finite = np.all(np.isfinite(Xb), axis=1)
    ok = np.zeros(len(Xb), dtype=bool)
    ok[finite] = np.all(_ik_ratio(Xb[finite], params) <= 1.0, axis=1)
    try:
        if ok.any():
            kinematics.ik(Xb[ok], params)
    except UnreachablePoseError:
        ok[:] = False
        live = np.flatnonzero(finite)
        for start in range(0, live.size, 4096):
            _bisect(Xb, live[start : start + 4096], ok, params)
    return ok


def measures(
    X: npt.ArrayLike, params: VeloceParams = DEFAULT_PARAMS
) -> dict[str, npt.NDArray[Any]]:
    """Reachability and the singularity measures at poses X (n, 4) m; NaN where unreachable.

    Returns
    -------
    dict[str, npt.NDArray[Any]]
        ``reachable`` (n,) bool and ``det_Jx``, ``det_Jq``, ``cond_J``, ``internal`` (n,).
    """
    Xb = np.atleast_2d(np.asarray(X, dtype=float))
    ok = _reachable_rows(Xb, params)
    out: dict[str, npt.NDArray[Any]] = {"reachable": ok}
    for m in MEASURES:
        out[m] = np.full(len(Xb), np.nan)
    if ok.any():
        with np.errstate(all="ignore"):
            sm = kinematics.singularity_measures(Xb[ok], params=params)
        for m in MEASURES:
            out[m][ok] = np.asarray(sm[m], dtype=float)
    return out


@dataclass(frozen=True)
class WorkspaceMap:
    """Measures on a grid of poses.

    Attributes
    ----------
    x, y, z, s : FloatArray
        The grid axes, m.
    reachable : BoolArray
        Bool, shape (nx, ny, nz, ns).
    det_Jx, det_Jq, cond_J, internal : FloatArray
        Same shape, NaN where unreachable (units in :data:`UNITS`).
    """

    x: FloatArray
    y: FloatArray
    z: FloatArray
    s: FloatArray
    reachable: BoolArray
    det_Jx: FloatArray
    det_Jq: FloatArray
    cond_J: FloatArray
    internal: FloatArray

    @property
    def shape(self) -> tuple[int, ...]:
        """(nx, ny, nz, ns)."""
        return self.reachable.shape

    def poses(self) -> FloatArray:
        """All grid poses, shape (nx, ny, nz, ns, 4), m."""
        return np.stack(np.meshgrid(self.x, self.y, self.z, self.s, indexing="ij"), axis=-1)

    def at(self, X: npt.ArrayLike) -> dict[str, Any]:
        """The values at the grid pose nearest to X (4,) m."""
        pose = np.asarray(X, dtype=float)
        idx = tuple(
            int(np.argmin(np.abs(ax - v)))
            for ax, v in zip((self.x, self.y, self.z, self.s), pose, strict=True)
        )
        out = {
            "X_m": [
                float(a[i]) for a, i in zip((self.x, self.y, self.z, self.s), idx, strict=True)
            ],
            "reachable": bool(self.reachable[idx]),
        }
        out.update({m: float(getattr(self, m)[idx]) for m in MEASURES})
        return out

    def summary(self, near_singular: float = 0.05) -> dict[str, Any]:
        """Counts, the reachable bounding box and the measures' ranges over reachable poses.

        Parameters
        ----------
        near_singular : float, optional
            A pose counts as near a singularity where a |det| or |internal| is below this fraction
            of its value at :data:`HOME`.
        """
        ok = self.reachable
        n_ok = int(ok.sum())
        out: dict[str, Any] = {
            "grid_points": int(ok.size),
            "reachable": n_ok,
            "reachable_fraction": n_ok / ok.size if ok.size else 0.0,
            "shape": list(ok.shape),
        }
        if n_ok:
            P = self.poses()[ok]
            out["reachable_box_m"] = {
                a: [float(P[:, i].min()), float(P[:, i].max())] for i, a in enumerate("xyzs")
            }
        home = measures(HOME[None])
        for m in MEASURES:
            v = getattr(self, m)[ok]
            if not v.size:
                continue
            entry: dict[str, Any] = {
                "min": float(np.min(v)),
                "max": float(np.max(v)),
                "min_abs": float(np.min(np.abs(v))),
                "unit": UNITS[m],
            }
            if m != "cond_J" and home["reachable"][0]:
                ref = abs(float(home[m][0]))
                entry["home"] = float(home[m][0])
                entry["near_singular_points"] = int(np.sum(np.abs(v) < near_singular * ref))
            else:
                entry["home"] = float(home[m][0])
            out[m] = entry
        return out

    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write every array to a ``.npz`` file."""
        out = Path(path)
        np.savez_compressed(
            out, **{k: getattr(self, k) for k in ("x", "y", "z", "s", "reachable", *MEASURES)}
        )
        return out


def _axis(lo_hi: Sequence[float], step: float, name: str) -> FloatArray:
    lo, hi = (float(v) for v in lo_hi)
    if not (math.isfinite(lo) and math.isfinite(hi) and lo <= hi):
        raise ParameterError(f"{name} range must satisfy lo <= hi, got {lo_hi}")
    count = math.floor((hi - lo) / step + 1e-9) + 1
    if count > MAX_GRID_POINTS:  # before allocating the axis (--step 1e-300)
        raise ParameterError(
            f"{name}: {count:.3g} grid points along it at step {step:g} m: too many (use a "
            f"coarser step)"
        )
    return np.round(lo + step * np.arange(int(count)), 12)  # no 1e-16 residue at 0


#: Grid points per task of a parallel map (a few seconds of work each).
CHUNK_POINTS = 4096


@dataclass(frozen=True)
class _Chunk:
    """One task of a parallel map: ``measures`` of its poses (picklable)."""

    params: VeloceParams

    def __call__(self, poses: FloatArray) -> dict[str, npt.NDArray[Any]]:
        return measures(poses, self.params)


def _measure_rows(
    rows: FloatArray,
    params: VeloceParams,
    jobs: int,
    progress: Callable[[int, int], None] | None,
) -> dict[str, npt.NDArray[Any]]:
    """:func:`measures` of the poses ``rows`` (n, 4) m, chunk by chunk, in ``jobs``
    processes (1: here); ``progress(points done, points)`` after each chunk. The result does
    not depend on ``jobs`` (every pose is measured alone, the chunks are put back in order)."""
    starts = range(0, len(rows), CHUNK_POINTS)
    chunks = [rows[i : i + CHUNK_POINTS] for i in starts]
    task = _Chunk(params)
    done: dict[int, dict[str, npt.NDArray[Any]]] = {}

    def keep(item: tuple[int, dict[str, npt.NDArray[Any]]]) -> None:
        done[item[0]] = item[1]
        if progress is not None:
            progress(min(len(done) * CHUNK_POINTS, len(rows)), len(rows))

    if jobs <= 1 or len(chunks) <= 1:
        for i, chunk in enumerate(chunks):
            keep((i, task(chunk)))
    else:
        from veloce_mj.design.worker_pool import WorkerPool

        with WorkerPool(min(jobs, len(chunks))) as pool:
            pool.stream(_Indexed(task), enumerate(chunks), keep, window=2 * jobs)
    parts = [done[i] for i in range(len(chunks))]
    return {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}


@dataclass(frozen=True)
class _Indexed:
    """``(i, fn(item))`` for ``(i, item)``: a chunk's place travels with its result."""

    fn: Callable[[FloatArray], dict[str, npt.NDArray[Any]]]

    def __call__(self, item: tuple[int, FloatArray]) -> tuple[int, dict[str, npt.NDArray[Any]]]:
        return item[0], self.fn(item[1])


def map_workspace(
    x: Sequence[float] = DEFAULT_X,
    y: Sequence[float] = DEFAULT_Y,
    z: Sequence[float] = DEFAULT_Z,
    s: Sequence[float] = DEFAULT_S,
    step: float = DEFAULT_STEP,
    params: VeloceParams = DEFAULT_PARAMS,
    jobs: int = 1,
    progress: Callable[[int, int], None] | None = None,
) -> WorkspaceMap:
    """Grid the workspace and compute reachability and the singularity measures.

    Parameters
    ----------
    x, y, z : Sequence[float], optional
        (lo, hi) ranges, m, sampled every ``step`` from lo (hi included when on the grid).
    s : Sequence[float], optional
        The screw-travel values to map, m.
    step : float, optional
        Grid step, m (> 0).
    params : VeloceParams, optional
        Robot parameters.
    jobs : int, optional
        Worker processes (1: this one); the map is the same for any number.
    progress : callable (done, total), optional
        Called with the grid points measured so far after each chunk of the grid.

    Returns
    -------
    WorkspaceMap
        :class:`WorkspaceMap` with arrays of shape (nx, ny, nz, ns).
    """
    if not (math.isfinite(step) and step > 0):
        raise ParameterError(f"step must be > 0, got {step}")
    ax = [_axis(x, step, "x"), _axis(y, step, "y"), _axis(z, step, "z")]
    s_ax = np.asarray(sorted(float(v) for v in s), dtype=float)
    if s_ax.size == 0:
        raise ParameterError("at least one s value is needed")
    n = ax[0].size * ax[1].size * ax[2].size * s_ax.size
    if n > MAX_GRID_POINTS:
        raise ParameterError(f"{n} grid points: too many (use a coarser step)")
    P = np.stack(np.meshgrid(*ax, s_ax, indexing="ij"), axis=-1)
    shape = P.shape[:-1]
    m = _measure_rows(P.reshape(-1, 4), params, jobs, progress)
    return WorkspaceMap(
        x=ax[0],
        y=ax[1],
        z=ax[2],
        s=s_ax,
        reachable=m["reachable"].reshape(shape),
        **{k: m[k].reshape(shape) for k in MEASURES},
    )


# --------------------------------------------------------------------------- trajectories


@dataclass(frozen=True)
class TrajectoryCheck:
    """Singularity margins along a trajectory.

    Attributes
    ----------
    reachable : bool
        Every sample reachable.
    first_unreachable_time : float or None
        Time of the first unreachable sample, s (None if none).
    min_abs_det_Jx, t_min_abs_det_Jx : float
        Smallest |det J_x| (m^4) and when (s).
    min_abs_det_Jq, t_min_abs_det_Jq : float
        Smallest |det J_q| and when.
    max_cond_J, t_max_cond_J : float
        Largest condition number of J and when.
    min_abs_internal, t_min_abs_internal : float
        Smallest |eq 2.23 value| and when.
    margins : dict[str, float]
        Each worst value relative to its value at :data:`HOME` (1 = as well conditioned as the
        centre; for cond J the ratio cond(HOME) / max cond).
    samples : int
        Number of samples checked.
    """

    reachable: bool
    first_unreachable_time: float | None
    min_abs_det_Jx: float
    t_min_abs_det_Jx: float
    min_abs_det_Jq: float
    t_min_abs_det_Jq: float
    max_cond_J: float
    t_max_cond_J: float
    min_abs_internal: float
    t_min_abs_internal: float
    margins: dict[str, float]
    samples: int

    def to_dict(self) -> dict[str, Any]:
        """The fields as a JSON-ready dict."""
        from dataclasses import asdict

        return asdict(self)


def check_trajectory(
    traj: SampledPath | npt.ArrayLike,
    params: VeloceParams = DEFAULT_PARAMS,
    t: npt.ArrayLike | None = None,
) -> TrajectoryCheck:
    """Minimum distance to singularity along a path.

    Parameters
    ----------
    traj : SampledPath or array_like
        A :class:`~veloce_mj.trajectory.Trajectory` (its ``t`` and ``X``), or an array of poses (n,
        4) m (then ``t`` gives the times, default the sample index).
    params : VeloceParams, optional
        Robot parameters.
    t : array_like or None, optional
        Sample times, s, when ``traj`` is an array.

    Returns
    -------
    TrajectoryCheck
        :class:`TrajectoryCheck` (worst values over the reachable samples; NaN if none).
    """
    if isinstance(traj, SampledPath):
        X = np.asarray(traj.X, dtype=float)
        times = np.asarray(traj.t, dtype=float)
    else:
        X = np.atleast_2d(np.asarray(traj, dtype=float))
        times = np.arange(len(X), dtype=float) if t is None else np.asarray(t, dtype=float)
    if X.ndim != 2 or X.shape[1] != 4 or len(times) != len(X) or len(X) == 0:
        raise ParameterError(
            f"expected poses (n, 4) with n times, got {X.shape}, {np.shape(times)}"
        )
    m = measures(X, params)
    ok = m["reachable"]
    home = measures(HOME[None], params)

    def worst(name: str, largest: bool = False) -> tuple[float, float]:
        v = m[name]
        if name != "cond_J":
            v = np.abs(v)
        if not ok.any():
            return math.nan, math.nan
        i = int(np.nanargmax(v) if largest else np.nanargmin(v))
        return float(v[i]), float(times[i])

    dx, tdx = worst("det_Jx")
    dq, tdq = worst("det_Jq")
    cj, tcj = worst("cond_J", largest=True)
    it, tit = worst("internal")
    margins = {
        "det_Jx": dx / abs(float(home["det_Jx"][0])),
        "det_Jq": dq / abs(float(home["det_Jq"][0])),
        "cond_J": float(home["cond_J"][0]) / cj if cj else math.nan,
        "internal": it / abs(float(home["internal"][0])),
    }
    bad = np.flatnonzero(~ok)
    return TrajectoryCheck(
        reachable=bool(ok.all()),
        first_unreachable_time=float(times[bad[0]]) if bad.size else None,
        min_abs_det_Jx=dx,
        t_min_abs_det_Jx=tdx,
        min_abs_det_Jq=dq,
        t_min_abs_det_Jq=tdq,
        max_cond_J=cj,
        t_max_cond_J=tcj,
        min_abs_internal=it,
        t_min_abs_internal=tit,
        margins=margins,
        samples=int(len(X)),
    )


# --------------------------------------------------------------------------- plots


def _slice_heights(z: FloatArray, reach_xy: BoolArray, n: int = 4) -> list[int]:
    """Indices of up to n heights spread over those where >= 10 % of the largest reachable
    x-y area is reachable."""
    count = reach_xy.sum(axis=(0, 1))
    live = np.flatnonzero(count >= 0.1 * count.max()) if count.max() else np.array([], int)
    if live.size == 0:
        live = np.arange(z.size)
    pick = np.unique(np.round(np.linspace(0, live.size - 1, min(n, live.size))).astype(int))
    return [int(live[i]) for i in pick]


@dataclass(frozen=True)
class _Style:
    """How one quantity is drawn: its data (nx, ny, nz, ns), colour map and limits."""

    label: str
    data: FloatArray
    cmap: str
    limits: dict[str, float]
    title: str


def _styles(wmap: WorkspaceMap) -> list[_Style]:
    """The quantities plotted: reachability, then each measure (log10 for cond J; a
    symmetric diverging map for a measure that changes sign)."""
    out = [
        _Style(
            "reachability",
            wmap.reachable.astype(float),
            "Greens",
            {"vmin": 0, "vmax": 1},
            "reachable (ik)",
        )
    ]
    for key in MEASURES:
        data = getattr(wmap, key)
        title, cmap = f"{key} [{UNITS[key]}]", "viridis"
        limits: dict[str, float] = {}
        if key == "cond_J":
            data, title, cmap = np.log10(data), "log10 cond J", "magma_r"
        finite = data[np.isfinite(data)]
        if finite.size and key != "cond_J":
            lim = float(np.max(np.abs(finite)))
            if np.min(finite) < 0 < np.max(finite):
                cmap, limits = "RdBu_r", {"vmin": -lim, "vmax": lim}
        out.append(_Style(key, data, cmap, limits, title))
    return out


def _plot_quantity(
    plt: ModuleType,
    wmap: WorkspaceMap,
    style: _Style,
    heights: Sequence[int],
    trajectory_X: FloatArray | None,
    path: Path,
) -> None:
    """One figure: x-y slices at ``heights`` (indices of z), then the x-z slice at y = 0."""
    k_s = int(np.argmin(np.abs(wmap.s)))
    j_y = int(np.argmin(np.abs(wmap.y)))
    mm = 1e3
    ext_xy = [wmap.x[0] * mm, wmap.x[-1] * mm, wmap.y[0] * mm, wmap.y[-1] * mm]
    ext_xz = [wmap.x[0] * mm, wmap.x[-1] * mm, wmap.z[0] * mm, wmap.z[-1] * mm]
    shown = {
        "origin": "lower",
        "cmap": style.cmap,
        "aspect": "equal",
        "interpolation": "nearest",
        **style.limits,
    }
    ncol = len(heights) + 1
    # constrained layout: each panel's labels keep clear of its neighbours'
    fig, axes = plt.subplots(
        1, ncol, figsize=(3.3 * ncol, 3.6), squeeze=False, layout="constrained"
    )
    axes = axes[0]
    im = None
    for a, kz in zip(axes[:-1], heights, strict=False):
        im = a.imshow(style.data[:, :, kz, k_s].T, extent=ext_xy, **shown)
        a.set_title(f"z = {wmap.z[kz] * mm:.0f} mm, s = {wmap.s[k_s] * mm:.0f} mm", fontsize=8)
        a.set_xlabel("x [mm]")
        a.set_facecolor("0.85")
        if kz == heights[0]:
            a.set_ylabel("y [mm]")
        else:  # the x-y slices share their y axis: its numbers once, on the first
            a.sharey(axes[0])
            a.tick_params(labelleft=False)
        if trajectory_X is not None:
            a.plot(trajectory_X[:, 0] * mm, trajectory_X[:, 1] * mm, "k-", lw=0.8)
    a = axes[-1]
    im = a.imshow(style.data[:, j_y, :, k_s].T, extent=ext_xz, **shown)
    a.set_title(f"y = {wmap.y[j_y] * mm:.0f} mm, s = {wmap.s[k_s] * mm:.0f} mm", fontsize=8)
    a.set_xlabel("x [mm]")
    a.set_ylabel("z [mm]")
    a.set_facecolor("0.85")
    if trajectory_X is not None:
        a.plot(trajectory_X[:, 0] * mm, trajectory_X[:, 2] * mm, "k-", lw=0.8)
    if im is not None:
        fig.colorbar(im, ax=list(axes), shrink=0.8, label=style.title)
    fig.suptitle(f"VELOCE workspace: {style.title}", fontsize=10)
    fig.savefig(path, dpi=100)
    plt.close(fig)


def plot_workspace(
    wmap: WorkspaceMap,
    out_dir: str | os.PathLike[str],
    *,
    trajectory_X: FloatArray | None = None,
    n_heights: int = 4,
) -> list[Path]:
    """One PNG per quantity (reachability, det J_x, det J_q, cond J, internal), as slices.

    Parameters
    ----------
    wmap : WorkspaceMap
        The map.
    out_dir : str or os.PathLike[str]
        Folder for ``workspace_<quantity>.png``.
    trajectory_X : FloatArray or None, optional
        Poses (n, 4) m of a trajectory to overlay, or None.
    n_heights : int, optional
        Number of x-y slices.

    Returns
    -------
    list[Path]
        The PNG paths.
    """
    from veloce_mj.outputs.plots import pyplot

    plt = pyplot()
    folder = Path(out_dir)
    folder.mkdir(parents=True, exist_ok=True)
    k_s = int(np.argmin(np.abs(wmap.s)))
    heights = _slice_heights(wmap.z, wmap.reachable[:, :, :, k_s], n_heights)
    paths = []
    for style in _styles(wmap):
        path = folder / f"workspace_{style.label.lower()}.png"
        _plot_quantity(plt, wmap, style, heights, trajectory_X, path)
        paths.append(path)
    return paths
