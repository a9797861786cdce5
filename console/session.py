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

import numpy as np

from console.commands import Command, EventKind, FineCommand, Reason, Source
from console.decode.gestures import Candidate, GestureTable, load_gesture_table
from console.decode.marker import MarkerCandidate, MarkerConfig, load_marker_config
from console.errors import ConsoleError
from console.frontend import FrameClock, FrontEnd, MarkerFrontEnd
from console.handover import (
    REST_SPEED_M_S,
    Handover,
    HandoverConfig,
    HandoverMode,
    load_handover_config,
    wanted_owner,
)
from console.machines import DebouncedMachine, Event, Progress
from console.teleop import Teleoperation
from inputs.driver import Driver
from inputs.frames import Frame, HandFrame, MarkerFrame, MasterFrame, RejectedFrame
from mapping.coarse import CoarseConfig, CoarseMapper, load_coarse_config
from mapping.command_scaling import (
    COMMAND_SCALING_MODES,
    CommandScaler,
    CommandScalingConfig,
    CommandScalingState,
    load_command_scaling_config,
    load_command_scaling_mode,
)
from mapping.fine import FineConfig, FineMapper, load_fine_config
from sim.command import HOLD, RobotState, RobotStatus, TipTwist
from sim.instrument import KinematicInstrument
from sim.metrics import axis_error_deg, tip_error_mm
from sim.plan import NavigationPlan, Target, default_plan, load_plan
from sim.robot import NeedleHolder, RobotConfig
from sim.task import load_task

