"""Generator of ``models/veloce.xml`` from :mod:`veloce_mj.robot.params` (one source of truth).

Run ``python -m veloce_mj.robot.builder`` to regenerate the shipped file;
``tests/test_model.py`` fails if the committed file differs from what this module writes.

Structure (one root body ``base`` under ``<worldbody>``, because Pinocchio 4.1 reads only the
first child of the worldbody)::

    base (fixed)
      rear_arm{i}    hinge q{i} about -v_i at A_i: q = 0 horizontal and radial, q > 0 lifts
        rod{i}a/b    universal joint (two hinges) at B_i +- (w/2) v_i, rod along -z at zero
      plate_lower    slides plate_x/y/z + ball plate_ball (no nested free joint in MuJoCo);
                     sites C1a..C3b at E + r u_i + h e_z +- (w/2) v_i (chains 1, 3)
        plate_upper  slide s along z at E + h e_z; sites C2a..C4b (chains 2, 4)
        screw        hinge alpha about z at E, coupled alpha = (pi/p) s by a joint equality
                     (the helical joint, which MuJoCo does not have); site end_effector at E

Each rod is closed on the plate by a site-based ``connect`` (a body-based one takes its second
anchor from the default pose). Universal joints rather than balls at the elbow: a ball adds
a free spin of each rod about its own axis (8 DOF that nothing drives, a slower step) while
the universal joint locks it as the real parallelogram's elbow pins do.

The zero configuration (qpos0) is the rear arms horizontal and rods vertical, which does not
close the loops; the joint equality is measured from qpos0 where s = alpha = 0, so it is
exact. Simulations start from :func:`veloce_mj.robot.kinematics.configuration` (the ``home``
keyframe is one), where every loop is closed to 1e-12 m.

Constraint settings (``DEFAULT_SETTINGS``) were chosen from ``benchmarks/bench_constraints.py``.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any, cast

import numpy as np
import numpy.typing as npt

from veloce_mj.resources import model_dir
from veloce_mj.robot import names
from veloce_mj.robot.kinematics import HOME_POSE, U, V
from veloce_mj.robot.params import CHAIN_ANGLES, DEFAULT_PARAMS, UPPER_CHAINS, VeloceParams

MODEL_DIR = model_dir()


@dataclass(frozen=True)
class ModelSettings:
    """Simulation settings written into the MJCF.

    Attributes
    ----------
    timestep : float
        Physics step, s.
    timeconst : float
        Equality-constraint time constant, s (MuJoCo clamps it to >= 2 timestep).
    dampratio : float
        Equality-constraint damping ratio.
    impedance : float
        solimp dmin = dmax (constraint impedance, close to 1 = hard).
    integrator : str
        MuJoCo integrator name.
    solver : str
        MuJoCo solver name.
    iterations : int
        Maximum solver iterations.
    tolerance : float
        Solver tolerance.
    """

    timestep: float = 5e-4
    timeconst: float = 1e-3
    dampratio: float = 1.0
    impedance: float = 0.9999
    integrator: str = "RK4"
    solver: str = "Newton"
    iterations: int = 50
    tolerance: float = 1e-10


DEFAULT_SETTINGS = ModelSettings()


def _f(x: float) -> str:
    """Format a number compactly and exactly enough (repr of a float, 12 significant digits)."""
    s = f"{x:.12g}"
    return "0" if s == "-0" else s


def _v(a: Iterable[float]) -> str:
    """Space-separated numbers (an MJCF vector attribute)."""
    return " ".join(_f(float(x)) for x in a)


def _quat_z(angle: float) -> str:
    return _v([math.cos(angle / 2), 0, 0, math.sin(angle / 2)])


def _inertial(mass: float, pos: Iterable[float], diag: Iterable[float]) -> str:
    """An ``<inertial>`` element: mass (kg), centre ``pos`` (3,) m, principal inertia ``diag``
    (3,) kg m^2."""
    return f'<inertial pos="{_v(pos)}" mass="{_f(mass)}" diaginertia="{_v(diag)}"/>'


def _rear_arm(i: int, p: VeloceParams) -> list[str]:
    n = i - 1
    beta = CHAIN_ANGLES[n]
    # Bar along the arm's x: small axial inertia, I_a - m r_g^2 about the two other axes.
    lines = [
        f'<body name="{names.REAR_ARMS[n]}" pos="{_v(p.R * U[n])}" quat="{_quat_z(beta)}">',
        f"  {_inertial(p.m_ra, (p.r_g, 0, 0), (1e-5, p.I_ra_cm, p.I_ra_cm))}",
        f'  <joint name="{names.ACTUATED_JOINTS[n]}" class="actuated"/>',
        f'  <geom name="rear_arm{i}_geom" class="arm" fromto="0 0 0 {_f(p.L)} 0 0"/>',
        f'  <geom name="elbow{i}_geom" class="arm" '
        f'fromto="{_f(p.L)} {_f(-p.w / 2)} 0 {_f(p.L)} {_f(p.w / 2)} 0"/>',
        f'  <site name="B{i}" pos="{_f(p.L)} 0 0"/>',
    ]
    for k, sign in zip(names.RODS, (1, -1), strict=True):
        ju, jv = names.rod_joints(i, k)
        lines += [
            f'  <body name="rod{i}{k}" pos="{_f(p.L)} {_f(sign * p.w / 2)} 0">',
            f"    {_inertial(p.m_rod, (0, 0, -p.l / 2), p.rod_inertia)}",
            f'    <joint name="{ju}" class="universal" axis="0 1 0"/>',
            f'    <joint name="{jv}" class="universal" axis="1 0 0"/>',
            f'    <geom name="rod{i}{k}_geom" class="rod" fromto="0 0 0 0 0 {_f(-p.l)}"/>',
            f'    <site name="{names.rod_end_site(i, k)}" pos="0 0 {_f(-p.l)}"/>',
            "  </body>",
        ]
    return lines + ["</body>"]


def _plate_sites(chains: Sequence[int], z: float, p: VeloceParams) -> list[str]:
    lines = []
    for i in chains:
        n = i - 1
        centre = p.r * U[n] + np.array([0, 0, z])
        lines.append(f'<site name="C{i}" pos="{_v(centre)}"/>')
        for k, sign in zip(names.RODS, (1, -1), strict=True):
            lines.append(
                f'<site name="{names.plate_site(i, k)}" '
                f'pos="{_v(centre + sign * p.w / 2 * V[n])}"/>'
            )
    return lines


def _plate(p: VeloceParams) -> list[str]:
    lower_chains = [i for i, d in zip(names.CHAINS, UPPER_CHAINS, strict=True) if d == 0]
    upper_chains = [i for i, d in zip(names.CHAINS, UPPER_CHAINS, strict=True) if d == 1]

    def disk(m: float) -> tuple[float, float, float]:
        """Principal inertia of a disk of mass m (kg) and radius r, kg m^2."""
        return (m * p.r**2 / 4, m * p.r**2 / 4, m * p.r**2 / 2)

    screw_len = 2 * p.h
    lines = [
        f'<body name="{names.LOWER_PLATE}">',
        f"  {_inertial(p.m_lower, (0, 0, p.h), disk(p.m_lower))}",
        *(
            f'  <joint name="{j}" class="plate_slide" axis="{ax}"/>'
            for j, ax in zip(names.PLATE_SLIDES, ("1 0 0", "0 1 0", "0 0 1"), strict=True)
        ),
        f'  <joint name="{names.PLATE_BALL}" type="ball"/>',
        f'  <geom name="plate_lower_geom" class="plate" size="{_f(p.r)} 0.004" '
        f'pos="0 0 {_f(p.h)}"/>',
        *("  " + s for s in _plate_sites(lower_chains, p.h, p)),
        f'  <body name="{names.UPPER_PLATE}" pos="0 0 {_f(p.h)}">',
        f"    {_inertial(p.m_upper, (0, 0, 0), disk(p.m_upper))}",
        f'    <joint name="{names.SCREW_SLIDE}" class="screw_slide"/>',
        '    <geom name="plate_upper_geom" class="plate" size="'
        f'{_f(p.r * 0.8)} 0.004" rgba="0.35 0.45 0.7 1"/>',
        *("    " + s for s in _plate_sites(upper_chains, 0.0, p)),
        "  </body>",
        f'  <body name="{names.SCREW}">',
        f"    {_inertial(p.m_s, (0, 0, p.h), (p.m_s * screw_len**2 / 12, p.m_s * screw_len**2 / 12, p.I_s))}",
        f'    <joint name="{names.SCREW_HINGE}" class="screw_hinge"/>',
        f'    <geom name="screw_geom" class="screw" fromto="0 0 0 0 0 {_f(screw_len)}"/>',
        '    <geom name="tool_geom" class="tool" size="0.006 0.02 0.002" pos="0.0 0.0 0.002"/>',
        f'    <site name="{names.END_EFFECTOR_SITE}" pos="0 0 0"/>',
        "  </body>",
        "</body>",
    ]
    return lines


def build_mjcf(
    params: VeloceParams = DEFAULT_PARAMS,
    settings: ModelSettings = DEFAULT_SETTINGS,
    home: npt.NDArray[np.float64] | None = None,
    lumped_rods: bool = False,
) -> str:
    """MJCF text of the robot.

    Parameters
    ----------
    params : VeloceParams, optional
        Robot parameters (every mass, inertia and length comes from here).
    settings : ModelSettings, optional
        Timestep, solver and constraint softness.
    home : FloatArray or None, optional
        qpos of the ``home`` keyframe (omitted when None).
    lumped_rods : bool, optional
        Replace each rod's distributed mass by two point masses of m_rod / 2 at its ends (the
        thesis' Assumption 2), a variant used to test the analytical model.
    """
    p, s = params, settings
    if lumped_rods:
        # Two end point masses: same mass, centre; inertia about the centre m_rod (l/2)^2.
        # The plate end half cannot be put on the plate without changing the tree, so the rod
        # inertia of a dumbbell is used: it equals 'half mass at each end' in kinetic energy.
        # cast: the view stands in for VeloceParams (every attribute but rod_inertia forwarded)
        p = cast(VeloceParams, _LumpedParams(p))
    solref = f"{_f(max(s.timeconst, 2 * s.timestep))} {_f(s.dampratio)}"
    solimp = f"{_f(s.impedance)} {_f(s.impedance)} 0.001 0.5 2"
    body_lines: list[str] = []
    for i in names.CHAINS:
        body_lines += _rear_arm(i, p)
    body_lines += _plate(p)
    eq_lines = [
        f'<connect name="{names.loop_equality(i, k)}" site1="{names.rod_end_site(i, k)}" '
        f'site2="{names.plate_site(i, k)}"/>'
        for i in names.CHAINS
        for k in names.RODS
    ]
    eq_lines.append(
        f'<joint name="{names.HELICAL_EQUALITY}" joint1="{names.SCREW_HINGE}" '
        f'joint2="{names.SCREW_SLIDE}" polycoef="0 {_f(p.screw_ratio)} 0 0 0"/>'
    )
    act_lines = [
        f'<motor name="{a}" joint="{j}" class="motor"/>'
        for a, j in zip(names.ACTUATORS, names.ACTUATED_JOINTS, strict=True)
    ]

    def ind(lines: list[str], n: int) -> str:
        return "\n".join(" " * n + ln for ln in lines)

    key = ""
    if home is not None:
        key = f'\n  <keyframe>\n    <key name="home" qpos="{_v(home)}"/>\n  </keyframe>\n'
    return f"""<!-- VELOCE parallel robot (LIRMM, Heli4 family). GENERATED by veloce_mj/robot/builder.py
     from veloce_mj/robot/params.py: do not edit by hand; see models/README.md for provenance. -->
