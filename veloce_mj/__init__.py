"""veloce-mj: a workbench for control of the VELOCE 4-DOF parallel robot.

The Python API is this package's face (:mod:`veloce_mj.api`)::

    import veloce_mj as vm

    run = vm.run("pd_ff", duration=2.0, controller={"params": {"kp": 300.0}})
    run.metrics["rmse_cartesian_mm"], run.plot(), run.save("runs/pd_ff")

with :func:`~veloce_mj.api.scenarios`, :func:`~veloce_mj.api.load`,
:func:`~veloce_mj.api.run`, :class:`~veloce_mj.api.Run` and :func:`~veloce_mj.api.context`
(a controller's run context, for testing a law tick by tick).

One package per layer, a lower layer never importing a higher one (``docs/architecture.md``;
enforced by ``tests/test_architecture.py``): the top-level modules (``errors``, ``files``,
``interrupts``, ``jit``, ``resources``) -> :mod:`~veloce_mj.robot` ->
:mod:`~veloce_mj.fractional`, ``metrics`` -> :mod:`~veloce_mj.dynamics`, ``trajectory``,
:mod:`~veloce_mj.cache` -> :mod:`~veloce_mj.control` -> :mod:`~veloce_mj.plant` ->
:mod:`~veloce_mj.engine` -> :mod:`~veloce_mj.outputs` -> :mod:`~veloce_mj.design`,
:mod:`~veloce_mj.identification`, :mod:`~veloce_mj.report`, :mod:`~veloce_mj.bench` ->
:mod:`~veloce_mj.cli` and :mod:`~veloce_mj.api` -> ``launcher``. Nothing in the package
imports this root for its attributes.

Importing the package runs nothing: the API's names, ``PACKAGE_DIR`` (the package's folder),
``MODEL_PATH`` (the shipped robot model, package data of an installed wheel) and
``__version__`` (the installed metadata) are looked up on first access
(:mod:`veloce_mj.resources`). The ``veloce`` program (:mod:`veloce_mj.launcher`) holds the
signals from its first line, which is only as early as this package's import is short.
"""

from __future__ import annotations

TYPE_CHECKING = False  # typing's own constant, without importing typing (milliseconds)

__all__ = [
    "MODEL_PATH", "PACKAGE_DIR", "Run", "__version__", "context", "load", "run", "scenarios",
]  # fmt: skip

_API = ("Run", "context", "load", "run", "scenarios")


def _lazy_attribute(name: str) -> object:
    if name in _API:
        from veloce_mj import api

        return getattr(api, name)
    if name in ("__version__", "PACKAGE_DIR", "MODEL_PATH"):
        from veloce_mj import resources

        if name == "__version__":
            return resources.version()
        return resources.package_dir() if name == "PACKAGE_DIR" else resources.model_path()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


if TYPE_CHECKING:
    from pathlib import Path

    from veloce_mj.api import Run, context, load, run, scenarios

    __version__: str  # the type checker sees the attributes, not the lazy hook below
    PACKAGE_DIR: Path
    MODEL_PATH: Path
else:

    def __getattr__(name: str) -> object:
        """Module attributes computed on first access (PEP 562, module docstring)."""
        value = _lazy_attribute(name)
        globals()[name] = value  # later accesses skip this function
        return value

    def __dir__() -> list[str]:
        return sorted({*globals(), *__all__})
