"""The robot's nominal dynamics inside a control law, at the measured state.

A law that needs the joint-space model at the measured q (4,) rad, q_dot (4,) rad/s
(computed torque, a model-based observer) declares the fields below in its layout, returns
:func:`values` from its ``setup`` and calls :func:`nominal_terms` in the law:

    M(q) (4, 4) kg m^2  ->  s.dyn_M
    h(q, q_dot) = C(q, q_dot) q_dot + G(q) (4,) N m  ->  s.dyn_h

The model is the thesis' joint-space model (eqs. 2.12-2.21), in the corrected form by default
(``docs/errata.md``; ``variant="thesis"`` gives it as printed), with the designer's nominal
parameters (``context.params``: never the plant's perturbed ones). It is the same source the
analytical plant integrates (:mod:`veloce_mj.dynamics.analytical_kernels`), so on that plant
with nominal parameters and no friction, computed torque cancels the dynamics exactly. The
pose the Jacobians need comes from Newton's method warm started from the previous tick's
(``s.dyn_X``, set by :func:`values` to the trajectory's first pose): one or two iterations
per tick.

Cost per tick: one forward kinematics and five 4x4 eliminations, all in the compiled law; no
allocation.

Example
-------
::

    from veloce_mj.control import nominal_dynamics as nd
    from veloce_mj.control.nominal_dynamics import nominal_terms  # by name: see below

    layout = Layout(params=(..., *nd.PARAMS), state=(..., *nd.STATE), ...)

    def setup(self, context):
        return {..., **nd.values(context)}

    @staticmethod
    def law(k, t, q, q_dot, tau, p, s, tab, sig):
        nominal_terms(q, q_dot, p, s)  # s.dyn_M, s.dyn_h at (q, q_dot)
        ...

The law calls the kernel by its own name: the compiler finds a law's helpers among the
module's global names (``nd.nominal_terms`` would not be found).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from veloce_mj.control.controller import ControlContext
from veloce_mj.control.layout import Field, vector
from veloce_mj.dynamics.analytical_kernels import (
    V_ROWS,
    Model,
    Work,
    dynamics_terms,
    model_constants,
)
from veloce_mj.jit import kernel

__all__ = ["PARAMS", "STATE", "nominal_terms", "values"]

#: Params fields: the model's constants (read-only in the law).
PARAMS: tuple[Field, ...] = (
    Field("dyn_geometry", (6,), "m", doc="R, L, l, r, h (m) and g (m/s^2)"),
    Field("dyn_U", (4, 3), "1", doc="radial unit vector of each chain"),
    vector("dyn_D", "1", doc="1 on the chains holding the upper plate"),
    vector("dyn_I_a", "kg m^2", doc="rear-arm inertia per joint"),
    vector("dyn_Ml_Ga", "kg m", doc="rear-arm gravity moment per joint (eq 2.16)"),
    Field("dyn_M_p", (4, 4), "kg", doc="plate mass matrix in x, y, z, s"),
)
#: State fields: the terms (``dyn_M``, ``dyn_h``), the pose, and the kernels' scratch.
STATE: tuple[Field, ...] = (
    Field("dyn_M", (4, 4), "kg m^2", doc="M(q) at the last measured state"),
    vector("dyn_h", "N m", doc="C(q, q_dot) q_dot + G(q) at the last measured state"),
    vector("dyn_X", "m", doc="pose [x, y, z, s] of the last measured q"),
    Field("dyn_BC", (4, 3), "m", doc="scratch"),
    Field("dyn_BCd", (4, 3), "m/s", doc="scratch"),
    Field("dyn_Jx", (4, 4), "m", doc="scratch"),
    Field("dyn_A", (4, 4), "1", doc="scratch"),
    Field("dyn_J", (4, 4), "m/rad", doc="J = J_x^-1 J_q at the last measured q"),
    Field("dyn_v", (V_ROWS, 4), "1", doc="scratch"),
)


def values(context: ControlContext, variant: str = "corrected") -> dict[str, NDArray[Any]]:
    """The fields' values for a run: the nominal model's constants and the first pose.

    Parameters
    ----------
    context : ControlContext
        The run's context (its nominal parameters and trajectory).
    variant : str
        ``"corrected"`` (default) or ``"thesis"``.

    Returns
    -------
    dict
        Name -> array, to merge into ``setup``'s result (the scratch starts at zero).
    """
    out: dict[str, NDArray[Any]] = dict(model_constants(context.params, variant))
    out["dyn_X"] = np.array(context.trajectory.X[0], dtype=float)
    return out


@kernel
def nominal_terms(q: NDArray[np.float64], q_dot: NDArray[np.float64], p: Any, s: Any) -> bool:
    """M(q) into ``s.dyn_M`` and C(q, q_dot) q_dot + G(q) into ``s.dyn_h`` (module docstring).

    Parameters
    ----------
    q, q_dot : ndarray
        (4,) measured joint angles, rad, and rates, rad/s.
    p, s : named tuples
        The law's params and state, with :data:`PARAMS` and :data:`STATE` among their fields.

    Returns
    -------
    bool
        False when the pose of ``q`` cannot be found (a singular configuration): the terms
        then keep the last tick's values.
    """
    # the law's tuples are made at run time: the shared kernels get this module's (their
    # compiled code is cached once for every caller, its argument types by reference)
    m = Model(p.dyn_geometry, p.dyn_U, p.dyn_D, p.dyn_I_a, p.dyn_Ml_Ga, p.dyn_M_p)
    w = Work(s.dyn_BC, s.dyn_BCd, s.dyn_Jx, s.dyn_A, s.dyn_J, s.dyn_v)
    return dynamics_terms(q=q, q_dot=q_dot, X=s.dyn_X, m=m, w=w, M=s.dyn_M, h=s.dyn_h)
