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


#: MuJoCo's functions by address, by name, made at their first use.
STEP_FUNCTIONS_: dict[str, object] = {}


def compiled_steps(names: tuple[str, str] = ("mj_step1", "mj_step2")) -> tuple[object, object]:
    """The loop's two physics calls as numba first-class functions (by address).

    ``names``: MuJoCo's two calls around the control point
    (:func:`veloce_mj.robot.model.control_point_calls`; by default MuJoCo's split of
    ``mj_step``, ``mj_step1`` and ``mj_step2``).

    Declared ``void(intp, intp)``: the model and data pointers travel as the integers the
    bindings give (``_address``); pointers and pointer-sized integers are passed identically
    by the C calling conventions of the supported platforms (x86-64, arm64).
    """
    first, second = (_function(n) for n in names)
    return first, second


def _function(name: str) -> object:
    """MuJoCo's ``name`` as a numba first-class function, made once per process."""
    if name not in STEP_FUNCTIONS_:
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

        STEP_FUNCTIONS_[name] = MujocoFunction(name)
    return STEP_FUNCTIONS_[name]
