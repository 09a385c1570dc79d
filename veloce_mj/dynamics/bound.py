"""The control-input gain bound b = max ||M(q)^-1||_inf (thesis section 6.5, Fig 6.2).

Eq. 6.15 writes the dynamics as q_ddot = M^-1 Gamma - M^-1 (C q_dot + G); the L1 adaptive
controller needs a bound b on the input gain, taken as the largest infinity norm (maximum
absolute row sum, 1/(kg m^2)) of M(q)^-1 over the workspace. The thesis finds b = 160
"at the limit of the reachable workspace" and plots it in Fig 6.2.

Grid (choice; the thesis gives none): the workspace box of the Appendix 6 trajectories,
x, y in [-0.15, 0.15] m, z in [-0.70, -0.60] m, s in [-0.02, 0.02] m (:data:`WORKSPACE_BOX`),
regularly sampled (default 13 x 13 x 5 x 5 poses, both ends included, so the box faces where
the norm peaks are on the grid). Poses that some chain cannot reach, or closer to a parallel
singularity than |det J_x| = 1e-3 m^4 (the trajectory generator's limit), are excluded and
counted. The figure shows, for each model, the maximum of ||M^-1||_inf over z and s at each
(x, y), and marks the overall maximum.
"""

from __future__ import annotations

import itertools
import json
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from veloce_mj.errors import OutputError, ParameterError, UnreachablePoseError
from veloce_mj.memory import MAX_GRID_POINTS
from veloce_mj.robot import kinematics
from veloce_mj.robot.params import DEFAULT_PARAMS, VeloceParams

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from veloce_mj.dynamics.base import Dynamics

#: A float64 array (shapes and units in each docstring).
FloatArray = npt.NDArray[np.float64]
#: A box ((xmin, xmax), (ymin, ymax), (zmin, zmax), (smin, smax)), m.
Box = Sequence[Sequence[float]]

#: (min, max) of x, y, z, s, m: the Appendix 6 workspace box.
WORKSPACE_BOX = ((-0.15, 0.15), (-0.15, 0.15), (-0.70, -0.60), (-0.02, 0.02))
#: The thesis' bound (section 6.5), 1/(kg m^2).
THESIS_B = 160.0
#: Smallest |det J_x| (m^4) kept on the grid (as :func:`veloce_mj.trajectory.point_to_point`).
MIN_DET_JX = 1e-3


@dataclass
class BoundResult:
    """Result of :func:`bound`.

    Attributes
    ----------
    summary : dict[str, Any]
        JSON-ready dict: per model b, pose and joint angles where it occurs.
    X : FloatArray
        (m, 4) grid poses kept, m.
    axes : tuple[FloatArray, ...]
        The grid axes (x, y, z, s), m.
    norms : dict[str, FloatArray]
        Model name -> (m,) ||M^-1||_inf at each pose, 1/(kg m^2).
    """

    summary: dict[str, Any]
    X: FloatArray
    axes: tuple[FloatArray, ...]
    norms: dict[str, FloatArray] = field(default_factory=dict)