<mujoco model="veloce">
  <compiler angle="radian" autolimits="true" inertiafromgeom="false"/>
  <option timestep="{_f(s.timestep)}" integrator="{s.integrator}" solver="{s.solver}"
          iterations="{s.iterations}" tolerance="{_f(s.tolerance)}" gravity="0 0 {_f(-p.g)}">
    <flag contact="disable"/>
  </option>
  <default>
    <equality solref="{solref}" solimp="{solimp}"/>
    <geom contype="0" conaffinity="0" group="1" density="0"/>
    <site size="0.004" group="4" rgba="1 0.3 0.3 1"/>
    <default class="actuated"><joint type="hinge" axis="0 -1 0"/></default>
    <default class="universal"><joint type="hinge"/></default>
    <default class="plate_slide"><joint type="slide"/></default>
    <default class="screw_slide"><joint type="slide" axis="0 0 1"/></default>
    <default class="screw_hinge"><joint type="hinge" axis="0 0 1"/></default>
    <default class="motor"><motor ctrlrange="{_f(-p.torque_limit)} {_f(p.torque_limit)}" gear="1"/></default>
    <default class="arm"><geom type="capsule" size="0.012" rgba="0.75 0.75 0.78 1"/></default>
    <default class="rod"><geom type="capsule" size="{_f(p.rod_radius)}" rgba="0.15 0.15 0.15 1"/></default>
    <default class="plate"><geom type="cylinder" rgba="0.55 0.6 0.8 1"/></default>
    <default class="screw"><geom type="capsule" size="0.006" rgba="0.8 0.7 0.3 1"/></default>
    <default class="tool"><geom type="box" rgba="0.9 0.4 0.1 1"/></default>
  </default>
  <worldbody>
    <light name="top" pos="0 0 1" dir="0 0 -1"/>
    <body name="{names.BASE}">
      {_inertial(1.0, (0, 0, 0.02), (0.01, 0.01, 0.02))}
      <geom name="base_geom" type="cylinder" size="{_f(p.R + 0.02)} 0.01" pos="0 0 0.03" rgba="0.3 0.3 0.35 1"/>
{ind(body_lines, 6)}
    </body>
  </worldbody>
  <equality>
{ind(eq_lines, 4)}
  </equality>
  <actuator>
{ind(act_lines, 4)}
  </actuator>{key}
