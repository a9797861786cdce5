"""Synthetic hand sessions: scripted or step-by-step poses -> device-like `HandFrame`s.

Knows nothing of robots or commands. What it adds to the kinematic model
(`inputs.hands.model`) is what a real tracker adds: a fixed frame rate, smooth
transitions between poses, tracking noise, physiological tremor, and lost data (a lost
hand is missing from its frame; a lost frame has no hands, or is missing altogether).
Everything random comes from one `numpy.random.Generator` seeded by `SynthConfig.seed`,
so a script and a config give the same frames, and the same file bytes, every time.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal, NamedTuple

import numpy as np

from inputs.frames import Hand, HandFrame, HandType
from inputs.hands.driver import HandSessionWriter
from inputs.hands.model import HandPose, HandShape, PoseError, interpolate, make_hand

LostFrameMode = Literal["empty", "missing"]


@dataclass(frozen=True)
class SynthConfig:
    """How the synthetic tracker behaves.

    Attributes:
        rate_hz: frame rate [Hz].
        hand_size: `HandShape.size` of the simulated person (0.8-1.2 typical).
        noise_mm: standard deviation of tracking noise on every joint [mm].
        tremor_amplitude_mm: amplitude of physiological tremor of the whole hand [mm].
        tremor_band_hz: (low, high) band [Hz]; each hand's tremor frequency is drawn from it
            every time the hand appears.
        lost_frame_probability: chance that a whole frame is lost.
        lost_frame_mode: "empty" (the frame is there with no hands) or "missing" (no frame
            at all; frame_id and time still advance, leaving a gap).
        lost_hand_probability: chance that one hand is missing from a frame.
        transition_frames: frames a change of pose takes (smoothstep); 0 or 1 = at once.
        confidence: confidence reported for every hand.
        seed: seed of the random generator.
        start_timestamp_us: time of frame 0 [us].
        start_frame_id: id of frame 0.
    """

    rate_hz: float = 60.0
    hand_size: float = 1.0
    noise_mm: float = 0.7
    tremor_amplitude_mm: float = 0.4
    tremor_band_hz: tuple[float, float] = (8.0, 12.0)
    lost_frame_probability: float = 0.0
    lost_frame_mode: LostFrameMode = "empty"
    lost_hand_probability: float = 0.0
    transition_frames: int = 6
    confidence: float = 0.98
    seed: int = 0
    start_timestamp_us: int = 0
    start_frame_id: int = 0

    def __post_init__(self) -> None:
        if not self.rate_hz > 0:
            raise PoseError(f"rate_hz {self.rate_hz!r} must be positive", field="rate_hz")
        for name in ("noise_mm", "tremor_amplitude_mm"):
            if not getattr(self, name) >= 0:
                raise PoseError(f"{name} must be >= 0", field=name)
        lo, hi = self.tremor_band_hz
        if not 0 <= lo <= hi:
            raise PoseError("expected 0 <= low <= high", field="tremor_band_hz")
        for name in ("lost_frame_probability", "lost_hand_probability", "confidence"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise PoseError(f"{name} must be in [0, 1]", field=name)
        if self.lost_frame_mode not in ("empty", "missing"):
            raise PoseError(
                f"{self.lost_frame_mode!r}; expected 'empty' or 'missing'", field="lost_frame_mode"
            )
        if self.transition_frames < 0:
            raise PoseError("must be >= 0", field="transition_frames")


class ScriptStep(NamedTuple):
    """Hold `left` and `right` (None = that hand out of view) for `duration_s` seconds."""

    duration_s: float
    left: HandPose | None
    right: HandPose | None


HandScript = Sequence[ScriptStep | tuple[float, HandPose | None, HandPose | None]]


def _smoothstep(u: float) -> float:
    return u * u * (3.0 - 2.0 * u)


class _Side:
    """One hand's transition, tremor and id state."""

    def __init__(self, type_: HandType) -> None:
        self.type = type_
        self.target: HandPose | None = None
        self.start: HandPose | None = None  # where the running transition began
        self.shown: HandPose | None = None  # the pose shown in the last frame
        self.step = 0  # frames into the running transition
        self.prev_pos_mm: np.ndarray | None = None
        self.tremor_hz = 0.0
        self.tremor_phase = np.zeros(3)
        self.tremor_dir = np.zeros(3)
        self.id: int | None = None  # id of the hand while continuously visible


