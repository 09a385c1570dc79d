"""The joint-space dynamics M, C, G at one pose: thesis model, Pinocchio and MuJoCo.

Evaluates the four models of ``veloce_mj.dynamics`` (``thesis``: eqs 2.12-2.21 as printed,
``corrected``: with the errata, ``pinocchio`` and ``mujoco``: the closed-chain multibody
projections) at one pose and joint velocity, prints the gravity torques G and each model's
relative difference from Pinocchio in M, C q_dot and G, and writes ``dynamics.json``.

Run: python examples/dynamics_compare.py [OUT_DIR]  (default: a new temporary folder)
"""

import json
import sys
import tempfile
from pathlib import Path

import numpy as np

from veloce_mj.dynamics import MODEL_NAMES, make_dynamics
from veloce_mj.robot import kinematics

POSE = np.array([0.05, -0.03, -0.64, 0.01])  # [x, y, z, s], m: inside the workspace
Q_DOT = np.array([1.0, -0.5, 0.8, -1.2])  # rad/s


def relative(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.linalg.norm(a - b) / np.linalg.norm(b))


def main() -> None:
    out = Path(sys.argv[1] if len(sys.argv) > 1 else tempfile.mkdtemp(prefix="veloce_dyn_"))
    out.mkdir(parents=True, exist_ok=True)
    q = kinematics.ik(POSE)
    terms = {}
    for name in MODEL_NAMES:
        dyn = make_dynamics(name)
        terms[name] = {"M": dyn.M(q), "Cq_dot": dyn.C(q, Q_DOT) @ Q_DOT, "G": dyn.G(q)}
    print(f"pose {POSE} m, q = {np.array2string(q, precision=4)} rad")
    print(f"{'model':11s} {'G_1 .. G_4 (N m)':38s}   relative difference from pinocchio")
    print(f"{'':50s}   {'M':7s} {'C q_dot':7s} G")
    ref = terms["pinocchio"]
    report = {}
    for name, t in terms.items():
        diff = {key: relative(t[key], ref[key]) for key in t}
        report[name] = {"G_nm": t["G"].tolist(), **{f"rel_{k}": v for k, v in diff.items()}}
        g = " ".join(f"{v:9.6f}" for v in t["G"])
        print(f"{name:10s} {g}   {diff['M']:.1e} {diff['Cq_dot']:.1e} {diff['G']:.1e}")
    (out / "dynamics.json").write_text(json.dumps(report, indent=2) + "\n")
    print(f"wrote {out / 'dynamics.json'}")


if __name__ == "__main__":
    main()
