"""Waiting for the clients of a :class:`~veloce_mj.outputs.mcap.live.LiveServer` in tests."""

from __future__ import annotations

import time

from veloce_mj.outputs.mcap.live import LiveServer


def wait_for_subscribers(
    server: LiveServer, topics: int | set[str] = 1, timeout: float = 5.0
) -> bool:
    """Wait until clients of ``server`` subscribed to ``topics`` (a set, or a count of topics).

    Returns
    -------
    bool
        True if they did within ``timeout`` seconds.
    """
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        subs = server.subscribed_topics()
        if (isinstance(topics, int) and len(subs) >= topics) or (
            isinstance(topics, set) and topics <= subs
        ):
            return True
        time.sleep(0.01)
    return False
