"""The session loop: frames -> decoder -> debounced machine -> mapper -> robot.

Time is the frames' own: for each frame the robot is advanced (1 kHz physics) up to that
frame's time under the command in force, then the frame is decoded and the command for
the next interval is set. A replay is therefore a function of its recording and its
configuration, and runs as fast as the machine allows; live operation paces the same loop
with a clock (see `console.player.Player`).
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

from console.commands import Command, EventKind, FineCommand, Reason, Source
from console.decode.gestures import Candidate, GestureTable, load_gesture_table
from console.decode.marker import MarkerConfig, load_marker_config
from console.errors import ConsoleError
from console.frontend import FrontEnd, MarkerFrontEnd
from console.machines import Event, Progress
from inputs.driver import Driver
from inputs.frames import Frame, RejectedFrame
from mapping.coarse import CoarseConfig, CoarseMapper, load_coarse_config
from mapping.fine import FineMapper, load_fine_config
from sim.command import HOLD, RobotState, RobotStatus, TipTwist
from sim.metrics import axis_error_deg, tip_error_mm
from sim.plan import NavigationPlan, Target, default_plan, load_plan
from sim.robot import NeedleHolder, RobotConfig

# After the last frame the session lets the robot come to rest for at most this long [s].
SETTLE_MAX_S = 3.0
SETTLE_STEP_S = 0.01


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
    marker_config_path: Path | None = None
    marker_id: int | None = None

    def marker_config(self) -> MarkerConfig:
        """The marker decoder's configuration (shipped default, or the file), with the
        marker to follow overridden by `marker_id` when given."""
        config = load_marker_config(self.marker_config_path)
        if self.marker_id is not None:
            config = dataclasses.replace(config, marker_id=self.marker_id)
        return config


@dataclass
class Loaded:
    """The configuration files, read and checked once."""

    table: GestureTable
    coarse: CoarseConfig
    plan: NavigationPlan
    robot: RobotConfig

    @classmethod
    def from_config(cls, config: SessionConfig) -> Loaded:
        table = load_gesture_table(config.gestures_path)
        return cls(
            table=table,
            coarse=load_coarse_config(config.mapping_path, [c.value for c in table.commands]),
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


@dataclass(frozen=True)
class Message:
    """Something the user should read: a rejected frame, a robot warning."""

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


@dataclass(frozen=True)
class Stop:
    """The robot stopped by itself: a command it could not follow, or the emergency stop."""

    t_s: float
    kind: str  # "not_reachable" | "estop"
    message: str

    def to_json(self) -> dict[str, Any]:
        return {"t": round(self.t_s, 6), "kind": self.kind, "message": self.message}


@dataclass
class _Stats:
    frames: int = 0
    rejected: int = 0
    events: list[Event] = field(default_factory=list)
    messages: list[Message] = field(default_factory=list)
    stops: list[Stop] = field(default_factory=list)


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
        self.source = Source.MARKER if getattr(driver, "kind", None) == "marker" else Source.GESTURE
        self.front: FrontEnd | MarkerFrontEnd
        self.mapper: CoarseMapper | FineMapper
        if self.source is Source.MARKER:
            # The marker fine-tunes: its 12 commands move and turn the needle in the tool
            # frame (mapping/fine.py); gestures move it fast in the base frame.
            self.front = MarkerFrontEnd(
                self.config.marker_config(), self.config.required_frames, self.config.timeout_s
            )
            self.mapper = FineMapper(
                load_fine_config(self.config.mapping_path, [c.value for c in FineCommand])
            )
        else:
            self.front = FrontEnd(
                self.loaded.table, self.config.required_frames, self.config.timeout_s
            )
            self.mapper = CoarseMapper(self.loaded.coarse)
        self.decoder = self.front.decoder
        self.machine = self.front.machine
        self.plan = self.loaded.plan
        self.robot = NeedleHolder(self.loaded.robot, self.plan)
        if self.driver is not None:
            # Opened here so that a file that is not a session fails before anything runs,
            # and its header (which may name its target) is known.
            self.driver.open()
        self.target: Target = self._choose_target()
        self.stats = _Stats()
        self.t_s = 0.0
        self.last_frame: Frame | None = None
        self.last_candidate: Candidate | None = None
        self.estopped = False
        self.ended = False
        self._summary: dict[str, Any] | None = None
        self.settled = False
        self.settle_s = 0.0
        self._last_status = RobotStatus.OK
        self._frames: Iterator[Frame] | None = None
        self._wall_start: float | None = None

    # -- set-up -------------------------------------------------------------------------

    def _choose_target(self) -> Target:
        if self.config.target is not None:
            return self.plan.target(self.config.target)
        header = getattr(self.driver, "header", None)
        extra = getattr(header, "extra", None) or {}
        wanted = extra.get("target") if isinstance(extra, dict) else None
        if wanted is None:
            return self.plan.targets[0]
        if not isinstance(wanted, str) or wanted not in self.plan.target_names:
            where = getattr(self.driver, "description", "the session")
            raise ConsoleError(
                f"{where}: header field 'target' names {wanted!r}, which plan "
                f"'{self.plan.name}' does not have (targets: {', '.join(self.plan.target_names)}); "
                "give the plan it was recorded with (--plan) or a target (--target)"
            )
        return self.plan.target(wanted)

    def set_target(self, name: str) -> None:
        self.target = self.plan.target(name)

    # -- the loop -----------------------------------------------------------------------

    def _emit(self, events: list[Event]) -> None:
        for ev in events:
            self.stats.events.append(ev)
            for o in self.observers:
                o.on_event(self, ev)

    def _advance_robot(self, t_s: float) -> None:
        if t_s <= self.robot.t_s:
            return
        self.robot.step_to(t_s)
        status = self.robot.status
        if status != self._last_status:
            self._last_status = status
            if status == RobotStatus.NOT_REACHABLE:
                msg = self.robot.state().message
                self.stats.messages.append(Message(t_s, None, "warning", msg))
                self.stats.stops.append(Stop(t_s, "not_reachable", msg))
                self._emit(self.machine.force_release(Reason.NOT_REACHABLE, t_s))
                self.mapper.reset()
                self.robot.command(HOLD)  # the robot brakes to rest, then holds
                self._last_status = self.robot.status

    def _map(self, dt_s: float, events: Sequence[Event]) -> TipTwist:
        """The twist for the coming interval from the engaged command."""
        engaged = self.machine.engaged
        if isinstance(self.mapper, FineMapper):
            edge = any(e.kind is EventKind.ENGAGE for e in events)
            return self.mapper.update(engaged, dt_s, engaged_now=edge)
        return self.mapper.update(engaged, dt_s)

    def process(self, frame: Frame) -> list[Event]:
        """Run one frame through the pipeline; returns the events it caused."""
        if self._wall_start is None:
            self._wall_start = time.perf_counter()
        n_before = len(self.stats.events)
        t_prev = self.t_s
        t = self.front.clock(frame)
        # A gap longer than the timeout releases at the deadline, not at the next frame.
        deadline = self.front.timeout_before(t)
        if deadline is not None:
            self._advance_robot(deadline)
            self._emit(self.front.release_on_timeout(t))
            self.robot.command(self._map(deadline - t_prev, ()))
            t_prev = deadline
        self._advance_robot(t)
        self.t_s = t
        self.stats.frames += 1
        if isinstance(frame, RejectedFrame):
            self.stats.rejected += 1
            self.stats.messages.append(Message(t, frame.frame_id, "error", frame.message))
        cand, events = self.front.feed(frame, Reason.ESTOP if self.estopped else None)
        self.last_frame = frame
        self.last_candidate = cand
        self._emit(events)
        self.robot.command(self._map(t - t_prev, events))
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
        if self.ended or self._frames is None:
            return False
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
        """End the session: release what is engaged, let the robot come to rest (at most
        `SETTLE_MAX_S` of simulated time past the last frame, observers watching), and
        summarise. A second call returns the same summary."""
        if self._summary is not None:
            return self._summary
        last_frame_t_s = self.t_s
        self._emit(self.machine.end(self.t_s))
        self.last_frame = None
        self.last_candidate = None
        t, dt = self.robot.t_s, SETTLE_STEP_S
        t_end = t + SETTLE_MAX_S
        while t < t_end and not (self.mapper.at_rest and self.robot.at_rest):
            self.robot.command(self.mapper.update(None, dt))
            t += dt
            self._advance_robot(t)
            self.t_s = t
            for o in self.observers:
                o.on_frame(self)
        self.settled = self.mapper.at_rest and self.robot.at_rest
        self.settle_s = t - last_frame_t_s if t > last_frame_t_s else 0.0
        self.t_s = last_frame_t_s
        self._summary = self.summary()
        for o in self.observers:
            o.on_end(self, self._summary)
        return self._summary

    # -- operator actions ---------------------------------------------------------------

    def emergency_stop(self) -> None:
        """Stop the robot now (it brakes at once, within its limits); nothing engages
        until `clear_emergency_stop`."""
        self.estopped = True
        self.robot.emergency_stop()
        self.mapper.reset()
        self._emit(self.machine.emergency_stop(self.t_s))
        self.stats.messages.append(Message(self.t_s, None, "warning", "emergency stop"))
        self.stats.stops.append(Stop(self.t_s, "estop", "emergency stop"))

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

    @property
    def last_stop(self) -> Stop | None:
        """The robot's latest stop of its own (not reachable, emergency stop), if any."""
        return self.stats.stops[-1] if self.stats.stops else None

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
            "settled": self.settled,
            "settle_s": round(self.settle_s, 3),
            "stops": [x.to_json() for x in self.stats.stops],
            "messages": [m.to_json() for m in self.stats.messages],
            "wall_s": round(wall, 4),
        }
