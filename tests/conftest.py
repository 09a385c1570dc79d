"""Shared fixtures: one loaded model per session (loading costs ~50 ms)."""

import pytest

from veloce_mj.model import VeloceModel


@pytest.fixture(scope="session")
def vm():
    return VeloceModel()
