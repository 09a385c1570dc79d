"""Friction: the regressor columns of viscous and Coulomb friction and of passive damping.

Per actuated joint i the plant applies (``[plant] viscous_friction``, ``dry_friction``;
:mod:`veloce_mj.plant.effects`)

    tau_f,i = b_i q_dot_i + f_c,i sign(q_dot_i)      (b N m s/rad, f_c N m)

which adds 4 columns per kind (one parameter per joint, acting on that joint's row only).
The multibody plant can also damp its passive hinges (``[plant] passive_damping`` b_p,
N m s/rad, on the rods' universal joints and the screw's rotation); seen from the actuators
that is b_p Phi^T D_p Phi q_dot (:meth:`ClosedChainRegressor.passive_damping`), one column
and one parameter, kind ``passive``. Left out, it biases the viscous estimates (on the
hardware preset, whose b_p is 0.002; the measured bias is in ``docs/identification.md``).

MuJoCo's dry friction is a soft constraint: below a small speed the friction force is
anything in [-f_c, f_c], and a torque that chatters (a PD acting on quantized encoder
counts on the hardware preset) smears it over a wider band: at low speeds the mean friction
force falls short of f_c (measured in ``docs/identification.md``). Rows of a joint slower
than :data:`STICTION_SPEED` are therefore left out of the fit (all parameters).
"""

from __future__ import annotations

import numpy as np

from veloce_mj.dynamics.base import FloatArray
from veloce_mj.errors import ParameterError

#: Friction kinds, in column order.
KINDS = ("viscous", "coulomb", "passive")
#: Parameters per kind (per actuated joint, or one for the passive hinges).
WIDTH = {"viscous": 4, "coulomb": 4, "passive": 1}
#: Units of each kind's parameter.
UNITS = {"viscous": "N m s/rad", "coulomb": "N m", "passive": "N m s/rad"}
#: Rows of a joint slower than this (rad/s) are not used (module docstring).
STICTION_SPEED = 0.3
#: Velocity scale of the smooth sign in a feed-forward, f_c tanh(q_dot / v_s), rad/s: a
#: feed-forward along a rest-to-rest trajectory must not jump at rest.
SMOOTH_SPEED = 0.01


def parse_kinds(text: str | None) -> tuple[str, ...]:
    """The friction kinds of a ``--friction`` value (``"viscous,coulomb"``; "" or None: none).

    Raises
    ------
    ParameterError
        An unknown kind.
    """
    if not text:
        return ()
    kinds = [k.strip() for k in text.split(",") if k.strip()]
    unknown = [k for k in kinds if k not in KINDS]
    if unknown:
        raise ParameterError(
            f"unknown friction kind '{unknown[0]}' (expected a comma-separated subset of "
            f"{', '.join(KINDS)})"
        )
    return tuple(k for k in KINDS if k in kinds)


def names(kinds: tuple[str, ...]) -> tuple[str, ...]:
    """Parameter names of the friction columns, in column order: ``"<kind>.q<i>"`` per joint,
    ``"passive"`` for the passive hinges."""
    out: list[str] = []
    for kind in kinds:
        out.extend(f"{kind}.q{i + 1}" for i in range(4)) if WIDTH[kind] == 4 else out.append(kind)
    return tuple(out)


def count(kinds: tuple[str, ...]) -> int:
    """Number of friction parameters of ``kinds``."""
    return sum(WIDTH[k] for k in kinds)


def columns(
    q_dot: FloatArray,
    kinds: tuple[str, ...],
    passive: FloatArray | None = None,
    smooth: float = 0.0,
) -> FloatArray:
    """Friction regressor (n, 4, :func:`count`) at joint rates q_dot (n, 4) rad/s.

    Parameters
    ----------
    passive : FloatArray or None, optional
        (n, 4) the passive-damping torque per unit b_p, N m per N m s/rad (needed with kind
        ``passive``).
    smooth : float, optional
        Coulomb column tanh(q_dot / smooth) instead of sign(q_dot) when > 0, rad/s.

    Raises
    ------
    ParameterError
        Kind ``passive`` without ``passive``.
    """
    n = len(q_dot)
    out = np.zeros((n, 4, count(kinds)))
    idx = np.arange(4)
    c = 0
    for kind in kinds:
        if kind == "passive":
            if passive is None:
                raise ParameterError("passive damping needs its column (the closed-chain map)")
            out[:, :, c] = passive
        else:
            sign = np.tanh(q_dot / smooth) if smooth > 0 else np.sign(q_dot)
            out[:, idx, c + idx] = q_dot if kind == "viscous" else sign
        c += WIDTH[kind]
    return out


def kinds_of(parameter_names: list[str] | tuple[str, ...]) -> tuple[str, ...]:
    """The kinds of a list of friction parameter names (reading a parameters file), checked
    to be exactly :func:`names` of them.

    Raises
    ------
    ParameterError
        An unknown or incomplete set of names.
    """
    kinds = tuple(k for k in KINDS if any(n.split(".")[0] == k for n in parameter_names))
    if tuple(parameter_names) != names(kinds):
        raise ParameterError(
            f"friction parameters {list(parameter_names)} are not a set of whole kinds "
            f"({', '.join(KINDS)})"
        )
    return kinds
