"""A simulated operator: watches the needle tip as a navigation display shows it and makes
the gestures that bring it to the target.

It is the only place where the loop is closed: it sees the robot (with a human's reaction
delay), decides which gesture to hold and for how long, and asks the hand model for the
poses a real hand would take. What the device would have seen is what gets recorded, so
replaying the recording reproduces the run.

How it moves, like a person who knows the console: one axis at a time, the horizontal axes
first and the descent last; for each move it plans how long to hold the gesture after the
command engages (it knows the 30-frame debounce and the ramps, as a user watching the
progress bar does), releases with a little timing noise, waits until it has seen the tip
come to rest, and corrects again until the tip is within its tolerance.

With `perceive_speed` (for consoles whose command speed adapts, `mapping.command_scaling`)
it no longer takes the mapping's speed as known: it keeps a belief g of how fast the
needle goes (cruise g·speed, ramp-up min(1, g)·accel; the braking after a release it
knows, the console never slows it), one for moves that start near the target (within
`near_mm`, where it sees the needle slow down) and one for the others, plans its holds
with it, and after each move compares the displacement it saw with the one it planned,
moving the belief toward the gain that would have explained it. It is never told the
multiplier.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from console.commands import Command
from console.decode.gestures import PALM_AXES, GestureTable, HandRule, PalmDirection
from inputs.hands.model import HandPose
from mapping.coarse import CoarseConfig

LEFT_PALM_MM = (-110.0, 190.0, 20.0)
RIGHT_PALM_MM = (110.0, 200.0, 20.0)


def pose_for_rule(rule: HandRule, palm_position_mm: tuple[float, float, float]) -> HandPose:
    """A hand pose that meets a gesture-table rule: fingers straight or curled, palm facing."""
    normal = PALM_AXES[rule.palm]
    # Fingers point away from the operator unless the palm faces along z.
    direction = (0.0, 0.0, -1.0) if abs(normal[2]) < 0.5 else (0.0, 1.0, 0.0)
    flex = tuple(0.0 if s else 1.0 for s in rule.fingers)
    return HandPose(
        type=rule.hand,
        palm_position_mm=palm_position_mm,
        palm_normal=normal,
        palm_direction=direction,
        flexion=(0.6, *flex),  # type: ignore[arg-type]
    )


@dataclass(frozen=True)
class OperatorConfig:
    """How the simulated person behaves.

    Attributes:
        reaction_delay_s: what it sees of the robot is this old [s].
        tolerance_mm: it stops correcting an axis once within this [mm].
        timing_noise: relative sd of its hold times.
        timing_jitter_s: absolute sd of its release instants [s].
        settle_s: extra wait after the tip is seen at rest before the next decision [s].
        idle_start_s: hands shown at rest before the first gesture [s].
        idle_end_s: hands shown at rest once done [s].
        max_duration_s: it gives up after this long [s].
        seed: random seed of its noise.
        perceive_speed: learn the needle's speed from what it sees (module docstring)
            instead of taking the mapping's as known.
        learning_rate: share of the gap to the observed gain its belief moves per move.
        near_mm: moves starting within this of the target get their own belief [mm].
    """

    reaction_delay_s: float = 0.25
    tolerance_mm: float = 2.0
    timing_noise: float = 0.05
    timing_jitter_s: float = 0.008
    settle_s: float = 0.15
    idle_start_s: float = 0.5
    idle_end_s: float = 0.5
    max_duration_s: float = 90.0
    seed: int = 0
    perceive_speed: bool = False
    learning_rate: float = 0.6
    near_mm: float = 20.0


class SimulatedOperator:
    """Decides, frame by frame, which hand poses to show.

    Args:
        table: the gesture table (what each command looks like).
        coarse: the coarse mapping (speed and ramps it has learnt to expect).
        config: its behaviour.
        rate_hz: the tracker's frame rate.
        required_frames: the debounce length N.
        transition_s: how long its hand takes to change gesture.
    """

    def __init__(
        self,
        table: GestureTable,
        coarse: CoarseConfig,
        config: OperatorConfig,
        rate_hz: float,
        required_frames: int,
        transition_s: float,
    ) -> None:
        self.table = table
        self.coarse = coarse
        self.config = config
        self.rng = np.random.default_rng(config.seed)
        self.rate_hz = rate_hz
        self.required_frames = required_frames
        self.transition_s = transition_s
        if table.enabling is None:
            self.left = pose_for_rule(
                HandRule("left", PalmDirection.DOWN, (0, 0, 0, 0)), LEFT_PALM_MM
            )
        else:
            self.left = pose_for_rule(table.enabling, LEFT_PALM_MM)
        self.neutral = HandPose(
            type="right",
            palm_position_mm=RIGHT_PALM_MM,
            palm_normal=(0.0, -1.0, 0.0),
            palm_direction=(0.0, 0.0, -1.0),
            flexion=(0.6, 1.0, 1.0, 1.0, 1.0),
        )
        self._poses = {c: pose_for_rule(r, RIGHT_PALM_MM) for c, r in table.commands.items()}
        self._dirs = {c: np.asarray(coarse.directions[c.value]) for c in table.commands}
        self._seen: deque[tuple[float, npt.NDArray[np.float64]]] = deque()
        self._bar: deque[tuple[float, Command | None, int]] = deque()
        self._hold_s = 0.0
        self._gesture_from_s = 0.0
        self.command: Command | None = None
        self._release_at_s = 0.0
        self._next_decision_s = config.idle_start_s
        self.done = False
        self.done_at_s: float | None = None
        self.moves = 0
        # perceive_speed: its belief of the speed gain, near the target and away from it,
        # and the move to learn from (zone, axis, where it started, the hold it meant).
        self.speed_gain = {"near": 1.0, "far": 1.0}
        self._last_move: tuple[str, int, float, float] | None = None

    # -- perception ---------------------------------------------------------------------

    def observe(
        self,
        t_s: float,
        tip_pos_base_m: npt.NDArray[np.float64],
        building: Command | None = None,
        count: int = 0,
    ) -> None:
        """Tell it what the display shows now; it sees this `reaction_delay_s` later.

        Args:
            t_s: session time [s].
            tip_pos_base_m: (3,) needle tip.
            building: the command the debounce bar is filling for (or engaged).
            count: the bar's count of consecutive matching frames.
        """
        self._seen.append((t_s, np.array(tip_pos_base_m, dtype=float)))
        self._bar.append((t_s, building, count))

    def _visible(self, t_s: float) -> list[tuple[float, npt.NDArray[np.float64]]]:
        """What it can see by now: observations at least `reaction_delay_s` old."""
        horizon = t_s - self.config.reaction_delay_s
        while len(self._seen) > 1 and self._seen[1][0] <= horizon - 0.2:
            self._seen.popleft()
        while len(self._bar) > 1 and self._bar[1][0] <= horizon - 1.0:
            self._bar.popleft()
        return [(t, p) for (t, p) in self._seen if t <= horizon]

    def _perceived(self, t_s: float) -> npt.NDArray[np.float64] | None:
        vis = self._visible(t_s)
        return vis[-1][1] if vis else None

    def _at_rest(self, t_s: float) -> bool:
        """It has seen the tip still over the last 100 ms it can see."""
        vis = self._visible(t_s)
        if not vis or vis[-1][0] - vis[0][0] < 0.1:
            return False
        t_last = vis[-1][0]
        pts = [p for (t, p) in vis if t >= t_last - 0.1]
        return float(np.linalg.norm(pts[-1] - pts[0])) < 2e-4

    # -- planning -----------------------------------------------------------------------

    def _profile(self, gain: float) -> tuple[float, float, float]:
        """(ramp-up, ramp-down, cruise speed) it expects with the speed gain `gain`."""
        c = self.coarse
        return c.accel_m_s2 * min(1.0, gain), c.decel_m_s2, c.speed_m_s * gain

    def _distance_m(self, hold_s: float, gain: float) -> float:
        """The displacement it expects from a command held `hold_s` with the gain `gain`."""
        a, b, v = self._profile(gain)
        tau = max(hold_s, 0.0)
        if a * tau <= v:
            return 0.5 * a * tau * tau + (a * tau) ** 2 / (2.0 * b)
        return v * v / (2 * a) + v * (tau - v / a) + v * v / (2 * b)

    def _observed_gain(self, hold_s: float, distance_m: float) -> float:
        """The gain that explains `distance_m` after a hold of `hold_s` (bisection: the
        displacement grows with the gain)."""
        lo, hi = 0.05, 5.0
        if self._distance_m(hold_s, hi) <= distance_m:
            return hi
        if self._distance_m(hold_s, lo) >= distance_m:
            return lo
        for _ in range(40):
            mid = 0.5 * (lo + hi)
            if self._distance_m(hold_s, mid) < distance_m:
                lo = mid
            else:
                hi = mid
        return 0.5 * (lo + hi)

    def _hold_time_s(self, distance_m: float, gain: float = 1.0) -> float:
        """Time to keep a command engaged so that ramp-up, cruise and ramp-down cover `distance_m`."""
        if gain == 1.0:
            a, b, v = self.coarse.accel_m_s2, self.coarse.decel_m_s2, self.coarse.speed_m_s
        else:
            a, b, v = self._profile(gain)
        # Accelerate for tau then decelerate: d = a tau^2/2 + (a tau)^2/(2b).
        k = 0.5 * a + a * a / (2.0 * b)
        tau = math.sqrt(max(distance_m, 0.0) / k)
        if a * tau <= v:
            return tau
        t_acc = v / a
        d_ramps = v * v / (2 * a) + v * v / (2 * b)
        return t_acc + (distance_m - d_ramps) / v

    def _choose_move(self, error_m: npt.NDArray[np.float64]) -> tuple[Command, float] | None:
        tol = self.config.tolerance_mm * 1e-3
        horizontal = [(abs(error_m[i]), i) for i in (0, 1) if abs(error_m[i]) > tol]
        if horizontal:
            _, axis = max(horizontal)
        elif abs(error_m[2]) > tol:
            axis = 2
        else:
            return None
        want = np.zeros(3)
        want[axis] = math.copysign(1.0, float(error_m[axis]))
        best = max(self._dirs, key=lambda c: float(self._dirs[c] @ want))
        if float(self._dirs[best] @ want) < 0.9:
            return None
        return best, abs(float(error_m[axis]))

    # -- acting -------------------------------------------------------------------------

    def poses(
        self, t_s: float, target_base_m: npt.NDArray[np.float64]
    ) -> tuple[HandPose, HandPose]:
        """The (left, right) poses to show at time `t_s`."""
        c = self.config
        if self.command is not None:
            self._plan_release(t_s)
        if self.command is not None and t_s >= self._release_at_s:
            self.command = None
            # After letting go it waits until it can see the tip after the release, at
            # rest, and a moment more.
            self._next_decision_s = t_s + c.reaction_delay_s + self.transition_s + c.settle_s
        if self.command is None and not self.done and t_s >= self._next_decision_s:
            self._decide(t_s, target_base_m)
        if self.done and self.done_at_s is None:
            self.done_at_s = t_s
        if t_s > c.max_duration_s:
            self.done = True
            self.command = None
        right = self._poses[self.command] if self.command is not None else self.neutral
        return self.left, right

    def _decide(self, t_s: float, target_base_m: npt.NDArray[np.float64]) -> None:
        seen = self._perceived(t_s)
        if seen is None or not self._at_rest(t_s):
            self._next_decision_s = t_s + 0.02
            return
        c = self.config
        error = np.asarray(target_base_m) - seen
        if c.perceive_speed and self._last_move is not None:
            zone, axis, start, meant_s = self._last_move
            moved = abs(float(seen[axis]) - start)
            if moved > 2e-4 and meant_s > 0:  # a move it could see
                g = self._observed_gain(meant_s, moved)
                self.speed_gain[zone] += c.learning_rate * (g - self.speed_gain[zone])
            self._last_move = None
        move = self._choose_move(error)
        if move is None:
            self.done = True
            return
        command, distance = move
        gain = 1.0
        if c.perceive_speed:
            zone = "near" if float(np.linalg.norm(error)) * 1e3 < c.near_mm else "far"
            gain = self.speed_gain[zone]
            axis = int(np.argmax(np.abs(self._dirs[command])))
        hold = self._hold_time_s(distance, gain)
        if c.perceive_speed:
            self._last_move = (zone, axis, float(seen[axis]), hold)
        self._hold_s = hold * (1.0 + c.timing_noise * float(self.rng.standard_normal()))
        self._hold_s += c.timing_jitter_s * float(self.rng.standard_normal())
        self.command = command
        self._gesture_from_s = t_s
        # Until it sees the bar start filling, it expects the engage after the hand has
        # changed and N frames have matched.
        engage_s = t_s + 0.5 * self.transition_s + self.required_frames / self.rate_hz
        self._release_at_s = engage_s + self._release_offset_s()
        self.moves += 1

    def _release_offset_s(self) -> float:
        # It lets go `release_lag` early: the command releases once its hand, half-way back,
        # stops matching. Never so early that the command does not engage at all.
        release_lag = 0.5 * self.transition_s
        return max(self._hold_s - release_lag, -release_lag)

    def _plan_release(self, t_s: float) -> None:
        """Watching the debounce bar fill for its command, it predicts the engage instant."""
        horizon = t_s - self.config.reaction_delay_s
        start = None
        for t, building, count in self._bar:
            if t > horizon:
                break
            if t < self._gesture_from_s:
                continue
            if building == self.command and count >= 1:
                start = t - (count - 1) / self.rate_hz
            else:
                start = None
        if start is not None:
            engage_s = start + (self.required_frames - 1) / self.rate_hz
            self._release_at_s = engage_s + self._release_offset_s()

    @property
    def finished(self) -> bool:
        """It has decided the tip is where it wants it (and rests its hands from then on)."""
        return self.done and self.done_at_s is not None
