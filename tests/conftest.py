"""Shared fixtures, and a cache folder of the test run's own.

The suite never reads or writes the user's caches: before anything of veloce-mj is imported,
this module points every cache at one fresh empty folder of the run, shared by the xdist
workers (their environment is inherited from the controller) and removed at the end:
``VELOCE_CACHE_DIR`` for numba's compiled laws, the feed-forward and the trajectory;
``XDG_CACHE_HOME`` and ``MPLCONFIGDIR`` for what else would land under the home folder;
``HYPOTHESIS_STORAGE_DIRECTORY`` for Hypothesis's examples and constants, which would land
in ``.hypothesis/`` of the current folder. Where ``PYTHONDONTWRITEBYTECODE`` is set, also
``PYTHONPYCACHEPREFIX`` for Python's bytecode, so that the suite's short ``veloce``
processes compile the package's sources once, not each; elsewhere bytecode stays where
Python keeps it (a prefix would make every process of the suite ignore the installed
libraries' compiled bytecode and compile numba's, scipy's and matplotlib's sources again:
3.6-4.0 s for a first import against 1.1-1.3 s). So a law that no longer compiles cannot
hide behind a warm cache, and two suites on one machine do not meet.
``VELOCE_TEST_CACHE_DIR=FOLDER`` runs the suite with that folder instead (kept: a
developer's warm cache for the tests, never the user's own).

A cold loop's kernels are compiled in one process here (``VELOCE_SPLIT_COMPILE=0`` unless
set): the suite's two workers keep both cores busy, where a forked copy compiling beside
each cold compile only adds its start-up (measured: the suite 185 s with it, 174 s
without). ``tests/test_split_compile.py`` and the long
``test_a_cold_loop_gets_its_shared_kernels_compiled_by_a_forked_copy`` test the split.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path

#: Set by the process that made the run's folder; its workers keep what they inherit.
_OWNER = "VELOCE_TEST_CACHE_OWNER"


def _isolate_caches() -> Path | None:
    """Point the caches at the run's folder; returns it when this process made it."""
    if os.environ.get(_OWNER):
        return None
    given = os.environ.get("VELOCE_TEST_CACHE_DIR")
    root = Path(given) if given else Path(tempfile.mkdtemp(prefix="veloce-mj-tests-"))
    os.environ[_OWNER] = str(os.getpid())
    os.environ["VELOCE_CACHE_DIR"] = str(root / "veloce-mj")
    os.environ["XDG_CACHE_HOME"] = str(root / "xdg-cache")
    os.environ["MPLCONFIGDIR"] = str(root / "matplotlib")
    os.environ["HYPOTHESIS_STORAGE_DIRECTORY"] = str(root / "hypothesis")  # not .hypothesis/
    if os.environ.pop("PYTHONDONTWRITEBYTECODE", None) is not None:
        os.environ["PYTHONPYCACHEPREFIX"] = str(root / "bytecode")
    os.environ.pop("NUMBA_CACHE_DIR", None)  # it would win over VELOCE_CACHE_DIR
    os.environ.setdefault("VELOCE_SPLIT_COMPILE", "0")  # module docstring
    return None if given else root


_RUN_CACHE = _isolate_caches()


def _take_sigint_back() -> None:
    """A suite started as a shell's background job (``pytest ... &``) inherits SIGINT
    ignored, and so would every process it starts: the signal tests need Ctrl-C to act as
    it does at a terminal, so the run gets Python's own handler back (its children then
    start with the default action)."""
    import signal

    if signal.getsignal(signal.SIGINT) == signal.SIG_IGN:
        signal.signal(signal.SIGINT, signal.default_int_handler)


_take_sigint_back()

import pytest  # noqa: E402  (after the caches are isolated: the imports below read them)

from veloce_mj.robot.model import VeloceModel  # noqa: E402


def pytest_unconfigure(config: pytest.Config) -> None:
    if _RUN_CACHE is not None:  # only the process that made it (the workers got None)
        shutil.rmtree(_RUN_CACHE, ignore_errors=True)


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """The tests of a module that use one of its module-scoped fixtures run in one xdist
    worker (``--dist loadgroup``, pyproject.toml): spread over two workers, each would build
    the fixture (a Monte-Carlo comparison, its compilations) once of its own."""
    for item in items:
        info = getattr(item, "_fixtureinfo", None)
        if info is None:
            continue
        for name in item.fixturenames:
            defs = info.name2fixturedefs.get(name)
            if defs and defs[-1].scope == "module":
                item.add_marker(pytest.mark.xdist_group(item.module.__name__))
                break


@pytest.fixture(scope="session")
def vm():
    """The shipped model, loaded once per session."""
    return VeloceModel()
