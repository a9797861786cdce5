"""The MuJoCo scene, generated in Python: Panda + needle holder, table, phantom, plan.

The arm is built from the DH table in `sim.panda` (one body per joint, body pose
Rx(alpha) Tx(a) Tz(d), hinge about the body z axis), so the model's kinematics are
the published ones by construction and `fk_dh` checks them.

Collisions are not simulated: every geom has contype = conaffinity = 0. The needle
does not interact with the phantom (there is no tissue model); the phantom and the
target sites are for display and metrics only. This keeps one physics step cheap.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import numpy.typing as npt

from sim.errors import SimError
from sim.panda import DH_A_D_ALPHA, DQ_MAX_RAD_S, HOME_Q_RAD, N_JOINTS, Q_MAX_RAD, Q_MIN_RAD
from sim.plan import NavigationPlan

PHYSICS_DT_S = 0.001

# Approximate Franka-identified link masses [kg] (links 1..7).
LINK_MASS_KG = (4.97, 0.65, 3.23, 3.59, 1.23, 1.67, 0.74)
LINK_RADIUS_M = (0.06, 0.06, 0.06, 0.055, 0.055, 0.05, 0.045)

# Needle holder: a box on the flange; the needle continues along flange +z.
HOLDER_LENGTH_M = 0.05
NEEDLE_LENGTH_M = 0.15
FLANGE_TO_TIP_M = HOLDER_LENGTH_M + NEEDLE_LENGTH_M  # 0.20 m

# Joint servo: position gain of the integrated-velocity actuator and the gain of
# the velocity (feed-forward) actuator, per joint [N m/rad], [N m s/rad]. Both take
# the commanded joint velocity as ctrl. Chosen critically damped-ish for the link
# inertias plus armature; measured step responses settle in ~40 ms without overshoot.
SERVO_KP_NM_RAD = (4500.0, 4500.0, 3500.0, 3500.0, 2000.0, 2000.0, 2000.0)
SERVO_KV_NMS_RAD = (300.0, 300.0, 200.0, 200.0, 80.0, 80.0, 60.0)
ARMATURE_KG_M2 = (0.1, 0.1, 0.1, 0.1, 0.05, 0.05, 0.05)

JOINT_NAMES = tuple(f"joint{i + 1}" for i in range(N_JOINTS))
FLANGE_SITE = "flange"
TIP_SITE = "needle_tip"


def _f(x: float) -> str:
    s = f"{x:.9g}"
    return "0" if s == "-0" else s


def _vec(v: npt.ArrayLike) -> str:
    return " ".join(_f(float(x)) for x in np.asarray(v, dtype=np.float64).ravel())


def _body_pos_quat(a_m: float, d_m: float, alpha_rad: float) -> tuple[str, str]:
    pos = (a_m, -math.sin(alpha_rad) * d_m, math.cos(alpha_rad) * d_m)
    quat = (math.cos(alpha_rad / 2), math.sin(alpha_rad / 2), 0.0, 0.0)
    return _vec(pos), _vec(quat)


def _mat_to_quat(R: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    w = math.sqrt(max(0.0, 1.0 + R[0, 0] + R[1, 1] + R[2, 2])) / 2
    x = math.sqrt(max(0.0, 1.0 + R[0, 0] - R[1, 1] - R[2, 2])) / 2
    y = math.sqrt(max(0.0, 1.0 - R[0, 0] + R[1, 1] - R[2, 2])) / 2
    z = math.sqrt(max(0.0, 1.0 - R[0, 0] - R[1, 1] + R[2, 2])) / 2
    x = math.copysign(x, R[2, 1] - R[1, 2])
    y = math.copysign(y, R[0, 2] - R[2, 0])
    z = math.copysign(z, R[1, 0] - R[0, 1])
    q = np.array([w, x, y, z])
    return q / np.linalg.norm(q)


def _link_geom(i: int, child_pos: npt.NDArray[np.float64]) -> str:
    """A capsule from the body origin to the next joint (or a short one along z)."""
    r = LINK_RADIUS_M[i]
    m = LINK_MASS_KG[i]
    if np.linalg.norm(child_pos) > 1e-6:
        a, b = np.zeros(3), child_pos
    else:
        a, b = np.array([0.0, 0.0, -0.08]), np.array([0.0, 0.0, 0.0])
    return (
        f'<geom name="link{i + 1}" type="capsule" fromto="{_vec(a)} {_vec(b)}" size="{_f(r)}" '
        f'mass="{_f(m)}" class="arm"/>'
    )


def _arm_xml() -> str:
    rows = DH_A_D_ALPHA
    parts: list[str] = []
    closes = 0
    for i in range(N_JOINTS):
        a, d, alpha = rows[i]
        pos, quat = _body_pos_quat(a, d, alpha)
        na, nd, nalpha = rows[i + 1]
        child_pos = np.array([na, -math.sin(nalpha) * nd, math.cos(nalpha) * nd])
        parts.append(f'<body name="link{i + 1}" pos="{pos}" quat="{quat}" gravcomp="1">')
        parts.append(
            f'<joint name="{JOINT_NAMES[i]}" range="{_f(Q_MIN_RAD[i])} {_f(Q_MAX_RAD[i])}" '
            f'armature="{_f(ARMATURE_KG_M2[i])}"/>'
        )
        parts.append(_link_geom(i, child_pos))
        closes += 1
    a, d, alpha = rows[N_JOINTS]
    pos, quat = _body_pos_quat(a, d, alpha)
    r_needle = 0.0008
    parts.append(
        f'<body name="flange" pos="{pos}" quat="{quat}" gravcomp="1">'
        f'<site name="{FLANGE_SITE}" size="0.005" rgba="1 0 0 1"/>'
        f'<body name="needle_holder" gravcomp="1">'
        f'<geom name="holder" type="box" pos="0 0 {_f(HOLDER_LENGTH_M / 2)}" '
        f'size="0.012 0.012 {_f(HOLDER_LENGTH_M / 2)}" mass="0.15" class="tool"/>'
        f'<geom name="needle" type="cylinder" '
        f'fromto="0 0 {_f(HOLDER_LENGTH_M)} 0 0 {_f(FLANGE_TO_TIP_M)}" size="{_f(r_needle)}" '
        f'mass="0.005" rgba="0.85 0.85 0.9 1" class="tool"/>'
        f'<site name="{TIP_SITE}" pos="0 0 {_f(FLANGE_TO_TIP_M)}" size="0.002" rgba="1 1 0 1"/>'
        f"</body></body>"
    )
    parts.extend("</body>" for _ in range(closes))
    return "\n".join(parts)


def _actuators_xml() -> str:
    out = []
    for i, j in enumerate(JOINT_NAMES):
        rng = f"{_f(Q_MIN_RAD[i])} {_f(Q_MAX_RAD[i])}"
        cr = f"{_f(-DQ_MAX_RAD_S[i])} {_f(DQ_MAX_RAD_S[i])}"
        # Position servo on the integrated target (activation, clamped to the joint range)...
        out.append(
            f'<intvelocity name="{j}_pos" joint="{j}" kp="{_f(SERVO_KP_NM_RAD[i])}" '
            f'actrange="{rng}" ctrlrange="{cr}"/>'
        )
        # ...plus velocity feed-forward/damping, so a constant velocity is tracked without
        # lag. The controller ramps both commands over each tick, one value a physics step,
        # and adds the torque the ramp needs (sim.robot.NeedleHolder._apply).
        kv = _f(SERVO_KV_NMS_RAD[i])
        out.append(f'<velocity name="{j}_vel" joint="{j}" kv="{kv}" ctrlrange="{cr}"/>')
    return "\n".join(out)


def _plan_xml(plan: NavigationPlan) -> str:
    T = plan.T_base_phantom
    pos = _vec(T[:3, 3])
    quat = _vec(_mat_to_quat(T[:3, :3]))
    size = _vec(plan.phantom_size_m)
    parts = [
        f'<body name="phantom" pos="{pos}" quat="{quat}">',
        f'<geom name="phantom" type="{plan.phantom_shape}" size="{size}" '
        f'rgba="0.95 0.8 0.7 0.35" class="scenery"/>',
    ]
    for t in plan.targets:
        e, g = t.entry_phantom_m, t.target_phantom_m
        parts.append(
            f'<site name="target/{t.name}/entry" pos="{_vec(e)}" size="0.003" rgba="0 0.8 0 1"/>'
        )
        parts.append(
            f'<site name="target/{t.name}/target" pos="{_vec(g)}" size="0.003" rgba="1 0 0 1"/>'
        )
        parts.append(
            f'<site name="target/{t.name}/path" type="capsule" fromto="{_vec(e)} {_vec(g)}" '
            f'size="0.0007" rgba="0.2 0.6 1 0.8"/>'
        )
    parts.append("</body>")
    # Table top under the phantom's lowest point.
    lowest_z = float(T[2, 3] - np.abs(T[2, :3]) @ plan.phantom_size_m)
    if lowest_z > 0.01:
        c = T[:3, 3]
        parts.append(
            f'<geom name="table" type="box" pos="{_f(c[0])} {_f(c[1])} {_f(lowest_z / 2)}" '
            f'size="0.25 0.3 {_f(lowest_z / 2)}" rgba="0.5 0.45 0.4 1" class="scenery"/>'
        )
    return "\n".join(parts)


def build_scene_xml(plan: NavigationPlan | None = None) -> str:
    """The self-contained MJCF of the scene.

    Args:
        plan: phantom and targets to place; None for the robot alone on the floor.

    Returns:
        MJCF text (no includes, no meshes), loadable with `mujoco.MjModel.from_xml_string`.
    """
    home = _vec(HOME_Q_RAD)
    return f"""<mujoco model="contactless_needle_holder">
