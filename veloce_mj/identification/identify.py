"""Identification of the base inertial parameters and friction, from arrays or from a log.

Pipeline (``docs/identification.md``):

1. signals: zero-phase filter, differentiation, trim, decimation
   (:mod:`~veloce_mj.identification.filtering`); synthesized data may skip it;
2. observation matrix A (n, 4, r + f): the base regressor W_1 of the closed chain
   (:mod:`~veloce_mj.dynamics.regressor`, :mod:`~veloce_mj.identification.base_parameters`)
   and the friction columns asked for (:mod:`~veloce_mj.dynamics.friction`);
3. rows: one per joint and sample, without the rows of a joint slower than ``min_speed``
   (stiction); the excitation check refuses a motion that leaves parameters unidentifiable
   (:func:`~veloce_mj.identification.least_squares.unexcited`);
4. weighted least squares with standard deviations
   (:func:`~veloce_mj.identification.least_squares.solve`).

:class:`Identifier` holds the regressor and the base structure (built once, the costly part)
and is reused for validation runs.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from veloce_mj.dynamics import friction
from veloce_mj.dynamics.base import FloatArray, IdArray, as_batch
from veloce_mj.dynamics.friction import STICTION_SPEED
from veloce_mj.dynamics.regressor import ClosedChainRegressor
from veloce_mj.errors import ParameterError
from veloce_mj.identification.base_parameters import BaseParameters, find_base_parameters
from veloce_mj.identification.filtering import ProcessedSignals, SignalOptions
from veloce_mj.identification.least_squares import EXCITATION_TOLERANCE, Fit, solve, unexcited
from veloce_mj.robot.params import DEFAULT_PARAMS, VeloceParams

#: Fewer usable equations than this many per unknown: the log is too short.
MIN_ROWS_PER_PARAMETER = 10
#: A parameter explaining less than this share of the torque signal is "not well excited".
EXCITED_SHARE = 5e-3


@dataclass(frozen=True)
class IdentificationOptions:
    """Settings of an identification.

    Attributes
    ----------
    friction : tuple[str, ...]
        Friction kinds identified (:data:`~veloce_mj.dynamics.friction.KINDS`).
    signals : SignalOptions
        Filter and decimation of logged signals.
    weighted : bool
        Per-joint weighted least squares (else ordinary).
    min_speed : float
        Rows of joints slower than this are left out, rad/s (0: none).
    excitation_tolerance : float
        |R_ii| / |R_00| below which a parameter is not identifiable.
    positions : str
        ``measured`` (``q_meas``) or ``true`` (``q``) positions of a log.
    """

    friction: tuple[str, ...] = ()
    signals: SignalOptions = field(default_factory=SignalOptions)
    weighted: bool = True
    min_speed: float = STICTION_SPEED
    excitation_tolerance: float = EXCITATION_TOLERANCE
    positions: str = "measured"


@dataclass(frozen=True)
class Observation:
    """Stacked equations of a set of samples.

    Attributes
    ----------
    A : FloatArray
        (m, k) observation rows.
    b : FloatArray
        (m,) torques, N m.
    joint : IdArray
        (m,) joint index 0..3.
    W : FloatArray
        (n, 4, p) the full standard regressor of the samples (for true-value checks).
    D : FloatArray
        (n, 4) the passive-damping column.
    q_dot : FloatArray
        (n, 4) rad/s.
    mask : npt.NDArray[np.bool_]
        (n, 4) rows used.
    torque : FloatArray
        (n, 4) N m.
    """

    A: FloatArray
    b: FloatArray
    joint: IdArray
    W: FloatArray
    D: FloatArray
    q_dot: FloatArray
    mask: npt.NDArray[np.bool_]
    torque: FloatArray

    @property
    def sample(self) -> IdArray:
        """(m,) sample index (into the n samples) of each row."""
        out: IdArray = np.nonzero(self.mask)[0]
        return out


@dataclass(frozen=True)
class Identification:
    """An identification result.

    Attributes
    ----------
    names : tuple[str, ...]
        (k,) parameter names: base parameters, then friction.
    fit : Fit
        The least-squares fit (values, std, covariance, condition, rmse).
    kinds : tuple[str, ...]
        The friction kinds identified.
    n_base : int
        r, the number of base parameters (the first r of ``names``).
    share : FloatArray
        (k,) share of the torque signal each parameter explains, ||A_i x_i|| / ||b||.
    samples : int
        Samples used (before the row mask); ``fit.rows`` counts the equations used.
    """

    names: tuple[str, ...]
    fit: Fit
    kinds: tuple[str, ...]
    n_base: int
    share: FloatArray
    samples: int

    @property
    def base_values(self) -> FloatArray:
        """(r,) identified base parameters."""
        return self.fit.values[: self.n_base]

    @property
    def friction_values(self) -> FloatArray:
        """Identified friction parameters, in the column order of :attr:`kinds`."""
        return self.fit.values[self.n_base :]

    @property
    def well_excited(self) -> npt.NDArray[np.bool_]:
        """(k,) parameters explaining at least :data:`EXCITED_SHARE` of the torque."""
        out: npt.NDArray[np.bool_] = self.share >= EXCITED_SHARE
        return out


class Identifier:
    """Regressor and base structure of a model, and the identification on them.

    Parameters
    ----------
    model_path : str or Path or None, optional
        MJCF file (default: the shipped model).
    params : VeloceParams, optional
        The robot parameters of the file.
    base : BaseParameters or None, optional
        A base structure to reuse (default: found on random samples).
    """

    def __init__(
        self,
        model_path: str | Path | None = None,
        params: VeloceParams = DEFAULT_PARAMS,
        base: BaseParameters | None = None,
    ) -> None:
        self.regressor = ClosedChainRegressor(model_path, params)
        self.base = base or find_base_parameters(self.regressor)

    @property
    def model_path(self) -> Path:
        """The MJCF file."""
        return self.regressor.model_path

    def names(self, kinds: tuple[str, ...]) -> tuple[str, ...]:
        """Parameter names: the base parameters, then the friction parameters of ``kinds``."""
        return self.base.names + friction.names(kinds)

    def observe(
        self,
        q: npt.ArrayLike,
        q_dot: npt.ArrayLike,
        q_ddot: npt.ArrayLike,
        torque: npt.ArrayLike,
        kinds: tuple[str, ...],
        min_speed: float,
        X: npt.ArrayLike | None = None,
    ) -> Observation:
        """The stacked equations of samples q, q_dot, q_ddot (n, 4) and torques (n, 4) N m."""
        qb, _ = as_batch(q, "q")
        qd, _ = as_batch(q_dot, "q_dot", len(qb))
        qdd, _ = as_batch(q_ddot, "q_ddot", len(qb))
        tau, _ = as_batch(torque, "torque", len(qb))
        W, D = self.regressor.observation(qb, qd, qdd, X, passive=True)
        assert D is not None  # passive=True
        full = np.concatenate([self.base.reduce(W), friction.columns(qd, kinds, D)], axis=2)
        mask = np.abs(qd) > min_speed if min_speed > 0 else np.ones(qd.shape, dtype=bool)
        joint = np.broadcast_to(np.arange(4), qd.shape)[mask]
        return Observation(full[mask], tau[mask], joint, W, D, qd, mask, tau)

    def fit(self, obs: Observation, options: IdentificationOptions, samples: int) -> Identification:
        """Least squares on ``obs`` (checked for length and excitation).

        Raises
        ------
        ParameterError
            Too few equations, or parameters the motion does not excite (named).
        """
        names = self.names(options.friction)
        m, k = obs.A.shape
        if m < MIN_ROWS_PER_PARAMETER * k:
            raise ParameterError(
                f"too short: {m} usable equations ({samples} samples) for {k} parameters, "
                f"at least {MIN_ROWS_PER_PARAMETER * k} are needed (a longer or faster "
                f"excitation run; scenarios/identification.toml lasts 20 s)"
            )
        bad = unexcited(obs.A, options.excitation_tolerance)
        if len(bad):
            listed = ", ".join(names[int(i)] for i in bad)
            raise ParameterError(
                f"the excitation leaves {len(bad)} of {k} parameters not identifiable "
                f"(|R_ii|/|R_00| <= {options.excitation_tolerance:g}): {listed}"
            )
        fit = solve(obs.A, obs.b, obs.joint, options.weighted)
        norm_b = float(np.linalg.norm(obs.b)) or 1.0
        share = np.linalg.norm(obs.A, axis=0) * np.abs(fit.values) / norm_b
        return Identification(names, fit, options.friction, self.base.rank, share, samples)

    def identify_arrays(
        self,
        q: npt.ArrayLike,
        q_dot: npt.ArrayLike,
        q_ddot: npt.ArrayLike,
        torque: npt.ArrayLike,
        options: IdentificationOptions | None = None,
        X: npt.ArrayLike | None = None,
    ) -> tuple[Identification, Observation]:
        """Identify from samples (no filtering: for synthesized or already processed data)."""
        opts = options or IdentificationOptions()
        obs = self.observe(q, q_dot, q_ddot, torque, opts.friction, opts.min_speed, X)
        return self.fit(obs, opts, len(np.atleast_2d(np.asarray(q)))), obs

    def with_kinds(self, obs: Observation, kinds: tuple[str, ...]) -> Observation:
        """The equations of ``obs`` (same samples and rows) with the friction columns of
        ``kinds`` instead of its own (the base columns are kept, nothing is recomputed but
        the friction columns)."""
        r = self.base.rank
        fric = friction.columns(obs.q_dot, kinds, obs.D)[obs.mask]
        A = np.concatenate([obs.A[:, :r], fric], axis=1)
        return Observation(A, obs.b, obs.joint, obs.W, obs.D, obs.q_dot, obs.mask, obs.torque)

    def predict_samples(self, ident: Identification, obs: Observation) -> FloatArray:
        """Torques (n, 4) N m the identified parameters predict at every sample of ``obs``,
        the rows left out (slow joints) included."""
        full = self.base.reduce(obs.W) @ ident.base_values
        if ident.kinds:
            full = full + friction.columns(obs.q_dot, ident.kinds, obs.D) @ ident.friction_values
        out: FloatArray = full
        return out

    def predict(self, ident: Identification, obs: Observation) -> FloatArray:
        """Torques (m,) N m the identified parameters predict on the rows of ``obs``
        (whose columns must be those of ``ident``'s friction kinds)."""
        out: FloatArray = obs.A @ ident.fit.values
        return out

    def observe_signals(
        self, sig: ProcessedSignals, kinds: tuple[str, ...], min_speed: float
    ) -> Observation:
        """The stacked equations of processed log signals."""
        return self.observe(sig.q, sig.q_dot, sig.q_ddot, sig.torque, kinds, min_speed)


def rmse(residual: FloatArray) -> float:
    """Root mean square (N m) of a residual array."""
    return float(np.sqrt(np.mean(np.square(residual)))) if residual.size else float("nan")


def true_prediction(
    obs: Observation, standard: FloatArray, friction_true: dict[str, Any]
) -> FloatArray:
    """Torques (m,) the plant's true parameters give on the rows of ``obs``: W theta plus
    every friction kind the plant has (viscous, Coulomb with sign, passive damping)."""
    tau = obs.W @ standard
    qd = obs.q_dot
    tau = tau + np.asarray(friction_true["viscous"]) * qd
    tau = tau + np.asarray(friction_true["coulomb"]) * np.sign(qd)
    tau = tau + float(np.asarray(friction_true["passive"])[0]) * obs.D
    out: FloatArray = tau[obs.mask]
    return out
