"""The identified model as a :class:`~veloce_mj.dynamics.base.Dynamics`: feed-forward, M, C, G.

Built from a parameters file (:mod:`~veloce_mj.dynamics.identified_parameters`) on the MJCF
it was identified on. Everything comes from the base regressor W_1 (the closed-chain
regressor's independent columns, :mod:`~veloce_mj.dynamics.regressor`) and the base
values theta_b, so no physical body parameters are needed (the base values are
combinations, and need not be those of any rigid body)::

    Gamma(q, q_dot, q_ddot) = W_1(q, q_dot, q_ddot) theta_b + tau_friction(q_dot)
    G(q)        = W_1(q, 0, 0) theta_b
    M(q) e_j    = W_1(q, 0, e_j) theta_b - G(q)                  (column j, 4 passes)
    C(q, u) u   = W_1(q, u, 0) theta_b - G(q)
    C(q, u)     : the Christoffel matrix by polarization, column j = (c(u + e_j) -
                  c(u - e_j)) / 4 with c(w) = C(q, w) w (exact: c is quadratic in w)

:meth:`IdentifiedDynamics.inverse_batch` (hence the feed-forward) adds the identified
friction at the desired rates: b q_dot + f_c tanh(q_dot / v_s) (v_s =
:data:`~veloce_mj.dynamics.friction.SMOOTH_SPEED`: no jump at rest) + b_p Phi^T D_p
Phi q_dot. M, C and G are the rigid-body terms only (what the L1 input-gain bound and the
adaptive laws read).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import numpy.typing as npt

from veloce_mj.dynamics import friction
from veloce_mj.dynamics import identified_parameters as parameters_file
from veloce_mj.dynamics.base import Dynamics, FloatArray, as_batch
from veloce_mj.dynamics.identified_parameters import IdentifiedParameters
from veloce_mj.dynamics.regressor import ClosedChainRegressor
from veloce_mj.robot.params import DEFAULT_PARAMS, VeloceParams


class IdentifiedDynamics(Dynamics):
    """Joint-space dynamics of the identified base parameters and friction.

    Parameters
    ----------
    parameters : IdentifiedParameters
        The identified values (:func:`parameters_file.read`).
    model_path : str or Path or None, optional
        The MJCF file they belong to (default: the shipped model); checked.
    params : VeloceParams, optional
        The robot parameters of the file (kinematics).
    regressor : ClosedChainRegressor or None, optional
        An existing regressor of that file to share.
    source : str, optional
        The parameters file, for messages.

    Raises
    ------
    ModelError
        The parameters were identified on another model.
    """

    name = "identified"

    def __init__(
        self,
        parameters: IdentifiedParameters,
        model_path: str | Path | None = None,
        params: VeloceParams = DEFAULT_PARAMS,
        regressor: ClosedChainRegressor | None = None,
        source: str = "",
    ) -> None:
        super().__init__(params)
        self.regressor = regressor or ClosedChainRegressor(model_path, params)
        path = self.regressor.model_path
        parameters_file.check_model(parameters, path, self.regressor.n_parameters, source)
        self.parameters = parameters
        self.kinds = parameters.friction_kinds
        self._theta = parameters.values
        self._columns = parameters.columns

    @classmethod
    def from_file(
        cls,
        path: str | Path,
        model_path: str | Path | None = None,
        params: VeloceParams = DEFAULT_PARAMS,
    ) -> IdentifiedDynamics:
        """The identified dynamics of a parameters file (checked against the model).

        Raises
        ------
        ParameterError
            Unreadable or malformed file.
        ModelError
            Parameters of another model.
        """
        return cls(parameters_file.read(path), model_path, params, source=str(path))

    # -- the rigid-body part from the base regressor ------------------------------------
    def _rigid(
        self, q: FloatArray, q_dot: FloatArray, q_ddot: FloatArray, X: FloatArray
    ) -> tuple[FloatArray, FloatArray | None]:
        """(W_1 theta_b (n, 4) N m, the passive-damping column (n, 4) or None)."""
        W, D = self.regressor.observation(q, q_dot, q_ddot, X, passive="passive" in self.kinds)
        tau: FloatArray = W[..., self._columns] @ self._theta
        return tau, D

    def gravity_batch(self, q: npt.ArrayLike, X: npt.ArrayLike | None = None) -> FloatArray:
        qb, Xb = self.states(q, X=X)
        zero = np.zeros_like(qb)
        return self._rigid(qb, zero, zero, Xb)[0]

    def mass_batch(self, q: npt.ArrayLike, X: npt.ArrayLike | None = None) -> FloatArray:
        qb, Xb = self.states(q, X=X)
        n = len(qb)
        zero = np.zeros((n, 4))
        G = self._rigid(qb, zero, zero, Xb)[0]
        M = np.empty((n, 4, 4))
        for j in range(4):
            e = np.zeros((n, 4))
            e[:, j] = 1.0
            M[:, :, j] = self._rigid(qb, zero, e, Xb)[0] - G
        out: FloatArray = 0.5 * (M + np.swapaxes(M, 1, 2))
        return out

    def coriolis_batch(
        self, q: npt.ArrayLike, q_dot: npt.ArrayLike, X: npt.ArrayLike | None = None
    ) -> FloatArray:
        qb, qd, Xb = self.states(q, q_dot, X=X)
        zero = np.zeros_like(qb)
        out: FloatArray = self._rigid(qb, qd, zero, Xb)[0] - self._rigid(qb, zero, zero, Xb)[0]
        return out

    def coriolis_matrix_batch(
        self, q: npt.ArrayLike, q_dot: npt.ArrayLike, X: npt.ArrayLike | None = None
    ) -> FloatArray:
        """Christoffel matrix (n, 4, 4), kg m^2/s, by polarization (module docstring)."""
        qb, qd, Xb = self.states(q, q_dot, X=X)
        zero = np.zeros_like(qb)
        out = np.empty((len(qb), 4, 4))
        for j in range(4):
            e = np.zeros_like(qb)
            e[:, j] = 1.0
            plus = self._rigid(qb, qd + e, zero, Xb)[0]
            minus = self._rigid(qb, qd - e, zero, Xb)[0]
            out[:, :, j] = (plus - minus) / 4.0
        return out

    # -- inverse dynamics with friction -------------------------------------------------
    def friction_torque(
        self, q_dot: npt.ArrayLike, passive: FloatArray | None = None
    ) -> FloatArray:
        """Identified friction torque (n, 4), N m, at joint rates q_dot (n, 4) rad/s (the
        Coulomb term smoothed, module docstring); ``passive`` the passive-damping column."""
        qd, _ = as_batch(q_dot, "q_dot")
        F = friction.columns(qd, self.kinds, passive, smooth=friction.SMOOTH_SPEED)
        out: FloatArray = F @ self.parameters.friction_values
        return out

    def inverse_batch(
        self,
        q: npt.ArrayLike,
        q_dot: npt.ArrayLike,
        q_ddot: npt.ArrayLike,
        X: npt.ArrayLike | None = None,
    ) -> FloatArray:
        """Gamma = W_1 theta_b + identified friction (n, 4), N m (module docstring)."""
        qb, qd, qdd, Xb = self.states(q, q_dot, q_ddot, X=X)
        tau, D = self._rigid(qb, qd, qdd, Xb)
        if not self.kinds:
            return tau
        out: FloatArray = tau + self.friction_torque(qd, D)
        return out
