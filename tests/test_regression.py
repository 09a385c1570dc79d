"""The shipped scenarios give the numbers the recorded code gave.

``tests/data/landed_results_t0.3.json`` holds, for every shipped scenario of that time, the
true joint angles (rad) and applied torques (N m) at t = 0.3 s of a 0.6 s run. They were
recorded from the code as landed on 2026-12-13 on an Intel host, and re-recorded once, on
purpose, by ``benchmarks/record_regression.py`` on 2026-12-23 (AMD EPYC host) when the
physics changed for converged figures (issue 26: the multibody plant integrated by RK4
over the whole ``mj_step``, the drive's torque loop giving each physics step its mean):
q moved by up to 1e-4 rad (L1-FF), 3e-7 rad (MRAC-PD), 9e-13 rad (PD-FF). The runs last
0.6 s: the feed-forward is interpolated by a cubic spline whose end condition reaches a few
samples into the run's end, so the compared sample must lie well inside it.

Two promises, two kinds of assertion:

* on one machine, the compiled law and the interpreted reference agree **bit for bit** (where
  a law calls BLAS, both call the same routine, ``veloce_mj.jit.blas_dot``);
* across machines, the references hold **within a tolerance measured from the spread of the
  CPU code paths**: OpenBLAS picks its kernels for the CPU (``OPENBLAS_CORETYPE``), glibc's
  libm its FMA or plain variants (``GLIBC_TUNABLES``), numba its code generation for the host
  (``NUMBA_CPU_NAME``), and another rounding moves the last digits, which the closed loop
  carries forward. ``benchmarks/cpu_spread.py`` runs every reference scenario, both paths,
  in a fresh process per code path it can select on one machine, and measures
  ``max |x - x_ref| / max |x_ref|`` over the scenarios. On an AMD EPYC (Zen 3, AVX2, no
  AVX-512) host, 2026-12-23, mujoco 4.0.1, numpy 2.4.6 (OpenBLAS 0.3.31), numba 0.68.1,
  against these Intel-recorded references:

  ============================  ========  ==========
  code path                     q         torque
  ============================  ========  ==========
  host (OpenBLAS Zen/Haswell)   2.7e-15   8.5e-12
  OpenBLAS Sandybridge (AVX)    3.1e-15   1.25e-11
  OpenBLAS Prescott (SSE3)      3.1e-15   1.25e-11
  numba generic CPU             2.7e-15   8.5e-12
  libm without FMA              2.4e-15   9.4e-12
  all three lowest              2.4e-15   1.1e-11
  ============================  ========  ==========

  Measured again on the RK4 stepping, against the re-recorded (AMD) references, the same
  host, 2026-12-23 (``benchmarks/results/cpu_spread_rk4_2026-12-23.json``): host 0, OpenBLAS
  Haswell 9.0e-16 / 2.2e-12, Sandybridge and Prescott 1.65e-15 / 4.5e-12, numba generic 0,
  libm without FMA 9.0e-16 / 1.8e-12, all three lowest 1.5e-15 / 2.3e-12 (q / torque):
  below the spread above, so the tolerances below stand.

  numba's code generation moves nothing (no fast-math: no reassociation, no contraction);
  OpenBLAS's kernels and libm's variants move the torques. Their spread is much larger
  than q's because a torque is a feedback gain (up to 1e4 N m/rad) times a tracking error
  that is itself a small difference. The "vs reference" figures already span two CPU
  vendors (the references come from an Intel host with AVX-512 OpenBLAS kernels). The
  tolerances are the largest spread times 20, a margin for the code paths not measured
  (aarch64 builds, whose compilers contract into FMA): ``Q_TOL = 6.3e-14`` and
  ``TORQUE_TOL = 2.5e-10`` of each quantity's scale. What they still catch, measured the
  same way: a 1 % change of PD-FF's kp moves q by 9.7e-13 and the torques by 1.3e-10, of
  its kd q by 1.4e-13 (PD-FF on its own model's feed-forward leaves errors of 1e-10 rad, so
  its gains barely move q); a wrong sign diverges.
"""

import json
from pathlib import Path

import numpy as np
import pytest
from helpers import assert_same_results

import veloce_mj_controllers  # noqa: F401
from veloce_mj.engine import scenario as sc
from veloce_mj.engine.simulation import simulate

ROOT = Path(__file__).resolve().parent.parent
LANDED = json.loads((ROOT / "tests/data/landed_results_t0.3.json").read_text())
#: Largest deviation allowed from the references, relative to each quantity's scale (module
#: docstring: the measured cross-path spread times 20).
Q_TOL = 6.3e-14
TORQUE_TOL = 2.5e-10


def scaled_deviation(value: np.ndarray, reference: list[float]) -> float:
    """``max |value - reference| / max |reference|``."""
    ref = np.asarray(reference)
    return float(np.max(np.abs(value - ref)) / np.max(np.abs(ref)))


def run_to_twice_the_reference_time(name: str, fast: bool):
    s = sc.load(ROOT / "scenarios" / f"{name}.toml").with_overrides(
        {"duration": 2 * LANDED[name]["t"], "simulation.fast_path": fast}
    )
    return simulate(s)


def at_reference_time(r, name: str) -> tuple[np.ndarray, np.ndarray]:
    t_ref = LANDED[name]["t"]
    i = int(np.searchsorted(r.t, t_ref - 1e-9))
    assert r.t[i] == pytest.approx(t_ref, abs=1e-12)
    return r.q[i], r.torque[i]


#: Run in the slow step: the FO variants of L1-FF with the payload, whose laws their twins
#: without it and whose payload path ``l1_ff_io_payload`` cover in the default suite (each
#: runs its law interpreted, the suite's costliest regression cases).
SLOW_CASES = {"l1_ff_fo_adaptation_payload", "l1_ff_fo_filter_payload"}


@pytest.mark.parametrize(
    "name",
    [pytest.param(n, marks=pytest.mark.slow) if n in SLOW_CASES else n for n in sorted(LANDED)],
)
def test_results_unchanged_since_the_landed_code(name):
    ref = LANDED[name]
    fast = run_to_twice_the_reference_time(name, fast=True)
    interpreted = run_to_twice_the_reference_time(name, fast=False)
    # one machine: compiled and interpreted alike, bit for bit at the reference sample and
    # every recorded array and signal alike (tests/helpers.assert_same_results)
    q_fast, torque_fast = at_reference_time(fast, name)
    q_ref, torque_ref = at_reference_time(interpreted, name)
    np.testing.assert_array_equal(q_fast, q_ref)
    np.testing.assert_array_equal(torque_fast, torque_ref)
    assert_same_results(interpreted, fast)
    # any machine: within the measured cross-CPU spread (module docstring)
    assert scaled_deviation(q_fast, ref["q"]) <= Q_TOL, (q_fast, ref["q"])
    assert scaled_deviation(torque_fast, ref["torque"]) <= TORQUE_TOL, (torque_fast, ref)
