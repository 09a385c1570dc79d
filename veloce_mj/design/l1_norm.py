"""The L1 norm of a stable LTI system and the L1-norm condition of the L1 adaptive controller.

Thesis appendix 2, eq 18: ``||G||_L1 = int_0^inf |g(t)| dt`` (g the impulse response; the
peak-to-peak gain). For a proper system with feed-through D the impulse response holds
``D delta(t)``, which adds ``|D|``. For a system with several outputs/inputs the norm is
``max_i sum_j ||G_ij||_L1`` (Hovakimyan & Cao's definition, which reduces to eq 18 for SISO).

Condition (thesis eq 3.30): ``||G||_L1 L < 1`` with ``G(s) = H(s) (1 - C(s))``,
``H(s) = (s I - A_m)^-1 b`` and ``L = max_{theta in Theta} ||theta||_1``.

Algorithm (:func:`l1_norm`). The system is put in state space (A, B, C, D); rational
transfer functions go through a cascade of first- and second-order sections built from their
zeros and poles (no polynomial expansion, so filters with poles spread over 10 decades, such
as Charef approximations of fractional filters, stay well conditioned). On a time grid, the
samples ``g(t_k) = C x_k`` and the exact cell integrals ``int_{t_k}^{t_k+h} g dt = Psi(h) x_k``
come from one matrix exponential per grid segment of the augmented matrix
``[[A, 0], [C, 0]]`` (Van Loan), with ``x_{k+1} = e^{A h} x_k``, ``x_0 = B``. Inside a cell
where g keeps its sign, ``int |g| = |int g|``: exact. Where g changes sign, the crossing is
located with Brent's method (to about 1e-15 of the cell) and the two parts are integrated
exactly the same way. After the horizon ``T = (60 + 10 n) / sigma_min`` (sigma_min: the
slowest pole's decay rate; n: the order, to cover repeated poles ``t^m e^{-sigma t}``), the
tail ``int_T^inf g = -C A^-1 x(T)`` is added in magnitude (it is below ``e^-60`` of the
response). The grid starts at ``0.1 / rho`` (rho: the fastest pole's modulus, 64 cells) and
then runs decade by decade with ``cells_per_decade`` uniform cells per decade (500 by
default), refined to 32 cells per period of any oscillatory mode still alive.

Accuracy: the result is exact up to round-off (about 1e-13 relative, measured against closed
forms in ``tests/test_l1_norm.py``) provided every sign change of g is seen on the grid, i.e.
no cell holds two crossings. A response that crosses zero twice within one cell (a lobe
narrower than a cell, at most 1/500 of a decade of time) would lose that lobe's area; for a
sum of n real exponentials g has at most n - 1 crossings, each isolated on this grid in
practice.

Thesis numbers (section 6.5, Table 6.1), computed with this module (``veloce l1 check``;
``tests/test_l1_norm.py`` checks them):

* Eq 6.16 as printed, ``G = 160/(s + 320) (1 - 1/(0.02 s + 1)) = 160 s/((s + 50)(s + 320))``:
  ``||G||_L1 = 0.70910`` (closed form ``2 * 160 (e^{-50 t*} - e^{-320 t*}) / 270`` with
  ``t* = ln(6.4)/270``). The thesis' "||G|| L = 0.70263" holds only for L ~= 1; with
  ``L = theta_max = 30`` the product is 21.3 and the condition fails (errata).
* The Table 6.1 parameters themselves, ``A_m = -8`` (per joint), ``b = 160``,
  ``C(s) = 50/(s + 50)``, give ``H = 160/(s + 8)`` (not the printed 160/(s + 320)) and
  ``G = 160 s/((s + 8)(s + 50))``: ``||G||_L1 = 4.514``; with L = 30 the product is 135.4,
  the condition fails by two orders of magnitude. (Per the errata, L is taken as the
  projection bound theta_max = 30; read literally as ``max ||theta||_1`` over a 2-vector
  with ``||theta||_2 <= 30`` it would be 30 sqrt(2) = 42.4, worse still.)
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np
import numpy.typing as npt
from scipy import linalg, optimize, signal

from veloce_mj.errors import ParameterError

FloatArray = npt.NDArray[np.float64]
#: (A, B, C, D) with shapes (n, n), (n, m), (p, n), (p, m).
SS = tuple[FloatArray, FloatArray, FloatArray, FloatArray]
#: A continuous-time LTI system in any form :func:`as_state_space` accepts: a
#: ``scipy.signal.lti``, an object with ``zeros``, ``poles``, ``gain`` attributes, or a
#: ``(num, den)``, ``(zeros, poles, gain)`` or ``(A, B, C, D)`` tuple (scipy is untyped, so
#: the forms are told apart at run time).
System = object
#: Grid segments of the impulse-response integral: (start s, end s, number of cells).
Segments = list[tuple[float, float, int]]


@runtime_checkable
class ZerosPolesGain(Protocol):
    """A system given by its zeros and poles (rad/s) and gain, e.g. a Charef approximation."""

    @property
    def zeros(self) -> npt.ArrayLike: ...

    @property
    def poles(self) -> npt.ArrayLike: ...

    @property
    def gain(self) -> npt.ArrayLike: ...


@dataclass(frozen=True)
class L1Result:
    """Outcome of the L1-norm condition ``||G||_L1 L < 1`` (thesis eq 3.30).

    Attributes
    ----------
    l1_norm : float
        ``||G||_L1`` of ``G = H (1 - C)``, dimension of b (per unit of theta x).
    L : float
        The Lipschitz-type bound ``max ||theta||_1`` used.
    product : float
        ``l1_norm * L``.
    satisfied : bool
        ``product < 1``.
    """

    l1_norm: float
    L: float
    product: float
    satisfied: bool

    def to_dict(self) -> dict[str, float | bool]:
        """JSON-ready dict with exactly the fields l1_norm, L, product, satisfied."""
        return {
            "l1_norm": float(self.l1_norm),
            "L": float(self.L),
            "product": float(self.product),
            "satisfied": bool(self.satisfied),
        }


# --------------------------------------------------------------------------- conversion


def _real_gain(k: npt.ArrayLike) -> float:
    kc = complex(np.asarray(k).reshape(-1)[0])  # a scalar or the first entry of an array
    if abs(kc.imag) > 1e-12 * max(1.0, abs(kc.real)):
        raise ParameterError(f"the gain of a real system must be real, got {kc}")
    return kc.real


def _split(values: npt.ArrayLike, what: str) -> tuple[list[float], list[complex]]:
    """Real values and the upper members of conjugate pairs."""
    v = np.asarray(values, dtype=complex).reshape(-1)
    if not np.all(np.isfinite(v)):
        raise ParameterError(f"non-finite {what}")
    tol = 1e-10 * np.maximum(1.0, np.abs(v))
    is_real = np.abs(v.imag) <= tol
    reals = sorted(v[is_real].real.tolist(), key=abs)
    upper = v[~is_real & (v.imag > 0)]
    lower = v[~is_real & (v.imag < 0)]
    if upper.size != lower.size or not np.allclose(
        np.sort_complex(upper), np.sort_complex(np.conj(lower)), rtol=1e-8, atol=0.0
    ):
        raise ParameterError(f"complex {what} must come in conjugate pairs")
    return reals, sorted(upper.tolist(), key=abs)


def _series(first: SS, second: SS) -> SS:
    """State space of ``second(s) @ first(s)`` (the output of ``first`` drives ``second``)."""
    A1, B1, C1, D1 = first
    A2, B2, C2, D2 = second
    n1, n2 = A1.shape[0], A2.shape[0]
    A = np.zeros((n1 + n2, n1 + n2))
    A[:n1, :n1] = A1
    A[n1:, :n1] = B2 @ C1
    A[n1:, n1:] = A2
    B = np.vstack([B1, B2 @ D1])
    C = np.hstack([D2 @ C1, C2])
    D = D2 @ D1
    return A, B, C, D


def _static(gain: float) -> SS:
    return np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), np.array([[float(gain)]])


def _section_real(p: float, z: float | None) -> tuple[SS, float]:
    """``c (s - z)/(s - p)`` or ``c/(s - p)``, scaled to a unit gain; returns (ss, c)."""
    if z is None:
        c = abs(p) if p != 0.0 else 1.0
        r = math.sqrt(c)
        return (np.array([[p]]), np.array([[r]]), np.array([[r]]), np.zeros((1, 1))), c
    c = abs(p) / abs(z) if (p != 0.0 and z != 0.0) else 1.0
    res = c * (p - z)  # c (s - z)/(s - p) = c + c (p - z)/(s - p)
    r = math.sqrt(abs(res))
    return (
        np.array([[p]]),
        np.array([[r]]),
        np.array([[math.copysign(r, res)]]),
        np.array([[c]]),
    ), c


def _section_complex(p: complex, zeros: Sequence[complex]) -> tuple[SS, float]:
    """``c num(s)/((s - p)(s - conj p))`` with num monic from ``zeros`` (at most 2)."""
    a1 = -2.0 * p.real
    a0 = abs(p) ** 2
    wn = math.sqrt(a0)
    num = np.real(np.poly(zeros)) if zeros else np.array([1.0])
    prod_z = float(np.prod([abs(z) for z in zeros if z != 0])) if zeros else 1.0
    c = a0 / prod_z
    num = c * np.concatenate([np.zeros(3 - num.size), num])
    n2, n1, n0 = num
    A = np.array([[0.0, wn], [-wn, -a1]])
    B = np.array([[0.0], [1.0]])
    C = np.array([[(n0 - n2 * a0) / wn, n1 - n2 * a1]])
    D = np.array([[n2]])
    return (A, B, C, D), c


def zpk_to_ss(zeros: npt.ArrayLike, poles: npt.ArrayLike, gain: npt.ArrayLike) -> SS:
    """Balanced state space of ``gain prod(s - z)/prod(s - p)`` as a cascade of sections.

    Real poles form first-order sections, each with its nearest real zero; complex pole pairs
    form second-order sections, each with its nearest complex zero pair or up to two real
    zeros. Zeros left over (rare: more complex zero pairs than complex pole pairs) go with
    zero-free sections into one section converted by scipy.

    Parameters
    ----------
    zeros, poles : array_like
        s-plane zeros and poles, rad/s (complex values in conjugate pairs).
    gain : array_like
        The ZPK gain (a real number).

    Returns
    -------
    SS
        ``(A, B, C, D)``.

    Raises
    ------
    ParameterError
        Improper system (more zeros than poles), unpaired complex values.
    """
    z = np.asarray(zeros, dtype=complex).reshape(-1)
    p = np.asarray(poles, dtype=complex).reshape(-1)
    k = _real_gain(gain)
    if z.size > p.size:
        raise ParameterError(
            f"improper system: {z.size} zeros for {p.size} poles (the L1 norm needs a proper G)"
        )
    if p.size == 0:
        return _static(k)
    rz, cz = _split(z, "zeros")
    rp, cp = _split(p, "poles")
    sections: list[tuple[SS, float]] = []
    # complex pole pairs: nearest complex zero pair, else up to two real zeros
    free_real_poles = list(rp)
    for pc in cp:
        if cz:
            j = int(np.argmin([abs(zc - pc) for zc in cz]))
            zc = cz.pop(j)
            sections.append(_section_complex(pc, [zc, zc.conjugate()]))
        else:
            chosen = []
            for _ in range(2):
                if rz:
                    j = int(np.argmin([abs(zr - pc) for zr in rz]))
                    chosen.append(rz.pop(j))
            sections.append(_section_complex(pc, chosen))
    # real poles: nearest real zero (both lists sorted by modulus, Charef-style interlacing)
    if cz:  # leftover complex zero pairs: one generic section with enough real poles
        need = 2 * len(cz)
        if len(free_real_poles) < need:
            raise ParameterError("cannot realise the zeros with the available poles")
        gen_p, free_real_poles = free_real_poles[:need], free_real_poles[need:]
        gen_z = [w for zc in cz for w in (zc, zc.conjugate())]
        A, B, C, D = signal.zpk2ss(gen_z, gen_p, 1.0)
        sections.append(((A, B, C, D), 1.0))
    for pr in free_real_poles:
        if rz:
            j = int(np.argmin([abs(zr - pr) for zr in rz]))
            sections.append(_section_real(pr, rz.pop(j)))
        else:
            sections.append(_section_real(pr, None))
    ss = sections[0][0]
    scale = sections[0][1]
    for sec, c in sections[1:]:
        ss = _series(ss, sec)
        scale *= c
    A, B, C, D = (np.asarray(m, dtype=float) for m in ss)
    kf = k / scale
    return A, B, C * kf, D * kf


def as_state_space(system: System) -> SS:
    """(A, B, C, D) of a continuous-time LTI system given in any of the accepted forms.

    Parameters
    ----------
    system : System
        A ``scipy.signal.lti`` instance (StateSpace, TransferFunction, ZerosPolesGain); any
        object with ``zeros``, ``poles``, ``gain`` attributes (e.g. a Charef approximation from
        :mod:`veloce_mj.fractional`); a tuple ``(num, den)``, ``(zeros, poles, gain)`` or
        ``(A, B, C, D)``.

    Returns
    -------
    SS
        ``(A, B, C, D)``, float, consistent shapes.

    Raises
    ------
    ParameterError
        A discrete-time system, a form it cannot interpret, an improper or inconsistent or
        non-finite system.
    """
    if isinstance(system, signal.dlti):
        raise ParameterError("a discrete-time system has no L1 norm in the sense of eq 18")
    if isinstance(system, signal.StateSpace):
        A, B, C, D = system.A, system.B, system.C, system.D
    elif isinstance(system, signal.lti):
        zpk = system.to_zpk()
        A, B, C, D = zpk_to_ss(zpk.zeros, zpk.poles, zpk.gain)
    elif isinstance(system, ZerosPolesGain):
        A, B, C, D = zpk_to_ss(system.zeros, system.poles, system.gain)
    elif isinstance(system, tuple | list) and len(system) in (2, 3, 4):
        if len(system) == 2:
            num = np.atleast_1d(np.asarray(system[0], dtype=float))
            den = np.atleast_1d(np.asarray(system[1], dtype=float))
            den = np.trim_zeros(den, "f")
            num = np.trim_zeros(num, "f")
            if den.size == 0:
                raise ParameterError("the denominator is zero")
            if num.size > den.size:
                raise ParameterError("improper system: numerator degree above denominator's")
            if num.size == 0:
                return _static(0.0)
            z, p, k = signal.tf2zpk(num, den)
            A, B, C, D = zpk_to_ss(z, p, k)
        elif len(system) == 3:
            A, B, C, D = zpk_to_ss(*system)
        else:
            A, B, C, D = system
    else:
        raise ParameterError(
            f"cannot interpret {type(system).__name__} as an LTI system: pass a scipy.signal "
            "lti, an object with zeros/poles/gain, or (num, den), (z, p, k), (A, B, C, D)"
        )
    A = np.atleast_2d(np.asarray(A, dtype=float))
    n = A.shape[0] if A.size else 0
    A = A.reshape(n, n)
    B = np.asarray(B, dtype=float).reshape(n, -1) if n else np.zeros((0, np.shape(D)[-1]))
    D = np.atleast_2d(np.asarray(D, dtype=float))
    C = np.asarray(C, dtype=float).reshape(D.shape[0], n)
    if B.shape[1] != D.shape[1]:
        raise ParameterError(f"inconsistent state space: B {B.shape}, D {D.shape}")
    for m in (A, B, C, D):
        if not np.all(np.isfinite(m)):
            raise ParameterError("non-finite entry in the system")
    return A, B, C, D


# --------------------------------------------------------------------------- L1 norm


def _grid_segments(eig: npt.NDArray[np.complex128], T: float, cells_per_decade: int) -> Segments:
    """(start, end, n_cells) segments of the integration grid, covering [0, T]."""
    rho = float(np.max(np.abs(eig)))
    t0 = 0.1 / rho
    osc = [(abs(lam.imag), -lam.real) for lam in eig if abs(lam.imag) > 0.0]

    def h_osc(a: float) -> float:
        alive = [w for w, s in osc if s * a < 100.0]
        return (2.0 * math.pi / max(alive) / 32.0) if alive else math.inf

    segs = [(0.0, min(t0, T), max(64, math.ceil(min(t0, T) / h_osc(0.0))))]
    a = t0
    while a < T:
        b = min(10.0 * a, T)
        h = min(9.0 * a / cells_per_decade, h_osc(a))
        segs.append((a, b, max(1, math.ceil((b - a) / h))))
        a = b
    return segs


def _l1_norm_column(
    A: FloatArray, b: FloatArray, C: FloatArray, segs: Segments, max_cells: int
) -> FloatArray:
    """``int_0^inf |C e^{A t} b| dt`` for each output (row of C)."""
    n, p = A.shape[0], C.shape[0]
    M = np.zeros((n + p, n + p))
    M[:n, :n] = A
    M[n:, :n] = C
    total = np.zeros(p)
    x = b.astype(float).copy()
    if sum(s[2] for s in segs) > max_cells:
        raise ParameterError(
            f"the impulse response needs more than {max_cells} grid cells (very lightly damped "
            "or very stiff system); raise max_cells"
        )
    for start, end, cells in segs:
        h = (end - start) / cells
        E = linalg.expm(M * h)
        Phi, Psi = E[:n, :n], E[n:, :n]
        X = np.empty((cells + 1, n))
        X[0] = x
        for k in range(cells):
            X[k + 1] = Phi @ X[k]
        g = X @ C.T  # (cells + 1, p) samples
        cell_int = X[:-1] @ Psi.T  # (cells, p) exact integrals of g over each cell
        cross = g[:-1] * g[1:] < 0.0
        abs_int = np.abs(cell_int)
        for k, r in zip(*np.nonzero(cross), strict=True):
            xk = X[k]

            def f(tau: float, xk: FloatArray = xk, r: int = r) -> float:
                return float(C[r] @ (linalg.expm(A * tau) @ xk))

            tau = optimize.brentq(f, 0.0, h, xtol=1e-15 * h, rtol=4 * np.finfo(float).eps)
            part = float((linalg.expm(M * tau)[n:, :n] @ xk)[r])
            abs_int[k, r] = abs(part) + abs(cell_int[k, r] - part)
        total += abs_int.sum(axis=0)
        x = X[-1]
    tail = -C @ np.linalg.solve(A, x)
    return total + np.abs(tail)


def l1_norm(system: System, *, cells_per_decade: int = 500, max_cells: int = 2_000_000) -> float:
    """``||G||_L1`` (thesis appendix 2, eq 18) of a stable, proper, continuous-time system.

    Parameters
    ----------
    system : System
        Any form accepted by :func:`as_state_space`.
    cells_per_decade : int, optional
        Uniform grid cells per decade of time (see the module docstring).
    max_cells : int, optional
        Refuse (ParameterError) grids larger than this.

    Returns
    -------
    float
        ``max_i sum_j (|D_ij| + int_0^inf |g_ij(t)| dt)``; for SISO, eq 18 plus ``|D|``.

    Raises
    ------
    ParameterError
        Unstable or marginally stable system, improper system, bad input, or a norm that
        overflows in double precision (entries or poles far beyond a physical scale).
    """
    A, B, C, D = as_state_space(system)
    row_norms = np.abs(D).sum(axis=1)
    if A.shape[0] == 0:
        return float(np.max(row_norms))
    eig = linalg.eigvals(A)
    if np.max(eig.real) >= 0.0:
        raise ParameterError(
            f"the system is not exponentially stable (pole with real part "
            f"{np.max(eig.real):.6g} >= 0): its L1 norm is infinite"
        )
    sigma_min = float(np.min(-eig.real))
    T = (60.0 + 10.0 * A.shape[0]) / sigma_min
    with np.errstate(all="ignore"):  # an overflow is reported below, in one line
        segs = _grid_segments(eig, T, int(cells_per_decade))
        for j in range(B.shape[1]):
            row_norms = row_norms + _l1_norm_column(A, B[:, j], C, segs, max_cells)
    norm = float(np.max(row_norms))
    if not math.isfinite(norm):
        scale = max(float(np.max(np.abs(m), initial=0.0)) for m in (A, B, C))
        raise ParameterError(
            f"the L1 norm overflows in double precision (state-space entries up to {scale:.3g}, "
            f"slowest pole {sigma_min:.3g} rad/s): give gains and poles of a physical scale"
        )
    return norm


# --------------------------------------------------------------------------- condition


def reference_model_ss(A_m: npt.ArrayLike, b: npt.ArrayLike) -> SS:
    """The reference model ``H(s) = (s I - A_m)^-1 b`` as a state space.

    Parameters
    ----------
    A_m : array_like
        Scalar or (n, n), Hurwitz.
    b : array_like
        Scalar or (n,).

    Returns
    -------
    SS
        ``(A_m, b, I, 0)``.

    Raises
    ------
    ParameterError
        Shapes that do not match, non-finite values, or A_m not Hurwitz.
    """
    A = np.atleast_2d(np.asarray(A_m, dtype=float))
    if A.ndim != 2 or A.shape[0] != A.shape[1]:
        raise ParameterError(f"A_m must be a scalar or a square matrix, got shape {A.shape}")
    n = A.shape[0]
    bb = np.asarray(b, dtype=float).reshape(-1)
    if bb.size == 1 and n > 1:
        bb = np.full(n, bb[0])
    if bb.size != n:
        raise ParameterError(f"b must have {n} entries to match A_m, got {bb.size}")
    if not (np.all(np.isfinite(A)) and np.all(np.isfinite(bb))):
        raise ParameterError("A_m and b must be finite")
    if np.max(linalg.eigvals(A).real) >= 0.0:
        raise ParameterError("A_m must be Hurwitz (all eigenvalues with negative real part)")
    return A, bb.reshape(n, 1), np.eye(n), np.zeros((n, 1))


def g_state_space(A_m: npt.ArrayLike, b: npt.ArrayLike, C: System) -> SS:
    """State space of ``G(s) = H(s) (1 - C(s))`` (thesis eq 3.30).

    Parameters
    ----------
    A_m, b : array_like
        The reference model (:func:`reference_model_ss`).
    C : System
        The low-pass filter, SISO, in any form accepted by :func:`as_state_space`.

    Returns
    -------
    SS
        ``(A, B, C, D)`` of G.

    Raises
    ------
    ParameterError
        A filter that is not single-input single-output, or a bad reference model.
    """
    Ac, Bc, Cc, Dc = as_state_space(C)
    if Bc.shape[1] != 1 or Cc.shape[0] != 1 or Dc.shape != (1, 1):
        raise ParameterError("the filter C(s) must be single-input single-output")
    one_minus_c = (Ac, Bc, -Cc, np.eye(1) - Dc)
    return _series(one_minus_c, reference_model_ss(A_m, b))


def l1_condition(
    A_m: npt.ArrayLike, b: npt.ArrayLike, C: System, L: float, **kwargs: int
) -> L1Result:
    """Check the L1-norm condition ``||H (1 - C)||_L1 L < 1`` (thesis eq 3.30).

    Parameters
    ----------
    A_m : array_like
        Reference (state-predictor) matrix, scalar (one joint, Table 6.1: -8) or (n, n).
    b : array_like
        Input gain, scalar (Table 6.1 bound: 160) or (n,).
    C : System
        Low-pass filter C(s) in any form accepted by :func:`as_state_space` (Table 6.1:
        50/(s + 50)); a fractional filter enters through its rational approximation.
        The theory asks for a strictly proper C with C(0) = 1; this is not enforced.
    L : float
        ``max ||theta||_1`` over the parameter set (Table 6.1: theta_max = 30, see errata).
    **kwargs : int
        Passed to :func:`l1_norm` (``cells_per_decade``, ``max_cells``).

    Returns
    -------
    L1Result
        The norm, L, their product and whether the condition holds.

    Raises
    ------
    ParameterError
        L not a finite non-negative number, or a system :func:`l1_norm` refuses.
    """
    Lf = float(L)
    if not (math.isfinite(Lf) and Lf >= 0.0):
        raise ParameterError(f"L must be a finite non-negative number, got {L}")
    norm = l1_norm(g_state_space(A_m, b, C), **kwargs)
    product = norm * Lf
    return L1Result(l1_norm=norm, L=Lf, product=product, satisfied=bool(product < 1.0))


def first_order_filter(pole: float) -> tuple[list[float], list[float], float]:
    """The first-order low-pass ``C(s) = pole/(s + pole)`` (unit DC gain).

    Parameters
    ----------
    pole : float
        Cut-off, rad/s (> 0).

    Returns
    -------
    tuple
        ``(zeros, poles, gain)``.

    Raises
    ------
    ParameterError
        Not a positive finite frequency.
    """
    w = float(pole)
    if not (math.isfinite(w) and w > 0.0):
        raise ParameterError(f"the filter pole must be a positive frequency in rad/s, got {pole}")
    return [], [-w], w