</mujoco>
"""


class _LumpedParams:
    """Params view whose rods carry their mass at the two ends (rotational inertia of a
    dumbbell, m_rod (l/2)^2 transverse), for the lumped-rod model variant."""

    def __init__(self, p: VeloceParams) -> None:
        self._p = p

    def __getattr__(self, name: str) -> Any:
        return getattr(self._p, name)

    @property
    def rod_inertia(self) -> tuple[float, float, float]:
        """Principal inertia of a dumbbell rod about its centre (transverse, transverse,
        axial), kg m^2."""
        t = self._p.m_rod * (self._p.l / 2) ** 2
        return (t, t, 1e-9)


def home_qpos(xml: str, params: VeloceParams = DEFAULT_PARAMS) -> np.ndarray:
    """qpos of the ``home`` keyframe: :data:`~veloce_mj.robot.kinematics.HOME_POSE` with loops closed."""
    import mujoco

    from veloce_mj.robot.kinematics import configuration

    return configuration(mujoco.MjModel.from_xml_string(xml), HOME_POSE, params)


def generate(
    params: VeloceParams = DEFAULT_PARAMS,
    settings: ModelSettings = DEFAULT_SETTINGS,
    lumped_rods: bool = False,
) -> str:
    """Complete MJCF text with its ``home`` keyframe."""
    bare = build_mjcf(params, settings, lumped_rods=lumped_rods)
    return build_mjcf(params, settings, home=home_qpos(bare, params), lumped_rods=lumped_rods)


SCENE_XML = """<!-- Scene for viewing (veloce render, veloce view): the robot (veloce.xml, unchanged) under a
     gradient sky, over a floor, lit by a key and a fill light, with four named cameras.
     Nothing here touches the dynamics: the floor and lights have no mass and contacts stay off. -->
