"""Marker decoding (paper 2.4.3, eqs. 6-8): the status byte of a marker's move, its command.

Each frame, the followed marker's pose is compared with a neutral pose, captured once the
marker has been held still for a number of frames (and captured again on request). The
status byte S = (s_x, s_y, s_z, s_pitch, s_roll, s_yaw) has each flag +1, 0 or -1 as that
component of the move is at least +threshold, in between, or at most -threshold:

- s_x, s_y, s_z: the marker centre's displacement in the camera frame (x right, y down,
  z away from the camera);
- s_pitch, s_yaw, s_roll: the rotation vector of the relative rotation R_n^T R (R_n the
  neutral, R the current marker-to-camera rotation), whose components are about the
  neutral marker's own axes: pitch about its x, yaw about its y, roll about its z (the
  marker normal).

Exactly one non-zero flag is a command (`FineCommand`); two or more at once match nothing
(reason "ambiguous"), and so does a pose the tracker marked `ambiguous` (a possible flip
between the two planar-pose solutions), so a flip never produces a command.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import numpy.typing as npt

from console.commands import FineCommand, Reason
from inputs.frames import Frame, MarkerFrame, MarkerObservation
from sim.yamlio import YamlDoc

# (s_x, s_y, s_z, s_pitch, s_roll, s_yaw), each -1, 0 or +1 (paper eq. 8).
Status = tuple[int, int, int, int, int, int]

STATUS_NAMES = ("x", "y", "z", "pitch", "roll", "yaw")

# The command of each single-flag status byte: (index in S, sign) -> command.
_COMMANDS: dict[tuple[int, int], FineCommand] = {
    (0, 1): FineCommand.X_POS,
    (0, -1): FineCommand.X_NEG,
    (1, 1): FineCommand.Y_POS,
    (1, -1): FineCommand.Y_NEG,
    (2, 1): FineCommand.Z_POS,
    (2, -1): FineCommand.Z_NEG,
    (3, 1): FineCommand.PITCH_POS,
    (3, -1): FineCommand.PITCH_NEG,
    (4, 1): FineCommand.ROLL_POS,
    (4, -1): FineCommand.ROLL_NEG,
    (5, 1): FineCommand.YAW_POS,
    (5, -1): FineCommand.YAW_NEG,
}

DEFAULT_CONFIG_PATH = Path(__file__).resolve().parent.parent / "marker.yaml"


def _rotation(rvec: npt.ArrayLike) -> npt.NDArray[np.float64]:
    r = cv2.Rodrigues(np.asarray(rvec, dtype=np.float64).reshape(3, 1))[0]
    return np.asarray(r, dtype=np.float64)


def relative_move(
    neutral_rvec: npt.ArrayLike,
    neutral_tvec_m: npt.ArrayLike,
    rvec: npt.ArrayLike,
    tvec_m: npt.ArrayLike,
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """The move from the neutral pose to the current one.

    Args:
        neutral_rvec: (3,) neutral Rodrigues rotation, marker -> camera [rad].
        neutral_tvec_m: (3,) neutral marker centre in the camera frame [m].
        rvec: (3,) current rotation [rad].
        tvec_m: (3,) current centre [m].

    Returns:
        (d_cam_m, rot_marker_rad): (3,) displacement in the camera frame [m], and (3,) the
        rotation vector of R_n^T R about the neutral marker's x, y, z axes [rad].
    """
    r_rel = _rotation(neutral_rvec).T @ _rotation(rvec)
    rot = np.asarray(cv2.Rodrigues(r_rel)[0], dtype=np.float64).reshape(3)
    d = np.asarray(tvec_m, dtype=np.float64).reshape(3) - np.asarray(
        neutral_tvec_m, dtype=np.float64
    ).reshape(3)
    return d, rot


def _flag(value: float, threshold: float) -> int:
    if value >= threshold:
        return 1
    if value <= -threshold:
        return -1
    return 0


def status_byte(
    neutral_rvec: npt.ArrayLike,
    neutral_tvec_m: npt.ArrayLike,
    rvec: npt.ArrayLike,
    tvec_m: npt.ArrayLike,
    t_thr_m: float,
    r_thr_rad: float,
) -> Status:
    """The status byte S = (s_x, s_y, s_z, s_pitch, s_roll, s_yaw) (paper eqs. 6-8).

    Args:
        neutral_rvec: (3,) neutral Rodrigues rotation, marker -> camera [rad].
        neutral_tvec_m: (3,) neutral marker centre in the camera frame [m].
        rvec: (3,) current rotation [rad].
        tvec_m: (3,) current centre [m].
        t_thr_m: translation threshold [m] (a move of exactly the threshold counts).
        r_thr_rad: rotation threshold [rad].

    Returns:
        Six flags, each -1, 0 or +1: translation along camera x, y, z; rotation about the
        neutral marker's x (pitch), z (roll), y (yaw).
    """
    d, rot = relative_move(neutral_rvec, neutral_tvec_m, rvec, tvec_m)
    return (
        _flag(float(d[0]), t_thr_m),
        _flag(float(d[1]), t_thr_m),
        _flag(float(d[2]), t_thr_m),
        _flag(float(rot[0]), r_thr_rad),
        _flag(float(rot[2]), r_thr_rad),
        _flag(float(rot[1]), r_thr_rad),
    )


def command_of(status: Status) -> FineCommand | None:
    """The command of a status byte: its one non-zero flag; None for none or several."""
    nonzero = [(i, s) for i, s in enumerate(status) if s != 0]
    if len(nonzero) != 1:
        return None
    return _COMMANDS[nonzero[0]]


@dataclass(frozen=True)
class MarkerConfig:
    """How marker poses become commands (the shipped default: `console/marker.yaml`).

    Attributes:
        marker_id: the marker to follow; None follows the lowest id in view.
        translation_threshold_mm: translation that sets s_x, s_y or s_z [mm].
        rotation_threshold_deg: rotation that sets s_pitch, s_roll or s_yaw [deg].
        still_frames: frames the marker must stay still before its neutral is captured.
        still_translation_mm: "still": within this of the run's first pose [mm].
        still_rotation_deg: "still": within this rotation of the run's first pose [deg].
        path: the file it was read from, for messages.

    Raises:
        ValueError: a threshold not > 0 or `still_frames` < 1.
    """

    marker_id: int | None = None
    translation_threshold_mm: float = 20.0
    rotation_threshold_deg: float = 20.0
    still_frames: int = 15
    still_translation_mm: float = 3.0
    still_rotation_deg: float = 3.0
    path: str = "<config>"

    def __post_init__(self) -> None:
        for name in (
            "translation_threshold_mm",
            "rotation_threshold_deg",
            "still_translation_mm",
            "still_rotation_deg",
        ):
            v = getattr(self, name)
            if not (0.0 < v < math.inf):
                raise ValueError(f"{name} must be a finite number > 0, not {v!r}")
        if self.still_frames < 1:
            raise ValueError(f"still_frames must be >= 1, not {self.still_frames}")
        if self.marker_id is not None and self.marker_id < 0:
            raise ValueError(f"marker_id must be >= 0 or None, not {self.marker_id}")

    @property
    def translation_threshold_m(self) -> float:
        return self.translation_threshold_mm * 1e-3

    @property
    def rotation_threshold_rad(self) -> float:
        return math.radians(self.rotation_threshold_deg)


def load_marker_config(path: str | Path | None = None) -> MarkerConfig:
    """Read a marker decoder YAML (the shipped default when `path` is None).

    Raises:
        ConfigError: naming the file, line and key of the first problem.
    """
    doc = YamlDoc.from_file(path or DEFAULT_CONFIG_PATH)
    root = doc.root().mapping(
        allowed=("marker_id", "translation_threshold_mm", "rotation_threshold_deg", "neutral")
    )
    id_v = root.key("marker_id", default=None)
    marker_id = None if id_v.value is None else id_v.integer(min_value=0)
    t_thr = root.key("translation_threshold_mm").number(positive=True)
    r_thr = root.key("rotation_threshold_deg").number(positive=True, max_value=180.0)
    neutral = root.key("neutral").mapping(
        allowed=("still_frames", "still_translation_mm", "still_rotation_deg")
    )
    return MarkerConfig(
        marker_id=marker_id,
        translation_threshold_mm=t_thr,
        rotation_threshold_deg=r_thr,
        still_frames=neutral.key("still_frames").integer(min_value=1),
        still_translation_mm=neutral.key("still_translation_mm").number(positive=True),
        still_rotation_deg=neutral.key("still_rotation_deg").number(positive=True, max_value=180.0),
        path=doc.source,
    )


@dataclass(frozen=True, eq=False, slots=True)
class NeutralPose:
    """The pose moves are measured from.

    Attributes:
        marker_id: the marker it belongs to.
        rvec: (3,) Rodrigues rotation, marker -> camera [rad].
        tvec_m: (3,) marker centre in the camera frame [m].
        frame_id: the frame it was captured on.
    """

    marker_id: int
    rvec: npt.NDArray[np.float64]
    tvec_m: npt.NDArray[np.float64]
    frame_id: int


@dataclass(frozen=True, slots=True)
class MarkerCandidate:
    """This frame's candidate fine command, or None with the reason it has none.

    Attributes:
        command: the command, or None.
        reason: match, or why it matches nothing (no_neutral, marker_lost, ambiguous,
            no_match, rejected).
        status: the status byte, when a neutral and a trusted pose were both there.
        marker_id: the marker followed this frame, when one was seen.
    """

    command: FineCommand | None
    reason: Reason
    status: Status | None = None
    marker_id: int | None = None


class MarkerDecoder:
    """Turns a marker frame into this frame's candidate fine command.

    State a viewer can show: `neutral` (None until captured), `status` (this frame's
    status byte, None when there is none), `still_count` (frames the marker has been still
    while waiting for a neutral, out of `config.still_frames`).
    """

    def __init__(self, config: MarkerConfig) -> None:
        self.config = config
        self.neutral: NeutralPose | None = None
        self.status: Status | None = None
        self.still_count = 0
        self._still_anchor: MarkerObservation | None = None
        self._t_thr_m = config.translation_threshold_m
        self._r_thr_rad = config.rotation_threshold_rad

    @property
    def has_neutral(self) -> bool:
        return self.neutral is not None

    def recapture_neutral(self) -> None:
        """Forget the neutral pose; the next still run captures a new one.

        Until then every frame matches nothing (reason no_neutral), so an engaged command
        releases on the next frame.
        """
        self.neutral = None
        self._reset_still()

    def _reset_still(self) -> None:
        self.still_count = 0
        self._still_anchor = None

    def followed(self, frame: MarkerFrame) -> MarkerObservation | None:
        """The observation this decoder follows in `frame`, if it is in view."""
        if self.config.marker_id is not None:
            return frame.marker(self.config.marker_id)
        if self.neutral is not None:
            return frame.marker(self.neutral.marker_id)
        return min(frame.markers, key=lambda m: m.id) if frame.markers else None

    def _is_still(self, anchor: MarkerObservation, obs: MarkerObservation) -> bool:
        d, rot = relative_move(anchor.rvec, anchor.tvec_m, obs.rvec, obs.tvec_m)
        return (
            float(np.linalg.norm(d)) * 1e3 <= self.config.still_translation_mm
            and math.degrees(float(np.linalg.norm(rot))) <= self.config.still_rotation_deg
        )

    def _wait_for_neutral(self, obs: MarkerObservation, frame_id: int) -> bool:
        """Count still frames; capture the neutral on the `still_frames`-th. True if captured."""
        anchor = self._still_anchor
        if anchor is None or anchor.id != obs.id or not self._is_still(anchor, obs):
            self._still_anchor = obs
            self.still_count = 1
        else:
            self.still_count += 1
        if self.still_count < self.config.still_frames:
            return False
        self.neutral = NeutralPose(
            marker_id=obs.id,
            rvec=np.array(obs.rvec, dtype=np.float64),
            tvec_m=np.array(obs.tvec_m, dtype=np.float64),
            frame_id=frame_id,
        )
        self._reset_still()
        return True

    def decode(self, frame: Frame) -> MarkerCandidate:
        self.status = None
        if not isinstance(frame, MarkerFrame):
            self._reset_still()
            return MarkerCandidate(None, Reason.REJECTED)
        obs = self.followed(frame)
        if obs is None:
            self._reset_still()
            return MarkerCandidate(None, Reason.MARKER_LOST)
        if obs.ambiguous:
            # Neither a command nor a still frame: the pose may be the mirrored solution.
            self._reset_still()
            return MarkerCandidate(None, Reason.AMBIGUOUS, marker_id=obs.id)
        neutral = self.neutral
        if neutral is None:
            if not self._wait_for_neutral(obs, frame.frame_id):
                return MarkerCandidate(None, Reason.NEUTRAL, marker_id=obs.id)
            neutral = self.neutral
            if neutral is None:  # pragma: no cover - _wait_for_neutral just set it
                return MarkerCandidate(None, Reason.NEUTRAL, marker_id=obs.id)
        status = status_byte(
            neutral.rvec, neutral.tvec_m, obs.rvec, obs.tvec_m, self._t_thr_m, self._r_thr_rad
        )
        self.status = status
        cmd = command_of(status)
        if cmd is not None:
            return MarkerCandidate(cmd, Reason.MATCH, status, obs.id)
        reason = Reason.AMBIGUOUS if any(status) else Reason.NO_MATCH
        return MarkerCandidate(None, reason, status, obs.id)
