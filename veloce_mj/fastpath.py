"""The compiled control path: a whole control tick as one numba ``cfunc`` in ``mjcb_control``.

Why: the Python callback costs ~1.4 us per physics step before doing anything, and numpy
controllers 13-110 us per tick, i.e. 1.4x-6x the physics (engine notes). Here MuJoCo calls a
C function pointer (a numba ``@cfunc``, accepted by ``set_mjcb_control`` as a ctypes
object), so a tick costs about one microsecond and the closed loop runs near bare
``mj_step`` speed.

What the compiled callback does, identically to the reference Python path
(``simulation._ControlLoop``, which stays the specification and is tested equal to it):
find the control tick from ``data.time``; return if it already ran (zero-order hold); read q,
q_dot; apply the sensor model (precomputed noise, encoder rounding); call the controller's
kernel; saturate and speed-clamp; write ``ctrl``; record the tick into the recorder's array.

How it reaches the data: every array it touches (MuJoCo's qpos, qvel, ctrl, site_xpos,
``data.time``, the recorder, the controller's state) is passed by address through one
module-level table (:data:`_TABLE`), whose own address is compiled into the callback. The
address of ``data.time`` inside ``mjData`` is found once per process by writing sentinel
values through the bindings and locating them (checked twice), rather than hard-coding a
struct offset of one MuJoCo build. One compiled run at a time per process (the table is
global); the compiled callback is built once per controller kernel and process (~1 s).

Controllers opt in with ``kernel() -> Kernel | None``; numba is optional
(``veloce-mj[fast]``): without it, or with ``VELOCE_NO_NUMBA=1``, the reference path runs.
"""

from __future__ import annotations

import ctypes
import os
import threading
from dataclasses import dataclass, field

import numpy as np

try:
    if os.environ.get("VELOCE_NO_NUMBA"):
        raise ImportError("disabled by VELOCE_NO_NUMBA")
    import numba
    from numba import carray, types
    from numba.extending import intrinsic

    HAVE_NUMBA = True
except ImportError:  # pragma: no cover - exercised in CI without the extra
    HAVE_NUMBA = False


@dataclass
class Kernel:
    """A controller's compiled step and its arrays.

    ``step(k, t, q, q_dot, tau, state, params, table, sig)`` must be a ``numba.njit``
    function: k the tick, t (s), q, q_dot (4,) measured, tau (4,) output (N m), state and
    params 1-D float64, table (n_ticks, m) float64 per-tick data, sig 1-D float64 output laid
    out as ``controller.signals()`` (same names, sizes and order).
    """

    step: object
    state: np.ndarray
    params: np.ndarray
    table: np.ndarray
    n_signals: int
    keep: list = field(default_factory=list)


_SLOTS = 32
_TABLE = np.zeros(_SLOTS, dtype=np.int64)
_LOCK = threading.Lock()
_CALLBACKS: dict = {}
_TIME_ADDRESS_OFFSET: int | None = None

# Table slots (addresses) and sizes.
(QPOS, QVEL, CTRL, SITE_XPOS, TIME, REC, ENG, NOISE, MISC, IDX, STATE, PARAMS, CTAB, SIG,
 N_REC, N_COL, N_TICKS, N_STATE, N_PARAMS, CTAB_COLS, N_SIG, NQ, NV, NU, NSITE, SIG_OFF) = range(26)
# MISC slots: dt, last tick, record every, torque limit, speed limit, encoder resolution,
# payload mass, records written, sensors active.
(M_DT, M_LAST, M_EVERY, M_TLIM, M_SLIM, M_RES, M_PAYLOAD, M_NREC, M_SENS) = range(9)


def time_address(data) -> int:
    """Address of ``data.time`` (the ``mjData`` field), found by sentinels, cached."""
    global _TIME_ADDRESS_OFFSET
    if _TIME_ADDRESS_OFFSET is None:
        saved = data.time
        base = data._address
        n = 1 << 18  # 2 MiB: mjData's header with its solver statistics is ~160 KiB
        window = np.ctypeslib.as_array((ctypes.c_double * n).from_address(base))
        data.time = 271828.1828125
        hits = np.flatnonzero(window == 271828.1828125)
        data.time = -31415.9265625
        hits = [h for h in hits if window[h] == -31415.9265625]
        data.time = saved
        if len(hits) != 1:
            raise RuntimeError("cannot locate mjData.time for the compiled control path")
        _TIME_ADDRESS_OFFSET = int(hits[0]) * 8
    return data._address + _TIME_ADDRESS_OFFSET


