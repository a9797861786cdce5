"""JIGSAWS-layout kinematics files with known motion, made in tmp_path for tests.

76 columns a line: left master 1-19, right master 20-38 (position 3, rotation matrix 9
row-major, linear velocity 3, angular velocity 3, gripper 1), slave arms 39-76. The left
tool turns about +z and the right about (1, 1, 0)/sqrt(2); each matrix is written slightly
non-orthonormal (R (I + e S), S symmetric: its nearest rotation is still R), as JIGSAWS
matrices are.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import numpy.typing as npt

LEFT_AXIS = np.array([0.0, 0.0, 1.0])
RIGHT_AXIS = np.array([1.0, 1.0, 0.0]) / math.sqrt(2.0)


def left_angle_rad(k: int) -> float:
    """The left tool's angle about LEFT_AXIS at 1-based frame k."""
    return 0.05 * (k - 1)


def right_angle_rad(k: int) -> float:
    return -0.03 * (k - 1) + 0.4


def left_position_m(k: int) -> npt.NDArray[np.float64]:
    return np.array([0.01 * k, -0.02, 0.1 + 0.001 * k])


def right_position_m(k: int) -> npt.NDArray[np.float64]:
    return np.array([-0.05 + 0.002 * k, 0.03, -0.04 - 0.0005 * k])


def gripper_rad(side: str, k: int) -> float:
    return (0.2 if side == "left" else -0.1) + 0.01 * k


def rotation(axis: npt.ArrayLike, angle_rad: float) -> npt.NDArray[np.float64]:
    """Rodrigues: the rotation by `angle_rad` about unit `axis`."""
    a = np.asarray(axis, dtype=np.float64)
    k = np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])
    return np.eye(3) + math.sin(angle_rad) * k + (1.0 - math.cos(angle_rad)) * (k @ k)


def quaternion_wxyz(axis: npt.ArrayLike, angle_rad: float) -> npt.NDArray[np.float64]:
    """The unit quaternion of that rotation, w >= 0."""
    a = np.asarray(axis, dtype=np.float64)
    q = np.array([math.cos(angle_rad / 2), *(math.sin(angle_rad / 2) * a)])
    return q if q[0] >= 0 else -q


def _arm_columns(pos: npt.NDArray[np.float64], rot: npt.NDArray[np.float64], grip: float, k: int):
    s = np.array([[1.0, 0.3, -0.2], [0.3, -0.5, 0.1], [-0.2, 0.1, 0.8]])
    noisy = rot @ (np.eye(3) + 0.004 * math.sin(k) * s)  # slightly non-orthonormal
    vel = [0.001 * k, -0.002, 0.0005]
    ang = [0.1, 0.0, -0.05 * k]
    return [*pos, *noisy.reshape(-1), *vel, *ang, grip]


def kinematics_line(k: int) -> str:
    """Line k (1-based) of the file: 76 numbers, JIGSAWS-style formatting."""
    left = _arm_columns(
        left_position_m(k),
        rotation(LEFT_AXIS, left_angle_rad(k)),
        gripper_rad("left", k),
        k,
    )
    right = _arm_columns(
        right_position_m(k),
        rotation(RIGHT_AXIS, right_angle_rad(k)),
        gripper_rad("right", k),
        k,
    )
    slaves = [0.5 + 0.01 * i + 0.001 * k for i in range(38)]
    values = [*left, *right, *slaves]
    return "  ".join(f"{v:.9e}" for v in values)


def write_kinematics(path: Path, n: int = 60, lines: dict[int, str] | None = None) -> Path:
    """Write `n` frames; `lines` replaces given 1-based lines with other text."""
    text = [kinematics_line(k) for k in range(1, n + 1)]
    for k, replacement in (lines or {}).items():
        text[k - 1] = replacement
    path.write_text("\n".join(text) + "\n", encoding="utf-8")
    return path
