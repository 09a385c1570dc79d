"""Shared fixtures: one loaded model per session (loading costs ~50 ms)."""

import numpy as np
import pytest

from veloce_mj.model import VeloceModel


@pytest.fixture(scope="session")
def vm():
    return VeloceModel()


def workspace_poses(n: int, seed: int = 0) -> np.ndarray:
    """Random poses (n, 4) in the issue's workspace box: x, y in +-0.15, z in [-0.7, -0.6],
    s in +-0.02 (m)."""
    rng = np.random.default_rng(seed)
    lo = np.array([-0.15, -0.15, -0.70, -0.02])
    hi = np.array([0.15, 0.15, -0.60, 0.02])
    return lo + (hi - lo) * rng.random((n, 4))
