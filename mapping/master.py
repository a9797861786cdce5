"""Master-tool motion -> slave motion: incremental position mapping through the ratio R(t).

Each master arm drives one slave instrument. While the arm is engaged (operator present,
clutch released, the arm tracked), every sample moves the slave's target by the master's
displacement since the previous sample, rotated into the robot base frame and scaled by
the motion-scaling ratio of that moment:

    target += R(t) * R_base_master @ (m(t) - m(t - dt))

so a ratio that changes never makes the target jump, and on clutch release both start
poses re-anchor (the first engaged sample only records where the master is). Orientation
follows without scaling: the master's rotation since the previous sample, expressed in
the base frame, turns the slave's target orientation.

For the Franka needle holder the target becomes a tip twist (the master's own velocity as
feed-forward, plus a proportional pull on what is left of the error, within the speed
limit); the kinematic left instrument takes the target position directly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from sim.command import HOLD, TipTwist


def quat_to_matrix(wxyz: npt.ArrayLike) -> npt.NDArray[np.float64]:
    """(3, 3) rotation of a unit quaternion (w, x, y, z)."""
    w, x, y, z = (float(v) for v in np.asarray(wxyz, dtype=np.float64).reshape(4))
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def rotation_vector(r: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    """(3,) axis * angle [rad] of a rotation matrix (log map)."""
    c = max(-1.0, min(1.0, 0.5 * (float(np.trace(r)) - 1.0)))
    angle = math.acos(c)
    v = np.array([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]])
    if angle < 1e-9:
        return 0.5 * v
    s = math.sin(angle)
    if s < 1e-6:  # near pi: from the symmetric part
        m = 0.5 * (r + np.eye(3))
        axis = np.sqrt(np.clip(np.diag(m), 0.0, None))
        i = int(np.argmax(axis))
        axis = m[:, i] / max(axis[i], 1e-12)
        return axis / np.linalg.norm(axis) * angle
    return v * (angle / (2.0 * s))


@dataclass(frozen=True)
class MasterMappingConfig:
    """How the masters drive the slaves.

    Attributes:
        base_from_master: (3, 3) rotation taking master-frame vectors to the robot base
            frame (the console's view of the scene).
        gain_1_s: pull on the remaining position error of the Franka [1/s].
        rot_gain_1_s: pull on the remaining orientation error [1/s].
        max_speed_m_s: the slave tip speed asked for at most [m/s].
        max_rate_rad_s: the slave turn rate asked for at most [rad/s].
        brake_m_s2: the speed asked toward the target is at most sqrt(2 a d) at a
            distance d from it, so the Franka can always come to rest at the target
            instead of overshooting it [m/s²] (below its 1.5 m/s² Cartesian ramps).
        follow_orientation: the slave turns with the master (else keeps its orientation).
    """

    base_from_master: tuple[tuple[float, float, float], ...] = (
        (1.0, 0.0, 0.0),
        (0.0, 1.0, 0.0),
        (0.0, 0.0, 1.0),
    )
    gain_1_s: float = 8.0
    rot_gain_1_s: float = 4.0
    max_speed_m_s: float = 0.5
    max_rate_rad_s: float = 1.0
    brake_m_s2: float = 1.2
    follow_orientation: bool = True


@dataclass
class ArmMapping:
    """One master arm -> one slave target (position and orientation).

    Attributes:
        target_m: (3,) where the slave tip is asked to be [m].
        target_rot: (3, 3) the orientation asked for.
        engaged: the last sample moved the target.
        master_path_m: the master tip's path while engaged (what drives the slave) [m].
        master_path_total_m: its whole path, clutched repositioning included [m].
    """

    target_m: npt.NDArray[np.float64]
    target_rot: npt.NDArray[np.float64] = field(default_factory=lambda: np.eye(3))
    engaged: bool = False
    master_path_m: float = 0.0
    master_path_total_m: float = 0.0
    _prev_pos: npt.NDArray[np.float64] | None = None
    _prev_rot: npt.NDArray[np.float64] | None = None
    _any_prev: npt.NDArray[np.float64] | None = None
    last_step_m: npt.NDArray[np.float64] = field(default_factory=lambda: np.zeros(3))

    def update(
        self,
        position_m: npt.NDArray[np.float64] | None,
        orientation_wxyz: npt.NDArray[np.float64] | None,
        engaged: bool,
        ratio: float,
        base_from_master: npt.NDArray[np.float64],
        follow_orientation: bool,
    ) -> None:
        """One master sample. `position_m` None: the arm is not tracked (holds)."""
        self.last_step_m = np.zeros(3)
        if position_m is None:
            self._prev_pos = self._prev_rot = None
            self._any_prev = None
            self.engaged = False
            return
        if self._any_prev is not None:
            self.master_path_total_m += float(np.linalg.norm(position_m - self._any_prev))
        self._any_prev = position_m
        rot = quat_to_matrix(orientation_wxyz) if orientation_wxyz is not None else None
        if not engaged:
            # Clutched (or the operator away): the slave holds; on release the first
            # engaged sample re-anchors, so nothing jumps.
            self._prev_pos = self._prev_rot = None
            self.engaged = False
            return
        if self._prev_pos is not None:
            self.master_path_m += float(np.linalg.norm(position_m - self._prev_pos))
            step = ratio * (base_from_master @ (position_m - self._prev_pos))
            self.target_m = self.target_m + step
            self.last_step_m = step
            if follow_orientation and rot is not None and self._prev_rot is not None:
                d = base_from_master @ (rot @ self._prev_rot.T) @ base_from_master.T
                self.target_rot = d @ self.target_rot
        self._prev_pos = position_m
        self._prev_rot = rot
        self.engaged = True

    def resync(self, tip_m: npt.ArrayLike, tip_rot: npt.ArrayLike | None = None) -> None:
        """The slave could not follow: take where it is as the target."""
        self.target_m = np.array(tip_m, dtype=np.float64)
        if tip_rot is not None:
            self.target_rot = np.array(tip_rot, dtype=np.float64)


def servo_twist(
    arm: ArmMapping,
    tip_m: npt.NDArray[np.float64],
    tip_rot: npt.NDArray[np.float64],
    dt_s: float,
    config: MasterMappingConfig,
) -> TipTwist:
    """The Franka's tip twist toward the arm's target: feed-forward of the master's step
    plus a proportional pull on the error, within the speed and rate limits.

    The component toward the target is kept within what the tip can brake from before
    it gets there (`brake_m_s2`): when the master stops, the slave comes to rest at its
    target, not past it and back. Measured on an expert's trial (first six steps): the
    tip's path was 16 % (fixed 0.2) and 25 % (adaptive) longer than its target's, from
    overshoots after each fast stop (the 1-3 Hz band); with the cap the two paths agree
    within 1 % in that band."""
    ff = arm.last_step_m / dt_s if dt_s > 0 else np.zeros(3)
    e = arm.target_m - tip_m
    v = ff + config.gain_1_s * e
    d = float(np.linalg.norm(e))
    if d > 1e-9:
        u = e / d
        along = float(v @ u)
        cap = math.sqrt(2.0 * config.brake_m_s2 * d)
        if along > cap:
            v = v - (along - cap) * u
    n = float(np.linalg.norm(v))
    if n > config.max_speed_m_s:
        v *= config.max_speed_m_s / n
    w = config.rot_gain_1_s * rotation_vector(arm.target_rot @ tip_rot.T)
    m = float(np.linalg.norm(w))
    if m > config.max_rate_rad_s:
        w *= config.max_rate_rad_s / m
    if n < 1e-7 and m < 1e-7:
        return HOLD
    return TipTwist(
        (float(v[0]), float(v[1]), float(v[2])), (float(w[0]), float(w[1]), float(w[2])), "base"
    )
