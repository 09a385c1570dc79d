"""The shipped data: the robot model, the scenarios and the sweep specifications.

They live in the repository's ``models/`` and ``scenarios/`` folders; the wheel carries them as
package data under the names ``veloce_mj.shipped.models`` and ``veloce_mj.shipped.scenarios``
(``pyproject.toml`` maps the folders onto these names), found with :mod:`importlib.resources`,
so an installed package works from any folder. In a source checkout that is not installed
the same files are read from the repository folders.
"""

from __future__ import annotations

import functools
from importlib.resources import files
from pathlib import Path

_REPOSITORY = Path(__file__).resolve().parents[1]


def _folder(package: str, repository_folder: str) -> Path:
    try:
        anchor = files(package)
        path = Path(str(anchor.joinpath("README.md"))).parent
        if path.is_dir():
            return path
    except (ModuleNotFoundError, TypeError, ValueError):
        pass
    return _REPOSITORY / repository_folder


def package_dir() -> Path:
    """The installed package's folder (``veloce_mj/``)."""
    return Path(__file__).resolve().parent


@functools.cache
def version() -> str:
    """The installed distribution's version, or ``0.0.0+src`` from an uninstalled tree."""
    from importlib.metadata import PackageNotFoundError
    from importlib.metadata import version as installed

    try:
        return installed("veloce-mj")
    except PackageNotFoundError:  # running from a source tree without installation
        return "0.0.0+src"


def model_dir() -> Path:
    """Folder of ``veloce.xml`` (and ``scene.xml``)."""
    return _folder("veloce_mj.shipped.models", "models")


def model_path() -> Path:
    """The shipped MJCF of the robot."""
    return model_dir() / "veloce.xml"


def scenario_dir() -> Path:
    """Folder of the shipped scenarios (``*.toml``; sweep specifications in ``sweeps/``)."""
    return _folder("veloce_mj.shipped.scenarios", "scenarios")


def shipped_scenarios() -> dict[str, Path]:
    """Every shipped scenario, name (file stem) -> path, sorted by name."""
    return {p.stem: p for p in sorted(scenario_dir().glob("*.toml"))}


def scenario_file(name_or_path: str | Path) -> Path:
    """A scenario file: an existing path as given, else a shipped scenario by name
    (``pd_ff`` or ``pd_ff.toml``); the path as given when neither exists (the loader then
    reports it missing)."""
    path = Path(name_or_path)
    if path.exists():
        return path
    stem = path.name[:-5] if path.name.endswith(".toml") else path.name
    if path.parent == Path(".") and stem in shipped_scenarios():
        return shipped_scenarios()[stem]
    return path
