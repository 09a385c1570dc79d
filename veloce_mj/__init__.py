"""veloce-mj: a workbench for control of the VELOCE 4-DOF parallel robot.

Layers (lower never imports higher): params/errors -> kinematics, fractional, metrics ->
model, dynamics, trajectory -> simulation, logs, plots -> design, report -> cli.
"""

from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

from veloce_mj import resources as _resources

try:
    __version__ = version("veloce-mj")
except PackageNotFoundError:  # running from a source tree without installation
    __version__ = "0.0.0+src"

#: The package's folder.
PACKAGE_DIR = Path(__file__).resolve().parent
#: The shipped robot model (package data of an installed wheel; veloce_mj/resources.py).
MODEL_PATH = _resources.model_path()
