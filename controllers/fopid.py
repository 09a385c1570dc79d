r"""Fractional-order PID (PI^lambda D^mu), decentralized per joint, with feed-forward.

Not in the thesis: Podlubny's PI^lambda D^mu controller [Podlubny1999]_, the controller of
the FOMCON toolbox family [Tepljakov2011]_, with the fractional operators realized by
Charef's approximation (:mod:`veloce_mj.fractional.charef`, the thesis' chapter 4) and its
exact modal zero-order hold. Per actuated joint i, with e = q_d - q (rad)::

    Gamma_i = Gamma_FF,i + K_p,i e_i + K_i,i I^lambda e_i + K_d,i D^mu e_i      (N m)

with I^lambda = 1/s^lambda and the derivative taken as D^mu e = I^(1-mu) e_dot (Caputo's
form: the fractional integral of the measured velocity error, e_dot = q_dot_d - q_dot), so
no signal is differentiated numerically. Gamma_FF from the nominal model (eq. 2.28).

Limiting cases (tested): lambda = mu = 1 is the integer PID (I^1 the exact ZOH integrator,
I^0 the identity); K_i = 0 with mu = 1 is PD-FF. For a constant error e0 the integral term
is K_i e0 t^lambda / Gamma(1 + lambda), for a constant e_dot = c the derivative term
K_d c t^(1-mu) / Gamma(2 - mu) (exact fractional responses; the approximation stays within
its design error of them).

Units: K_p N m/rad; K_i N m/(rad s^lambda); K_d N m s^mu/rad; the approximation band
[omega_min, omega_max] rad/s and its error y_db (dB).

The defaults (PD-FF's K_p 600, K_d 4, with K_i 2000 and lambda 0.7; mu = 1) are chosen by
hand, not tuned: a fractional derivative (mu < 1) weakens the damping at the loop's
crossover for the same K_d, and a larger K_d passes the hardware preset's velocity noise.

Signals: ``tau_p``, ``tau_i``, ``tau_d``, ``tau_ff`` (N m).

References
----------
.. [Podlubny1999] I. Podlubny, "Fractional-order systems and PI^lambda D^mu-controllers",
   IEEE Transactions on Automatic Control 44(1), 208-214, 1999.
.. [Tepljakov2011] A. Tepljakov, E. Petlenkov and J. Belikov, "FOMCON: a MATLAB toolbox for
   fractional-order system identification and control", International Journal of
   Microelectronics and Computer Science 2(2), 51-62, 2011.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt
from numpy.typing import NDArray

from veloce_mj.control.controller import ControlContext, Controller, register
from veloce_mj.control.layout import Arrays, Field, Layout, vector
from veloce_mj.control.tunable import Tunable
from veloce_mj.errors import ParameterError
from veloce_mj.fractional.modal import step_loops
from veloce_mj_controllers.mrac_pd import check_order, fractional_integrator, fractional_mode_values
from veloce_mj_controllers.pd_ff import DESIRED_AND_FEEDFORWARD, desired_and_feedforward
from veloce_mj_controllers.validation import is_real_number, nonnegative_vector, positive


def operator_values(
    order: float, dt: float, prefix: str, design: tuple[float, float, float]
) -> dict[str, Any]:
    """Layout values of I^order at the control period: Charef's approximation for an order
    in (0, 1), the exact ZOH integrator (one mode at s = 0) for 1, the identity for 0.

    Parameters
    ----------
    order : float
        The integral's order, in [0, 1].
    dt : float
        Control period, s.
    prefix : str
        The fields' prefix.
    design : tuple
        (y_db, omega_min, omega_max) of the approximation.

    Returns
    -------
    dict
        ``{prefix}_ad``, ``_bd``, ``_c`` (modes,), ``{prefix}_d``, ``{prefix}_x`` (4, modes),
        and the size ``{prefix}_modes``.
    """
    if 0.0 < order < 1.0:
        approx = fractional_integrator(order, *design)  # not None: the order is below 1
        out: dict[str, Any] = dict(fractional_mode_values(approx, dt, prefix, 4))
        out[f"{prefix}_modes"] = out.pop("modes")
        return out
    # the exact ZOH integrator (one mode at s = 0: x += h u, y = x), or no mode and y = u
    ad, bd, c, d = ([1.0], [dt], [1.0], 0.0) if order == 1.0 else ([], [], [], 1.0)
    n = len(ad)
    return {
        f"{prefix}_ad": np.asarray(ad, complex),
        f"{prefix}_bd": np.asarray(bd, complex),
        f"{prefix}_c": np.asarray(c, complex),
        f"{prefix}_d": d,
        f"{prefix}_x": np.zeros((4, n), complex),
        f"{prefix}_modes": n,
    }


def _modal_fields(prefix: str, what: str) -> tuple[Field, ...]:
    """The params of one fractional operator's modal ZOH (size ``{prefix}_modes``)."""
    size = f"{prefix}_modes"
    return (
        vector(f"{prefix}_ad", "1", size, f"{what}: exp(p_i h)", "complex"),
        vector(f"{prefix}_bd", "s", size, f"{what}: (exp(p_i h) - 1) / p_i", "complex"),
        vector(f"{prefix}_c", "", size, f"{what}: output weights", "complex"),
        Field(f"{prefix}_d", (1,), "", doc=f"{what}: feed-through"),
    )


