"""Helpers shared by several test modules (imported as a module; fixtures live in conftest)."""

import numpy as np


def workspace_poses(n: int, seed: int = 0) -> np.ndarray:
    """Random poses (n, 4) in the issue's workspace box: x, y in +-0.15, z in [-0.7, -0.6],
    s in +-0.02 (m)."""
    rng = np.random.default_rng(seed)
    lo = np.array([-0.15, -0.15, -0.70, -0.02])
    hi = np.array([0.15, 0.15, -0.60, 0.02])
    return lo + (hi - lo) * rng.random((n, 4))
