"""Charef's rational approximation of the fractional integrator 1/s^beta, discretized.

Designs ``charef_integrator(beta, y_db, omega_min, omega_max)``, checks its magnitude against
omega^-beta over the design band, runs a unit step through its exact zero-order-hold
discretization (``FractionalFilter``) and compares it with the exact step response
t^beta / Gamma(1 + beta). Writes ``step.png``.

Run: python examples/fractional_filter.py [OUT_DIR]  (default: a new temporary folder)
"""

import math
import sys
import tempfile
from pathlib import Path

import numpy as np

from veloce_mj.fractional import FractionalFilter, charef_integrator
from veloce_mj.outputs.plots import pyplot

BETA, Y_DB = 0.5, 1.0  # order; allowed ripple, dB
OMEGA_MIN, OMEGA_MAX = 1e-3, 1e3  # design band, rad/s
DT, T_END, T_MIN = 1e-3, 10.0, 0.1  # sampling period, run length, start of the check, s


def main() -> None:
    out = Path(sys.argv[1] if len(sys.argv) > 1 else tempfile.mkdtemp(prefix="veloce_frac_"))
    out.mkdir(parents=True, exist_ok=True)
    approx = charef_integrator(BETA, Y_DB, OMEGA_MIN, OMEGA_MAX)
    lo, hi = approx.band
    w = np.logspace(math.log10(lo), math.log10(hi), 400)  # rad/s
    ripple = 20 * np.log10(np.abs(approx.frequency_response(w)) * w**BETA)
    print(f"{approx.n_sections} sections; |ripple| over the band <= {np.abs(ripple).max():.3f} dB")

    t = DT * np.arange(int(round(T_END / DT)) + 1)
    y = FractionalFilter(approx, DT).run(np.ones_like(t))
    exact = t**BETA / math.gamma(1.0 + BETA)
    check = t >= T_MIN
    rel = np.abs(y[check] / exact[check] - 1.0)
    k = int(round(1.0 / DT))
    print(f"step response at t = 1 s: {y[k]:.6f} (exact 1/Gamma(1 + beta) = {exact[k]:.6f})")
    print(f"max relative error over [{T_MIN:g}, {T_END:g}] s = {rel.max():.4f}")

    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.loglog(t[1:], exact[1:], "k", label="t^beta / Gamma(1 + beta)")
    ax.loglog(t[1:], y[1:], "--", label=f"Charef, {approx.n_sections} sections, ZOH")
    ax.set(xlabel="t (s)", ylabel="step response", title=f"1/s^{BETA:g}")
    ax.legend()
    fig.savefig(out / "step.png", dpi=100)
    print(f"wrote {out / 'step.png'}")


if __name__ == "__main__":
    main()
