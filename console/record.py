"""The rerun recorder: an observer that writes a session to an .rrd file.

Logged on the `sim_time` timeline (seconds since the first frame):
- `hands/<left|right>/joints`: the tracked hand joints (mm, Leap device frame) as points and
  bone segments;
- `commands/candidate`, `commands/engaged`: the decoded candidate and the engaged command
  (text), `commands/progress`: debounce progress (0..1), `commands/events`: engage/release;
- `robot/q_rad/<joint>`, `robot/tip`: joint positions and the needle-tip position (base frame,
  m), `robot/tip_trail`;
- `metrics/tip_error_mm`, `metrics/axis_error_deg`;
- `plan/targets`: the navigation targets (static).

A master-tool session (`session.teleop`) adds:
- `scaling/<factor>`: R(t) (`scaling/ratio`, and `scaling/ratio_raw`, eq. 11 before its
  bounds and smoothing) and each of its factors (`alpha_s`, `alpha_m`, `alpha_i`,
  `p_alpha`, `beta_b`, `beta_r`, `gamma_d`, `gamma_m`, and the last segment's
  `gracefulness` and `smoothness` once there is one) at every master sample (fixed
  scaling: the ratio alone);
  `scaling/mode`: "fixed" or "adaptive" (static);
- `teleop/left/tip`, `teleop/left/tip_trail`: the left (kinematic) instrument's tip (base
  frame, m);
- `teleop/clutch`: the clutch pedal (1 held, 0 released);
- `teleop/surgeme`: the surgeme the recognition model sees (text, on each change), and
  `teleop/surgeme_label`: the recording's own label (text, on each change);
- `task/step`: each task step as it completes (text), `task/step_index`: the step in
  progress (0-based);
- `task/critical_areas`, `task/handover`: the task's places (static).

A gesture or marker session with the adaptive command speed on (`mapping.command_scaling`)
adds, at every frame while it is on:
- `command_scaling/multiplier`: m(t), the speed multiplier the mappers apply, and
  `command_scaling/goal` (before its rate limit), `command_scaling/distance_mm` (θ as the
  factors see it), `command_scaling/ratio` and each factor of R(t) (as `scaling/`).
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from console.errors import ConsoleError
from inputs.frames import HandFrame

if TYPE_CHECKING:
    from console.machines import Event
    from console.session import Session
    from console.teleop import Teleoperation

# The `ScalingState` attributes logged as `scaling/<name>` (None values are skipped).
SCALING_SCALARS = (
    "ratio",
    "ratio_raw",
    "alpha_s",
    "alpha_m",
    "alpha_i",
    "p_alpha",
    "beta_b",
    "beta_r",
    "gamma_d",
    "gamma_m",
    "gracefulness",
    "smoothness",
)


class RerunRecorder:
    """Writes one .rrd per session, without a viewer.

    Args:
        path: the .rrd file to write.
        every_n_frames: log robot state every n frames (hand frames and events always).
    """

    def __init__(self, path: str | Path, every_n_frames: int = 1) -> None:
        try:
            import rerun as rr
        except ImportError as e:  # pragma: no cover - rerun-sdk is a dependency
            raise ConsoleError("writing .rrd files needs rerun-sdk: pip install rerun-sdk") from e
        self.rr = rr
        self.path = Path(path)
        if self.path.is_dir():
            raise ConsoleError(f"{self.path}: is a folder; --rrd needs a file name")
        if not self.path.parent.is_dir():
            raise ConsoleError(f"{self.path}: folder {self.path.parent} does not exist")
        self.every = max(1, int(every_n_frames))
        self.rec: Any = None
        self._n = 0
        self._trail: list[np.ndarray] = []
        self._left_trail: list[np.ndarray] = []
        self._state: Any = None
        self._command_state: Any = None
        self._surgeme: str | None = None
        self._surgeme_label: str | None = None
        self._steps_logged = 0

    def _open(self, session: Session) -> None:
        rr = self.rr
        # A fixed recording id keeps two replays' files comparable.
        self.rec = rr.RecordingStream("contactless-console", recording_id=session.name)
        try:
            self.rec.save(str(self.path))
        except (OSError, RuntimeError) as e:
            raise ConsoleError(f"{self.path}: cannot write the rerun recording: {e}") from None
        pts = []
        labels = []
        for t in session.plan.targets:
            pts += [t.entry_base_m, t.target_base_m]
            labels += [f"{t.name} entry", f"{t.name} target"]
        self.rec.log(
            "plan/targets", rr.Points3D(np.array(pts), labels=labels, radii=0.003), static=True
        )
        names = [session.robot.model.joint(i).name for i in range(7)]
        self._joint_paths = [f"robot/q_rad/{n}" for n in names]
        teleop = getattr(session, "teleop", None)
        if teleop is not None:
            task = teleop.task
            self.rec.log(
                "task/critical_areas",
                rr.Points3D(
                    np.array(list(task.critical_areas_m.values())),
                    labels=list(task.critical_areas_m),
                    radii=max(task.tolerance_m, 0.003),
                ),
                static=True,
            )
            self.rec.log(
                "task/handover",
                rr.Points3D([task.handover_m], labels=["hand-over"], radii=0.003),
                static=True,
            )
            self.rec.log("scaling/mode", rr.TextDocument(str(session.scaling_mode)), static=True)

    def _stream(self, session: Session) -> Any:
        if self.rec is None:
            self._open(session)
        return self.rec

    def on_frame(self, session: Session) -> None:
        rr = self.rr
        rec = self._stream(session)
        rec.set_time("sim_time", duration=session.t_s)
        frame = session.last_frame
        if isinstance(frame, HandFrame):
            for hand in frame.hands:
                b = hand.bones_mm.reshape(-1, 2, 3)
                rec.log(f"hands/{hand.type}/joints", rr.Points3D(b[:, 1], radii=2.0))
                rec.log(f"hands/{hand.type}/bones", rr.LineStrips3D(b.astype(np.float32)))
        cand = session.last_candidate
        if cand is not None:
            rec.log(
                "commands/candidate",
                rr.TextLog(cand.command.value if cand.command else f"none ({cand.reason.value})"),
            )
        p = session.progress
        rec.log("commands/progress", rr.Scalars(p.fraction))
        self._log_command_scaling(rec, session)
        teleop = getattr(session, "teleop", None)
        if teleop is not None:
            self._log_teleop(rec, teleop)
        self._n += 1
        if self._n % self.every:
            return
        if teleop is not None:
            left_m = np.array(teleop.left.tip_pos_m, dtype=np.float64)
            rec.log("teleop/left/tip", rr.Points3D([left_m], radii=0.002))
            self._left_trail.append(left_m)
        state = session.robot_state()
        for path, q in zip(self._joint_paths, state.q_rad, strict=True):
            rec.log(path, rr.Scalars(float(q)))
        rec.log("robot/tip", rr.Points3D([state.tip_pos_base_m], radii=0.002))
        self._trail.append(state.tip_pos_base_m.copy())
        tip_mm, axis_deg = session.errors(state)
        rec.log("metrics/tip_error_mm", rr.Scalars(tip_mm))
        rec.log("metrics/axis_error_deg", rr.Scalars(axis_deg))

    def _log_command_scaling(self, rec: Any, session: Session) -> None:
        """m(t) and its factors, once per frame while the command scaling is on."""
        state = getattr(session, "command_scaling_state", None)
        if state is None or state is self._command_state:
            return
        self._command_state = state
        rr = self.rr
        rec.log("command_scaling/multiplier", rr.Scalars(float(state.multiplier)))
        rec.log("command_scaling/goal", rr.Scalars(float(state.goal)))
        if np.isfinite(state.distance_mm):
            rec.log("command_scaling/distance_mm", rr.Scalars(float(state.distance_mm)))
        for name in SCALING_SCALARS:
            value = getattr(state.ratio, name, None)
            if value is not None:
                rec.log(f"command_scaling/{name}", rr.Scalars(float(value)))

    def _log_teleop(self, rec: Any, teleop: Teleoperation) -> None:
        """The ratio and its factors, the clutch, the surgeme and the task's progress, each
        once per master sample (nothing while the robot settles after the last one)."""
        rr = self.rr
        state = teleop.state
        if state is None or state is self._state:
            return
        self._state = state
        # Fixed scaling's factors are neutral placeholders (β_b = R, γ = 1), not evidence.
        for name in SCALING_SCALARS if state.adaptive else ("ratio", "ratio_raw"):
            value = getattr(state, name, None)
            if value is not None:
                rec.log(f"scaling/{name}", rr.Scalars(float(value)))
        frame = teleop.last_frame
        if frame is not None:
            rec.log("teleop/clutch", rr.Scalars(1.0 if frame.clutch else 0.0))
            if frame.surgeme != self._surgeme_label and frame.surgeme is not None:
                rec.log("teleop/surgeme_label", rr.TextLog(frame.surgeme))
            self._surgeme_label = frame.surgeme
        recognizer = getattr(getattr(teleop, "evidence", None), "recognizer", None)
        surgeme = getattr(recognizer, "surgeme", None)
        if surgeme is not None and surgeme != self._surgeme:
            rec.log(
                "teleop/surgeme", rr.TextLog(f"{surgeme} (ξ {getattr(recognizer, 'xi', None)})")
            )
        self._surgeme = surgeme
        monitor = teleop.monitor
        rec.log("task/step_index", rr.Scalars(float(monitor.index)))
        for r in monitor.records[self._steps_logged :]:
            rec.log(
                "task/step",
                rr.TextLog(
                    f"{r.step.arm} {r.step.action} at {r.step.to} ({r.error_mm:.2f} mm)",
                    level="INFO",
                ),
            )
        self._steps_logged = len(monitor.records)

    def on_event(self, session: Session, event: Event) -> None:
        rr = self.rr
        rec = self._stream(session)
        rec.set_time("sim_time", duration=event.t_s)
        rec.log(
            "commands/events",
            rr.TextLog(
                f"{event.kind.value} {event.command.value} ({event.reason.value})", level="INFO"
            ),
        )
        rec.log(
            "commands/engaged",
            rr.TextLog(session.engaged.value if session.engaged else "none"),
        )

    def on_end(self, session: Session, summary: dict[str, Any]) -> None:
        rec = self._stream(session)
        if self._trail:
            rec.log(
                "robot/tip_trail", self.rr.LineStrips3D([np.array(self._trail, dtype=np.float32)])
            )
        if self._left_trail:
            rec.log(
                "teleop/left/tip_trail",
                self.rr.LineStrips3D([np.array(self._left_trail, dtype=np.float32)]),
            )
        rec.flush()
        # Closes the file now, footer and all: a session may outlive its end (held by a
        # reference cycle until the garbage collector runs), and the file is only
        # complete once its stream lets it go.
        rec.disconnect()
