"""The session loop: frames -> decoder -> debounced machine -> mapper -> robot.

Time is the frames' own: for each frame the robot is advanced (1 kHz physics) up to that
frame's time under the command in force, then the frame is decoded and the command for
the next interval is set. A replay is therefore a function of its recording and its
configuration, and runs as fast as the machine allows; live operation paces the same loop
with a clock (see `console.player.Player`).
"""

from __future__ import annotations

import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

from console.commands import Command, Reason, Source
from console.decode.gestures import Candidate, GestureDecoder, GestureTable, load_gesture_table
from console.machines import DebouncedMachine, Event, Progress
from inputs.driver import Driver
from inputs.frames import Frame, RejectedFrame
from mapping.coarse import CoarseConfig, CoarseMapper, load_coarse_config
from sim.command import HOLD, RobotState, RobotStatus
from sim.metrics import axis_error_deg, tip_error_mm
from sim.plan import NavigationPlan, Target, default_plan, load_plan
from sim.robot import NeedleHolder, RobotConfig


@dataclass(frozen=True)
class SessionConfig:
    """Everything a replay depends on besides its recording.

    Attributes:
        required_frames: N consecutive matching frames to engage (paper: 30).
        timeout_s: release when frames stop arriving for longer than this [s].
        gestures_path: gesture table YAML (None: shipped default).
        mapping_path: mapping YAML (None: shipped default).
        plan_path: navigation plan YAML (None: shipped default).
        robot_config_path: robot YAML (None: built-in defaults).
        target: the plan target to measure against (None: the session's own, else the first).
    """

    required_frames: int = 30
    timeout_s: float = 0.25
    gestures_path: Path | None = None
    mapping_path: Path | None = None
    plan_path: Path | None = None
    robot_config_path: Path | None = None
    target: str | None = None


@dataclass
class Loaded:
    """The configuration files, read and checked once."""

    table: GestureTable
    coarse: CoarseConfig
    plan: NavigationPlan
    robot: RobotConfig

    @classmethod
    def from_config(cls, config: SessionConfig) -> Loaded:
        return cls(
            table=load_gesture_table(config.gestures_path),
            coarse=load_coarse_config(config.mapping_path),
            plan=load_plan(config.plan_path) if config.plan_path else default_plan(),
            robot=(
                RobotConfig.from_yaml(config.robot_config_path)
                if config.robot_config_path
                else RobotConfig()
            ),
        )


class Observer(Protocol):
    """Reads the session after each frame; never steers it."""

    def on_frame(self, session: Session) -> None: ...

    def on_event(self, session: Session, event: Event) -> None: ...

    def on_end(self, session: Session, summary: dict[str, Any]) -> None: ...


@dataclass
class Message:
    t_s: float
    frame_id: int | None
    level: str
    text: str

    def to_json(self) -> dict[str, Any]:
        return {
            "t": round(self.t_s, 6),
            "frame_id": self.frame_id,
            "level": self.level,
            "text": self.text,
        }


@dataclass
class _Stats:
    frames: int = 0
    rejected: int = 0
    events: list[Event] = field(default_factory=list)
    messages: list[Message] = field(default_factory=list)