def _pointer_cast(dtype):
    """A numba intrinsic turning an int64 address into a ``dtype*`` (for ``carray``)."""

    @intrinsic
    def cast(typingctx, addr):
        ptr = types.CPointer(dtype)

        def codegen(context, builder, signature, args):
            return builder.inttoptr(args[0], context.get_value_type(ptr))

        return ptr(addr), codegen

    return cast


if HAVE_NUMBA:
    _fptr = _pointer_cast(types.float64)
    _iptr = _pointer_cast(types.int64)


def _build_callback(step):
    """Compile the control callback for one controller ``step`` kernel."""
    table_address = _TABLE.ctypes.data

    @numba.cfunc(types.void(types.voidptr, types.voidptr), nogil=True)
    def callback(m, d):  # pragma: no cover - runs compiled
        P = carray(_iptr(table_address), (_SLOTS,))
        misc = carray(_fptr(P[MISC]), (16,))
        t = carray(_fptr(P[TIME]), (1,))[0]
        dt = misc[M_DT]
        k = int(t / dt + 1e-6)
        if k == int(misc[M_LAST]) or k >= P[N_TICKS]:
            return
        misc[M_LAST] = k
        idx = carray(_iptr(P[IDX]), (32,))
        qpos = carray(_fptr(P[QPOS]), (P[NQ],))
        qvel = carray(_fptr(P[QVEL]), (P[NV],))
        ctrl = carray(_fptr(P[CTRL]), (P[NU],))
        xpos = carray(_fptr(P[SITE_XPOS]), (P[NSITE], 3))
        noise = carray(_fptr(P[NOISE]), (P[N_TICKS], 8))
        state = carray(_fptr(P[STATE]), (P[N_STATE],))
        params = carray(_fptr(P[PARAMS]), (P[N_PARAMS],))
        ctab = carray(_fptr(P[CTAB]), (P[N_TICKS], P[CTAB_COLS]))
        sig = carray(_fptr(P[SIG]), (P[N_SIG] + 8 + 4 + 4 + 4,))
        q = sig[P[N_SIG]:P[N_SIG] + 4]
        qd = sig[P[N_SIG] + 4:P[N_SIG] + 8]
        qm = sig[P[N_SIG] + 8:P[N_SIG] + 12]
        qdm = sig[P[N_SIG] + 12:P[N_SIG] + 16]
        tau = sig[P[N_SIG] + 16:P[N_SIG] + 20]
        for j in range(4):
            q[j] = qpos[idx[j]]
            qd[j] = qvel[idx[4 + j]]
        res = misc[M_RES]
        for j in range(4):
            if misc[M_SENS] != 0.0:
                qm[j] = q[j] + noise[k, j]
                qdm[j] = qd[j] + noise[k, 4 + j]
                if res != 0.0:
                    qm[j] = np.round(qm[j] / res) * res
            else:
                qm[j] = q[j]
                qdm[j] = qd[j]
        step(k, k * dt, qm, qdm, tau, state, params, ctab, sig)
        tlim, slim = misc[M_TLIM], misc[M_SLIM]
        every = int(misc[M_EVERY])
        record = k % every == 0
        i = int(misc[M_NREC])
        rec = carray(_fptr(P[REC]), (P[N_REC], P[N_COL]))
        eng = carray(_fptr(P[ENG]), (P[N_TICKS], 12))
        for j in range(4):
            cmd = tau[j]
            out = min(max(cmd, -tlim), tlim)
            if slim != 0.0 and abs(qd[j]) > slim and out * qd[j] > 0:
                out = 0.0
            ctrl[idx[8 + j]] = out
            if record:
                rec[i, 1 + j] = q[j]
                rec[i, 5 + j] = qd[j]
                rec[i, 9 + j] = qm[j]
                rec[i, 13 + j] = eng[k, j]
                rec[i, 17 + j] = eng[k, 4 + j]
                rec[i, 25 + j] = eng[k, 8 + j]
                rec[i, 29 + j] = out
                rec[i, 33 + j] = cmd
        if not record:
            return
        rec[i, 0] = k * dt
        ee = idx[12]
        for j in range(3):
            rec[i, 21 + j] = xpos[ee, j]
        rec[i, 24] = qpos[idx[13]]
        gap = 0.0
        for p in range(8):
            a, b = idx[14 + 2 * p], idx[15 + 2 * p]
            dx = xpos[a, 0] - xpos[b, 0]
            dy = xpos[a, 1] - xpos[b, 1]
            dz = xpos[a, 2] - xpos[b, 2]
            gap = max(gap, np.sqrt(dx * dx + dy * dy + dz * dz))
        rec[i, 37] = gap
        rec[i, 38] = misc[M_PAYLOAD]
        off = P[SIG_OFF]
        for j in range(P[N_SIG]):
            rec[i, off + j] = sig[j]
        misc[M_NREC] = i + 1

    return callback


