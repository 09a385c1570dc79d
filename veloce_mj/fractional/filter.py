"""Streaming, multi-channel fractional-order filter (exact ZOH of a rational approximation).

``FractionalFilter(approximation, dt, channels)`` applies the same approximation (Charef,
Oustaloup, ...) to a vector of ``channels`` signals sampled every ``dt`` seconds, e.g. the 4
joints x 2 adaptive parameters of the fractional adaptation laws (thesis eqs 5.6-5.7, 6.12-6.13,
``D^-alpha`` = :func:`~veloce_mj.fractional.charef.charef_integrator`) or the fractional
low-pass filter of eq 6.14 (:func:`~veloce_mj.fractional.charef.charef_first_order`).

Discretization: exact zero-order hold of the whole transfer function in parallel (modal) form,
see :mod:`.discretize` (no Euler: Charef's poles reach 1e5-1e7 rad/s). Sampling rule: the
approximation's ``omega_max`` must not exceed the Nyquist frequency ``pi/dt``
(:func:`~veloce_mj.fractional.validation.check_sampling`, raises
:class:`~veloce_mj.fractional.validation.SamplingError`).

``step(u)`` returns ``y(t_n)`` for the input ``u(t_n)`` held over ``[t_n, t_n + dt)`` and advances
the state to ``t_{n+1}`` (the :func:`scipy.signal.dlsim` convention; a strictly proper filter's
first output is 0).

Cost: the per-step work is ``O(channels x modes)`` complex multiply-adds on preallocated arrays:
one kernel, :func:`~veloce_mj.fractional.modal.step_loops`, compiled with numba (one call per
step) or run by the interpreter (the reference, the same numbers bit for bit).
``benchmarks/bench_fractional.py`` times it.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import numpy.typing as npt

from veloce_mj.errors import FractionalError
from veloce_mj.fractional import modal as kernels
from veloce_mj.fractional.approximation import ComplexArray, FloatArray, ZPKApproximation
from veloce_mj.fractional.discretize import ModalZOH, zoh_modal
from veloce_mj.fractional.validation import check_count

__all__ = ["BACKENDS", "ChannelError", "FractionalFilter"]

#: Backend names accepted by :class:`FractionalFilter`.
BACKENDS = ("auto", "numba", "numpy")


class ChannelError(FractionalError):
    """A channel count that is not a positive integer, or an input of the wrong shape."""


class FractionalFilter:
    """Streaming filter: the exact ZOH equivalent of ``approximation`` on ``channels`` signals.

    Parameters
    ----------
    approximation : ZPKApproximation
        A :class:`~veloce_mj.fractional.approximation.ZPKApproximation`.
    dt : float
        Sampling period, s (``approximation.omega_max <= pi/dt``).
    channels : int, optional
        Number of independent signals filtered in parallel (>= 1).
    backend : str, optional
        ``"auto"`` (``"numba"`` when importable, else ``"numpy"``), ``"numba"`` (the kernel
        :func:`~veloce_mj.fractional.modal.step_loops` compiled) or ``"numpy"`` (the same
        kernel run by the interpreter on the numpy arrays: the reference, slow; the same
        numbers bit for bit).

    Attributes
    ----------
    approximation : ZPKApproximation
        The continuous approximation.
    dt : float
        Sampling period, s.
    channels : int
        Number of channels.
    discrete : ModalZOH
        The :class:`~veloce_mj.fractional.discretize.ModalZOH` coefficients
        (``ad``, ``bd``, ``c``, ``d``), read-only.
    backend : str
        The backend in use, ``"numba"`` or ``"numpy"``.

    Raises
    ------
    SamplingError
        dt not positive or too coarse for the band.
    ChannelError
        Channels not a positive integer.
    FractionalError
        Numba requested but not importable, or unknown backend.
    """

    def __init__(
        self,
        approximation: ZPKApproximation,
        dt: float,
        channels: int = 1,
        *,
        backend: str = "auto",
    ) -> None:
        if not isinstance(approximation, ZPKApproximation):
            raise FractionalError(
                f"approximation must be a ZPKApproximation, got {type(approximation).__name__}"
            )
        n_ch = check_count(channels, "channels", ChannelError)
        if backend not in BACKENDS:
            raise FractionalError(f"backend must be one of {BACKENDS}, got {backend!r}")
        if backend == "numba" and not kernels.HAVE_NUMBA:
            raise FractionalError(
                "backend 'numba' requested but numba is not importable "
                "(or disabled by VELOCE_NO_NUMBA)"
            )
        if backend == "auto":
            backend = "numba" if kernels.HAVE_NUMBA else "numpy"
        self.approximation = approximation
        self.discrete: ModalZOH = zoh_modal(approximation, dt)
        self.dt = self.discrete.dt
        self.channels = n_ch
        self.backend = backend
        m = self.discrete.n_modes
        self._x = np.zeros((n_ch, m), dtype=np.complex128)
        self._u = np.zeros(n_ch)
        self._y = np.zeros(n_ch)
        self._y_view = self._y.view()
        self._y_view.flags.writeable = False
        self._x_view = self._x.view()
        self._x_view.flags.writeable = False
        self._args = (self._x, self.discrete.ad, self.discrete.bd, self.discrete.c, self.discrete.d)
        self._step: Callable[..., None] = kernels.step_loops
        self._run: Callable[..., None] = kernels.run_loops
        if backend == "numba":
            assert kernels.step_kernel is not None and kernels.run_kernel is not None
            self._step = kernels.step_kernel
            self._run = kernels.run_kernel

    # -- state ----------------------------------------------------------------------------
    @property
    def state(self) -> ComplexArray:
        """Modal state, complex (channels, n_modes), read-only view (live)."""
        return self._x_view

    @property
    def n_modes(self) -> int:
        """Modal states per channel (real poles + conjugate pairs)."""
        return self.discrete.n_modes

    def output(self) -> FloatArray:
        """Output the state would give now for a zero input, float (channels,) (a new array)."""
        y: FloatArray = (self._x @ self.discrete.c).real
        return y

    def reset(self) -> None:
        """Zero the state (zero initial conditions, as the Laplace-domain design assumes)."""
        self._x[...] = 0.0

    def kernel_args(
        self,
    ) -> tuple[ComplexArray, ComplexArray, ComplexArray, ComplexArray, float]:
        """``(x, ad, bd, c, d)`` for :func:`~veloce_mj.fractional.modal.step_kernel`.

        ``x`` is the live, writable state: a controller's njit kernel may call
        ``step_kernel(x, ad, bd, c, d, u, y)`` on it directly.
        """
        return self._args

    # -- stepping -------------------------------------------------------------------------
    def step(self, u: npt.ArrayLike, out: FloatArray | None = None) -> FloatArray:
        """Advance one sample.

        Parameters
        ----------
        u : array_like
            Input at t_n, shape (channels,) (a scalar when channels == 1).
        out : ndarray or None, optional
            Optional float64 (channels,) array to receive y; default the filter's own
            buffer.

        Returns
        -------
        ndarray
            y(t_n), float (channels,). Without ``out`` this is a read-only view of a buffer that
            the next call overwrites: copy it to keep it.

        Raises
        ------
        ChannelError
            ``u`` of the wrong shape.
        """
        uu = self._u
        if not (type(u) is np.ndarray and u.shape == uu.shape):
            shape = np.shape(u)
            if not (shape == uu.shape or (shape == () and self.channels == 1)):
                raise ChannelError(f"input must have shape ({self.channels},), got {shape}")
        uu[...] = u
        if out is None:
            y = self._y
        else:
            if not (
                type(out) is np.ndarray
                and out.shape == uu.shape
                and out.dtype == np.float64
                and out.flags.c_contiguous
            ):
                raise ChannelError(
                    f"out must be a contiguous float64 array of shape ({self.channels},)"
                )
            y = out
        self._step(*self._args, uu, y)
        return self._y_view if out is None else out

    def run(self, u_seq: npt.ArrayLike) -> FloatArray:
        """Filter a whole sequence from the current state (the state advances).

        Parameters
        ----------
        u_seq : array_like
            Inputs, shape (n_steps, channels), or (n_steps,) when channels == 1.

        Returns
        -------
        ndarray
            Outputs of the same shape, float.
        """
        u = np.asarray(u_seq, dtype=float)
        squeeze = u.ndim == 1
        if squeeze:
            if self.channels != 1:
                raise ChannelError(
                    f"a 1-D input needs channels == 1, the filter has {self.channels}"
                )
            u = u[:, None]
        if u.ndim != 2 or u.shape[1] != self.channels:
            raise ChannelError(
                f"input must have shape (n_steps, {self.channels}), got {np.shape(u_seq)}"
            )
        u = np.ascontiguousarray(u)
        y = np.empty_like(u)
        self._run(*self._args, u, y)
        return y[:, 0] if squeeze else y

    def __repr__(self) -> str:
        return (
            f"FractionalFilter({self.approximation!r}, dt={self.dt:g}, "
            f"channels={self.channels}, backend={self.backend!r})"
        )
