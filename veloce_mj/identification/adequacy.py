"""Whether the identified model explains its log: the noise estimate, the adequacy rule, the
model-error standard deviations and the warnings naming what to try.

Noise estimate (:func:`noise_estimate`), from the data alone: the torque residual of the
identified model at every processed sample (slow rows included, so the series is
contiguous), high-passed by a zero-phase Butterworth (order :data:`HIGHPASS_ORDER`, run
forwards and backwards) at f_h = :data:`HIGHPASS_FRACTION` x the signal filter's cut-off
f_c; its RMS over the *interior* rows (rows used by the fit whose joint stays faster than
the row threshold for :data:`GUARD_S` on either side, so the stick-slip rows left out do not
leak through the high-pass) is the noise estimate. The measurement noise of a drive (the
encoder's quantization through the twice-differentiated positions) lies near f_c, above the
motion's band; what a model lacks is a function of q, q_dot, q_ddot along the excitation,
in the motion's band, below f_h. The residual's RMS over the same interior rows, divided by
the estimate, is the *residual ratio* rho.

Adequacy rule (:func:`decide`): the model is adequate when rho <= :data:`ADEQUACY_RATIO`
and, with a validation run, its ratio rho_v (the same estimate on the validation run's
residual) does not exceed :data:`VALIDATION_RATIO` x max(1, rho): the validation residual
*disagrees* with the fit's when it stands that much further above its own noise.

Model-error standard deviations: std_model_error = max(std x max(1, rho),
std_jackknife), the Gauss-Markov std scaled by the residual ratio when the residual exceeds
the noise (residual-based inflation), and never below the delete-a-block jackknife over
:data:`JACKKNIFE_BLOCKS` contiguous time blocks
(:func:`~veloce_mj.identification.least_squares.block_jackknife`), which holds for a residual
correlated in time.

Warnings: when rho exceeds the rule, every friction kind the fit left out
(:data:`~veloce_mj.dynamics.friction.KINDS`), one at a time and all together, is added and
the fit repeated on the same rows; the warning names the smallest addition that brings rho
within the rule (or the one that lowers it most) with the ``--friction`` to try, or says that
no friction kind explains the residual. Numbers measured with them are in
``docs/identification.md``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
import numpy.typing as npt

from veloce_mj.dynamics import friction
from veloce_mj.dynamics.base import FloatArray
from veloce_mj.errors import ParameterError
from veloce_mj.identification.identify import (
    Identification,
    IdentificationOptions,
    Identifier,
    Observation,
)
from veloce_mj.identification.least_squares import block_jackknife

#: rho (residual RMS over the noise estimate) above this: the model is not adequate.
ADEQUACY_RATIO = 1.5
#: The validation run's rho above this times max(1, rho of the fit): it disagrees.
VALIDATION_RATIO = 1.5
#: High-pass corner of the noise estimate, as a fraction of the signal filter's cut-off.
HIGHPASS_FRACTION = 0.4
#: Order of the noise estimate's Butterworth high-pass (each pass; run forwards and backwards).
HIGHPASS_ORDER = 4
#: A row is interior when its joint moves faster than the row threshold this long on either
#: side, s.
GUARD_S = 0.1
#: Contiguous time blocks of the jackknife.
JACKKNIFE_BLOCKS = 16
#: An added friction kind "explains part of the residual" when it lowers rho by this factor.
HELPS_FACTOR = 1.5


@dataclass(frozen=True)
class NoiseEstimate:
    """The noise estimate of one run's residual (module docstring).

    Attributes
    ----------
    noise_nm : float or None
        RMS of the high-passed residual over the interior rows, N m (None: no interior row).
    rmse_nm : float or None
        RMS of the residual over the same rows, N m.
    rows : int
        Interior rows (joint-samples).
    highpass_hz : float
        f_h, Hz.
    """

    noise_nm: float | None
    rmse_nm: float | None
    rows: int
    highpass_hz: float

    @property
    def ratio(self) -> float | None:
        """rho = rmse_nm / noise_nm (None when either is missing or the noise is 0)."""
        if self.noise_nm is None or self.rmse_nm is None or not self.noise_nm > 0:
            return None
        return self.rmse_nm / self.noise_nm


def interior(mask: npt.NDArray[np.bool_], guard: int) -> npt.NDArray[np.bool_]:
    """Rows (n, 4) of ``mask`` (n, 4) whose ``guard`` neighbours on each side (same joint)
    are in ``mask`` too; rows within ``guard`` of either end are not interior."""
    n = len(mask)
    width = 2 * guard + 1
    if n < width:
        return np.zeros_like(mask)
    c = np.concatenate([np.zeros((1, mask.shape[1])), np.cumsum(mask, axis=0)])
    window = c[width:] - c[:-width]  # rows i .. i + width - 1, centred on i + guard
    out = np.zeros_like(mask)
    out[guard : n - guard] = window == width
    return out


def noise_estimate(
    residual: npt.ArrayLike, mask: npt.NDArray[np.bool_], fs: float, cutoff_hz: float
) -> NoiseEstimate:
    """The noise estimate of a residual.

    Parameters
    ----------
    residual : array_like
        (n, 4) torque residual at every processed sample, N m.
    mask : ndarray of bool
        (n, 4) the rows the fit uses.
    fs : float
        Sample rate of the processed samples, Hz.
    cutoff_hz : float
        The signal filter's cut-off f_c, Hz.

    Returns
    -------
    NoiseEstimate
        RMS of the residual high-passed at :data:`HIGHPASS_FRACTION` f_c and of the residual
        itself, over the interior rows.
    """
    import scipy.signal

    r = np.asarray(residual, dtype=float)
    fh = HIGHPASS_FRACTION * cutoff_hz
    inner = interior(mask, int(round(GUARD_S * fs)))
    rows = int(inner.sum())
    if rows == 0 or not 0 < fh < 0.5 * fs:
        return NoiseEstimate(None, None, rows, fh)
    sos = scipy.signal.butter(HIGHPASS_ORDER, fh, btype="highpass", fs=fs, output="sos")
    pad = min(3 * int(round(fs / fh)), len(r) - 1)
    high = scipy.signal.sosfiltfilt(sos, r, axis=0, padlen=pad)
    noise = float(np.sqrt(np.mean(high[inner] ** 2)))
    return NoiseEstimate(noise, float(np.sqrt(np.mean(r[inner] ** 2))), rows, fh)


def decide(ratio: float | None, validation_ratio: float | None) -> tuple[bool, list[str]]:
    """The adequacy rule (module docstring): (adequate, the reasons it is not).

    Parameters
    ----------
    ratio : float or None
        rho of the fit (None: no noise estimate, not adequate).
    validation_ratio : float or None
        rho of the validation run (None: no validation run, or no estimate there).

    Returns
    -------
    tuple of (bool, list of str)
        Adequate, and the rule's clauses that failed (``"residual"``, ``"validation"``,
        ``"noise"``).
    """
    failed = []
    if ratio is None:
        failed.append("noise")
    elif ratio > ADEQUACY_RATIO:
        failed.append("residual")
    if validation_ratio is not None and validation_ratio > VALIDATION_RATIO * max(
        1.0, ratio or 1.0
    ):
        failed.append("validation")
    return not failed, failed


@dataclass(frozen=True)
class Candidate:
    """A refit with friction kinds added to the model.

    Attributes
    ----------
    added : tuple[str, ...]
        The kinds added.
    kinds : tuple[str, ...]
        The kinds of the refit (the ``--friction`` to try).
    ratio : float or None
        rho of the refit.
    """

    added: tuple[str, ...]
    kinds: tuple[str, ...]
    ratio: float | None

    def to_json(self) -> dict[str, Any]:
        """The candidate as a JSON object."""
        return {
            "added": list(self.added),
            "friction": ",".join(self.kinds),
            "ratio": _num(self.ratio),
        }


@dataclass(frozen=True)
class Adequacy:
    """Whether the model explains its log, and the uncertainties that include model error.

    Attributes
    ----------
    adequate : bool
        The rule's verdict (:func:`decide`).
    failed : tuple[str, ...]
        The rule's clauses that failed.
    warnings : tuple[str, ...]
        What the reader should know and try, one sentence each.
    noise : NoiseEstimate
        The fit's noise estimate.
    validation : NoiseEstimate or None
        The validation run's.
    inflation : float
        max(1, rho): the factor on the Gauss-Markov std.
    std_jackknife : FloatArray
        (k,) delete-a-block jackknife std (NaN: too few blocks).
    std_model_error : FloatArray
        (k,) max(std x inflation, std_jackknife).
    candidates : tuple[Candidate, ...]
        The refits tried for the warnings (none when the residual is within the rule).
    blocks : int
        Jackknife blocks used.
    """

    adequate: bool
    failed: tuple[str, ...]
    warnings: tuple[str, ...]
    noise: NoiseEstimate
    validation: NoiseEstimate | None
    inflation: float
    std_jackknife: FloatArray
    std_model_error: FloatArray
    candidates: tuple[Candidate, ...] = field(default=())
    blocks: int = 0

    def to_json(self) -> dict[str, Any]:
        """The rule, its inputs and the refits, as a JSON object."""
        return {
            "model_adequate": self.adequate,
            "failed": list(self.failed),
            "rule": (
                f"residual <= {ADEQUACY_RATIO:g} x noise estimate, and validation ratio <= "
                f"{VALIDATION_RATIO:g} x max(1, fit ratio)"
            ),
            "ratio": _num(self.noise.ratio),
            "validation_ratio": _num(self.validation.ratio) if self.validation else None,
            "noise_estimate": (
                f"RMS of the residual high-passed at {self.noise.highpass_hz:g} Hz "
                f"(Butterworth order {HIGHPASS_ORDER}, zero phase) over the rows whose joint "
                f"moves for {GUARD_S:g} s on either side"
            ),
            "std_inflation": _num(self.inflation),
            "jackknife_blocks": self.blocks,
            "candidates": [c.to_json() for c in self.candidates],
        }


def _num(v: float | None) -> float | None:
    return float(v) if v is not None and math.isfinite(float(v)) else None


def run_noise(
    identifier: Identifier,
    ident: Identification,
    obs: Observation,
    fs: float,
    cutoff_hz: float,
) -> NoiseEstimate:
    """The noise estimate of the residual of ``ident`` on the samples of ``obs``."""
    residual = obs.torque - identifier.predict_samples(ident, obs)
    return noise_estimate(residual, obs.mask, fs, cutoff_hz)


def _candidates(
    identifier: Identifier,
    obs: Observation,
    options: IdentificationOptions,
    samples: int,
    fs: float,
) -> list[Candidate]:
    missing = tuple(k for k in friction.KINDS if k not in options.friction)
    sets = [(k,) for k in missing] + ([missing] if len(missing) > 1 else [])
    out = []
    for added in sets:
        kinds = tuple(k for k in friction.KINDS if k in options.friction or k in added)
        opts = replace(options, friction=kinds)
        o = identifier.with_kinds(obs, kinds)
        try:
            refit = identifier.fit(o, opts, samples)
        except ParameterError:  # too few rows or not excited with the added columns
            continue
        ratio = run_noise(identifier, refit, o, fs, options.signals.cutoff_hz).ratio
        out.append(Candidate(added, kinds, ratio))
    return out


def _friction_warning(ratio: float, noise: NoiseEstimate, candidates: list[Candidate]) -> str:
    head = (
        f"residual {ratio:.1f}x the noise estimate (RMS {noise.rmse_nm:.2g} N m, noise "
        f"{noise.noise_nm:.2g} N m)"
    )
    rated = [c for c in candidates if c.ratio is not None]
    within = [c for c in rated if c.ratio is not None and c.ratio <= ADEQUACY_RATIO]
    if within:
        best = min(within, key=lambda c: (len(c.added), c.ratio or 0.0))
        terms = ", ".join(f"`{k}`" for k in best.added)
        return (
            f"{head}: the friction model may lack {terms} (with "
            f"{'it' if len(best.added) == 1 else 'them'} the residual is {best.ratio:.1f}x; "
            f"try --friction {','.join(best.kinds)})"
        )
    helping = [c for c in rated if c.ratio is not None and c.ratio * HELPS_FACTOR <= ratio]
    tail = (
        "the plant has an effect the model lacks (cogging, screw or stick-slip friction, "
        "the drive's delay or torque loop, a noise-free simulation's time step): the "
        "intervals to read are std_model_error, not std"
    )
    if helping:
        best = min(helping, key=lambda c: c.ratio or 0.0)
        terms = ", ".join(f"`{k}`" for k in best.added)
        return (
            f"{head}: adding {terms} lowers it to {best.ratio:.1f}x (try --friction "
            f"{','.join(best.kinds)}); what remains means {tail}"
        )
    return f"{head}, and no friction kind left out explains it: {tail}"


def assess(
    identifier: Identifier,
    ident: Identification,
    obs: Observation,
    options: IdentificationOptions,
    fs: float,
    validation: tuple[Observation, float, str] | None = None,
) -> Adequacy:
    """The adequacy of an identification on its log (module docstring).

    Parameters
    ----------
    identifier : Identifier
        The model's regressor and base structure.
    ident : Identification
        The fit.
    obs : Observation
        Its equations (every processed sample, with the row mask).
    options : IdentificationOptions
        The options of the fit (friction kinds, filter cut-off, weighting).
    fs : float
        Sample rate of the processed samples, Hz.
    validation : tuple of (Observation, float, str) or None, optional
        The validation run's equations, their sample rate (Hz) and its log's name.

    Returns
    -------
    Adequacy
        The verdict, the warnings and the model-error standard deviations.
    """
    cutoff = options.signals.cutoff_hz
    noise = run_noise(identifier, ident, obs, fs, cutoff)
    vnoise = None
    if validation is not None:
        vobs, vfs, _ = validation
        vnoise = run_noise(identifier, ident, vobs, vfs, cutoff)
    ratio = noise.ratio
    adequate, failed = decide(ratio, vnoise.ratio if vnoise is not None else None)
    warnings: list[str] = []
    candidates: list[Candidate] = []
    if "noise" in failed:
        warnings.append(
            f"no noise estimate: no row of the fit moves for {GUARD_S:g} s on either side "
            f"(a faster or longer excitation); the model's adequacy is unknown"
        )
    if "residual" in failed and ratio is not None:
        candidates = _candidates(identifier, obs, options, ident.samples, fs)
        warnings.append(_friction_warning(ratio, noise, candidates))
    if "validation" in failed and vnoise is not None and vnoise.ratio is not None:
        assert validation is not None
        warnings.append(
            f"validation residual {vnoise.ratio:.1f}x its noise estimate, more than "
            f"{VALIDATION_RATIO:g}x the fit's {max(1.0, ratio or 1.0):.1f}x: the model predicts "
            f"{validation[2]} worse than it fits its own log (an effect it lacks that the "
            f"validation motion excites more, another plant, payload or model, or an "
            f"excitation that does not cover the validation motion)"
        )
    inflation = max(1.0, ratio) if ratio is not None else 1.0
    sample = obs.sample
    n = int(obs.mask.shape[0])
    blocks = min(JACKKNIFE_BLOCKS, n)
    block = (sample * blocks) // max(n, 1)
    weight = 1.0 / ident.fit.joint_sigma[obs.joint] if options.weighted else None
    jack = block_jackknife(obs.A, obs.b, block, weight)
    std = ident.fit.std
    model_error = np.fmax(std * inflation, jack)  # fmax: a NaN jackknife leaves the other
    return Adequacy(
        adequate=adequate,
        failed=tuple(failed),
        warnings=tuple(warnings),
        noise=noise,
        validation=vnoise,
        inflation=inflation,
        std_jackknife=jack,
        std_model_error=model_error,
        candidates=tuple(candidates),
        blocks=len(np.unique(block)),
    )
