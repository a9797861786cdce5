"""The simulated operator's second stage: fine-tuning the needle with the hand-held marker.

Like the gesture operator (`console.operator`) it watches the navigation display with a
human's reaction delay and closes the loop only through what a real camera would see: it
decides where to hold the marker and the marker model (`inputs.marker.render`) projects it
into the camera.

How it works, as a person who knows the console:

1. It brings the marker into the camera's view and holds it still until the viewer shows
   the neutral pose captured and the marker owning the motion.
2. It looks at the needle once it has seen it at rest, and turns it first: the rotation
   that takes the needle axis onto the planned entry->target direction, written in the
   tool frame, has a part about tool x (`pitch`) and about tool y (`yaw`); for the larger
   one it counts how many jogs of `jog_step_deg` bring it within half a step, and makes
   them one after the other (tilt the marker past the threshold, hold it until it sees
   the command engage on the debounce bar, bring it back to neutral).
3. Then it moves the tip: the tip-to-target error in the tool frame, the largest of
   x, y, z first, jogs of `jog_step_mm` until every component is within half a step.
4. It is done when the axis and every tip component are within half a step, and lowers
   the marker out of view.

Its hand is not still: a physiological tremor (8-12 Hz) and a slow drift move the marker
a little all the time, well below the decoder's thresholds.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from enum import Enum

import numpy as np
import numpy.typing as npt

from console.commands import FineCommand, Source
from inputs.marker.synth import (
    FACING,
    axis_rotation,
    minimum_jerk,
    rotation_matrix,
    rotation_vector,
)
from mapping.fine import FineConfig

# Tool axis -> (positive command, negative command) for translation and rotation jogs.
_MOVE = {
    0: (FineCommand.X_POS, FineCommand.X_NEG),
    1: (FineCommand.Y_POS, FineCommand.Y_NEG),
    2: (FineCommand.Z_POS, FineCommand.Z_NEG),
}
_TURN = {
    0: (FineCommand.PITCH_POS, FineCommand.PITCH_NEG),
    1: (FineCommand.YAW_POS, FineCommand.YAW_NEG),
}
# Command -> (kind, axis, sign) of the marker gesture that makes it: translations along the
# camera's axes, turns about the marker's own neutral axes (pitch: x, yaw: y, roll: z).
_GESTURE: dict[FineCommand, tuple[str, int, int]] = {
    FineCommand.X_POS: ("move", 0, 1),
    FineCommand.X_NEG: ("move", 0, -1),
    FineCommand.Y_POS: ("move", 1, 1),
    FineCommand.Y_NEG: ("move", 1, -1),
    FineCommand.Z_POS: ("move", 2, 1),
    FineCommand.Z_NEG: ("move", 2, -1),
    FineCommand.PITCH_POS: ("turn", 0, 1),
    FineCommand.PITCH_NEG: ("turn", 0, -1),
    FineCommand.YAW_POS: ("turn", 1, 1),
    FineCommand.YAW_NEG: ("turn", 1, -1),
    FineCommand.ROLL_POS: ("turn", 2, 1),
    FineCommand.ROLL_NEG: ("turn", 2, -1),
}


@dataclass(frozen=True)
class MarkerOperatorConfig:
    """How the simulated person handles the marker.

    Attributes:
        reaction_delay_s: what it sees of the robot and the GUI is this old [s].
        neutral_distance_m: how far from the camera it holds the marker [m].
        neutral_tilt_deg: the marker's tilt about its own x, then y, when held neutral
            (a marker square-on is a degenerate case for planar pose) [deg].
        move_mm: how far it moves the marker for a translation command [mm] (the decoder's
            threshold is 20 mm).
        turn_deg: how far it turns the marker for a rotation command [deg] (threshold 20°).
        move_s: how long a move out (or back) takes, minimum jerk [s].
        pause_s: rest at neutral between two jogs of one burst [s].
        settle_s: extra wait after it has seen the needle at rest [s].
        tremor_mm: amplitude of the hand's tremor, each camera axis [mm].
        tremor_deg: amplitude of its rotational tremor, each marker axis [deg].
        tremor_band_hz: (low, high) band of the tremor [Hz].
        max_hold_s: it gives up holding a command that does not engage after this long [s].
        max_duration_s: it gives up fine-tuning after this long [s].
        seed: random seed of its tremor.
    """

    reaction_delay_s: float = 0.25
    neutral_distance_m: float = 0.45
    neutral_tilt_deg: tuple[float, float] = (12.0, 8.0)
    move_mm: float = 30.0
    turn_deg: float = 30.0
    move_s: float = 0.3
    pause_s: float = 0.1
    settle_s: float = 0.15
    tremor_mm: float = 0.5
    tremor_deg: float = 0.3
    tremor_band_hz: tuple[float, float] = (8.0, 12.0)
    max_hold_s: float = 3.0
    max_duration_s: float = 240.0
    seed: int = 0


class _Phase(Enum):
    HIDDEN = "hidden"  # not yet in view
    PRESENT = "present"  # held still at neutral, waiting for neutral + ownership
    LOOK = "look"  # at neutral, waiting to see the needle at rest
    OUT = "out"  # moving out to make a command
    HOLD = "hold"  # holding it until it sees it engage
    BACK = "back"  # moving back to neutral
    PAUSE = "pause"  # at neutral between two jogs of a burst
    DONE = "done"  # lowered out of view


@dataclass(frozen=True)
class _Seen:
    t_s: float
    tip_m: npt.NDArray[np.float64]
    rot: npt.NDArray[np.float64]  # (3, 3) tool frame in base
    owner: Source
    neutral: bool
    engaged: FineCommand | None


class MarkerOperator:
    """Decides, camera frame by camera frame, where the marker is (or that it is out of view).

    Args:
        fine: the fine mapping (jog steps it has learnt to expect).
        config: its behaviour.
    """

    def __init__(self, fine: FineConfig, config: MarkerOperatorConfig | None = None) -> None:
        self.fine = fine
        self.config = c = config or MarkerOperatorConfig()
        self.rng = np.random.default_rng(c.seed)
        self.neutral_rot = (
            FACING
            @ axis_rotation(0, math.radians(c.neutral_tilt_deg[0]))
            @ axis_rotation(1, math.radians(c.neutral_tilt_deg[1]))
        )
        self.neutral_tvec_m = np.array([0.0, 0.0, c.neutral_distance_m])
        lo, hi = c.tremor_band_hz
        self._tremor_f = self.rng.uniform(lo, hi, size=6)
        self._tremor_phase = self.rng.uniform(0.0, 2.0 * math.pi, size=6)
        self._drift_f = self.rng.uniform(0.2, 0.5, size=6)
        self._drift_phase = self.rng.uniform(0.0, 2.0 * math.pi, size=6)
        self._seen: deque[_Seen] = deque()
        self.phase = _Phase.HIDDEN
        self._phase_from_s = 0.0
        self._next_look_s = 0.0
        self.command: FineCommand | None = None
        self._burst = 0  # jogs left in this burst, after the current one
        self._started_s: float | None = None
        self.done_at_s: float | None = None
        self.jogs = 0
        self.missed = 0  # commands it held that never engaged

    # -- perception -------------------------------------------------------------------

    def observe(
        self,
        t_s: float,
        tip_pos_base_m: npt.ArrayLike,
        tip_rot_base: npt.ArrayLike,
        owner: Source,
        neutral_captured: bool,
        engaged: FineCommand | None,
    ) -> None:
        """Tell it what the display and the viewer show now; it sees this later."""
        self._seen.append(
            _Seen(
                t_s,
                np.array(tip_pos_base_m, dtype=np.float64),
                np.array(tip_rot_base, dtype=np.float64).reshape(3, 3),
                owner,
                bool(neutral_captured),
                engaged,
            )
        )

    def _visible(self, t_s: float) -> list[_Seen]:
        horizon = t_s - self.config.reaction_delay_s
        while len(self._seen) > 1 and self._seen[1].t_s <= horizon - 0.2:
            self._seen.popleft()
        return [s for s in self._seen if s.t_s <= horizon]

    def _latest(self, t_s: float) -> _Seen | None:
        vis = self._visible(t_s)
        return vis[-1] if vis else None

    def _needle_at_rest(self, t_s: float) -> bool:
        """It has seen the tip and the needle axis still over the last 100 ms it can see."""
        vis = self._visible(t_s)
        if not vis or vis[-1].t_s - vis[0].t_s < 0.1:
            return False
        last = vis[-1]
        window = [s for s in vis if s.t_s >= last.t_s - 0.1]
        first = window[0]
        moved = float(np.linalg.norm(last.tip_m - first.tip_m))
        turned = float(np.linalg.norm(last.rot[:, 2] - first.rot[:, 2]))
        return moved < 5e-6 and turned < 1e-5

    # -- the plan ----------------------------------------------------------------------

    def corrections(
        self,
        tip_m: npt.NDArray[np.float64],
        rot: npt.NDArray[np.float64],
        target_m: npt.NDArray[np.float64],
        direction: npt.NDArray[np.float64],
    ) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
        """(turn needed about tool x, y, z [rad], tip error in the tool frame [m])."""
        a = rot[:, 2]
        cross = np.cross(a, direction)
        s = float(np.linalg.norm(cross))
        angle = math.atan2(s, float(a @ direction))
        turn_base = cross / s * angle if s > 1e-12 else np.zeros(3)
        return rot.T @ turn_base, rot.T @ (np.asarray(target_m) - tip_m)

    def _choose(
        self, seen: _Seen, target_m: npt.NDArray[np.float64], direction: npt.NDArray[np.float64]
    ) -> tuple[FineCommand, int] | None:
        turn, err = self.corrections(seen.tip_m, seen.rot, target_m, direction)
        step_rad = math.radians(self.fine.jog_step_deg)
        step_m = self.fine.jog_step_mm * 1e-3
        axis = max((0, 1), key=lambda i: abs(turn[i]))
        if abs(turn[axis]) > 0.5 * step_rad:
            n = round(abs(turn[axis]) / step_rad)
            pos, neg = _TURN[axis]
            return (pos if turn[axis] > 0 else neg), max(1, n)
        axis = max((0, 1, 2), key=lambda i: abs(err[i]))
        if abs(err[axis]) > 0.5 * step_m:
            n = round(abs(err[axis]) / step_m)
            pos, neg = _MOVE[axis]
            return (pos if err[axis] > 0 else neg), max(1, n)
        return None

    # -- acting ------------------------------------------------------------------------

    def start(self, t_s: float) -> None:
        """The gestures have done their part: it brings the marker into view."""
        if self.phase is _Phase.HIDDEN:
            self._enter(_Phase.PRESENT, t_s)
            self._started_s = t_s

    @property
    def finished(self) -> bool:
        return self.phase is _Phase.DONE

    def _enter(self, phase: _Phase, t_s: float) -> None:
        self.phase = phase
        self._phase_from_s = t_s

    def pose(
        self,
        t_s: float,
        target_m: npt.NDArray[np.float64],
        direction: npt.NDArray[np.float64],
    ) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]] | None:
        """Where the marker is at `t_s` (rvec, tvec_m in the camera frame), None: out of view.

        Args:
            t_s: session time [s].
            target_m: (3,) the target point, base frame [m].
            direction: (3,) unit entry->target direction, base frame.
        """
        self._step(t_s, target_m, direction)
        if self.phase in (_Phase.HIDDEN, _Phase.DONE):
            return None
        u = 0.0
        if self.phase is _Phase.OUT:
            u = minimum_jerk((t_s - self._phase_from_s) / self.config.move_s)
        elif self.phase is _Phase.HOLD:
            u = 1.0
        elif self.phase is _Phase.BACK:
            u = 1.0 - minimum_jerk((t_s - self._phase_from_s) / self.config.move_s)
        rot, tvec = self.neutral_rot, self.neutral_tvec_m.copy()
        if u > 0.0 and self.command is not None:
            kind, axis, sign = _GESTURE[self.command]
            if kind == "move":
                tvec[axis] += sign * u * self.config.move_mm * 1e-3
            else:
                rot = rot @ axis_rotation(axis, sign * u * math.radians(self.config.turn_deg))
        return self._tremor(t_s, rot, tvec)

    def _tremor(
        self, t_s: float, rot: npt.NDArray[np.float64], tvec: npt.NDArray[np.float64]
    ) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
        c = self.config
        w = 2.0 * math.pi * t_s
        shake = np.sin(w * self._tremor_f + self._tremor_phase)
        drift = np.sin(w * self._drift_f + self._drift_phase)
        d = (shake[:3] + drift[:3]) * (0.5 * c.tremor_mm * 1e-3)
        r = (shake[3:] + drift[3:]) * (0.5 * math.radians(c.tremor_deg))
        return rotation_vector(rot @ rotation_matrix(r)), tvec + d

    def _step(
        self, t_s: float, target_m: npt.NDArray[np.float64], direction: npt.NDArray[np.float64]
    ) -> None:
        c = self.config
        since = t_s - self._phase_from_s
        if self.phase in (_Phase.HIDDEN, _Phase.DONE):
            return
        if self._started_s is not None and t_s - self._started_s > c.max_duration_s:
            self.command = None
            self._finish(t_s)
            return
        seen = self._latest(t_s)
        if self.phase is _Phase.PRESENT:
            if seen is not None and seen.neutral and seen.owner is Source.MARKER:
                self._enter(_Phase.LOOK, t_s)
                self._next_look_s = t_s
        elif self.phase is _Phase.LOOK:
            if t_s < self._next_look_s or seen is None or not self._needle_at_rest(t_s):
                return
            if seen.owner is not Source.MARKER:
                return
            move = self._choose(seen, target_m, direction)
            if move is None:
                self._finish(t_s)
                return
            self.command, n = move
            self._burst = n - 1
            self._enter(_Phase.OUT, t_s)
        elif self.phase is _Phase.OUT:
            if since >= c.move_s:
                self._enter(_Phase.HOLD, t_s)
        elif self.phase is _Phase.HOLD:
            if seen is not None and seen.engaged is self.command and seen.t_s >= self._phase_from_s:
                self.jogs += 1
                self._enter(_Phase.BACK, t_s)
            elif since > c.max_hold_s:
                self.missed += 1
                self._burst = 0
                self._enter(_Phase.BACK, t_s)
        elif self.phase is _Phase.BACK:
            if since >= c.move_s:
                if self._burst > 0:
                    self._burst -= 1
                    self._enter(_Phase.PAUSE, t_s)
                else:
                    self.command = None
                    self._enter(_Phase.LOOK, t_s)
                    # The last jog plays out (jog_duration_s), then it sees it at rest.
                    self._next_look_s = t_s + c.settle_s
        elif self.phase is _Phase.PAUSE and since >= c.pause_s:
            self._enter(_Phase.OUT, t_s)

    def _finish(self, t_s: float) -> None:
        self._enter(_Phase.DONE, t_s)
        self.done_at_s = t_s