def workspace_grid(
    n_xy: int = 13,
    n_z: int = 5,
    n_s: int = 5,
    box: Box = WORKSPACE_BOX,
    params: VeloceParams = DEFAULT_PARAMS,
    min_det_jx: float = MIN_DET_JX,
) -> tuple[FloatArray, FloatArray, tuple[FloatArray, ...], int]:
    """Reachable grid poses.

    Parameters
    ----------
    n_xy, n_z, n_s : int, optional
        Points per axis (x and y share n_xy), each >= 1.
    box : Box, optional
        ((xmin, xmax), (ymin, ymax), (zmin, zmax), (smin, smax)), m.
    min_det_jx : float, optional
        Smallest |det J_x| kept, m^4.

    Returns
    -------
    X : FloatArray
        (m, 4) kept poses, m.
    q : FloatArray
        (m, 4) their joint angles, rad.
    axes : tuple[FloatArray, ...]
        The grid axes (x, y, z, s), m.
    excluded : int
        Number of excluded poses.
    """
    if min(n_xy, n_z, n_s) < 1:
        raise ParameterError("grid sizes must be >= 1")
    points = n_xy * n_xy * n_z * n_s
    if points > MAX_GRID_POINTS:  # before any allocation (--grid 2147483648 took 23 GiB)
        raise ParameterError(
            f"a grid of {points:,} poses ({n_xy} x {n_xy} x {n_z} x {n_s}): more than "
            f"{MAX_GRID_POINTS:,} (a coarser grid)"
        )
    edges = np.asarray(box, dtype=float)
    if edges.shape != (4, 2) or np.any(edges[:, 1] < edges[:, 0]):
        raise ParameterError("box must be 4 (min, max) pairs with min <= max (m)")
    axes = tuple(
        np.linspace(lo, hi, n) for (lo, hi), n in zip(edges, (n_xy, n_xy, n_z, n_s), strict=True)
    )
    X = np.array(list(itertools.product(*axes)))
    try:
        q = kinematics.ik(X, params)
        ok = np.ones(len(X), dtype=bool)
    except UnreachablePoseError:
        ok = np.zeros(len(X), dtype=bool)
        q = np.zeros_like(X)
        for i, x in enumerate(X):
            try:
                q[i] = kinematics.ik(x, params)
                ok[i] = True
            except UnreachablePoseError:
                pass
    det = np.zeros(len(X))
    det[ok] = np.abs(np.linalg.det(kinematics.jacobians(X[ok], q[ok], params)[0]))
    ok &= det >= min_det_jx
    if not ok.any():
        raise ParameterError("no reachable, non-singular pose on the grid")
    return X[ok], q[ok], axes, int((~ok).sum())


def inverse_mass_norm(M: FloatArray) -> FloatArray:
    """||M^-1||_inf (max absolute row sum) of each (n, 4, 4) mass matrix: (n,), 1/(kg m^2)."""
    norm: FloatArray = np.abs(np.linalg.inv(M)).sum(axis=2).max(axis=1)
    return norm


def bound(
    models: Iterable[str] | dict[str, Dynamics] | None = None,
    n_xy: int = 13,
    n_z: int = 5,
    n_s: int = 5,
    box: Box = WORKSPACE_BOX,
    model_path: str | Path | None = None,
    params: VeloceParams = DEFAULT_PARAMS,
) -> BoundResult:
    """b = max ||M(q)^-1||_inf over the workspace grid, for each model.

    Parameters
    ----------
    models : Iterable[str] or dict[str, Dynamics] or None, optional
        Names (default: thesis, corrected, pinocchio, mujoco) or a dict name ->
        :class:`~veloce_mj.dynamics.base.Dynamics`.
    n_xy, n_z, n_s : int, optional
        Points per axis of the grid (see :func:`workspace_grid`).
    box : Box, optional
        The grid's box (see :func:`workspace_grid`), m.
    model_path : str or Path or None, optional
        MJCF file for the multibody models.
    params : VeloceParams, optional
        Robot parameters.
    """
    from veloce_mj.dynamics import MODEL_NAMES, make_dynamics

    if models is None:
        models = MODEL_NAMES
    if isinstance(models, dict):
        dyns: Mapping[str, Dynamics] = models
    else:
        dyns = {name: make_dynamics(name, model_path, params) for name in models}
    X, q, axes, excluded = workspace_grid(n_xy, n_z, n_s, box, params)
    result = BoundResult(summary={}, X=X, axes=axes)
    per_model = {}
    for name, dyn in dyns.items():
        norms = inverse_mass_norm(dyn.mass_batch(q, X))
        result.norms[name] = norms
        k = int(np.argmax(norms))
        per_model[name] = {
            "b": float(norms[k]),
            "pose_m": X[k].tolist(),
            "q_rad": q[k].tolist(),
            "min": float(norms.min()),
            "ratio_to_thesis_b": float(norms[k] / THESIS_B),
        }
    result.summary = {
        "thesis_b": THESIS_B,
        "grid": {
            "box_m": np.asarray(box, dtype=float).tolist(),
            "points_per_axis": [n_xy, n_xy, n_z, n_s],
            "poses": int(len(X)),
            "excluded": excluded,
            "min_det_jx_m4": MIN_DET_JX,
        },
        "models": per_model,
    }
    return result