SCALING_MODES = ("fixed", "adaptive")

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
        marker_config_path: marker decoder YAML (None: shipped default).
        marker_id: follow only this marker (None: as the marker YAML says).
        handover_mode: who moves the needle when hands and marker are both attached:
            "auto", "gesture" or "marker" (None: as the mapping YAML says).
        scaling: master-tool sessions: "fixed" (ratio `fixed_ratio`) or "adaptive"
            motion scaling (None: the recording's own, else adaptive).
        fixed_ratio: the ratio of fixed mode (the dVRK default 0.2).
        scaling_config_path: adaptive-scaling YAML (None: shipped default).
        task_path: the master-slave transfer task YAML (None: the shipped ring transfer).
        operator_history_path: the operator's previous trials (JSON), for the adaptive
            ratio's baseline skill β_b (eq. 3); None: no record (β_b = R_d).
        beta_b: β_b itself, overriding the history (the scaling bench gives each simulated
            operator its own fixed-mode trial as its history).
        surgeme_model_path: the surgeme recognizer (None: the shipped model).
        command_scaling: gesture and marker sessions: "off" (the configured command
            speeds) or "adaptive" (the factors of R(t) scale them,
            `mapping.command_scaling`); None: the recording's own, else the command
            scaling YAML's (off).
        command_scaling_path: command scaling YAML (None: shipped default).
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
    handover_mode: str | None = None
    scaling: str | None = None
    fixed_ratio: float = 0.2
    scaling_config_path: Path | None = None
    task_path: Path | None = None
    operator_history_path: Path | None = None
    beta_b: float | None = None
    surgeme_model_path: Path | None = None
    command_scaling: str | None = None
    command_scaling_path: Path | None = None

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
    fine: FineConfig
    handover: HandoverConfig
    marker: MarkerConfig
    plan: NavigationPlan
    robot: RobotConfig
    # Read when a session turns the adaptive command speed on (most leave it off).
    command_scaling: CommandScalingConfig | None = None

    @classmethod
    def from_config(cls, config: SessionConfig) -> Loaded:
        table = load_gesture_table(config.gestures_path)
        return cls(
            table=table,
            coarse=load_coarse_config(config.mapping_path, [c.value for c in table.commands]),
            fine=load_fine_config(config.mapping_path, [c.value for c in FineCommand]),
            handover=load_handover_config(config.mapping_path),
            marker=config.marker_config(),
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
    handovers: list[Handover] = field(default_factory=list)


# Stream names (`Driver.streams`) -> the input they feed.
STREAM_SOURCES = {"hands": Source.GESTURE, "marker": Source.MARKER}
# Streams that do not go through a decoder and a debounced machine.
DIRECT_STREAMS = ("master",)


def driver_streams(driver: Driver | None) -> tuple[str, ...]:
    """The streams a driver yields (`Driver.streams`: "hands", "marker", "master");
    hands for a session fed by hand without a driver."""
    return tuple(driver.streams) if driver is not None else ("hands",)


@dataclass
class Channel:
    """One input of a session: its decoder and debounced machine, and its mapping.

    Attributes:
        source: gesture (the hands) or marker.
        front: decoder + machine on the session's clock.
        mapper: coarse (gestures, base frame) or fine (marker, tool frame).
        last_frame: this input's latest frame.
        last_candidate: what that frame decoded to.
    """

    source: Source
    front: FrontEnd | MarkerFrontEnd
    mapper: CoarseMapper | FineMapper
    last_frame: Frame | None = None
    last_candidate: Candidate | MarkerCandidate | None = None

    @property
    def machine(self) -> DebouncedMachine:
        return self.front.machine


class Session:
    """One run of the pipeline over a stream of frames.

    Feed frames with `process` (a closed-loop operator does), or let `step`/`run` pull them
    from a driver.

    A session takes one input stream or several (`streams`, by default the driver's):
    "hands" (gestures, coarse mapping) and "marker" (fine mapping). With both, the
    two-stage rules of `console.handover` decide which one moves the robot (`owner`).

    Args:
        config: what a replay depends on besides its recording.
        driver: where frames come from (opened here).
        loaded: the configuration files, already read (else read from `config`).
        observers: read the session after each frame.
        name: the session's name in its summary.
        streams: the input streams to expect ("hands", "marker"); default the driver's
            `streams`, or hands alone.
    """

    def __init__(
        self,
        config: SessionConfig | None = None,
        *,
        driver: Driver | None = None,
        loaded: Loaded | None = None,
        observers: Sequence[Observer] = (),
        name: str = "session",
        streams: Sequence[str] | None = None,
    ) -> None:
        self.config = config or SessionConfig()
        self.loaded = loaded or Loaded.from_config(self.config)
        self.name = name
        self.driver = driver
        self.observers = list(observers)
        if self.driver is not None:
            # Opened here so that a file that is not a session fails before anything runs,
            # and its header (which may name its target) is known.
            self.driver.open()
        if streams is None:
            streams = driver_streams(driver)
        self.clock = FrameClock()
        self.channels: dict[Source, Channel] = {}
        for name_ in streams:
            if name_ in DIRECT_STREAMS:
                continue
            source = STREAM_SOURCES.get(name_)
            if source is None:
                known = ", ".join([*STREAM_SOURCES, *DIRECT_STREAMS])
                raise ConsoleError(f"unknown input stream {name_!r}; known: {known}")
            self.channels[source] = self._channel(source)
        if "master" in streams and self.channels:
            raise ConsoleError(
                "master tools cannot be attached together with hands or a marker (yet)"
            )
        if not self.channels and "master" not in streams:
            raise ConsoleError("a session needs at least one input stream")
        # One input: every frame is its own (the per-frame fast path).
        self._only = next(iter(self.channels.values())) if len(self.channels) == 1 else None
        self.handover_config = self.loaded.handover
        self.handover_mode = self.handover_config.mode
        if self.config.handover_mode is not None:
            try:
                self.handover_mode = HandoverMode(self.config.handover_mode)
            except ValueError:
                raise ConsoleError(
                    f"handover mode must be one of {', '.join(m.value for m in HandoverMode)}, "
                    f"not {self.config.handover_mode!r}"
                ) from None
        first = next(iter(self.channels)) if self.channels else Source.MASTER
        wanted = Source(self.handover_mode.value) if self.handover_mode.value != "auto" else first
        self.owner: Source = wanted if wanted in self.channels else first
        self.plan = self.loaded.plan
        self.robot = NeedleHolder(self.loaded.robot, self.plan)
        self.teleop: Teleoperation | None = None
        self.scaling_mode: str | None = None
        if "master" in streams:
            self.teleop = self._teleop()
        self.target: Target = self._choose_target()
        # Adaptive command speed (gesture and marker sessions): the multiplier the
        # mappers apply, 1 (exactly the configured speeds) while it is off.
        self.speed_factor = 1.0
        self.command_scaler: CommandScaler | None = None
        self._scaling_off_pending = False
        self._factor_stats: list[float] = []  # min, max, sum, count
        self.command_scaling_mode: str | None = None
        if self.channels:
            if self.config.command_scaling_path is not None:
                self._command_scaling_config()  # a file given is checked whole, at once
            self.command_scaling_mode = self._command_scaling_mode()
            if self.command_scaling_mode == "adaptive":
                self.command_scaler = self._make_command_scaler()
        self.stats = _Stats()
        self.t_s = 0.0
        self.last_frame: Frame | None = None
        self.last_candidate: Candidate | MarkerCandidate | None = None
        self.estopped = False
        self.ended = False
        self._summary: dict[str, Any] | None = None
        self.settled = False
        self.settle_s = 0.0
        self._last_status = RobotStatus.OK
        self._frames: Iterator[Frame] | None = None
        self._wall_start: float | None = None

    def _teleop(self) -> Teleoperation:
        from console.scaling_evidence import make_scaler

        header = getattr(self.driver, "header", None)
        extra = getattr(header, "extra", None) or {}
        recorded = extra.get("scaling") if isinstance(extra, dict) else None
        mode = self.config.scaling or (recorded if recorded in SCALING_MODES else "adaptive")
        if mode not in SCALING_MODES:
            raise ConsoleError(f"scaling must be one of {', '.join(SCALING_MODES)}, not {mode!r}")
        self.scaling_mode = mode
        task = load_task(self.config.task_path)
        left = KinematicInstrument(task.start_m["left"])
        scaler, evidence = make_scaler(
            mode, self.config, task, robot_rot=lambda: self.robot.tip_rot_base
        )
        return Teleoperation(self.robot, left, task, scaler, evidence)

    # -- adaptive command speed ---------------------------------------------------------

    def _command_scaling_config(self) -> CommandScalingConfig:
        cfg = self.loaded.command_scaling
        if cfg is None:
            cfg = load_command_scaling_config(
                self.config.command_scaling_path, self.config.scaling_config_path
            )
            self.loaded.command_scaling = cfg
        return cfg

    def _command_scaling_mode(self) -> str:
        header = getattr(self.driver, "header", None)
        extra = getattr(header, "extra", None) or {}
        recorded = extra.get("command_scaling") if isinstance(extra, dict) else None
        if recorded is not None and recorded not in COMMAND_SCALING_MODES:
            where = getattr(self.driver, "path", None) or "the recording"
            raise ConsoleError(
                f"{where}: line 1: field 'command_scaling': expected one of "
                f"{', '.join(COMMAND_SCALING_MODES)}, got {recorded!r}"
            )
        mode = self.config.command_scaling
        if mode is None:
            mode = recorded or load_command_scaling_mode(self.config.command_scaling_path)
        if mode not in COMMAND_SCALING_MODES:
            raise ConsoleError(
                f"command scaling must be one of {', '.join(COMMAND_SCALING_MODES)}, not {mode!r}"
            )
        return mode

    def _make_command_scaler(self) -> CommandScaler:
        from mapping.scaling import baseline_skill_level, load_operator_history

        cfg = self._command_scaling_config()
        beta_b = self.config.beta_b
        if beta_b is None and self.config.operator_history_path is not None:
            history = load_operator_history(self.config.operator_history_path)
            beta_b = baseline_skill_level(history, cfg.scaling.baseline)
        critical = np.array([t.target_base_m for t in self.plan.targets], dtype=np.float64)
        return CommandScaler(cfg, critical, beta_b=beta_b, initial=self.speed_factor)

    def set_command_scaling(self, mode: str) -> None:
        """The operator's switch: "adaptive" or "off", live. Turning it on starts the
        multiplier from where it is (1), turning it off ramps it back to 1 first (at the
        rate limit), so the commanded speed never steps."""
        if mode not in COMMAND_SCALING_MODES:
            raise ConsoleError(
                f"command scaling must be one of {', '.join(COMMAND_SCALING_MODES)}, not {mode!r}"
            )
        if not self.channels:
            raise ConsoleError("command scaling is for gesture and marker sessions")
        self.command_scaling_mode = mode
        if mode == "adaptive":
            self._scaling_off_pending = False
            if self.command_scaler is None:
                self.command_scaler = self._make_command_scaler()
        elif self.command_scaler is not None:
            self._scaling_off_pending = True

    @property
    def command_scaling_state(self) -> CommandScalingState | None:
        """The multiplier and its factors at the latest frame (None while off)."""
        return self.command_scaler.state if self.command_scaler is not None else None

    def _update_speed_factor(self, t_s: float) -> None:
        scaler = self.command_scaler
        if scaler is None:
            return
        robot = self.robot
        m = scaler.update(
            t_s,
            robot.tip_pos_base_m,
            robot.tip_rot_base,
            "marker" if self.owner is Source.MARKER else "gesture",
            goal_override=1.0 if self._scaling_off_pending else None,
        )
        if self._scaling_off_pending and abs(m - 1.0) < 1e-9:
            self.command_scaler = None
            self._scaling_off_pending = False
            m = 1.0
        self.speed_factor = m
        st = self._factor_stats
        if not st:
            st.extend((m, m, 0.0, 0.0))
        st[0], st[1], st[2], st[3] = min(st[0], m), max(st[1], m), st[2] + m, st[3] + 1.0

    def _channel(self, source: Source) -> Channel:
        c = self.config
        if source is Source.MARKER:
            # The marker fine-tunes: its 12 commands move and turn the needle in the tool
            # frame (mapping/fine.py); gestures move it fast in the base frame.
            front: FrontEnd | MarkerFrontEnd = MarkerFrontEnd(
                self.loaded.marker, c.required_frames, c.timeout_s, self.clock
            )
            return Channel(source, front, FineMapper(self.loaded.fine))
        front = FrontEnd(self.loaded.table, c.required_frames, c.timeout_s, self.clock)
        return Channel(source, front, CoarseMapper(self.loaded.coarse))

    # -- the input that moves the robot ---------------------------------------------------

    @property
    def channel(self) -> Channel:
        """The input that owns the motion (a master-tool session has none)."""
        try:
            return self.channels[self.owner]
        except KeyError:
            raise ConsoleError("a master-tool session has no debounced input") from None

    @property
    def source(self) -> Source:
        return self.owner

    @property
    def front(self) -> FrontEnd | MarkerFrontEnd:
        return self.channel.front

    @property
    def machine(self) -> DebouncedMachine:
        return self.channel.front.machine

    @property
    def decoder(self) -> Any:
        return self.channel.front.decoder

    @property
    def mapper(self) -> CoarseMapper | FineMapper:
        return self.channel.mapper

    @property
    def _mappers_at_rest(self) -> bool:
        return all(ch.mapper.at_rest for ch in self.channels.values())

    @property
    def two_stage(self) -> bool:
        """Both gestures and the marker are attached."""
        return len(self.channels) > 1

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
                if self.channels:
                    self._emit(self.machine.force_release(Reason.NOT_REACHABLE, t_s))
                    self.mapper.reset()
                if self.teleop is not None:
                    # The master drives on, but the slave's target restarts from where it is.
                    self.teleop.arms["right"].resync(
                        self.robot.tip_pos_base_m, self.robot.tip_rot_base
                    )
                self.robot.command(HOLD)  # the robot brakes to rest, then holds
                self._last_status = self.robot.status

    def _map(self, dt_s: float, events: Sequence[Event]) -> TipTwist:
        """The twist for the coming interval from the owner's engaged command."""
        ch = self.channel
        engaged = ch.machine.engaged
        m = self.speed_factor
        if isinstance(ch.mapper, FineMapper):
            edge = any(e.kind is EventKind.ENGAGE and e.source is ch.source for e in events)
            return ch.mapper.update(engaged, dt_s, engaged_now=edge, speed_factor=m)
        return ch.mapper.update(engaged, dt_s, speed_factor=m)

    def _channel_of(self, frame: Frame) -> Channel | None:
        if isinstance(frame, HandFrame):
            return self.channels.get(Source.GESTURE)
        if isinstance(frame, MarkerFrame):
            return self.channels.get(Source.MARKER)
        stream = getattr(frame, "stream", "")
        if stream in STREAM_SOURCES:
            return self.channels.get(STREAM_SOURCES[stream])
        return self.channel if len(self.channels) == 1 else None

    def process(self, frame: Frame) -> list[Event]:
        """Run one frame through the pipeline; returns the events it caused."""
        if self._wall_start is None:
            self._wall_start = time.perf_counter()
        n_before = len(self.stats.events)
        t_prev = self.t_s
        t = self.clock.time_of(frame)
        # A gap longer than a timeout releases at its deadline, not at the next frame.
        for ch in self.channels.values():
            deadline = ch.front.timeout_before(t)
            if deadline is not None:
                deadline = max(deadline, t_prev)
                self._advance_robot(deadline)
                events = ch.front.release_on_timeout(t)
                self._emit(events)
                self.robot.command(self._map(deadline - t_prev, events))
                t_prev = deadline
        self._advance_robot(t)
        self.t_s = t
        self.stats.frames += 1
        if isinstance(frame, RejectedFrame):
            self.stats.rejected += 1
            self.stats.messages.append(Message(t, frame.frame_id, "error", frame.message))
        if self.teleop is not None:
            self._process_master(frame, t)
            self.last_frame = frame
            for o in self.observers:
                o.on_frame(self)
            return self.stats.events[n_before:]
        if self.command_scaler is not None:
            self._update_speed_factor(t)
        ch = self._only or self._channel_of(frame)
        events = []
        cand: Candidate | MarkerCandidate | None = None
        if ch is not None:
            forced = Reason.ESTOP if self.estopped else None
            cand, events = ch.front.feed(frame, forced, owner=ch.source is self.owner)
            ch.last_frame = frame
            ch.last_candidate = cand
        self.last_frame = frame
        self.last_candidate = cand
        self._emit(events)
        self.robot.command(self._map(t - t_prev, events))
        if len(self.channels) > 1:
            self._arbitrate(t)
        for o in self.observers:
            o.on_frame(self)
        return self.stats.events[n_before:]

    def _process_master(self, frame: Frame, t_s: float) -> None:
        teleop = self.teleop
        assert teleop is not None
        if isinstance(frame, MasterFrame):
            if self.estopped:
                teleop.hold()
                return
            teleop.process(frame, t_s)
        else:
            teleop.hold()  # a sample that cannot be used: both slaves hold
            self.robot.command(HOLD)

    # -- two-stage operation --------------------------------------------------------------

    def set_handover_mode(self, mode: HandoverMode | str) -> None:
        """The operator's switch: auto (by distance), or the input to move the robot."""
        self.handover_mode = HandoverMode(mode)
        if len(self.channels) > 1:
            self._arbitrate(self.t_s)

    def distance_mm(self) -> float:
        """Tip to the active target [mm] (the tip of the last physics step)."""
        return tip_error_mm(self.robot.tip_pos_base_m, self.target)

    def _wanted(self, distance_mm: float) -> Source:
        want = wanted_owner(
            self.handover_mode, HandoverMode(self.owner.value), distance_mm, self.handover_config
        )
        source = Source(want.value)
        return source if source in self.channels else self.owner

    @property
    def switch_pending(self) -> bool:
        """The input that should move the needle (the switch, or in auto mode the tip's
        distance) is not yet the one that does: its hand-over waits for the outgoing
        command's release and the needle's rest."""
        return self.two_stage and self._wanted(self.distance_mm()) is not self.owner

    def _arbitrate(self, t_s: float) -> None:
        distance = self.distance_mm()
        want = HandoverMode(self._wanted(distance).value)
        if want.value == self.owner.value:
            return
        out = self.channel
        if out.machine.engaged is not None:
            if self.handover_mode is HandoverMode.AUTO:
                return  # the operator is moving: hand over once they let go
            self._emit(out.machine.force_release(Reason.HANDOVER, t_s))
        if not out.mapper.at_rest:
            return  # its ramp runs down (a jog plays out) first
        speed = float(np.linalg.norm(self.robot.state().tip_vel_base_m_s))
        if speed >= REST_SPEED_M_S:
            return  # and the needle comes to rest
        new = self.channels[Source(want.value)]
        new.machine.reset()
        self.owner = new.source
        why = "distance" if self.handover_mode is HandoverMode.AUTO else "switch"
        self.stats.handovers.append(
            Handover(t_s, out.source.value, new.source.value, why, distance, speed)
        )
        self.stats.messages.append(
            Message(
                t_s,
                None,
                "info",
                f"hand-over ({why}): {new.source.value} moves the needle now "
                f"(tip {distance:.1f} mm from {self.target.name})",
            )
        )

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
        for ch in self.channels.values():
            self._emit(ch.machine.end(self.t_s))
            ch.last_frame = None
            ch.last_candidate = None
        self.last_frame = None
        self.last_candidate = None
        t, dt = self.robot.t_s, SETTLE_STEP_S
        t_end = t + SETTLE_MAX_S
        while t < t_end and not (self._mappers_at_rest and self.robot.at_rest):
            self.robot.command(
                self.mapper.update(None, dt, speed_factor=self.speed_factor)
                if self.channels
                else HOLD
            )
            t += dt
            self._advance_robot(t)
            self.t_s = t
            for o in self.observers:
                o.on_frame(self)
        self.settled = self._mappers_at_rest and self.robot.at_rest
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
        if self.teleop is not None:
            self.teleop.hold()
        for ch in self.channels.values():
            ch.mapper.reset()
            self._emit(ch.machine.emergency_stop(self.t_s))
        self.stats.messages.append(Message(self.t_s, None, "warning", "emergency stop"))
        self.stats.stops.append(Stop(self.t_s, "estop", "emergency stop"))

    def clear_emergency_stop(self) -> None:
        self.estopped = False
        self.robot.clear_estop()

    # -- what observers read --------------------------------------------------------------

    @property
    def engaged(self) -> Command | None:
        return self.machine.engaged if self.channels else None

    @property
    def progress(self) -> Progress:
        if not self.channels:
            return Progress(None, 0, self.config.required_frames)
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
            "inputs": [c.value for c in self.channels] or ["master"],
            "handovers": [h.to_json() for h in self.stats.handovers],
            "messages": [m.to_json() for m in self.stats.messages],
            "wall_s": round(wall, 4),
            **self._teleop_summary(),
            **self._command_scaling_summary(),
        }

    def _command_scaling_summary(self) -> dict[str, Any]:
        if not self.channels:
            return {}
        out: dict[str, Any] = {"command_scaling": self.command_scaling_mode}
        st = self._factor_stats
        if st:
            out["speed_factor"] = {
                "min": round(st[0], 4),
                "max": round(st[1], 4),
                "mean": round(st[2] / st[3], 4),
            }
        return out

    def _teleop_summary(self) -> dict[str, Any]:
        if self.teleop is None:
            return {}
        return {"scaling": self.scaling_mode, **self.teleop.summary(self.t_s)}