<mujoco model="veloce scene">
  <include file="veloce.xml"/>
  <statistic center="0 0 -0.36" extent="1.0"/>
  <visual>
    <headlight diffuse="0.2 0.2 0.2" ambient="0.2 0.2 0.2" specular="0.05 0.05 0.05"/>
    <global azimuth="120" elevation="-16" offwidth="1920" offheight="1088"/>
    <quality shadowsize="2048" offsamples="4"/>
    <map znear="0.01" zfar="20" shadowclip="1.5"/>
  </visual>
  <asset>
    <texture name="sky" type="skybox" builtin="gradient" rgb1="0.8 0.86 0.94" rgb2="0.36 0.44 0.54"
             width="512" height="3072"/>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.6 0.62 0.64" rgb2="0.52 0.54 0.56"
             width="512" height="512" mark="edge" markrgb="0.45 0.47 0.5"/>
    <material name="floor" texture="grid" texrepeat="6 6" reflectance="0"/>
  </asset>
  <worldbody>
    <geom name="floor" type="plane" size="1.2 1.2 0.05" pos="0 0 -0.85" material="floor"/>
    <light name="key" pos="1.2 -1.6 1.5" dir="-0.45 0.6 -0.66" directional="true"
           diffuse="0.4 0.4 0.4" specular="0.2 0.2 0.2" castshadow="true"/>
    <light name="fill" pos="-1.5 1.0 0.5" dir="0.8 -0.5 -0.3" directional="true"
           diffuse="0.25 0.25 0.28" specular="0 0 0" castshadow="false"/>
    <!-- front: the whole robot and workspace (the default of veloce render) -->
    <camera name="front" pos="0.6152 -1.0656 -0.0272"
            xyaxes="0.8660 0.5000 0 -0.1378 0.2387 0.9613" fovy="45"/>
    <!-- side: nearly level with the plate, for the vertical moves (the robot over the
         Appendix 6 path fills 82 % of the frame's height: tests/test_render.py) -->
    <camera name="side" pos="1.1698 0.3135 -0.2196"
            xyaxes="-0.2588 0.9659 0 -0.0674 -0.0181 0.9976" fovy="45"/>
    <!-- top: straight down from above the base, the whole robot in view (the base drawn
         translucent by the render stage, so the plate shows through it) -->
    <camera name="top" pos="0 0 0.95" xyaxes="1 0 0 0 1 0" fovy="45"/>
    <!-- plate: close-up that follows the travelling plate and the screw -->
    <camera name="plate" pos="0.3495 -0.4166 -0.3964" mode="targetbody" target="plate_lower"
            fovy="45"/>
  </worldbody>
</mujoco>
"""


def main() -> None:
    MODEL_DIR.mkdir(exist_ok=True)
    (MODEL_DIR / "veloce.xml").write_text(generate())
    (MODEL_DIR / "scene.xml").write_text(SCENE_XML)


if __name__ == "__main__":
    main()
