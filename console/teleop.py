"""Master-slave teleoperation inside a session: master samples -> ratio -> both slaves.

Each master sample (`inputs.frames.MasterFrame`) runs, in order: the evidence of the
adaptive ratio from the slaves' state (tool-tip distances to the critical areas and to
each other, their speeds, the right tool's recent path, the surgeme the recognition
model sees), the scaler (fixed or adaptive, `mapping.scaling`), the incremental position
mapping of both arms (`mapping.master`), and the commands: a tip twist for the Franka
(right), a target for the kinematic left instrument. A task monitor follows the transfer
task (`sim.task`) from what the slaves and grippers do, for the trial's figures.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np
import numpy.typing as npt

from inputs.frames import MasterFrame
from mapping.master import ArmMapping, MasterMappingConfig, servo_twist
from sim.instrument import KinematicInstrument
from sim.robot import NeedleHolder
from sim.task import HANDOVER, TaskStep, TransferTask

# The arm the operator moves is judged from its master's speed over about this long [s].
OPERATED_TAU_S = 0.2
# A gripper below this opening [rad] is closed on the ring.
GRIPPER_CLOSED_BELOW_RAD = 0.45


class Scaler(Protocol):
    """Fixed or adaptive: the ratio of this sample from the evidence."""

    def update(self, t_s: float, evidence: Any, hold: bool = False) -> Any: ...


@dataclass
class StepRecord:
    """One task step as it happened."""

    step: TaskStep
    t_s: float
    error_mm: float

    def to_json(self) -> dict[str, Any]:
        return {
            "arm": self.step.arm,
            "to": self.step.to,
            "action": self.step.action,
            "t": round(self.t_s, 4),
            "error_mm": round(self.error_mm, 3),
        }


class TaskMonitor:
    """Follows the task's steps from the slave tips and the grippers.

    A grasp, a release or a transfer completes on the gripper's closing (opening) edge;
    a hold completes once the arm has stayed within twice the tolerance of its place for
    0.3 s. The tip's distance to the place at that moment is the step's error; a step
    acted on further than the tolerance is a failure (the ring misses its peg).
    """

    def __init__(self, task: TransferTask) -> None:
        self.task = task
        self.index = 0
        self.records: list[StepRecord] = []
        self._closed: dict[str, bool] = {"left": False, "right": False}
        self._at_since: float | None = None

    @property
    def done(self) -> bool:
        return self.index >= len(self.task.steps)

    @property
    def completion_s(self) -> float | None:
        return self.records[-1].t_s if self.done and self.records else None

    @property
    def failures(self) -> int:
        tol_mm = self.task.tolerance_m * 1e3
        return sum(1 for r in self.records if r.error_mm > tol_mm)

    def update(
        self, t_s: float, tips: dict[str, npt.NDArray[np.float64]], grippers: dict[str, float]
    ) -> None:
        closed = {k: g < GRIPPER_CLOSED_BELOW_RAD for k, g in grippers.items()}
        edges = {k: closed[k] != self._closed[k] for k in closed}
        self._closed.update(closed)
        if self.done:
            return
        step = self.task.steps[self.index]
        err = float(np.linalg.norm(tips[step.arm] - self.task.place_m(step.to))) * 1e3
        complete = False
        if step.action in ("grasp", "transfer"):
            complete = edges[step.arm] and closed[step.arm]
        elif step.action == "release":
            complete = edges[step.arm] and not closed[step.arm]
        else:  # hold
            if err <= 2e3 * self.task.tolerance_m:
                self._at_since = t_s if self._at_since is None else self._at_since
                complete = t_s - self._at_since >= 0.3
            else:
                self._at_since = None
        if complete:
            self.records.append(StepRecord(step, t_s, err))
            self.index += 1
            self._at_since = None


@dataclass
class TeleopStats:
    clutch_count: int = 0
    slave_path_m: float = 0.0
    ratios: list[float] = field(default_factory=list)
    samples: int = 0
    rejected: int = 0


class Teleoperation:
    """The master channel of a session.

    Args:
        robot: the Franka needle holder (the right slave).
        left: the kinematic left instrument.
        task: the transfer task (critical areas, steps).
        scaler: fixed or adaptive ratio.
        evidence: builds the scaler's evidence from the slaves (see `console.scaling_evidence`).
        config: the master mapping.
    """

    def __init__(
        self,
        robot: NeedleHolder,
        left: KinematicInstrument,
        task: TransferTask,
        scaler: Scaler,
        evidence: Any,
        config: MasterMappingConfig | None = None,
    ) -> None:
        self.robot = robot
        self.left = left
        self.task = task
        self.scaler = scaler
        self.evidence = evidence
        self.config = config or MasterMappingConfig()
        self.R_bm = np.asarray(self.config.base_from_master, dtype=np.float64)
        self.arms = {
            "right": ArmMapping(robot.tip_pos_base_m, robot.tip_rot_base),
            "left": ArmMapping(left.tip_pos_m.copy()),
        }
        self.monitor = TaskMonitor(task)
        self.stats = TeleopStats()
        self.state: Any = None  # the scaler's latest state (every factor)
        self._clutch = False
        self._t_prev: float | None = None
        self._right_prev = robot.tip_pos_base_m
        self.last_frame: MasterFrame | None = None
        self._operated_arm = "right"
        self._master_speed = {"right": 0.0, "left": 0.0}
        self._master_prev: dict[str, npt.NDArray[np.float64] | None] = {}

    @property
    def ratio(self) -> float:
        return float(self.state.ratio) if self.state is not None else float("nan")

    def tips(self) -> dict[str, npt.NDArray[np.float64]]:
        return {"right": self.robot.tip_pos_base_m, "left": self.left.tip_pos_m.copy()}

    def process(self, frame: MasterFrame, t_s: float) -> None:
        """One master sample at session time `t_s` (the robot already advanced to it)."""
        dt = 0.0 if self._t_prev is None else max(t_s - self._t_prev, 0.0)
        self._t_prev = t_s
        self.left.step_to(t_s)
        tips = self.tips()
        right_now = tips["right"]
        self.stats.slave_path_m += float(np.linalg.norm(right_now - self._right_prev))
        self._right_prev = right_now
        # Clutched (or away): the slaves stand still and the ratio holds (mapping.scaling).
        held = frame.clutch or not frame.operator_present
        self.state = self.scaler.update(t_s, self.evidence.build(t_s, tips, frame), hold=held)
        ratio = float(self.state.ratio)
        self.stats.ratios.append(ratio)
        self.stats.samples += 1
        if frame.clutch and not self._clutch:
            self.stats.clutch_count += 1
        self._clutch = frame.clutch
        engaged = frame.operator_present and not frame.clutch
        # R(t) is the ratio of the tool being operated (the one whose master moves); the
        # other one, held still meanwhile, keeps at most the idle ratio.
        idle_ratio = self.state.idle_ratio
        active = self._operated(frame, dt)
        for side in ("right", "left"):
            arm = frame.arm(side)
            r = ratio if idle_ratio is None or side == active else min(ratio, idle_ratio)
            self.arms[side].update(
                None if arm is None else arm.position_m,
                None if arm is None else arm.orientation_wxyz,
                engaged and arm is not None,
                r,
                self.R_bm,
                self.config.follow_orientation,
            )
        if self.robot.status.value != "ok":
            self.arms["right"].resync(self.robot.tip_pos_base_m, self.robot.tip_rot_base)
        self.robot.command(
            servo_twist(
                self.arms["right"],
                self.robot.tip_pos_base_m,
                self.robot.tip_rot_base,
                dt if dt > 0 else 0.01,
                self.config,
            )
        )
        self.left.command(self.arms["left"].target_m)
        grippers = {
            side: (a.gripper_rad if (a := frame.arm(side)) is not None else 1.0)
            for side in ("right", "left")
        }
        self.monitor.update(t_s, tips, grippers)
        self.last_frame = frame

    def _operated(self, frame: MasterFrame, dt_s: float) -> str:
        """The arm the operator moves: the faster of the two masters over the last
        ~0.2 s (the other must be twice as fast to take over; tremor is ~10 mm/s, a
        reach 100 mm/s and more)."""
        if dt_s > 0:
            a = min(1.0, dt_s / OPERATED_TAU_S)
            for side in ("right", "left"):
                arm = frame.arm(side)
                prev = self._master_prev.get(side)
                speed = 0.0
                if arm is not None and prev is not None:
                    speed = float(np.linalg.norm(arm.position_m - prev)) / dt_s
                self._master_speed[side] += a * (speed - self._master_speed[side])
        for side in ("right", "left"):
            arm = frame.arm(side)
            self._master_prev[side] = None if arm is None else arm.position_m
        other = "left" if self._operated_arm == "right" else "right"
        if self._master_speed[other] > 2.0 * self._master_speed[self._operated_arm] + 1e-3:
            self._operated_arm = other
        return self._operated_arm

    def hold(self) -> None:
        """A sample that could not be used: both slaves hold, and re-anchor on the next."""
        self.stats.rejected += 1
        for side in ("right", "left"):
            self.arms[side].update(None, None, False, 0.0, self.R_bm, False)

    def summary(self, duration_s: float) -> dict[str, Any]:
        master = sum(a.master_path_m for a in self.arms.values())
        master_total = sum(a.master_path_total_m for a in self.arms.values())
        slave = self.stats.slave_path_m + self.left.path_m
        done = self.monitor.completion_s
        t = done if done is not None else duration_s
        ratios = np.asarray(self.stats.ratios) if self.stats.ratios else np.array([np.nan])
        # The precise targets are the critical areas (the pegs); the hand-over point is in
        # free space and reported on its own.
        errors = [r.error_mm for r in self.monitor.records if r.step.to != HANDOVER]
        handover = [
            r.error_mm
            for r in self.monitor.records
            if r.step.to == HANDOVER and r.step.action == "transfer"
        ]
        return {
            "completion_time_s": round(t, 3),
            "task_completed": done is not None,
            "master_path_m": round(master, 4),
            "master_path_total_m": round(master_total, 4),
            "slave_path_m": round(slave, 4),
            "control_efficiency": round(slave / master, 4) if master > 0 else None,
            "clutch_count": self.stats.clutch_count,
            "mean_speed_mm_s": round(1e3 * slave / t, 3) if t > 0 else None,
            "ratio_min": round(float(ratios.min()), 4),
            "ratio_max": round(float(ratios.max()), 4),
            "ratio_mean": round(float(ratios.mean()), 4),
            "target_error_mm": round(float(np.mean(errors)), 4) if errors else None,
            "handover_error_mm": round(float(np.mean(handover)), 4) if handover else None,
            "failures": self.monitor.failures,
            "steps": [r.to_json() for r in self.monitor.records],
        }