class CompiledLoop:
    """Drop-in replacement of the reference loop that runs the compiled callback."""

    def __init__(self, ref, data, kernel: Kernel):
        self.ref = ref
        vm, rec = ref.vm, ref.rec
        ids = vm.ids
        if rec.signal_offset != 39:
            raise AssertionError("record layout changed: update the compiled callback")
        self.misc = np.zeros(16)
        self.misc[[M_DT, M_LAST, M_EVERY, M_TLIM, M_SLIM, M_RES, M_SENS]] = (
            ref.dt, -1, ref.every, ref.plant.torque_limit, ref.plant.speed_limit,
            ref.sensors.res, float(ref.sensors.active))
        self.idx = np.zeros(32, dtype=np.int64)
        self.idx[0:4], self.idx[4:8], self.idx[8:12] = ids.qpos_q, ids.dof_q, ids.actuators
        self.idx[12], self.idx[13] = ids.end_effector_site, ids.qpos_s
        self.idx[14:30] = ids.loop_site_pairs.reshape(-1)
        tr = ref.traj
        self.eng = np.ascontiguousarray(np.hstack([tr.q, tr.q_dot, tr.X]))
        self.sig = np.zeros(kernel.n_signals + 20)
        self.kernel = kernel
        self.data = data
        self.arrays = dict(qpos=data.qpos, qvel=data.qvel, ctrl=data.ctrl, xpos=data.site_xpos)
        with _LOCK:
            if kernel.step not in _CALLBACKS:
                _CALLBACKS[kernel.step] = _build_callback(kernel.step)
        self.callback = _CALLBACKS[kernel.step].ctypes
        self._install(time_address(data))

    def _install(self, t_addr: int) -> None:
        k, r = self.kernel, self.ref
        a = lambda x: x.ctypes.data  # noqa: E731
        for arr in (k.state, k.params, k.table, r.rec.data, r.sensors.noise):
            assert arr.flags.c_contiguous and arr.dtype == np.float64
        T = _TABLE
        T[:] = 0
        T[QPOS], T[QVEL], T[CTRL] = (a(self.arrays[n]) for n in ("qpos", "qvel", "ctrl"))
        T[SITE_XPOS], T[TIME] = a(self.arrays["xpos"]), t_addr
        T[REC], T[ENG], T[NOISE] = a(r.rec.data), a(self.eng), a(r.sensors.noise)
        T[MISC], T[IDX], T[STATE], T[PARAMS] = a(self.misc), a(self.idx), a(k.state), a(k.params)
        T[CTAB], T[SIG] = a(k.table), a(self.sig)
        T[N_REC], T[N_COL] = r.rec.data.shape
        T[N_TICKS], T[N_STATE], T[N_PARAMS] = len(r.traj.t), len(k.state), len(k.params)
        T[CTAB_COLS], T[N_SIG] = k.table.shape[1], k.n_signals
        m = r.vm.mj
        T[NQ], T[NV], T[NU], T[NSITE], T[SIG_OFF] = m.nq, m.nv, m.nu, m.nsite, 39

    def ticks_done(self) -> int:
        return int(self.misc[M_LAST]) + 1

    def sync(self) -> None:
        """Copy the record count back to the recorder."""
        self.ref.rec.n = int(self.misc[M_NREC])

    def set_payload(self, mass: float) -> None:
        self.ref.payload.set(mass)
        self.misc[M_PAYLOAD] = mass


def compiled_loop(ref, data):
    """A :class:`CompiledLoop` for the reference loop ``ref``, or None when the controller
    has no kernel or numba is unavailable."""
    make = getattr(ref.controller, "kernel", None)
    if not HAVE_NUMBA or make is None:
        return None
    kernel = make()
    if kernel is None:
        return None
    n_sig = sum(np.size(v) for v in ref.controller.signals().values())
    if n_sig != kernel.n_signals:
        raise AssertionError(f"{ref.controller.name}: kernel signals {kernel.n_signals} != "
                             f"signals() {n_sig}")
    return CompiledLoop(ref, data, kernel)


_JITTED: dict = {}


def njit_cached(func):
    """``numba.njit(cache=True)`` of a plain-Python kernel, compiled once per process."""
    if func not in _JITTED:
        _JITTED[func] = numba.njit(cache=True, nogil=True)(func)
    return _JITTED[func]