@register("fopid")
class FractionalPID(Controller):
    """PI^lambda D^mu controller (module docstring).

    Parameters
    ----------
    kp, ki, kd : array_like, optional
        Gains, scalar or (4,) >= 0: N m/rad, N m/(rad s^lambda), N m s^mu/rad.
    lam : float, optional
        Order of the integral, in (0, 1] (1: integer).
    mu : float, optional
        Order of the derivative, in [0, 1] (1: integer, D^1 e = e_dot).
    y_db, omega_min, omega_max : float, optional
        Charef's design: error (dB) and band (rad/s).
    """

    TUNABLE = {
        "kp": Tunable(50.0, 1e4, "log"),
        "ki": Tunable(10.0, 1e5, "log"),
        "kd": Tunable(0.5, 100.0, "log"),
        "lam": Tunable(0.3, 1.0),
        "mu": Tunable(0.5, 1.0),
    }
    needs_feedforward = True
    layout = Layout(
        params=(
            vector("kp", "N m/rad"),
            vector("ki", "N m/(rad s^lambda)"),
            vector("kd", "N m s^mu/rad"),
            *_modal_fields("fi", "I^lambda"),
            *_modal_fields("fd", "I^(1 - mu)"),
        ),
        state=(
            Field("fi_x", (4, "fi_modes"), dtype="complex", doc="I^lambda modal state"),
            Field("fd_x", (4, "fd_modes"), dtype="complex", doc="I^(1 - mu) modal state"),
            vector("e", "rad", doc="scratch: q_d - q"),
            vector("e_dot", "rad/s", doc="scratch: q_dot_d - q_dot"),
            vector("ie", "rad s^lambda", doc="scratch: I^lambda e"),
            vector("de", "rad/s^mu", doc="scratch: D^mu e"),
        ),
        table=DESIRED_AND_FEEDFORWARD,
        signals=(
            vector("tau_p", "N m", doc="K_p e"),
            vector("tau_i", "N m", doc="K_i I^lambda e"),
            vector("tau_d", "N m", doc="K_d D^mu e"),
            vector("tau_ff", "N m"),
        ),
    )

    def __init__(
        self,
        kp: npt.ArrayLike = 600.0,
        ki: npt.ArrayLike = 2000.0,
        kd: npt.ArrayLike = 4.0,
        lam: float = 0.7,
        mu: float = 1.0,
        y_db: float = 1.0,
        omega_min: float = 1e-2,
        omega_max: float = 3000.0,
    ) -> None:
        self.kp = nonnegative_vector(kp, "kp")
        self.ki = nonnegative_vector(ki, "ki")
        self.kd = nonnegative_vector(kd, "kd")
        self.lam = check_order(lam, "lam")
        if not (is_real_number(mu) and 0.0 <= mu <= 1.0):
            raise ParameterError(f"mu must be in [0, 1] (1 = integer order), got {mu!r}")
        self.mu = float(mu)
        self.design = (positive(y_db, "y_db"), positive(omega_min, "omega_min"),
                       positive(omega_max, "omega_max"))  # fmt: skip

    def setup(self, context: ControlContext) -> dict[str, npt.ArrayLike]:
        return {
            "kp": self.kp,
            "ki": self.ki,
            "kd": self.kd,
            **operator_values(self.lam, context.dt, "fi", self.design),
            **operator_values(1.0 - self.mu, context.dt, "fd", self.design),
            **desired_and_feedforward(context, True),
        }

    @staticmethod
    def law(
        k: int,
        t: float,
        q: NDArray[np.float64],
        q_dot: NDArray[np.float64],
        tau: NDArray[np.float64],
        p: Arrays,
        s: Arrays,
        tab: Arrays,
        sig: Arrays,
    ) -> None:
        """Gamma = Gamma_FF + K_p e + K_i I^lambda e + K_d I^(1 - mu) e_dot per joint."""
        for j in range(4):
            s.e[j] = tab.q_d[k, j] - q[j]
            s.e_dot[j] = tab.q_dot_d[k, j] - q_dot[j]
        step_loops(s.fi_x, p.fi_ad, p.fi_bd, p.fi_c, p.fi_d[0], s.e, s.ie)
        step_loops(s.fd_x, p.fd_ad, p.fd_bd, p.fd_c, p.fd_d[0], s.e_dot, s.de)
        for j in range(4):
            sig.tau_p[j] = p.kp[j] * s.e[j]
            sig.tau_i[j] = p.ki[j] * s.ie[j]
            sig.tau_d[j] = p.kd[j] * s.de[j]
            sig.tau_ff[j] = tab.ff[k, j]
            tau[j] = tab.ff[k, j] + sig.tau_p[j] + sig.tau_i[j] + sig.tau_d[j]
