"""MuJoCo's stepping functions as numba first-class functions, so that the
compiled control loop steps the multibody plant without returning to Python.

The functions are taken by address from the shared library the Python bindings loaded (the
same file, hence the same global state as the bindings) and typed ``void(intp, intp)``: the
model and data pointers travel as the integers the bindings give (``_address``).
"""

from __future__ import annotations

import ctypes
import glob
import os
from typing import Any


def _mujoco_library() -> ctypes.CDLL:
    """The MuJoCo shared library the bindings loaded (same file: the same global state)."""
    import mujoco

    folder = os.path.dirname(mujoco.__file__)
    for pattern in ("libmujoco.so*", "libmujoco*.dylib", "mujoco.dll"):
        hits = sorted(glob.glob(os.path.join(folder, pattern)))
        if hits:
            return ctypes.CDLL(hits[0])
    raise RuntimeError(f"MuJoCo's shared library not found in {folder}")


#: ``mj_step1``, ``mj_step2``, ``mj_step`` and ``mj_kinematics`` by address, made at the
#: first call.
STEP_FUNCTIONS_: tuple[object, object, object, object] | None = None


def compiled_steps(whole: bool = False) -> tuple[object, object]:
    """The loop's two physics calls as numba first-class functions (by address).

    ``mj_step1`` and ``mj_step2`` (the split of ``mj_step`` around the control tick), or
    with ``whole`` ``mj_kinematics`` and ``mj_step``: the model's integrator is ``RK4``,
    which only the whole step runs (``mj_step2`` integrates with Euler); ``mj_kinematics``
    then gives the tick the site positions it records (``mj_step`` leaves ``qpos`` and
    ``qvel`` current, and would compute ``mj_step1``'s stages again) and ``mj_step``
    integrates with ``ctrl`` held over the step.

    Declared ``void(intp, intp)``: the model and data pointers travel as the integers the
    bindings give (``_address``); pointers and pointer-sized integers are passed identically
    by the C calling conventions of the supported platforms (x86-64, arm64).
    """
    global STEP_FUNCTIONS_
    if STEP_FUNCTIONS_ is None:
        import numba.experimental.function_type  # noqa: F401 - registers WAP typing
        from numba import types

        lib = _mujoco_library()
        signature = types.void(types.intp, types.intp)

        class MujocoFunction(types.WrapperAddressProtocol):
            def __init__(self, name: str) -> None:
                self.name = name
                address = ctypes.cast(getattr(lib, name), ctypes.c_void_p).value
                if address is None:  # a resolved symbol is never NULL: unreachable
                    raise RuntimeError(f"MuJoCo's {name} has a NULL address")
                self.address = address

            def __wrapper_address__(self) -> int:
                return self.address

            def signature(self) -> Any:
                return signature

        STEP_FUNCTIONS_ = (
            MujocoFunction("mj_step1"),
            MujocoFunction("mj_step2"),
            MujocoFunction("mj_step"),
            MujocoFunction("mj_kinematics"),
        )
    step1, step2, step, kinematics = STEP_FUNCTIONS_
    return (kinematics, step) if whole else (step1, step2)
