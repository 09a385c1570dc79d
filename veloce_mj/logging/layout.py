"""The Foxglove layout shipped with the package (``veloce_mj/data/foxglove_layout.json``).

A layout in the format Foxglove exports and imports (``Layouts > Import from file``):
``configById`` (panel id -> settings) and ``layout`` (a binary split tree of panel ids).
Left: a 3D panel following the ``base`` frame, showing ``/scene`` on the ``/tf`` frames and
the desired/actual end-effector poses. Right, top to bottom: Cartesian tracking errors (mm),
applied torques, the torque terms of joint 1 (PD / feed-forward / adaptive), the adaptive
torques of all joints, and the loop-gap health. Every plot uses the message log time
(``receiveTime``), i.e. simulation time.

The JSON file is generated from :func:`build_layout` (:func:`write_layout` rewrites it; a test
checks they agree).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from veloce_mj import PACKAGE_DIR

LAYOUT_PATH = PACKAGE_DIR / "data" / "foxglove_layout.json"
JOINTS = ("q1", "q2", "q3", "q4")
_COLORS = ("#4e98e2", "#f5774d", "#61cbff", "#b9d174", "#e06fd6")


def _plot(title: str, series: list[tuple[str, str]], y_label: str = "") -> dict[str, Any]:
    return {
        "title": title,
        "paths": [
            {
                "value": value,
                "enabled": True,
                "timestampMethod": "receiveTime",
                "label": label,
                "color": _COLORS[i % len(_COLORS)],
            }
            for i, (value, label) in enumerate(series)
        ],
        "showXAxisLabels": True,
        "showYAxisLabels": True,
        "showLegend": True,
        "legendDisplay": "floating",
        "showPlotValuesInLegend": False,
        "isSynced": True,
        "xAxisVal": "timestamp",
        "sidebarDimension": 240,
        **({"yAxisLabel": y_label} if y_label else {}),
    }


def _three_d() -> dict[str, Any]:
    return {
        "cameraState": {
            "perspective": True,
            "distance": 1.4,
            "phi": 65.0,
            "thetaOffset": 35.0,
            "targetOffset": [0.0, 0.0, -0.4],
            "target": [0.0, 0.0, 0.0],
            "targetOrientation": [0.0, 0.0, 0.0, 1.0],
            "fovy": 45.0,
            "near": 0.01,
            "far": 100.0,
        },
        "followMode": "follow-pose",
        "followTf": "base",
        "scene": {"transforms": {"showLabel": False, "axisScale": 0.25}},
        "transforms": {},
        "topics": {
            "/tf": {"visible": True},
            "/scene": {"visible": True},
            "/pose/desired": {"visible": True, "type": "axis", "axisScale": 0.6},
            "/pose/actual": {"visible": True, "type": "arrow", "color": "#f5774dff"},
        },
        "layers": {
            "grid": {
                "visible": True,
                "layerId": "foxglove.Grid",
                "frameId": "base",
                "size": 1.0,
                "divisions": 20,
                "lineWidth": 1,
                "color": "#248eff66",
                "position": [0.0, 0.0, -0.8],
                "rotation": [0.0, 0.0, 0.0],
            }
        },
        "publish": {
            "type": "point",
            "poseTopic": "/move_base_simple/goal",
            "pointTopic": "/clicked_point",
            "poseEstimateTopic": "/initialpose",
        },
        "imageMode": {},
    }


def _split(ids: list[str], direction: str) -> Any:
    """A balanced binary split tree over panel ids (equal shares)."""
    if len(ids) == 1:
        return ids[0]
    k = len(ids) // 2
    return {
        "first": _split(ids[:k], direction),
        "second": _split(ids[k:], direction),
        "direction": direction,
        "splitPercentage": 100.0 * k / len(ids),
    }


def build_layout() -> dict[str, Any]:
    """The layout as a dict (Foxglove's exported-layout format)."""
    plots = {
        "Plot!cartesian_error": _plot(
            "Cartesian tracking error X_d - X [mm]",
            [(f"/cartesian.error_mm.{a}", f"e_{a}") for a in ("x", "y", "z", "s")]
            + [("/cartesian.error_mm.norm", "|e|")],
            "mm",
        ),
        "Plot!torques": _plot(
            "Applied torques [N m]", [(f"/torques.applied.{j}", f"tau_{j}") for j in JOINTS], "N m"
        ),
        "Plot!torque_terms": _plot(
            "Torque terms, joint q1 [N m]",
            [
                ("/torques.applied.q1", "applied"),
                ("/torques.tau_pd.q1", "PD"),
                ("/torques.tau_ff.q1", "feed-forward"),
                ("/torques.tau_adaptive.q1", "adaptive"),
            ],
            "N m",
        ),
        "Plot!adaptive": _plot(
            "Adaptive torques [N m]",
            [(f"/torques.tau_adaptive.{j}", f"adaptive {j}") for j in JOINTS],
            "N m",
        ),
        "Plot!health": _plot(
            "Loop-closure gap [m] and payload [kg]",
            [("/health.loop_gap_m", "loop gap"), ("/health.payload_kg", "payload")],
        ),
    }
    config: dict[str, Any] = {"3D!robot": _three_d(), **plots}
    return {
        "configById": config,
        "globalVariables": {},
        "userNodes": {},
        "playbackConfig": {"speed": 1.0},
        "layout": {
            "first": "3D!robot",
            "second": _split(list(plots), "column"),
            "direction": "row",
            "splitPercentage": 50.0,
        },
    }


def load_layout(path: str | Path = LAYOUT_PATH) -> dict[str, Any]:
    """The shipped layout (or the one at ``path``) as a dict."""
    layout: dict[str, Any] = json.loads(Path(path).read_text())
    return layout


def plot_paths(layout: dict[str, Any]) -> list[str]:
    """Every message path the layout's plots read (e.g. ``/cartesian.error_mm.x``)."""
    return [
        p["value"]
        for key, cfg in layout["configById"].items()
        if key.startswith("Plot!")
        for p in cfg.get("paths", [])
    ]


def write_layout(path: str | Path = LAYOUT_PATH) -> Path:
    """Write :func:`build_layout` as JSON to ``path``."""
    path = Path(path)
    path.write_text(json.dumps(build_layout(), indent=2) + "\n")
    return path