def markdown(summary: Mapping[str, Any]) -> str:
    """The bound table as Markdown."""
    g = summary["grid"]
    lines = [
        f"# Control-input gain bound b = max ||M^-1||_inf (thesis b = {summary['thesis_b']:g})",
        "",
        f"Grid: {g['poses']} poses ({' x '.join(map(str, g['points_per_axis']))}, "
        f"{g['excluded']} excluded) in the box {g['box_m']} m.",
        "",
        "| model | b (1/(kg m^2)) | b / 160 | pose x, y, z, s (mm) | min over grid |",
        "|---|---|---|---|---|",
    ]
    for name, v in summary["models"].items():
        pose = ", ".join(f"{1e3 * c:.0f}" for c in v["pose_m"])
        lines.append(
            f"| {name} | {v['b']:.2f} | {v['ratio_to_thesis_b']:.3f} | {pose} | {v['min']:.2f} |"
        )
    return "\n".join(lines) + "\n"


def figure(result: BoundResult) -> Figure:
    """Fig 6.2-like figure: max over (z, s) of ||M^-1||_inf on the (x, y) grid, per model."""
    from matplotlib.figure import Figure

    xs, ys = result.axes[0], result.axes[1]
    names = list(result.norms)
    fig = Figure(figsize=(4.2 * len(names), 4.0), layout="constrained")
    axes = np.atleast_1d(fig.subplots(1, len(names)))
    vmax = max(v.max() for v in result.norms.values())
    vmin = min(v.min() for v in result.norms.values())
    ix = np.abs(result.X[:, :1] - xs[None]).argmin(axis=1)
    iy = np.abs(result.X[:, 1:2] - ys[None]).argmin(axis=1)
    mesh = None
    for ax, name in zip(axes, names, strict=True):
        img = np.full((len(ys), len(xs)), np.nan)
        np.fmax.at(img, (iy, ix), result.norms[name])
        mesh = ax.pcolormesh(
            1e3 * xs, 1e3 * ys, img, shading="nearest", vmin=vmin, vmax=vmax, cmap="viridis"
        )
        info = result.summary["models"][name]
        px, py = (1e3 * c for c in info["pose_m"][:2])
        ax.plot(px, py, "r*", ms=12)
        ax.set_title(f"{name}: b = {info['b']:.1f}")
        ax.set_xlabel("x (mm)")
        ax.set_aspect("equal")
    axes[0].set_ylabel("y (mm)")
    assert mesh is not None  # one panel per model, at least one model
    fig.colorbar(mesh, ax=list(axes), label="max over z, s of ||M^-1||_inf (1/(kg m^2))")
    fig.suptitle(f"Control input gain bound (thesis Fig 6.2: b = {THESIS_B:g})")
    return fig


def write_report(result: BoundResult, out_dir: str | Path) -> dict[str, str]:
    """Write ``bound.md``, ``bound.json`` and ``bound.png`` to ``out_dir``; returns the paths."""
    out = Path(out_dir)
    try:
        out.mkdir(parents=True, exist_ok=True)
        paths = {"markdown": out / "bound.md", "json": out / "bound.json", "png": out / "bound.png"}
        paths["markdown"].write_text(markdown(result.summary))
        figure(result).savefig(paths["png"], dpi=110)
        summary = dict(result.summary, files={k: str(v) for k, v in paths.items()})
        paths["json"].write_text(json.dumps(summary, indent=2))
    except OSError as exc:
        raise OutputError(f"cannot write the bound report to {out}: {exc}") from None
    return {k: str(v) for k, v in paths.items()}