<!-- Generated by sim/scene.py from the Franka Panda DH table; do not edit by hand. -->
<compiler angle="radian" autolimits="true"/>
<option timestep="{_f(PHYSICS_DT_S)}" integrator="implicitfast"/>
<visual><global offwidth="1280" offheight="960"/></visual>
<default>
  <joint type="hinge" axis="0 0 1" limited="true"/>
  <default class="arm"><geom contype="0" conaffinity="0" rgba="0.92 0.92 0.95 1"/></default>
  <default class="tool"><geom contype="0" conaffinity="0" rgba="0.2 0.2 0.25 1"/></default>
  <default class="scenery"><geom contype="0" conaffinity="0"/></default>
  <site group="3"/>
</default>
<worldbody>
<light pos="0.5 -0.5 1.5" dir="-0.3 0.3 -1" directional="true"/>
<geom name="floor" type="plane" size="2 2 0.05" rgba="0.3 0.32 0.35 1" class="scenery"/>
<geom name="link0" type="cylinder" fromto="0 0 0 0 0 0.2" size="0.07" rgba="0.92 0.92 0.95 1" class="scenery"/>
<site name="base" size="0.01"/>
{_arm_xml()}
{_plan_xml(plan) if plan is not None else ""}
</worldbody>
<actuator>
{_actuators_xml()}
</actuator>
<keyframe><key name="home" qpos="{home}" act="{home}"/></keyframe>
</mujoco>
"""


def export_mjcf(path: str | Path, plan: NavigationPlan | None = None) -> Path:
    """Write the scene as one self-contained MJCF file.

    Args:
        path: output file.
        plan: as `build_scene_xml`.

    Returns:
        The path written.

    Raises:
        SimError: if the file cannot be written.
    """
    p = Path(path)
    try:
        p.write_text(build_scene_xml(plan), encoding="utf-8")
    except OSError as exc:
        raise SimError(f"cannot write MJCF to {p}: {exc}") from exc
    return p
