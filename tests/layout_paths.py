"""What the tests read of a Foxglove layout (:mod:`veloce_mj.outputs.mcap.foxglove_layout`)."""

from __future__ import annotations

from typing import Any


def plot_paths(layout: dict[str, Any]) -> list[str]:
    """Every message path the layout's plots read (e.g. ``/cartesian.error_mm.x``)."""
    return [
        p["value"]
        for key, cfg in layout["configById"].items()
        if key.startswith("Plot!")
        for p in cfg.get("paths", [])
    ]
