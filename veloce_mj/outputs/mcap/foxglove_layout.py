"""The Foxglove layouts of a run log, built from foxglove-sdk's layout model.

Left: a 3D panel following the ``base`` frame, showing ``/scene`` on the ``/tf`` frames and
the desired (axes) and actual (arrow) end-effector poses. Right, top to bottom: Cartesian
tracking errors (mm), applied torques (N m), the torque terms of joint q1 (applied and each
``tau_*`` term the controller declares), the end-effector pose X (m), the loop-closure gap
(m) and the payload (kg), each on its own axis; a controller family with torque terms beyond PD and
feed-forward (``tau_adaptive`` of MRAC-PD, L1-FF, Slotine-Li) also gets one panel per extra
term, all four joints. Every plot uses the message log time (``receiveTime``), i.e.
simulation time.

The shipped file ``veloce_mj/data/foxglove_layout.json`` (:data:`LAYOUT_PATH`) is
:func:`build_layout` without a controller: the torque terms every shipped controller declares
(``tau_pd``, ``tau_ff``), so that a log of any of them, the main job's PD-FF included, fills
every panel. ``build_layout("mrac_pd")`` (or :func:`write_layout` with ``controller=``) is the
layout of one controller family, from its declared signals.

Every panel is a ``foxglove.layouts`` object (``ThreeDeePanel``, ``PlotPanel``,
``PlotConfig``, ``PlotSeries``, ...) and its configuration is the model's own serialization,
so its keys are Foxglove's by construction. The file holds them in the format Foxglove
exports and imports (``Layouts > Import from file``; Lichtblick reads it too): ``configById``
(panel id ``<type>!<name>`` -> configuration, the panel title as ``foxglovePanelTitle``) and
``layout`` (a binary split tree of panel ids: ``first``, ``second``, ``direction``,
``splitPercentage``), with ``globalVariables``, ``userNodes`` and ``playbackConfig``; the SDK
model describes the panels, not that container. :func:`build_sdk_layout` gives the same
panels as a ``foxglove.layouts.Layout`` (the SDK's own format, e.g. for its notebook viewer).

The JSON file is generated from :func:`build_layout` (:func:`write_layout` rewrites it; a test
checks they agree).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from veloce_mj.errors import ControllerDefinitionError
from veloce_mj.outputs.mcap.channels import AXES, TORQUE_PREFIX, declared_signal_widths
from veloce_mj.resources import package_dir

if TYPE_CHECKING:
    from foxglove import layouts as fl

LAYOUT_PATH = package_dir() / "data" / "foxglove_layout.json"
JOINTS = ("q1", "q2", "q3", "q4")
#: Torque terms every shipped controller declares: the shipped layout plots only these.
COMMON_TERMS = ("tau_pd", "tau_ff")
#: Legend labels of the torque terms (others: the name without ``tau_``).
TERM_LABELS = {"tau_pd": "PD", "tau_ff": "feed-forward", "tau_adaptive": "adaptive"}
_COLORS = ("#4e98e2", "#f5774d", "#61cbff", "#b9d174", "#e06fd6")


@dataclass(frozen=True)
class _Panel:
    """One panel of the layout: its id name (``configById`` key after ``<type>!``) and the
    SDK model object."""

    name: str
    panel: fl.ThreeDeePanel | fl.PlotPanel


def _series(value: str, label: str, i: int) -> fl.PlotSeries:
    from foxglove import layouts as fl

    return fl.PlotSeries(
        value=value,
        label=label,
        enabled=True,
        timestamp_method="receiveTime",
        color=_COLORS[i % len(_COLORS)],
    )


def _plot(name: str, title: str, series: list[tuple[str, str]], y_label: str = "") -> _Panel:
    """A time plot of message paths ``series`` ((path, label), ...) titled ``title``."""
    from foxglove import layouts as fl

    config = fl.PlotConfig(
        paths=[_series(value, label, i) for i, (value, label) in enumerate(series)],
        show_x_axis_labels=True,
        show_y_axis_labels=True,
        show_legend=True,
        legend_display="floating",
        show_plot_values_in_legend=False,
        is_synced=True,
        x_axis_val="timestamp",
        sidebar_dimension=240,
        y_axis_label=y_label or None,
    )
    return _Panel(name, fl.PlotPanel(title=title, config=config))


def _three_d() -> _Panel:
    """The robot: ``/scene`` on the ``/tf`` frames, seen from the front, following ``base``."""
    from foxglove import layouts as fl

    # the model has no FrameTransforms class: any topic class with only `visible` set
    # serializes to {"visible": true}
    tf = fl.BaseRendererSceneUpdateTopicSettings(visible=True)
    config = fl.ThreeDeeConfig(
        camera_state=fl.ThreeDeeCameraState(
            perspective=True,
            distance=1.4,
            phi=65.0,
            theta_offset=35.0,
            target_offset=(0.0, 0.0, -0.4),
            target=(0.0, 0.0, 0.0),
            target_orientation=(0.0, 0.0, 0.0, 1.0),
            fovy=45.0,
            near=0.01,
            far=100.0,
        ),
        follow_mode="follow-pose",
        follow_tf="base",
        scene=fl.BaseRendererSceneSettings(
            transforms=fl.BaseRendererTransforms(show_label=False, axis_size=0.25)
        ),
        topics={
            "/tf": tf,
            "/scene": fl.BaseRendererSceneUpdateTopicSettings(visible=True),
            "/pose/desired": fl.BaseRendererPoseTopicSettings(
                visible=True, type="axis", axis_scale=0.6
            ),
            "/pose/actual": fl.BaseRendererPoseTopicSettings(
                visible=True, type="arrow", color="#f5774dff"
            ),
        },
        layers={
            "grid": fl.BaseRendererGridLayerSettings(
                visible=True,
                frame_id="base",
                size=1.0,
                divisions=20,
                line_width=1,
                color="#248eff66",
                position=(0.0, 0.0, -0.8),
                rotation=(0.0, 0.0, 0.0),
            )
        },
    )
    return _Panel("robot", fl.ThreeDeePanel(title="Robot (base frame)", config=config))


def _label(term: str) -> str:
    return TERM_LABELS.get(term, term.removeprefix(TORQUE_PREFIX))


def torque_terms(controller: str | None) -> list[str]:
    """The ``tau_*`` torque terms a layout plots: those ``controller`` (a registered name)
    declares, or :data:`COMMON_TERMS` for None.

    Raises
    ------
    ControllerDefinitionError
        An unknown controller, or one whose signal sizes are
        known only once it runs (its terms cannot be laid out in advance).
    """
    if controller is None:
        return list(COMMON_TERMS)
    widths = declared_signal_widths(controller)
    if widths is None:
        raise ControllerDefinitionError(
            f"controller {controller!r}: not registered, or its signals are not declared "
            f"with fixed sizes; no layout can be built for it"
        )
    return [k for k, w in widths.items() if k.startswith(TORQUE_PREFIX) and w == len(JOINTS)]


def _plots(terms: list[str]) -> list[_Panel]:
    """The right-hand column: errors, torques, torque terms, pose, extra terms, gap, payload."""
    extra = [t for t in terms if t not in COMMON_TERMS]
    return [
        _plot(
            "cartesian_error",
            "Cartesian tracking error X_d - X [mm]",
            [(f"/cartesian.error_mm.{a}", f"e_{a}") for a in AXES]
            + [("/cartesian.error_mm.norm", "|e|")],
            "mm",
        ),
        _plot(
            "torques",
            "Applied torques [N m]",
            [(f"/torques.applied.{j}", f"tau_{j}") for j in JOINTS],
            "N m",
        ),
        _plot(
            "torque_terms",
            "Torque terms, joint q1 [N m]",
            [("/torques.applied.q1", "applied")] + [(f"/torques.{t}.q1", _label(t)) for t in terms],
            "N m",
        ),
        _plot(
            "pose",
            "End-effector pose X: x, y, z, s [m]",
            [(f"/cartesian.actual.{a}", a) for a in AXES],
            "m",
        ),
        *(
            _plot(
                t,
                f"{_label(t).capitalize()} torques [N m]",
                [(f"/torques.{t}.{j}", f"{_label(t)} {j}") for j in JOINTS],
                "N m",
            )
            for t in extra
        ),
        _plot(  # one quantity per axis: a gap of ~1e-6 m beside 0-2 kg showed as a flat line
            "loop_gap",
            "Loop-closure gap [m]",
            [("/health.loop_gap_m", "loop gap")],
            "m",
        ),
        _plot("payload", "Payload [kg]", [("/health.payload_kg", "payload")], "kg"),
    ]


def _panels(controller: str | None) -> tuple[_Panel, list[_Panel]]:
    return _three_d(), _plots(torque_terms(controller))


def build_sdk_layout(controller: str | None = None) -> fl.Layout:
    """The layout as a ``foxglove.layouts.Layout`` (the SDK's format).

    Parameters
    ----------
    controller : str, optional
        A registered controller name (its family's panels), or None (the
        panels every shipped controller fills, as shipped).
    """
    from foxglove import layouts as fl

    robot, plots = _panels(controller)
    column = fl.SplitContainer(
        direction="column", items=[fl.SplitItem(content=p.panel) for p in plots]
    )
    return fl.Layout(
        content=fl.SplitContainer(
            direction="row",
            items=[fl.SplitItem(content=robot.panel), fl.SplitItem(content=column)],
        )
    )


def _panel_id(p: _Panel) -> str:
    from foxglove import layouts as fl

    kind = "3D" if isinstance(p.panel, fl.ThreeDeePanel) else "Plot"
    return f"{kind}!{p.name}"


def _exported_config(p: _Panel) -> dict[str, Any]:
    """A panel's ``configById`` entry: the model's serialization of its configuration (None
    fields left out), with its title as ``foxglovePanelTitle``."""
    serialized: dict[str, Any] = json.loads(p.panel.to_json())
    config: dict[str, Any] = serialized.get("config", {})
    if serialized.get("title"):
        config["foxglovePanelTitle"] = serialized["title"]
    return config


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


def build_layout(controller: str | None = None) -> dict[str, Any]:
    """The layout as a dict, in the format Foxglove exports and imports.

    Parameters
    ----------
    controller : str, optional
        A registered controller name (its family's panels), or None (the
        panels every shipped controller fills: the shipped file).

    Raises
    ------
    ControllerDefinitionError
        See :func:`torque_terms`.
    """
    robot, plots = _panels(controller)
    config = {_panel_id(p): _exported_config(p) for p in (robot, *plots)}
    return {
        "configById": config,
        "globalVariables": {},
        "userNodes": {},
        "playbackConfig": {"speed": 1.0},
        "layout": {
            "first": _panel_id(robot),
            "second": _split([_panel_id(p) for p in plots], "column"),
            "direction": "row",
            "splitPercentage": 50.0,
        },
    }


def load_layout(path: str | Path = LAYOUT_PATH) -> dict[str, Any]:
    """The shipped layout (or the one at ``path``) as a dict."""
    layout: dict[str, Any] = json.loads(Path(path).read_text())
    return layout


def write_layout(path: str | Path = LAYOUT_PATH, controller: str | None = None) -> Path:
    """Write :func:`build_layout` (of ``controller``, default: the shipped one) as JSON to
    ``path``."""
    path = Path(path)
    path.write_text(json.dumps(build_layout(controller), indent=2) + "\n")
    return path
