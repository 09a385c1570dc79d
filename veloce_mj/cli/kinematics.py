"""`veloce ik`, `veloce fk` and `veloce model check`.

numpy and the kinematics are imported by the handlers, so building the ``veloce`` parser
(``veloce --help``, any other command) does not pay for them.
"""

from __future__ import annotations

import argparse
import json

from veloce_mj.errors import ModelError


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Add the ``ik``, ``fk`` and ``model`` sub-commands to ``sub``."""
    p = sub.add_parser("ik", help="inverse kinematics: pose X Y Z S (m) -> joint angles (rad)")
    for name in ("x", "y", "z", "s"):
        p.add_argument(name, type=float, help=f"{name} (m)")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.set_defaults(handler=_ik)

    p = sub.add_parser("fk", help="forward kinematics: joint angles Q1..Q4 (rad) -> pose (m)")
    for name in ("q1", "q2", "q3", "q4"):
        p.add_argument(name, type=float, help=f"{name} (rad)")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.set_defaults(handler=_fk)

    p = sub.add_parser("model", help="model utilities")
    msub = p.add_subparsers(dest="model_command", required=True)
    c = msub.add_parser("check", help="load the MJCF in both engines and check it")
    c.add_argument("--model", default=None, help="MJCF path (default: models/veloce.xml)")
    c.add_argument("--json", action="store_true", help="print JSON")
    c.set_defaults(handler=_model_check)


def _ik(args: argparse.Namespace) -> int:
    import numpy as np

    from veloce_mj.robot import kinematics

    X = np.array([args.x, args.y, args.z, args.s])
    q = kinematics.ik(X)
    if args.json:
        print(json.dumps({"X_m": X.tolist(), "q_rad": q.tolist(), "q_deg": np.degrees(q).tolist()}))
    else:
        print("q (rad): " + " ".join(f"{v:.9f}" for v in q))
        print("q (deg): " + " ".join(f"{v:.6f}" for v in np.degrees(q)))
    return 0


def _fk(args: argparse.Namespace) -> int:
    import numpy as np

    from veloce_mj.robot import kinematics

    q = np.array([args.q1, args.q2, args.q3, args.q4])
    X = kinematics.fk(q)
    if args.json:
        print(json.dumps({"q_rad": q.tolist(), "X_m": X.tolist()}))
    else:
        print("X (m): " + " ".join(f"{v:.9f}" for v in X))
    return 0


def _model_check(args: argparse.Namespace) -> int:
    from veloce_mj.robot.check import check_model

    report = check_model(args.model)
    if args.json:
        print(json.dumps(report, indent=2))
    else:
        for key, value in report.items():
            print(f"{key}: {value}")
    if report["problems"]:
        raise ModelError("model check failed: " + "; ".join(report["problems"]))
    return 0
