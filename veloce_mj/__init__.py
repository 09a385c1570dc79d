"""veloce-mj: a workbench for control of the VELOCE 4-DOF parallel robot.

One package per layer, a lower layer never importing a higher one (``docs/architecture.md``;
enforced by ``tests/test_architecture.py``): the top-level modules (``errors``, ``files``,
``interrupts``, ``jit``, ``resources``) -> :mod:`~veloce_mj.robot` ->
:mod:`~veloce_mj.fractional`, ``metrics`` -> :mod:`~veloce_mj.dynamics`, ``trajectory``,
:mod:`~veloce_mj.cache` -> :mod:`~veloce_mj.control` -> :mod:`~veloce_mj.plant` ->
:mod:`~veloce_mj.engine` -> :mod:`~veloce_mj.outputs` -> :mod:`~veloce_mj.design`,
:mod:`~veloce_mj.identification`, :mod:`~veloce_mj.report`, :mod:`~veloce_mj.bench` ->
:mod:`~veloce_mj.cli` -> ``launcher``.

Importing the package runs nothing: ``PACKAGE_DIR`` (the package's folder), ``MODEL_PATH``
(the shipped robot model, package data of an installed wheel, :mod:`veloce_mj.resources`) and
``__version__`` (the installed metadata, :mod:`importlib.metadata`) are computed on first
access. The ``veloce`` program (:mod:`veloce_mj.launcher`) holds the signals from its first
line, which is only as early as this package's import is short.
"""

from __future__ import annotations

TYPE_CHECKING = False  # typing's own constant, without importing typing (milliseconds)

__all__ = ["MODEL_PATH", "PACKAGE_DIR", "__version__"]


def _read_version() -> str:
    """The installed distribution's version, or ``0.0.0+src`` from an uninstalled tree."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("veloce-mj")
    except PackageNotFoundError:  # running from a source tree without installation
        return "0.0.0+src"


def _lazy_attribute(name: str) -> object:
    from pathlib import Path

    if name == "__version__":
        return _read_version()
    if name == "PACKAGE_DIR":
        return Path(__file__).resolve().parent
    if name == "MODEL_PATH":
        from veloce_mj import resources

        return resources.model_path()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


if TYPE_CHECKING:
    from pathlib import Path

    __version__: str  # the type checker sees the attributes, not the lazy hook below
    PACKAGE_DIR: Path
    MODEL_PATH: Path
else:

    def __getattr__(name: str) -> object:
        """Module attributes computed on first access (PEP 562, module docstring)."""
        value = _lazy_attribute(name)
        globals()[name] = value  # later accesses skip this function
        return value
