"""A simulated person at a master console doing the transfer task (`sim.task`).

It is the only place where the loop is closed: it sees the slave tips as the endoscope
shows them (with its reaction delay), moves its hands on the two master tools, presses
the clutch, and knows nothing of the ratio but what it sees the slave do.

How it moves, as people do at a console (the skill level sets every number):

- It steers the slave by eye. It predicts where the slave is now from what it last saw
  (its reaction delay) and what its own hand has done since, through the ratio it
  believes in; it wants the slave to go at a speed that falls with the distance left (a
  ceiling of its own far from the place, slower within a few centimetres of it) and moves
  its hand at that speed divided by the ratio, within what a hand can do (speed and
  acceleration). Its belief in the ratio follows what it sees the slave do for its hand's
  motion while its hand moves steadily (it starts out believing the dVRK's 0.2; a
  surprise it takes in faster), so a ratio that changes changes how far its hand travels,
  not where the slave ends. After a pause (at rest, or clutched) it does not trust its
  belief: it starts as if the ratio were the largest it has known, until it sees the
  slave follow again.
- Its hand is not perfect: a motor noise that grows with its speed, a path that bows out
  early in a move (more for a novice), and a physiological tremor (8-12 Hz) all the time.
- It acts (closes or opens the gripper) once it sees the tip at rest within its aim of the
  place.
- Its hand has a bounded workspace on the master. When it reaches the edge, it clutches:
  presses the pedal, brings the master back across the workspace, releases, and carries
  on. A larger ratio needs fewer of these.

Every sample carries the surgeme the person is performing (paper Table I): S3/S6 moving to
the next target, S4/S7 locating it (within `locate_m` of it), S2/S5 grasping, S1 the
bimanual transfer; the labels train the recognition model of the task awareness.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field
from enum import Enum

import numpy as np
import numpy.typing as npt

from inputs.frames import MasterArm, MasterFrame
from inputs.marker.synth import minimum_jerk
from sim.task import HANDOVER, TaskStep, TransferTask

# It judges the ratio from the slave's motion over the last this long it can see [s].
RECENT_S = 0.2
# While clutched it brings its hand back across its workspace, this far past the centre
# (a fraction of the half-width), against the way it must go.
REPOSITION_FRACTION = 0.7
# How fast its belief in the ratio follows what it sees [s].
BELIEF_TAU_S = 0.3
# ... and faster when what it sees differs from what it believes by more than a third.
SURPRISE_LOG = math.log(1.33)
SURPRISE_TAU_S = 0.1
# It judges the ratio only while its hand moves steadily: the slave follows the hand a
# little late (the robot's ramps), so at the start and the end of a motion the slave's
# displacement says little about the ratio. Steady: its hand's displacement in the two
# halves of the window differ by at most this fraction.
STEADY_FRACTION = 0.3
# A belief it has not been able to check for this long (the hand at rest, or clutched) is
# stale [s]: the ratio may have changed meanwhile, so it starts the next motion as if the
# ratio were the largest it has seen, until it has seen the slave follow again.
STALE_S = 0.5

# Gripper opening [rad]: open, closed on the ring.
GRIPPER_OPEN_RAD = 0.8
GRIPPER_CLOSED_RAD = 0.1
_IDENTITY_WXYZ = np.array([1.0, 0.0, 0.0, 0.0])

# Surgemes (paper Table I) per arm: (move, locate, grasp).
_SURGEMES = {"right": ("S3", "S4", "S2"), "left": ("S6", "S7", "S5")}
TRANSFER_SURGEME = "S1"
SURGEMES = ("S1", "S2", "S3", "S4", "S5", "S6", "S7")


@dataclass(frozen=True)
class Skill:
    """How well a person operates the console (a novice at 0, an expert at 1).

    Attributes:
        level: 0 (novice) .. 1 (expert).
        reaction_delay_s: how old what it sees is [s].
        fitts_a_s: Fitts' law intercept [s].
        fitts_b_s: Fitts' law slope [s per bit] (index of difficulty log2(1 + A / w)).
        fitts_w_m: effective target width of a master reach [m].
        endpoint_noise: sd of its hand's motor noise as a fraction of its speed.
        tremor_m: tremor amplitude of the hand on the master [m].
        curvature: the via-point's offset from the straight line, a fraction of the length.
        grasp_s: time to close or open the gripper [s].
        clutch_pause_s: time to press or release the clutch pedal [s].
        hesitation_s: pause before each new reach [s].
        aim_m: it acts once it sees the tip this close to the place, at rest [m].
        slave_speed_m_s: the slave speed it is at ease with far from the place [m/s].
        near_speed_factor: ... times this within `locate_m` of it.
        servo_gain_1_s: the slave speed it wants falls with the distance left at this
            rate [1/s] (its reaction delay times this stays well under 1: no oscillation).
        hand_speed_m_s: the fastest it moves its hand on the master [m/s].
        hand_accel_m_s2: its hand's acceleration at most [m/s²].
    """

    level: float
    reaction_delay_s: float
    fitts_a_s: float
    fitts_b_s: float
    fitts_w_m: float
    endpoint_noise: float
    tremor_m: float
    curvature: float
    grasp_s: float
    clutch_pause_s: float
    hesitation_s: float
    aim_m: float
    slave_speed_m_s: float
    near_speed_factor: float
    servo_gain_1_s: float
    hand_speed_m_s: float
    hand_accel_m_s2: float

    @classmethod
    def at(cls, level: float) -> Skill:
        """The skill profile of `level` in [0, 1], interpolated from novice to expert."""
        if not 0.0 <= level <= 1.0:
            raise ValueError(f"skill level must be in [0, 1], not {level!r}")
        u = float(level)

        def lerp(novice: float, expert: float) -> float:
            return novice + (expert - novice) * u

        return cls(
            level=u,
            reaction_delay_s=lerp(0.32, 0.16),
            fitts_a_s=lerp(0.30, 0.15),
            fitts_b_s=lerp(0.20, 0.10),
            fitts_w_m=0.01,
            endpoint_noise=lerp(0.10, 0.04),
            tremor_m=lerp(0.0002, 0.00005),
            curvature=lerp(0.12, 0.03),
            grasp_s=lerp(0.7, 0.4),
            clutch_pause_s=lerp(0.35, 0.18),
            hesitation_s=lerp(0.25, 0.08),
            aim_m=lerp(0.0010, 0.0005),
            slave_speed_m_s=lerp(0.06, 0.12),
            near_speed_factor=lerp(0.3, 0.45),
            servo_gain_1_s=lerp(1.6, 2.4),
            hand_speed_m_s=lerp(0.35, 0.6),
            hand_accel_m_s2=lerp(1.5, 3.0),
        )


SKILL_LEVELS = {"novice": 0.0, "intermediate": 0.5, "expert": 1.0}


@dataclass(frozen=True)
class MasterOperatorConfig:
    """The console and the person's habits that do not depend on skill.

    Attributes:
        rate_hz: master sample rate [Hz] (the dVRK's 100).
        home_m: arm -> (3,) where its master tool starts, master frame [m].
        workspace_half_m: (3,) half sizes of the box each hand can reach around its home [m].
        margin_m: it keeps this far inside the box when it plans a reach [m].
        believed_ratio: the ratio it expects at the start (the dVRK default 0.2).
        locate_m: within this of the place a reach is "locating" (S4/S7) [m].
        min_reach_m: with less room than this left on the master for the reach it
            wants, it clutches first [m].
        max_duration_s: it gives up after this long [s].
        seed: its noise.
    """

    rate_hz: float = 100.0
    home_m: dict[str, tuple[float, float, float]] = field(
        default_factory=lambda: {"right": (0.0, -0.15, 0.0), "left": (0.0, 0.15, 0.0)}
    )
    workspace_half_m: tuple[float, float, float] = (0.20, 0.15, 0.12)
    margin_m: float = 0.01
    believed_ratio: float = 0.2
    locate_m: float = 0.03
    min_reach_m: float = 0.03
    max_duration_s: float = 300.0
    seed: int = 0


class _Phase(Enum):
    IDLE = "idle"
    PLAN = "plan"
    MOVE = "move"
    CLUTCH_DOWN = "clutch_down"
    REPOSITION = "reposition"
    CLUTCH_UP = "clutch_up"
    ACT = "act"
    DONE = "done"


@dataclass
class _Reach:
    """A quintic from (start, v0, a0) to rest at `end_m` over `duration_s` (minimum jerk
    when it starts at rest), plus a lateral bump `bump_m` * 16 s^2 (1 - s)^2 that bends it."""

    t0_s: float
    duration_s: float
    start_m: npt.NDArray[np.float64]
    end_m: npt.NDArray[np.float64]
    bump_m: npt.NDArray[np.float64]
    coeffs: npt.NDArray[np.float64]  # (6, 3)

    @classmethod
    def plan(
        cls,
        t0_s: float,
        duration_s: float,
        start_m: npt.NDArray[np.float64],
        end_m: npt.NDArray[np.float64],
        v0: npt.NDArray[np.float64],
        a0: npt.NDArray[np.float64],
        bump_m: npt.NDArray[np.float64],
    ) -> _Reach:
        big_t = duration_s
        d = end_m - start_m
        c = np.zeros((6, 3))
        c[0], c[1], c[2] = start_m, v0, 0.5 * a0
        c[3] = (20 * d - 12 * v0 * big_t - 3 * a0 * big_t**2) / (2 * big_t**3)
        c[4] = (-30 * d + 16 * v0 * big_t + 3 * a0 * big_t**2) / (2 * big_t**4)
        c[5] = (12 * d - 6 * v0 * big_t - a0 * big_t**2) / (2 * big_t**5)
        return cls(t0_s, duration_s, start_m.copy(), end_m.copy(), bump_m, c)

    def at(self, t_s: float) -> tuple[npt.NDArray[np.float64], ...]:
        """(position, velocity, acceleration) at `t_s` (at rest at the end once past it)."""
        tau = min(max(t_s - self.t0_s, 0.0), self.duration_s)
        c = self.coeffs
        p = c[0] + tau * (c[1] + tau * (c[2] + tau * (c[3] + tau * (c[4] + tau * c[5]))))
        v = c[1] + tau * (2 * c[2] + tau * (3 * c[3] + tau * (4 * c[4] + tau * 5 * c[5])))
        a = 2 * c[2] + tau * (6 * c[3] + tau * (12 * c[4] + tau * 20 * c[5]))
        u = tau / self.duration_s
        k = 16.0 * u * u * (1 - u) * (1 - u)
        dk = 32.0 * u * (1 - u) * (1 - 2 * u) / self.duration_s
        return p + k * self.bump_m, v + dk * self.bump_m, a


@dataclass
class _Arm:
    side: str
    home_m: npt.NDArray[np.float64]
    pos_m: npt.NDArray[np.float64]
    gripper_rad: float = GRIPPER_OPEN_RAD
    phase: _Phase = _Phase.IDLE
    since_s: float = 0.0
    reach: _Reach | None = None
    believed_ratio: float = 0.2
    believed_at_s: float = -math.inf
    surgeme: str = "S3"
    grip_from: float = GRIPPER_OPEN_RAD
    grip_to: float = GRIPPER_OPEN_RAD
    clutches: int = 0
    reaches: int = 0
    vel_m_s: npt.NDArray[np.float64] = field(default_factory=lambda: np.zeros(3))
    acc_m_s2: npt.NDArray[np.float64] = field(default_factory=lambda: np.zeros(3))
    history: deque[tuple[float, npt.NDArray[np.float64]]] = field(default_factory=deque)
    motor_noise: npt.NDArray[np.float64] = field(default_factory=lambda: np.zeros(3))
    bow: npt.NDArray[np.float64] | None = None


class MasterOperator:
    """Decides, sample by sample, where both master tools are and whether the clutch is held.

    Args:
        task: what to do.
        skill: how well.
        config: the console and its habits.
        base_from_master: (3, 3) master-frame vectors -> robot base frame (as the mapping).
    """

    def __init__(
        self,
        task: TransferTask,
        skill: Skill,
        config: MasterOperatorConfig | None = None,
        base_from_master: npt.ArrayLike | None = None,
    ) -> None:
        self.task = task
        self.skill = skill
        self.config = c = config or MasterOperatorConfig()
        self.rng = np.random.default_rng(c.seed)
        self.R_bm = (
            np.eye(3) if base_from_master is None else np.asarray(base_from_master, dtype=float)
        )
        self.arms = {
            side: _Arm(
                side,
                np.asarray(c.home_m[side], dtype=float),
                np.asarray(c.home_m[side], dtype=float).copy(),
                believed_ratio=c.believed_ratio,
                surgeme=_SURGEMES[side][0],
            )
            for side in ("left", "right")
        }
        self._half = np.asarray(c.workspace_half_m, dtype=float)
        lo, hi = 8.0, 12.0
        self._tremor_f = self.rng.uniform(lo, hi, size=(2, 3))
        self._tremor_phase = self.rng.uniform(0.0, 2.0 * math.pi, size=(2, 3))
        self._seen: deque[tuple[float, npt.NDArray[np.float64], npt.NDArray[np.float64]]] = deque()
        self.step_index = 0
        self.frame_id = 0
        self.done_at_s: float | None = None
        self._clutch = False
        # The largest ratio it has seen the slave follow its hand with.
        self._largest_seen = c.believed_ratio
        self._start_step(0, 0.0)

    # -- perception ---------------------------------------------------------------------

    def observe(self, t_s: float, right_tip_m: npt.ArrayLike, left_tip_m: npt.ArrayLike) -> None:
        """What the endoscope shows now; it sees this `reaction_delay_s` later."""
        self._seen.append(
            (t_s, np.array(right_tip_m, dtype=float), np.array(left_tip_m, dtype=float))
        )

    def _visible(
        self, t_s: float
    ) -> list[tuple[float, npt.NDArray[np.float64], npt.NDArray[np.float64]]]:
        horizon = t_s - self.skill.reaction_delay_s
        while len(self._seen) > 1 and self._seen[1][0] <= horizon - 0.3:
            self._seen.popleft()
        return [s for s in self._seen if s[0] <= horizon]

    def _slave_seen(self, t_s: float, side: str) -> npt.NDArray[np.float64] | None:
        vis = self._visible(t_s)
        if not vis:
            return None
        return vis[-1][1] if side == "right" else vis[-1][2]

    def _slave_at_rest(self, t_s: float, side: str) -> bool:
        vis = self._visible(t_s)
        if not vis or vis[-1][0] - vis[0][0] < 0.1:
            return False
        i = 1 if side == "right" else 2
        last = vis[-1][0]
        pts = [s[i] for s in vis if s[0] >= last - 0.1]
        return float(np.linalg.norm(pts[-1] - pts[0])) < 0.0005  # < 5 mm/s

    # -- the task -----------------------------------------------------------------------

    @property
    def step(self) -> TaskStep | None:
        steps = self.task.steps
        return steps[self.step_index] if self.step_index < len(steps) else None

    @property
    def finished(self) -> bool:
        return self.done_at_s is not None

    def _start_step(self, index: int, t_s: float) -> None:
        self.step_index = index
        step = self.step
        for arm in self.arms.values():
            if arm.phase is not _Phase.ACT:
                arm.phase = _Phase.IDLE
        if step is None:
            self.done_at_s = t_s
            for arm in self.arms.values():
                arm.phase = _Phase.DONE
            return
        arm = self.arms[step.arm]
        arm.phase = _Phase.PLAN
        arm.since_s = t_s + self.skill.hesitation_s

    def _goal(self, step: TaskStep) -> npt.NDArray[np.float64]:
        return self.task.place_m(step.to)

    # -- acting -------------------------------------------------------------------------

    def sample(self, t_s: float) -> MasterFrame:
        """The master sample at `t_s` (call once per sample, in time order)."""
        if t_s > self.config.max_duration_s and self.done_at_s is None:
            self.done_at_s = t_s
            for arm in self.arms.values():
                arm.phase = _Phase.DONE
        step = self.step
        if step is not None:
            self._act(t_s, self.arms[step.arm], step)
        arms = {}
        for k, (side, arm) in enumerate(self.arms.items()):
            pos = self._position(t_s, arm)
            tremor = self.skill.tremor_m * np.sin(
                2.0 * math.pi * self._tremor_f[k] * t_s + self._tremor_phase[k]
            )
            g = self._gripper(t_s, arm)
            arms[side] = MasterArm(pos + tremor, _IDENTITY_WXYZ.copy(), g)
        active = self.arms[step.arm] if step is not None else None
        frame = MasterFrame(
            frame_id=self.frame_id,
            timestamp_us=round(t_s * 1e6),
            left=arms["left"],
            right=arms["right"],
            clutch=self._clutch,
            operator_present=True,
            surgeme=active.surgeme if active is not None else None,
        )
        self.frame_id += 1
        return frame

    def _position(self, t_s: float, arm: _Arm) -> npt.NDArray[np.float64]:
        r = arm.reach
        if r is not None:  # a planned move (bringing the hand back while clutched)
            arm.pos_m, arm.vel_m_s, arm.acc_m_s2 = r.at(t_s)
        arm.history.append((t_s, arm.pos_m.copy()))
        while len(arm.history) > 2 and arm.history[1][0] < t_s - 1.0:
            arm.history.popleft()
        return arm.pos_m

    def _master_at(self, arm: _Arm, t_s: float) -> npt.NDArray[np.float64]:
        """Where its hand was at `t_s` (its own recent past; proprioception)."""
        best = arm.history[0][1] if arm.history else arm.pos_m
        for t, pm in arm.history:
            if t > t_s:
                break
            best = pm
        return best

    def _gripper(self, t_s: float, arm: _Arm) -> float:
        if arm.phase is not _Phase.ACT:
            return arm.gripper_rad
        u = min(1.0, max(0.0, (t_s - arm.since_s) / self.skill.grasp_s))
        arm.gripper_rad = arm.grip_from + (arm.grip_to - arm.grip_from) * minimum_jerk(u)
        return arm.gripper_rad

    def _reach_done(self, t_s: float, arm: _Arm) -> bool:
        return arm.reach is None or t_s >= arm.reach.t0_s + arm.reach.duration_s

    def _act(self, t_s: float, arm: _Arm, step: TaskStep) -> None:
        sk = self.skill
        goal = self._goal(step)
        if arm.phase is _Phase.PLAN:
            if t_s < arm.since_s:
                return
            seen = self._slave_seen(t_s, arm.side)
            if seen is None or not self._slave_at_rest(t_s, arm.side):
                return
            error = goal - seen
            dist = float(np.linalg.norm(error))
            if dist <= self.skill.aim_m:
                self._begin_action(t_s, arm, step)
                return
            arm.surgeme = self._moving_surgeme(arm, step, dist)
            if self._blocked(arm, error):
                self._begin_clutch(t_s, arm)
                return
            arm.phase, arm.since_s = _Phase.MOVE, t_s
            arm.reaches += 1
            side = self.rng.normal(size=3)
            u = error / dist
            side -= (side @ u) * u
            n = float(np.linalg.norm(side))
            arm.bow = side / n * (2.0 * sk.curvature) if n > 1e-9 else None
        elif arm.phase is _Phase.MOVE:
            self._servo(t_s, arm, goal, step)
        elif arm.phase is _Phase.CLUTCH_DOWN:
            if t_s - arm.since_s >= sk.clutch_pause_s:
                # Bring the hand back across the workspace, against the way it must go.
                seen = self._slave_seen(t_s, arm.side)
                error = goal - (seen if seen is not None else goal)
                d = self.R_bm.T @ error
                n = float(np.linalg.norm(d))
                u = d / n if n > 1e-9 else np.zeros(3)
                back = arm.home_m - REPOSITION_FRACTION * (self._half - self.config.margin_m) * u
                self._reposition(t_s, arm, back - arm.pos_m)
                arm.phase = _Phase.REPOSITION
        elif arm.phase is _Phase.REPOSITION:
            if self._reach_done(t_s, arm):
                arm.reach = None
                arm.phase, arm.since_s = _Phase.CLUTCH_UP, t_s
        elif arm.phase is _Phase.CLUTCH_UP:
            if t_s - arm.since_s >= sk.clutch_pause_s:
                self._clutch = False
                arm.phase = _Phase.PLAN
                arm.since_s = t_s + sk.clutch_pause_s
        elif arm.phase is _Phase.ACT:
            if t_s - arm.since_s >= sk.grasp_s + sk.hesitation_s:
                arm.phase = _Phase.IDLE
                self._start_step(self.step_index + 1, t_s)

    def _moving_surgeme(self, arm: _Arm, step: TaskStep, dist: float) -> str:
        """Moving (S3/S6) far from the place, locating it (S4/S7) near it; coming to the
        hand-over point where the other arm waits is the transfer itself (S1)."""
        move, locate, _ = _SURGEMES[arm.side]
        if dist > self.config.locate_m:
            return move
        return TRANSFER_SURGEME if step.to == HANDOVER and step.action == "transfer" else locate

    def _begin_clutch(self, t_s: float, arm: _Arm) -> None:
        self._clutch = True
        arm.vel_m_s = np.zeros(3)
        arm.phase, arm.since_s = _Phase.CLUTCH_DOWN, t_s
        arm.clutches += 1

    def _blocked(self, arm: _Arm, slave_error: npt.NDArray[np.float64]) -> bool:
        """Its hand is at the edge of its workspace in the direction it must go."""
        d = self.R_bm.T @ slave_error
        n = float(np.linalg.norm(d))
        if n < 1e-9:
            return False
        return self._room(arm.pos_m, d / n * self.config.min_reach_m) < 1.0

    def _servo(self, t_s: float, arm: _Arm, goal: npt.NDArray[np.float64], step: TaskStep) -> None:
        """One sample of moving the slave toward `goal` by eye.

        It predicts where the slave is now from what it saw (its delay) and what its own
        hand has done since, through the ratio it believes; it wants the slave to go at a
        speed that falls with the distance left (fast far away, slow near the place, a
        ceiling of its own), and moves its hand at that speed divided by the ratio (within
        what a hand does). The ratio it believes follows what it sees the slave do for
        its hand's motion, so a ratio that changes only changes how far its hand travels.
        """
        sk, c = self.skill, self.config
        dt = 1.0 / c.rate_hz
        d = sk.reaction_delay_s
        seen = self._slave_seen(t_s, arm.side)
        if seen is None:
            return
        self._update_belief(t_s, arm, seen)
        r = max(arm.believed_ratio, 0.02)
        if t_s - arm.believed_at_s > STALE_S:
            r = max(r, self._largest_seen)  # cautious until it sees the slave follow
        m_then = self._master_at(arm, t_s - d)
        predicted = seen + r * (self.R_bm @ (arm.pos_m - m_then))
        error = goal - predicted
        dist = float(np.linalg.norm(error))
        arm.surgeme = self._moving_surgeme(arm, step, dist)
        cap = sk.slave_speed_m_s * (sk.near_speed_factor if dist <= c.locate_m else 1.0)
        v_slave = min(cap, sk.servo_gain_1_s * dist)
        direction = error / dist if dist > 1e-9 else np.zeros(3)
        # A novice's path bows out early in a move (its curvature), straightening as it goes.
        if arm.bow is not None and dist > c.locate_m:
            direction = direction + arm.bow * min(1.0, (dist - c.locate_m) / 0.1)
            direction /= max(float(np.linalg.norm(direction)), 1e-9)
        want = self.R_bm.T @ (direction * v_slave) / r
        n = float(np.linalg.norm(want))
        if n > sk.hand_speed_m_s:
            want *= sk.hand_speed_m_s / n
        # Motor noise: proportional to the speed, low-passed (a hand does not jitter at 100 Hz).
        arm.motor_noise += (self.rng.normal(0.0, 1.0, 3) - arm.motor_noise) * 0.1
        want = want + arm.motor_noise * sk.endpoint_noise * float(np.linalg.norm(want))
        dv = want - arm.vel_m_s
        m = float(np.linalg.norm(dv))
        if m > sk.hand_accel_m_s2 * dt:
            dv *= sk.hand_accel_m_s2 * dt / m
        arm.vel_m_s = arm.vel_m_s + dv
        nxt = arm.pos_m + arm.vel_m_s * dt
        home, margin = arm.home_m, c.margin_m
        lo, hi = home - self._half + margin, home + self._half - margin
        if (nxt < lo).any() or (nxt > hi).any():
            # The edge of its workspace: it stops there and clutches.
            arm.pos_m = np.clip(nxt, lo, hi)
            self._begin_clutch(t_s, arm)
            return
        arm.pos_m = nxt
        # Done moving once it sees the slave at rest close enough to act, or it is
        # creeping: it looks again (PLAN) without moving.
        if dist <= sk.aim_m and float(np.linalg.norm(arm.vel_m_s)) < 0.002:
            arm.vel_m_s = np.zeros(3)
            arm.phase, arm.since_s = _Phase.PLAN, t_s + 0.5 * d

    def _update_belief(self, t_s: float, arm: _Arm, seen: npt.NDArray[np.float64]) -> None:
        """The ratio it sees: the slave's speed over the last 0.2 s it can see, for its
        hand's over the same 0.2 s."""
        d = self.skill.reaction_delay_s
        before = self._slave_seen(t_s - RECENT_S, arm.side)
        if before is None:
            return
        m_end = self._master_at(arm, t_s - d)
        m_mid = self._master_at(arm, t_s - d - 0.5 * RECENT_S)
        m_start = self._master_at(arm, t_s - d - RECENT_S)
        dm = float(np.linalg.norm(m_end - m_start))
        if dm < 0.001:
            return  # its hand barely moved: nothing to judge by
        first, second = float(np.linalg.norm(m_mid - m_start)), float(np.linalg.norm(m_end - m_mid))
        if abs(first - second) > STEADY_FRACTION * max(first, second):
            return  # speeding up or slowing down: the slave's lag would fool it
        r_obs = min(1.0, max(0.02, float(np.linalg.norm(seen - before)) / dm))
        # A surprise (the slave much faster or slower than it expected) it takes in faster.
        surprised = abs(math.log(r_obs / max(arm.believed_ratio, 0.02))) > SURPRISE_LOG
        tau = SURPRISE_TAU_S if surprised else BELIEF_TAU_S
        a = min(1.0, (1.0 / self.config.rate_hz) / tau)
        arm.believed_ratio += a * (r_obs - arm.believed_ratio)
        arm.believed_at_s = t_s
        self._largest_seen = max(self._largest_seen, arm.believed_ratio)

    def _begin_action(self, t_s: float, arm: _Arm, step: TaskStep) -> None:
        arm.phase, arm.since_s = _Phase.ACT, t_s
        arm.grip_from = arm.gripper_rad
        _, _, grasp = _SURGEMES[arm.side]
        if step.action == "grasp":
            arm.grip_to, arm.surgeme = GRIPPER_CLOSED_RAD, grasp
        elif step.action == "release":
            arm.grip_to, arm.surgeme = GRIPPER_OPEN_RAD, grasp
        elif step.action == "transfer":
            # The left takes the ring (closes) while the right lets go.
            arm.grip_to, arm.surgeme = GRIPPER_CLOSED_RAD, TRANSFER_SURGEME
            other = self.arms["right" if arm.side == "left" else "left"]
            other.gripper_rad = GRIPPER_OPEN_RAD
        else:  # hold: stay at the hand-over point for the other arm
            arm.grip_to, arm.surgeme = arm.gripper_rad, TRANSFER_SURGEME

    def _room(self, pos: npt.NDArray[np.float64], want: npt.NDArray[np.float64]) -> float:
        """The largest s in [0, 1] with pos + s * want inside the workspace (less margin)."""
        c = self.config
        lo = self._home_of(pos) - self._half + c.margin_m
        hi = self._home_of(pos) + self._half - c.margin_m
        s = 1.0
        for i in range(3):
            if want[i] > 1e-12:
                s = min(s, (hi[i] - pos[i]) / want[i])
            elif want[i] < -1e-12:
                s = min(s, (lo[i] - pos[i]) / want[i])
        return max(0.0, s)

    def _home_of(self, pos: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        # Each hand's box is around its own home.
        right, left = self.arms["right"].home_m, self.arms["left"].home_m
        return right if np.linalg.norm(pos - right) <= np.linalg.norm(pos - left) else left

    def _reposition(self, t_s: float, arm: _Arm, delta_m: npt.NDArray[np.float64]) -> None:
        """While clutched: a minimum-jerk move of its hand by `delta_m`, timed by Fitts'
        law and bowed by its curvature, kept inside its workspace."""
        sk = self.skill
        amp = float(np.linalg.norm(delta_m))
        duration = sk.fitts_a_s + sk.fitts_b_s * math.log2(1.0 + amp / sk.fitts_w_m)
        end = arm.pos_m + delta_m
        home = arm.home_m
        end = np.clip(end, home - self._half, home + self._half)
        side = self.rng.normal(size=3)
        if amp > 1e-9:
            u = delta_m / amp
            side -= (side @ u) * u
        n = float(np.linalg.norm(side))
        bump = (side / n if n > 1e-12 else side) * sk.curvature * amp
        arm.reach = _Reach.plan(t_s, duration, arm.pos_m, end, np.zeros(3), np.zeros(3), bump)
        arm.reaches += 1

    # -- figures ------------------------------------------------------------------------

    @property
    def clutches(self) -> int:
        return sum(a.clutches for a in self.arms.values())
