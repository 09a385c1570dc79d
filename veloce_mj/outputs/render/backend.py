"""The OpenGL backend for offscreen rendering: chosen once per process, one line when none works.

MuJoCo renders through an OpenGL context that PyOpenGL binds to one platform per process
(``PYOPENGL_PLATFORM``, fixed at the first ``import OpenGL``), so a backend that fails cannot
be followed by another in the same process. The choice is therefore made before any context
exists:

- ``MUJOCO_GL`` set (``egl``, ``osmesa``, ``glfw``/``glx``): that backend and no other, as
  MuJoCo itself would use it;
- unset: EGL, then OSMesa, each tried first in a short child process (a context made current
  and a MuJoCo render context created on a one-body model); a library that is not installed
  is skipped without a process.

:func:`offscreen_context` returns a current context of the chosen backend; when no backend
works it raises :class:`RenderBackendError` (a :class:`~veloce_mj.errors.VeloceError`: one
line, exit 2) naming what each backend said.
"""

from __future__ import annotations

import ctypes.util
import os
import subprocess
import sys
from typing import Any

from veloce_mj.errors import VeloceError

#: Backends tried, in order, when ``MUJOCO_GL`` is not set.
AUTOMATIC = ("egl", "osmesa")
#: ``MUJOCO_GL`` values and the module of ``mujoco`` whose ``GLContext`` they use.
MODULES = {"egl": "mujoco.egl", "osmesa": "mujoco.osmesa", "glfw": "mujoco.glfw"}
ALIASES = {"glx": "glfw", "enable": "glfw", "enabled": "glfw", "on": "glfw", "true": "glfw"}
#: The shared library each backend loads (skipped without a probe when it is absent).
LIBRARIES = {"egl": "EGL", "osmesa": "OSMesa", "glfw": "GL"}
#: Seconds a probe may take (a broken driver can hang).
PROBE_TIMEOUT_S = 60.0

_PROBE = """
import mujoco, importlib
ctx = importlib.import_module({module!r}).GLContext(16, 16)
ctx.make_current()
model = mujoco.MjModel.from_xml_string("<mujoco><worldbody><geom size='1'/></worldbody></mujoco>")
mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_100)
"""

_chosen: str | None = None


class RenderBackendError(VeloceError):
    """No OpenGL backend can render offscreen on this machine (or the requested one fails)."""


def requested() -> str:
    """The backend ``MUJOCO_GL`` asks for ("" when unset), aliases resolved."""
    value = os.environ.get("MUJOCO_GL", "").strip().lower()
    return ALIASES.get(value, value)


def _hint() -> str:
    return (
        "install Mesa's EGL or OSMesa (Debian: libegl1, libosmesa6) or set MUJOCO_GL to a "
        "working backend"
    )


def _last_line(text: str) -> str:
    lines = [line.strip() for line in text.strip().splitlines() if line.strip()]
    return lines[-1] if lines else "failed without a message"


def probe(name: str) -> str | None:
    """Why backend ``name`` cannot render offscreen, or None when it can (child process)."""
    library = LIBRARIES[name]
    if ctypes.util.find_library(library) is None:
        return f"lib{library} not found"
    env = dict(os.environ, MUJOCO_GL=name)
    env.pop("PYOPENGL_PLATFORM", None)
    if name != "glfw":
        env["PYOPENGL_PLATFORM"] = name
    code = _PROBE.format(module=MODULES[name])
    try:
        done = subprocess.run(
            [sys.executable, "-c", code],
            env=env,
            capture_output=True,
            text=True,
            timeout=PROBE_TIMEOUT_S,
        )
    except subprocess.TimeoutExpired:
        return f"no answer in {PROBE_TIMEOUT_S:g} s"
    return None if done.returncode == 0 else _last_line(done.stderr)


def choose() -> str:
    """The backend this process renders with (chosen on the first call, then kept).

    Raises
    ------
    RenderBackendError
        ``MUJOCO_GL`` names an unknown or disabled backend, or (unset)
        neither EGL nor OSMesa works.
    """
    global _chosen
    if _chosen is not None:
        return _chosen
    wanted = requested()
    if wanted in ("disable", "disabled", "off", "false", "0"):
        raise RenderBackendError(f"rendering is disabled (MUJOCO_GL={wanted})")
    if wanted:
        if wanted not in MODULES:
            raise RenderBackendError(
                f"MUJOCO_GL={wanted}: unknown OpenGL backend (use one of {', '.join(MODULES)})"
            )
        library = LIBRARIES[wanted]
        if ctypes.util.find_library(library) is None:
            raise RenderBackendError(f"MUJOCO_GL={wanted}: lib{library} not found; {_hint()}")
        _chosen = wanted
        return wanted
    reasons = []
    for name in AUTOMATIC:
        why = probe(name)
        if why is None:
            os.environ["MUJOCO_GL"] = name  # child processes (and MuJoCo's own renderer) agree
            _chosen = name
            return name
        reasons.append(f"{name}: {why}")
    raise RenderBackendError(
        f"no OpenGL backend can render offscreen ({'; '.join(reasons)}); {_hint()}"
    )


def offscreen_context(width: int, height: int) -> Any:
    """A current OpenGL context of the chosen backend for images up to ``width`` x
    ``height`` pixels (a ``mujoco.egl/osmesa/glfw.GLContext``; MuJoCo ships no types).

    Raises
    ------
    RenderBackendError
        No backend works, or the chosen one fails to make a context.
    """
    import importlib

    name = choose()
    try:
        module = importlib.import_module(MODULES[name])
        context = module.GLContext(width, height)
        if getattr(context, "_context", True) is None:  # GLFW gives no window, says nothing
            raise RuntimeError("no window (is a display available?)")
        context.make_current()
    except Exception as exc:  # noqa: BLE001 - any failure of the GL stack is the same story
        message = _last_line(str(exc)) if str(exc) else type(exc).__name__
        raise RenderBackendError(
            f"the OpenGL backend {name} cannot render offscreen ({message}); {_hint()}"
        ) from None
    return context
