"""The suite's caches are its own (tests/conftest.py): nothing lands in the user's home."""

from __future__ import annotations

import os
from pathlib import Path

import numba

from veloce_mj import files


def _run_folder() -> Path:
    return Path(os.environ["VELOCE_CACHE_DIR"])


def test_every_cache_folder_lies_in_the_run_folder():
    home_cache = Path.home() / ".cache" / "veloce-mj"
    root = _run_folder()
    assert os.environ.get("NUMBA_CACHE_DIR") is None
    for kind in ("feedforward", "trajectory", "numba"):
        assert files.cache_folder(kind) == root / kind
        assert not files.cache_folder(kind).is_relative_to(home_cache)
    assert Path(numba.config.CACHE_DIR) == root / "numba"


def test_the_run_folder_is_not_the_users():
    root = _run_folder().resolve()
    assert not root.is_relative_to(Path.home().resolve() / ".cache")
    assert Path(os.environ["MPLCONFIGDIR"]).resolve().parent == root.parent


def test_hypothesis_keeps_its_examples_in_the_run_folder():
    """Hypothesis's storage (examples, constants) is the run's, not ``.hypothesis/`` of the
    current folder."""
    from hypothesis.configuration import storage_directory

    root = _run_folder().parent
    assert Path(os.environ["HYPOTHESIS_STORAGE_DIRECTORY"]) == root / "hypothesis"
    where = storage_directory("examples")  # a Path, or (Hypothesis >= 6.13x) a holder of one
    assert Path(getattr(where, "path", where)).is_relative_to(root)
