"""The adaptive ratio's evidence (paper eq. 2, 9, 10) from the slaves' state, each sample.

- OD (object distance) and θ: the nearer of the two tool tips to the nearest critical
  area's centre [mm]. The paper's OD is the larger of two *camera images'* estimates of
  that distance (its stereo endoscope); the simulation knows it exactly.
- LV: the faster of the two tool tips [mm/s], over the last sample interval.
- RV: the Franka's needle turn rate [deg/s] (the left instrument keeps its orientation).
- TD: the distance between the two tool tips [mm].
- ξ: the precise degree (Table I) of the surgeme the recognition model sees in the last
  second of kinematics (`mapping.surgemes`, the shipped random forest); unknown (γ_m in
  the middle of its range) until the first full window. Fixed scaling needs none.
- the active tool tip's position, for the real-time skill's σ-segments: the tool that
  moves (the one with the higher speed averaged over about a second). When the other tool
  takes over, its path is joined on to the end of the first one's (an offset), so the
  skill window sees one continuous path of whichever tool the operator is moving, never a
  jump from one tip to the other.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import numpy.typing as npt

from inputs.frames import MasterFrame
from mapping.scaling import (
    AdaptiveScaler,
    FixedScaler,
    ScalingEvidence,
    baseline_skill_level,
    load_operator_history,
    load_scaling_config,
)
from mapping.surgemes import OnlineSurgemeRecognizer, load_surgeme_model
from sim.task import TransferTask

# Time constant of the speed average that decides which tool is the active one [s].
ACTIVE_TAU_S = 1.0


class EvidenceBuilder:
    """Turns the slaves' state at each master sample into `ScalingEvidence`.

    Args:
        task: the critical areas.
        robot_rot: a callable giving the Franka tip's (3, 3) orientation now.
        recognizer: an online surgeme recognizer (`update(t_s, features) -> xi | None`),
            or None.
    """

    def __init__(self, task: TransferTask, robot_rot: Any = None, recognizer: Any = None) -> None:
        self.task = task
        self.centres = task.centres_m
        self.robot_rot = robot_rot
        self.recognizer = recognizer
        self._prev: tuple[float, dict[str, npt.NDArray[np.float64]]] | None = None
        self._prev_rot: npt.NDArray[np.float64] | None = None
        self.last: ScalingEvidence | None = None
        self.last_xi: int | None = None
        self.active = "right"
        self._speed = {"right": 0.0, "left": 0.0}
        self._offset = np.zeros(3)
        self._fed: npt.NDArray[np.float64] | None = None

    def _nearest_mm(self, p: npt.NDArray[np.float64]) -> float:
        d = self.centres - p
        return float(np.sqrt((d * d).sum(axis=1)).min() * 1e3)

    def build(
        self, t_s: float, tips: dict[str, npt.NDArray[np.float64]], frame: MasterFrame
    ) -> ScalingEvidence:
        right, left = tips["right"], tips["left"]
        od = min(self._nearest_mm(right), self._nearest_mm(left))
        lv = rv = 0.0
        rot = self.robot_rot() if self.robot_rot is not None else None
        if self._prev is not None:
            t0, prev = self._prev
            dt = t_s - t0
            if dt > 0:
                speeds = {k: float(np.linalg.norm(tips[k] - prev[k])) / dt for k in self._speed}
                lv = 1e3 * max(speeds.values())
                a = min(1.0, dt / ACTIVE_TAU_S)
                for k in self._speed:
                    self._speed[k] += a * (speeds[k] - self._speed[k])
                if rot is not None and self._prev_rot is not None:
                    c = (float(np.trace(rot @ self._prev_rot.T)) - 1.0) * 0.5
                    rv = math.degrees(math.acos(max(-1.0, min(1.0, c)))) / dt
        other = "left" if self.active == "right" else "right"
        if self._speed[other] > 2.0 * self._speed[self.active] + 1e-4:
            # The other tool moves now: continue the skill path from where it was.
            self.active = other
            if self._fed is not None:
                self._offset = self._fed - tips[other]
        fed = tips[self.active] + self._offset
        self._fed = fed
        self._prev = (t_s, {"right": right.copy(), "left": left.copy()})
        self._prev_rot = rot
        xi = None
        if self.recognizer is not None:
            r_arm, l_arm = frame.right, frame.left
            xi = self.recognizer.update(
                t_s,
                right,
                left,
                r_arm.gripper_rad if r_arm is not None else 1.0,
                l_arm.gripper_rad if l_arm is not None else 1.0,
                frame.clutch,
            )
        self.last_xi = xi
        ev = ScalingEvidence(
            object_distance_mm=od,
            linear_speed_mm_s=lv,
            rotational_speed_deg_s=rv,
            tool_distance_mm=float(np.linalg.norm(right - left)) * 1e3,
            critical_distance_mm=od,
            precise_degree=xi,
            tip_pos_m=(float(fed[0]), float(fed[1]), float(fed[2])),
        )
        self.last = ev
        return ev


def make_scaler(mode: str, config: Any, task: TransferTask, robot_rot: Any = None):
    """(scaler, evidence builder) for a session's `scaling` mode ("fixed" or "adaptive").

    The adaptive scaler's baseline skill β_b is the session config's `beta_b` if given,
    else eq. 3 on the operator's history file (`operator_history_path`), else R_d.
    """
    if mode == "fixed":
        scaler: Any = FixedScaler(config.fixed_ratio)
    else:
        cfg = load_scaling_config(config.scaling_config_path)
        beta_b = config.beta_b
        if beta_b is None and config.operator_history_path is not None:
            history = load_operator_history(config.operator_history_path)
            beta_b = baseline_skill_level(history, cfg.baseline)
        scaler = AdaptiveScaler(cfg, beta_b=beta_b)
        recognizer = OnlineSurgemeRecognizer(
            load_surgeme_model(config.surgeme_model_path),
            task.centres_m,
            table=cfg.task.surgemes,
            levels=cfg.task.levels,
        )
        return scaler, EvidenceBuilder(task, robot_rot, recognizer)
    return scaler, EvidenceBuilder(task, robot_rot)
