"""veloce-mj: a workbench for control of the VELOCE 4-DOF parallel robot.

Layers (lower never imports higher): params/errors -> kinematics, fractional, metrics ->
model, dynamics, trajectory -> simulation, logs, plots -> design, report -> cli.

Importing the package is cheap (no numpy, no MuJoCo): ``__version__`` is read from the
installed metadata on first access, since :mod:`importlib.metadata` alone costs ~20 ms.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from veloce_mj import resources as _resources

__all__ = ["MODEL_PATH", "PACKAGE_DIR", "__version__"]

#: The package's folder.
PACKAGE_DIR = Path(__file__).resolve().parent
#: The shipped robot model (package data of an installed wheel; veloce_mj/resources.py).
MODEL_PATH = _resources.model_path()


def _read_version() -> str:
    """The installed distribution's version, or ``0.0.0+src`` from an uninstalled tree."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("veloce-mj")
    except PackageNotFoundError:  # running from a source tree without installation
        return "0.0.0+src"


if TYPE_CHECKING:
    __version__: str  # the type checker sees the attribute, not the lazy hook below
else:

    def __getattr__(name: str) -> str:
        """Module attributes computed on first access (PEP 562): ``__version__``."""
        if name == "__version__":
            value = _read_version()
            globals()[name] = value  # later accesses skip this function
            return value
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
