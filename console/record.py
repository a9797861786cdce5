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
        self._n += 1
        if self._n % self.every:
            return
        state = session.robot_state()
        for path, q in zip(self._joint_paths, state.q_rad, strict=True):
            rec.log(path, rr.Scalars(float(q)))
        rec.log("robot/tip", rr.Points3D([state.tip_pos_base_m], radii=0.002))
        self._trail.append(state.tip_pos_base_m.copy())
        tip_mm, axis_deg = session.errors(state)
        rec.log("metrics/tip_error_mm", rr.Scalars(tip_mm))
        rec.log("metrics/axis_error_deg", rr.Scalars(axis_deg))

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
        rec.flush()
