"""The Franka Emika Panda: published kinematics and limits, and a reference FK.

Figures are Franka's published values (modified DH, Craig convention, and the
"Robot and interface specifications" limits). `fk_dh` is a pure-numpy forward
kinematics kept independent of MuJoCo so the generated model can be checked
against it.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from sim.errors import SimError

N_JOINTS = 7

# Modified DH (Craig): row i is (a_{i-1} [m], d_i [m], alpha_{i-1} [rad]); the last row
# is the fixed flange frame (no joint). T_{i-1,i} = Rx(alpha) Tx(a) Rz(q_i) Tz(d).
DH_A_D_ALPHA = np.array(
    [
        [0.0, 0.333, 0.0],
        [0.0, 0.0, -math.pi / 2],
        [0.0, 0.316, math.pi / 2],
        [0.0825, 0.0, math.pi / 2],
        [-0.0825, 0.384, -math.pi / 2],
        [0.0, 0.0, math.pi / 2],
        [0.088, 0.0, math.pi / 2],
        [0.0, 0.107, 0.0],  # flange
    ]
)  # (8, 3)

HOME_Q_RAD = np.array(
    [0.0, -math.pi / 4, 0.0, -3 * math.pi / 4, 0.0, math.pi / 2, math.pi / 4]
)  # (7,)
# Flange position at home in the base frame [m]; its z axis points down (-z base).
HOME_FLANGE_POS_BASE_M = np.array([0.30689, 0.0, 0.59028])  # (3,)

Q_MIN_RAD = np.array([-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973])
Q_MAX_RAD = np.array([2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973])
DQ_MAX_RAD_S = np.array([2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61])
DDQ_MAX_RAD_S2 = np.array([15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0])

CART_LIN_VEL_MAX_M_S = 1.7
CART_ANG_VEL_MAX_RAD_S = 2.5
CART_LIN_ACC_MAX_M_S2 = 13.0
CART_ANG_ACC_MAX_RAD_S2 = 25.0

# Shoulder (joint 2 axis) height above the base and reach from it to the flange when
# the arm is stretched: d1, and |(a4 .. d5)| chain lengths summed (0.316 + hypot(0.0825,
# 0.384)... approximated by the straight-line bound used for "not reachable" messages).
SHOULDER_POS_BASE_M = np.array([0.0, 0.0, 0.333])  # (3,)
FLANGE_REACH_FROM_SHOULDER_M = (
    math.hypot(0.0825, 0.316) + math.hypot(0.0825, 0.384) + math.hypot(0.088, 0.107)
)


def _rot_x(alpha_rad: float) -> npt.NDArray[np.float64]:
    c, s = math.cos(alpha_rad), math.sin(alpha_rad)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _rot_z(theta_rad: float) -> npt.NDArray[np.float64]:
    c, s = math.cos(theta_rad), math.sin(theta_rad)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def dh_link_transform(
    a_m: float, d_m: float, alpha_rad: float, q_rad: float
) -> npt.NDArray[np.float64]:
    """One modified-DH step Rx(alpha) Tx(a) Rz(q) Tz(d).

    Args:
        a_m: link length a_{i-1} [m].
        d_m: link offset d_i [m].
        alpha_rad: link twist alpha_{i-1} [rad].
        q_rad: joint angle theta_i [rad].

    Returns:
        (4, 4) homogeneous transform from frame i-1 to frame i.
    """
    T = np.eye(4)
    rx = _rot_x(alpha_rad)
    T[:3, :3] = rx @ _rot_z(q_rad)
    T[:3, 3] = np.array([a_m, 0.0, 0.0]) + rx @ np.array([0.0, 0.0, d_m])
    return T


def fk_dh(q_rad: npt.ArrayLike) -> npt.NDArray[np.float64]:
    """Flange pose in the base frame from the DH table.

    Args:
        q_rad: (7,) joint angles [rad].

    Returns:
        (4, 4) T_base_flange (translation in metres).

    Raises:
        SimError: if q_rad is not seven finite numbers.
    """
    q = np.asarray(q_rad, dtype=np.float64)
    if q.shape != (N_JOINTS,) or not np.all(np.isfinite(q)):
        raise SimError(f"fk_dh needs 7 finite joint angles, got shape {q.shape}")
    T = np.eye(4)
    for i, (a, d, alpha) in enumerate(DH_A_D_ALPHA):
        qi = q[i] if i < N_JOINTS else 0.0
        T = T @ dh_link_transform(a, d, alpha, qi)
    return T
