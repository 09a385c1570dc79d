"""veloce-mj: a workbench for control of the VELOCE 4-DOF parallel robot.

Layers (lower never imports higher): params/errors -> kinematics, fractional, metrics ->
model, dynamics, trajectory -> simulation, logs, plots -> design, report -> cli.
"""

from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

try:
    __version__ = version("veloce-mj")
except PackageNotFoundError:  # running from a source tree without installation
    __version__ = "0.0.0+src"

#: Repository root when run from a source checkout or an editable install.
PACKAGE_DIR = Path(__file__).resolve().parent
MODEL_PATH = PACKAGE_DIR.parent / "models" / "veloce.xml"
