"""Versions of the packages and the platform that made a log (its ``versions`` record)."""

from __future__ import annotations

import functools
import platform
from importlib.metadata import PackageNotFoundError, version

#: Record key -> distribution name of the packages whose versions a log records.
PACKAGES = (
    ("veloce-mj", "veloce-mj"),
    ("mujoco", "mujoco"),
    ("pinocchio", "pin"),
    ("foxglove-sdk", "foxglove-sdk"),
    ("mcap", "mcap"),
    ("numpy", "numpy"),
    ("scipy", "scipy"),
)


def versions() -> dict[str, str]:
    """Versions of the packages and engines that made the log (looked up once per process).

    Returns
    -------
    dict of str to str
        Package (:data:`PACKAGES` keys; ``"not installed"`` when absent), plus ``python``
        and ``platform``.
    """
    return dict(_versions())


@functools.lru_cache(maxsize=1)
def _versions() -> tuple[tuple[str, str], ...]:
    out: dict[str, str] = {}
    for key, dist in PACKAGES:
        try:
            out[key] = version(dist)
        except PackageNotFoundError:
            out[key] = "not installed"
    out["python"] = platform.python_version()
    out["platform"] = platform.platform()
    return tuple(out.items())
