"""Names of the MJCF elements of ``models/veloce.xml``: the contract between the model file,
the kinematics (which fills a configuration by joint name) and the engine (which resolves
ids once by these names, never by bare indices). Chains are numbered 1..4 as in the thesis;
the two rods of parallelogram i are ``a`` (at +w/2 along v_i) and ``b`` (at -w/2).
"""

from __future__ import annotations

CHAINS = (1, 2, 3, 4)
RODS = ("a", "b")

ACTUATED_JOINTS = tuple(f"q{i}" for i in CHAINS)
ACTUATORS = tuple(f"motor{i}" for i in CHAINS)
REAR_ARMS = tuple(f"rear_arm{i}" for i in CHAINS)
ROD_BODIES = tuple(f"rod{i}{k}" for i in CHAINS for k in RODS)
PLATE_SLIDES = ("plate_x", "plate_y", "plate_z")
PLATE_BALL = "plate_ball"
SCREW_SLIDE = "s"
SCREW_HINGE = "alpha"
LOWER_PLATE = "plate_lower"
UPPER_PLATE = "plate_upper"
SCREW = "screw"
END_EFFECTOR_SITE = "end_effector"
HELICAL_EQUALITY = "helical"
BASE = "base"


def rod_joints(i: int, k: str) -> tuple[str, str]:
    """The universal joint (first about v_i, then about the rod frame's x) of rod ``i k``."""
    return f"rod{i}{k}_u", f"rod{i}{k}_v"


def loop_equality(i: int, k: str) -> str:
    """Site-based ``connect`` closing rod ``i k`` on the plate."""
    return f"loop{i}{k}"


def rod_end_site(i: int, k: str) -> str:
    return f"rod{i}{k}_end"


def plate_site(i: int, k: str) -> str:
    return f"C{i}{k}"


LOOP_EQUALITIES = tuple(loop_equality(i, k) for i in CHAINS for k in RODS)
