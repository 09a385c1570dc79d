"""The text drawn over a picture of a run: the scenario, time, tracking error, payload, and
what the two trace colours mean.

Each block is ``(corner, left column, right column)`` for MuJoCo's ``mjr_overlay`` (the same
call the interactive viewer's ``set_texts`` makes, so a rendered still and the viewer show
the same text). ``corner`` is a ``mujoco.mjtGridPos`` name.
"""

from __future__ import annotations

from veloce_mj.outputs.render.track import Instant

#: One overlay block: (corner, left column, right column); columns are lines joined by "\n".
Block = tuple[str, str, str]


def status_block(name: str, now: Instant, speed: float = 1.0, paused: bool = False) -> Block:
    """Top-left block: scenario, time, tracking error, payload (when on), speed (when not 1)."""
    rows = [("time", f"{now.t:6.3f} s"), ("error", f"{now.error * 1e3:.3f} mm")]
    if now.payload > 0:
        rows.append(("payload", f"{now.payload:g} kg"))
    if speed != 1.0:
        rows.append(("speed", f"{speed:g}x"))
    if paused:
        rows.append(("", "paused"))
    if name:
        rows.insert(0, ("scenario", name))
    return (
        "mjGRID_TOPLEFT",
        "\n".join(label for label, _ in rows),
        "\n".join(value for _, value in rows),
    )


def legend_block() -> Block:
    """Bottom-left block: the meaning of the trace colours."""
    return ("mjGRID_BOTTOMLEFT", "green\nmagenta", "desired path\nend-effector")


def blocks(name: str, now: Instant, speed: float = 1.0, paused: bool = False) -> list[Block]:
    """Every block of a picture of a run at ``now``."""
    return [status_block(name, now, speed, paused), legend_block()]