class HandStream:
    """Frame-by-frame synthetic tracker for a closed loop.

    Call `next_frame` once per frame with the poses the simulated operator wants now; the
    stream keeps frame_id and time, blends from the previous pose over
    `transition_frames`, and adds noise, tremor and lost data.

    Hand ids follow the device: a hand keeps its id while it stays in view and gets a new
    one when it reappears after being lost (or out of view).

    Args:
        config: tracker behaviour.
        shape: the hand's sizes; default `HandShape(config.hand_size)`.
    """

    def __init__(self, config: SynthConfig | None = None, shape: HandShape | None = None) -> None:
        self.config = config or SynthConfig()
        self.shape = shape or HandShape(self.config.hand_size)
        self.rng = np.random.default_rng(self.config.seed)
        self.frame_index = 0
        self._sides = {"left": _Side("left"), "right": _Side("right")}
        self._next_id = 1

    @property
    def frame_id(self) -> int:
        """Id of the next frame."""
        return self.config.start_frame_id + self.frame_index

    @property
    def timestamp_us(self) -> int:
        """Time of the next frame [us]."""
        return self.config.start_timestamp_us + round(self.frame_index * 1e6 / self.config.rate_hz)

    @property
    def dt_s(self) -> float:
        return 1.0 / self.config.rate_hz

    def next_frame(self, left: HandPose | None, right: HandPose | None) -> HandFrame | None:
        """The next frame.

        Args:
            left: the pose the left hand should take (type "left"), or None: out of view.
            right: the same for the right hand (type "right").

        Returns:
            The frame; or None when this frame is lost and `lost_frame_mode` is "missing"
            (the device delivered nothing; frame_id and time advanced all the same).

        Raises:
            PoseError: a pose of the wrong hand type.
        """
        cfg = self.config
        for want, pose in (("left", left), ("right", right)):
            if pose is not None and pose.type != want:
                raise PoseError(f"a {pose.type} pose given as the {want} hand", field=want)
        fid, ts = self.frame_id, self.timestamp_us
        t_s = (ts - cfg.start_timestamp_us) * 1e-6
        # Draw the loss decisions every frame, in a fixed order, so the stream of random
        # numbers does not depend on which hands happen to be present.
        u_frame, u_left, u_right = self.rng.random(3)
        frame_lost = u_frame < cfg.lost_frame_probability
        hands: list[Hand] = []
        for side, pose, u in (
            (self._sides["left"], left, u_left),
            (self._sides["right"], right, u_right),
        ):
            shown = self._advance(side, pose, t_s)
            if shown is None or frame_lost or u < cfg.lost_hand_probability:
                side.id = None  # the tracker loses this hand; it comes back with a new id
                continue
            if side.id is None:
                side.id = self._next_id
                self._next_id += 1
            hands.append(
                make_hand(
                    self.shape, shown, side.id, self.rng, cfg.noise_mm, confidence=cfg.confidence
                )
            )
        self.frame_index += 1
        if frame_lost and cfg.lost_frame_mode == "missing":
            return None
        return HandFrame(frame_id=fid, timestamp_us=ts, hands=tuple(hands))

    def _advance(self, side: _Side, pose: HandPose | None, t_s: float) -> HandPose | None:
        """Move `side` one frame toward `pose`; the pose to show (tremor, velocity) or None."""
        cfg = self.config
        if pose is None:
            side.target = side.start = side.shown = None
            side.prev_pos_mm = None
            return None
        if side.shown is None:
            # (Re)appearing: at the wanted pose at once, with a fresh tremor.
            side.target = side.start = side.shown = pose
            side.step = cfg.transition_frames
            lo, hi = cfg.tremor_band_hz
            side.tremor_hz = float(self.rng.uniform(lo, hi))
            side.tremor_phase = self.rng.uniform(0.0, 2.0 * math.pi, size=3)
            v = self.rng.normal(size=3)
            side.tremor_dir = v / np.linalg.norm(v)
        elif pose != side.target:
            side.start, side.target, side.step = side.shown, pose, 0
        if side.step < cfg.transition_frames and side.start is not None:
            side.step += 1
            shown = interpolate(side.start, pose, _smoothstep(side.step / cfg.transition_frames))
        else:
            shown = pose
        side.shown = shown
        tremor = (
            cfg.tremor_amplitude_mm
            * side.tremor_dir
            * np.sin(2.0 * math.pi * side.tremor_hz * t_s + side.tremor_phase)
        )
        pos = np.asarray(shown.palm_position_mm) + tremor
        if side.prev_pos_mm is None:
            vel = np.asarray(shown.palm_velocity_mm_s)
        else:
            vel = (pos - side.prev_pos_mm) / self.dt_s
        side.prev_pos_mm = pos
        return shown.replace(palm_position_mm=tuple(pos), palm_velocity_mm_s=tuple(vel))


def synthesize(script: HandScript, config: SynthConfig | None = None) -> Iterator[HandFrame]:
    """Frames for a script of held poses.

    Each step lasts `round(duration_s * rate_hz)` frames; a change of pose between steps
    blends over `config.transition_frames` frames at the start of the new step.

    Args:
        script: steps `(duration_s, left, right)`.
        config: tracker behaviour; deterministic for a given seed.

    Yields:
        Frames in time order (lost frames in "missing" mode are skipped).
    """
    stream = HandStream(config)
    for i, step in enumerate(script):
        duration_s, left, right = step
        if not duration_s >= 0:
            raise PoseError(f"step {i}: duration_s {duration_s!r} must be >= 0", field="duration_s")
        for _ in range(round(duration_s * stream.config.rate_hz)):
            frame = stream.next_frame(left, right)
            if frame is not None:
                yield frame


def write_session(
    path: str | Path,
    frames: Iterable[HandFrame],
    *,
    source: str = "synthetic",
    header_extra: dict[str, Any] | None = None,
    decimals: int = 4,
) -> int:
    """Write frames as a hand session file (see FORMAT.md).

    Args:
        path: the file to (over)write.
        frames: the frames, in time order.
        source: the header's "source".
        header_extra: more header keys, e.g. {"rate_hz": 60, "generator": "..."}.
        decimals: decimal places kept for floats [mm].

    Returns:
        The number of frames written.
    """
    with HandSessionWriter(path, source=source, header_extra=header_extra, decimals=decimals) as w:
        return w.write_all(frames)