class Session:
    """One run of the pipeline over a stream of frames.

    Feed frames with `process` (a closed-loop operator does), or let `step`/`run` pull them
    from a driver.
    """

    def __init__(
        self,
        config: SessionConfig | None = None,
        *,
        driver: Driver | None = None,
        loaded: Loaded | None = None,
        observers: Sequence[Observer] = (),
        name: str = "session",
    ) -> None:
        self.config = config or SessionConfig()
        self.loaded = loaded or Loaded.from_config(self.config)
        self.name = name
        self.driver = driver
        self.observers = list(observers)
        self.decoder = GestureDecoder(self.loaded.table)
        self.machine = DebouncedMachine(
            self.loaded.table.commands,
            Source.GESTURE,
            self.config.required_frames,
            self.config.timeout_s,
        )
        self.mapper = CoarseMapper(self.loaded.coarse)
        self.plan = self.loaded.plan
        self.robot = NeedleHolder(self.loaded.robot, self.plan)
        if self.driver is not None:
            # Opened here so that a file that is not a session fails before anything runs,
            # and its header (which may name its target) is known.
            self.driver.open()
        self.target: Target = self._choose_target()
        self.stats = _Stats()
        self.t0_us: int | None = None
        self.t_s = 0.0
        self.last_frame: Frame | None = None
        self.last_candidate: Candidate | None = None
        self.estopped = False
        self.ended = False
        self._last_status = RobotStatus.OK
        self._frames: Iterator[Frame] | None = None
        self._wall_start: float | None = None

    # -- set-up -------------------------------------------------------------------------

    def _choose_target(self) -> Target:
        name = self.config.target
        if name is None and self.driver is not None:
            header = getattr(self.driver, "header", None)
            extra = getattr(header, "extra", None) or {}
            t = extra.get("target") if isinstance(extra, dict) else None
            if isinstance(t, str) and any(x.name == t for x in self.plan.targets):
                name = t
        return self.plan.target(name) if name else self.plan.targets[0]

    def set_target(self, name: str) -> None:
        self.target = self.plan.target(name)

    # -- the loop -----------------------------------------------------------------------

    def _emit(self, events: list[Event]) -> None:
        for ev in events:
            self.stats.events.append(ev)
            for o in self.observers:
                o.on_event(self, ev)

    def _frame_time_s(self, frame: Frame) -> float:
        ts = frame.timestamp_us
        if ts is None:
            return self.t_s
        if self.t0_us is None:
            self.t0_us = ts
        return max(self.t_s, (ts - self.t0_us) * 1e-6)

    def _advance_robot(self, t_s: float) -> None:
        if t_s <= self.robot.data.time:
            return
        self.robot.step_to(t_s)
        status = self.robot.status
        if status != self._last_status:
            self._last_status = status
            if status == RobotStatus.NOT_REACHABLE:
                msg = self.robot.state().message
                self.stats.messages.append(Message(t_s, None, "warning", msg))
                self._emit(self.machine.force_release(Reason.NOT_REACHABLE, t_s))
                self.mapper.reset()
                self.robot.command(HOLD)

    def process(self, frame: Frame) -> list[Event]:
        """Run one frame through the pipeline; returns the events it caused."""
        if self._wall_start is None:
            self._wall_start = time.perf_counter()
        n_before = len(self.stats.events)
        t_prev = self.t_s
        t = self._frame_time_s(frame)
        # A gap longer than the timeout releases at the deadline, not at the next frame.
        deadline = self.machine.deadline_s()
        if deadline is not None and t > deadline:
            self._advance_robot(deadline)
            self._emit(self.machine.check_timeout(t))
            self.robot.command(self.mapper.update(self.machine.engaged, deadline - t_prev))
            t_prev = deadline
        self._advance_robot(t)
        self.t_s = t
        self.stats.frames += 1
        frame_id = frame.frame_id if frame.frame_id is not None else -1
        if isinstance(frame, RejectedFrame):
            self.stats.rejected += 1
            self.stats.messages.append(Message(t, frame.frame_id, "error", frame.message))
        if self.estopped:
            cand = Candidate(None, Reason.ESTOP)
        else:
            cand = self.decoder.decode(frame)
        self.last_frame = frame
        self.last_candidate = cand
        self._emit(self.machine.update(cand.command, cand.reason, frame_id, t))
        self.robot.command(self.mapper.update(self.machine.engaged, t - t_prev))
        for o in self.observers:
            o.on_frame(self)
        return self.stats.events[n_before:]

    def open(self) -> None:
        if self.driver is None:
            raise RuntimeError("this session has no driver; feed it with process()")
        if self._frames is None:
            self._frames = iter(self.driver.frames())

    def step(self) -> bool:
        """Process the driver's next frame; False when the recording has ended."""
        self.open()
        if self.ended:
            return False
        assert self._frames is not None
        frame = next(self._frames, None)
        if frame is None:
            self.ended = True
            return False
        self.process(frame)
        return True

    def run(self) -> dict[str, Any]:
        """Process every frame as fast as possible and return the summary."""
        self._wall_start = time.perf_counter()
        try:
            while self.step():
                pass
        finally:
            if self.driver is not None:
                self.driver.close()
        return self.finish()

    def finish(self) -> dict[str, Any]:
        """End the session: release what is engaged, let the robot come to rest, summarise."""
        summary = self.summary()
        for o in self.observers:
            o.on_end(self, summary)
        return summary

    # -- operator actions ---------------------------------------------------------------

    def emergency_stop(self) -> None:
        """Halt the robot at once; nothing engages until `clear_emergency_stop`."""
        self.estopped = True
        self.robot.emergency_stop()
        self.mapper.reset()
        self._emit(self.machine.emergency_stop(self.t_s))
        self.stats.messages.append(Message(self.t_s, None, "warning", "emergency stop"))

    def clear_emergency_stop(self) -> None:
        self.estopped = False
        self.robot.clear_estop()

    # -- what observers read --------------------------------------------------------------

    @property
    def engaged(self) -> Command | None:
        return self.machine.engaged

    @property
    def progress(self) -> Progress:
        return self.machine.progress

    def robot_state(self) -> RobotState:
        return self.robot.state()

    def errors(self, state: RobotState | None = None) -> tuple[float, float]:
        """(tip error mm, axis error deg) against the active target."""
        s = state or self.robot.state()
        return (
            tip_error_mm(s.tip_pos_base_m, self.target),
            axis_error_deg(s.tip_axis_base, self.target),
        )

    def summary(self) -> dict[str, Any]:
        state = self.robot.state()
        tip_mm, axis_deg = self.errors(state)
        wall = 0.0 if self._wall_start is None else time.perf_counter() - self._wall_start
        return {
            "session": self.name,
            "frames": self.stats.frames,
            "rejected_frames": self.stats.rejected,
            "duration_s": round(self.t_s, 6),
            "events": [{**e.to_json(), "reason": e.reason.value} for e in self.stats.events],
            "target": self.target.name,
            "tip_error_mm": round(tip_mm, 4),
            "axis_error_deg": round(axis_deg, 4),
            "max_tip_speed_m_s": round(float(self.robot.max_tip_speed_m_s), 6),
            "max_joint_speed_ratio": round(float(self.robot.max_joint_speed_ratio), 6),
            "tip_pos_base_m": [round(float(x), 6) for x in state.tip_pos_base_m],
            "robot_status": state.status.value,
            "messages": [m.to_json() for m in self.stats.messages],
            "wall_s": round(wall, 4),
        }
