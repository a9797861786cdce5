"""Synthetic marker sessions: a scripted marker pose -> camera images with known poses.

A script is a list of keyframes (`MarkerPose`): the pose the marker reaches at a time.
Between keyframes the marker moves along a minimum-jerk profile (translation linearly in
the camera frame, rotation about the fixed axis of the relative rotation, in the
marker's own frame), so a turn about one marker axis stays a turn about that axis. On top
of the script: physiological hand tremor (8-12 Hz, a fraction of a mm and of a degree),
optional lost frames (the marker occluded: the background alone), and the camera's
imaging: `inputs.marker.render.render_marker` (perspective warp onto a fixed textured
background, anti-aliased), Gaussian blur, a slow lighting drift and sensor noise.

Everything random comes from one `numpy.random.Generator` seeded by
`MarkerSynthConfig.seed`, so a script and a config give the same images and the same
ground truth every time.

A session on disk (`write_marker_session`), for `out` = `take.mkv` or `take/`::

    take.mkv (FFV1), take.avi (MJPG) or take/000000.png ...   the images
    take_camera.yaml                                         the camera (`save_camera`)
    take_truth.jsonl                                         header, then a line per frame

It reads back through `inputs.marker.driver.MarkerDriver` (source `take.mkv` or `take`,
camera `take_camera.yaml`) with the same frames and times: frame i at i / rate_hz.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, NamedTuple

import cv2
import numpy as np
import numpy.typing as npt

from inputs.errors import InputError
from inputs.marker.camera import CameraModel, save_camera
from inputs.marker.detect import get_dictionary
from inputs.marker.render import Background, RenderConfig, render_marker

TRUTH_FORMAT = "contactless-marker-truth"
TRUTH_VERSION = 1

# Video containers written, and the codec of each. FFV1 (FFmpeg backend) is lossless: it
# reads back through cv2.VideoCapture bit-exact, so the decoder sees exactly the rendered
# images, at ~0.5 MB per noisy 640x480 frame. MJPG (OpenCV's own MJPEG writer, quality
# `MJPG_QUALITY`) is ~6x smaller and lossy (mean error ~2 grey levels, mostly noise).
VIDEO_FOURCC: dict[str, str] = {".mkv": "FFV1", ".avi": "MJPG"}
MJPG_QUALITY = 95

# `all_commands_script` defaults.
NEUTRAL_DISTANCE_M = 0.45
NEUTRAL_TILT_DEG = (12.0, 8.0)  # about the marker's x, then y: IPPE is not degenerate
MOVE_M = 0.030
TURN_DEG = 30.0

# A marker facing the camera: its +z (out of the print) toward the camera, +y up.
FACING = np.array([[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]])
# Where a lost frame's marker is rendered: in front of the camera, far outside its view.
_OFF_SCREEN_TVEC_M = np.array([1.0e3, 0.0, 1.0])


class MarkerPose(NamedTuple):
    """A keyframe: the marker is at (rvec, tvec_m) at time t_s.

    Attributes:
        t_s: time from the start of the script [s].
        rvec: (3,) Rodrigues rotation, marker -> camera [rad].
        tvec_m: (3,) marker centre in the camera frame [m].
    """

    t_s: float
    rvec: tuple[float, float, float]
    tvec_m: tuple[float, float, float]


class Segment(NamedTuple):
    """Move to (rvec, tvec_m) over `duration_s` (a hold: the same pose as before)."""

    duration_s: float
    rvec: npt.ArrayLike
    tvec_m: npt.ArrayLike


def _vec3(v: npt.ArrayLike, field: str) -> tuple[float, float, float]:
    a = np.asarray(v, dtype=np.float64).reshape(-1)
    if a.shape != (3,) or not np.all(np.isfinite(a)):
        raise InputError(f"must be 3 finite numbers, got {v!r}", field=field)
    return (float(a[0]), float(a[1]), float(a[2]))


def rotation_matrix(rvec: npt.ArrayLike) -> npt.NDArray[np.float64]:
    """(3, 3) rotation of a (3,) Rodrigues vector [rad]."""
    return np.asarray(
        cv2.Rodrigues(np.asarray(rvec, dtype=np.float64).reshape(3, 1))[0], dtype=np.float64
    )


def rotation_vector(r: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    """(3,) Rodrigues vector [rad] of a (3, 3) rotation."""
    return np.asarray(cv2.Rodrigues(np.ascontiguousarray(r))[0], dtype=np.float64).reshape(3)


def axis_rotation(axis: int, angle_rad: float) -> npt.NDArray[np.float64]:
    """(3, 3) rotation by `angle_rad` about the x (0), y (1) or z (2) axis."""
    v = np.zeros(3)
    v[axis] = angle_rad
    return rotation_matrix(v)


def minimum_jerk(u: float) -> float:
    """Minimum-jerk profile 10u^3 - 15u^4 + 6u^5 of progress u in [0, 1] (clipped)."""
    u = min(1.0, max(0.0, u))
    return u * u * u * (10.0 + u * (-15.0 + 6.0 * u))


@dataclass(frozen=True)
class MarkerScript:
    """Where the marker is over time: keyframes with minimum-jerk moves between them.

    Attributes:
        keyframes: in time order, the first at t_s = 0; two keyframes with the same pose
            are a hold.
        name: what to call the script in files and messages.

    Raises:
        InputError: no keyframe, a first keyframe not at 0, times not increasing, or a
            pose that is not 3 finite numbers; naming the keyframe.
    """

    keyframes: tuple[MarkerPose, ...]
    name: str = "custom"

    def __post_init__(self) -> None:
        kfs = tuple(
            MarkerPose(
                float(k.t_s),
                _vec3(k.rvec, f"keyframes[{i}].rvec"),
                _vec3(k.tvec_m, f"keyframes[{i}].tvec_m"),
            )
            for i, k in enumerate(self.keyframes)
        )
        if not kfs:
            raise InputError("a script needs at least one keyframe", field="keyframes")
        if kfs[0].t_s != 0.0:
            raise InputError(f"must be at t_s = 0, got {kfs[0].t_s!r}", field="keyframes[0].t_s")
        for i in range(1, len(kfs)):
            if not (kfs[i].t_s > kfs[i - 1].t_s and math.isfinite(kfs[i].t_s)):
                raise InputError(
                    f"times must increase: {kfs[i].t_s!r} after {kfs[i - 1].t_s!r}",
                    field=f"keyframes[{i}].t_s",
                )
        for i, k in enumerate(kfs):
            if k.tvec_m[2] <= 0.0:
                raise InputError(
                    f"the marker must be in front of the camera (z > 0), got {k.tvec_m[2]!r} m",
                    field=f"keyframes[{i}].tvec_m",
                )
        object.__setattr__(self, "keyframes", kfs)

    @classmethod
    def from_segments(
        cls,
        start_rvec: npt.ArrayLike,
        start_tvec_m: npt.ArrayLike,
        segments: Sequence[Segment | tuple[float, npt.ArrayLike, npt.ArrayLike]],
        name: str = "custom",
    ) -> MarkerScript:
        """A script from a start pose and (duration_s, target rvec, target tvec_m) segments.

        Raises:
            InputError: a duration not > 0, or a bad pose; naming the segment.
        """
        kfs = [MarkerPose(0.0, _vec3(start_rvec, "start_rvec"), _vec3(start_tvec_m, "start"))]
        t_s = 0.0
        for i, seg in enumerate(segments):
            duration_s, rvec, tvec_m = seg
            if not (0.0 < float(duration_s) < math.inf):
                raise InputError(
                    f"duration must be > 0 s, got {duration_s!r}", field=f"segments[{i}]"
                )
            t_s += float(duration_s)
            kfs.append(
                MarkerPose(
                    t_s, _vec3(rvec, f"segments[{i}].rvec"), _vec3(tvec_m, f"segments[{i}].tvec_m")
                )
            )
        return cls(tuple(kfs), name)

    @property
    def duration_s(self) -> float:
        """Time of the last keyframe [s]."""
        return self.keyframes[-1].t_s

    def pose_at(self, t_s: float) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
        """(rvec (3,) [rad], tvec_m (3,) [m]) of the script at `t_s` (held past either end)."""
        kfs = self.keyframes
        if t_s <= 0.0 or len(kfs) == 1:
            k = kfs[0] if t_s <= 0.0 else kfs[-1]
            return np.array(k.rvec), np.array(k.tvec_m)
        times = [k.t_s for k in kfs]
        i = int(np.searchsorted(times, t_s, side="right"))
        if i >= len(kfs):
            return np.array(kfs[-1].rvec), np.array(kfs[-1].tvec_m)
        a, b = kfs[i - 1], kfs[i]
        s = minimum_jerk((t_s - a.t_s) / (b.t_s - a.t_s))
        ta, tb = np.array(a.tvec_m), np.array(b.tvec_m)
        ra = rotation_matrix(a.rvec)
        step = rotation_vector(ra.T @ rotation_matrix(b.rvec))  # in the marker's own frame
        return rotation_vector(ra @ rotation_matrix(s * step)), ta + s * (tb - ta)


def neutral_rvec(tilt_deg: tuple[float, float] = NEUTRAL_TILT_DEG) -> npt.NDArray[np.float64]:
    """(3,) rvec of a marker facing the camera (+y up), tilted about its own x, then y [rad]."""
    r = (
        FACING
        @ axis_rotation(0, math.radians(tilt_deg[0]))
        @ axis_rotation(1, math.radians(tilt_deg[1]))
    )
    return rotation_vector(r)


# The twelve single-axis moves, in `console.commands.FineCommand` order: (name, kind,
# axis, sign). Translations along the camera axis; turns about the marker's own axis
# (pitch: x, roll: z, yaw: y).
ALL_COMMAND_MOVES: tuple[tuple[str, str, int, int], ...] = (
    ("x+", "move", 0, 1),
    ("x-", "move", 0, -1),
    ("y+", "move", 1, 1),
    ("y-", "move", 1, -1),
    ("z+", "move", 2, 1),
    ("z-", "move", 2, -1),
    ("pitch+", "turn", 0, 1),
    ("pitch-", "turn", 0, -1),
    ("roll+", "turn", 2, 1),
    ("roll-", "turn", 2, -1),
    ("yaw+", "turn", 1, 1),
    ("yaw-", "turn", 1, -1),
)


def all_commands_script(
    *,
    still_s: float = 1.5,
    move_s: float = 0.4,
    hold_s: float = 1.5,
    rest_s: float = 0.5,
    distance_m: float = NEUTRAL_DISTANCE_M,
    move_m: float = MOVE_M,
    turn_deg: float = TURN_DEG,
) -> MarkerScript:
    """Still at neutral, then each of the twelve single-axis moves, held, and back.

    Args:
        still_s: the still start at the neutral pose (the decoder's neutral capture) [s].
        move_s: time of each move out and back [s].
        hold_s: time each move is held [s].
        rest_s: time at neutral between moves (the previous command releases) [s].
        distance_m: neutral distance in front of the camera [m].
        move_m: translation of the x, y, z moves [m].
        turn_deg: rotation of the pitch, roll, yaw moves [deg].
    """
    r_n = rotation_matrix(neutral_rvec())
    rv_n = rotation_vector(r_n)
    t_n = np.array([0.0, 0.0, distance_m])
    segments: list[Segment] = [Segment(still_s, rv_n, t_n)]
    for _, kind, axis, sign in ALL_COMMAND_MOVES:
        if kind == "move":
            rv, tv = rv_n, t_n + sign * move_m * np.eye(3)[axis]
        else:
            rv, tv = rotation_vector(r_n @ axis_rotation(axis, sign * math.radians(turn_deg))), t_n
        segments += [
            Segment(move_s, rv, tv),
            Segment(hold_s, rv, tv),
            Segment(move_s, rv_n, t_n),
            Segment(rest_s, rv_n, t_n),
        ]
    return MarkerScript.from_segments(rv_n, t_n, segments, name="all-commands")


BUILTIN_SCRIPTS = {"all-commands": all_commands_script}


@dataclass(frozen=True, eq=False)
class RecordedPoses:
    """A marker's pose frame by frame, as someone held it (the simulated operator of a
    two-stage session): one entry per camera frame, None while it is out of view.

    Attributes:
        rate_hz: frame rate [Hz]; entry i is at t = i / rate_hz.
        poses: per frame, (rvec (3,) [rad], tvec_m (3,) [m]) in the camera frame, or None.
        name: what to call it in files and messages.

    Raises:
        InputError: no frame, a rate not > 0, or a pose that is not 3 finite numbers.
    """

    rate_hz: float
    poses: tuple[tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]] | None, ...]
    name: str = "recorded"

    def __post_init__(self) -> None:
        if not self.poses:
            raise InputError("no frame", field="poses")
        if not 0.0 < self.rate_hz < math.inf:
            raise InputError(f"must be > 0, got {self.rate_hz!r}", field="rate_hz")
        poses = []
        for i, p in enumerate(self.poses):
            if p is None:
                poses.append(None)
                continue
            r, t = (np.array(_vec3(v, f"poses[{i}]")) for v in p)
            poses.append((r, t))
        object.__setattr__(self, "poses", tuple(poses))

    @property
    def duration_s(self) -> float:
        return (len(self.poses) - 1) / self.rate_hz

    def _index(self, t_s: float) -> int:
        return min(len(self.poses) - 1, max(0, round(t_s * self.rate_hz)))

    def visible_at(self, t_s: float) -> bool:
        return self.poses[self._index(t_s)] is not None

    def pose_at(self, t_s: float) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
        """The pose of the frame at `t_s` (a frame out of view: the marker off screen)."""
        p = self.poses[self._index(t_s)]
        if p is None:
            return rotation_vector(FACING), _OFF_SCREEN_TVEC_M.copy()
        return p[0].copy(), p[1].copy()


Poses = MarkerScript | RecordedPoses


@dataclass(frozen=True)
class MarkerSynthConfig:
    """The synthetic camera, the marker, and what perturbs them.

    Attributes:
        rate_hz: frame rate [Hz].
        width: image width [px].
        height: image height [px].
        hfov_deg: horizontal field of view of the ideal camera [deg].
        marker_id: id of the marker in `dictionary`.
        dictionary: predefined ArUco dictionary name.
        marker_length_m: side of the black square [m].
        background: "textured" (fixed random blobs) or "plain" grey.
        supersample: rendering supersampling (anti-aliasing), >= 1.
        blur_sigma_px: Gaussian blur of every image [px] (0: none).
        noise_sigma: sensor noise sd, fresh every frame [grey levels].
        lighting_drift: amplitude of the slow gain drift, a fraction (0.1: +-10 %).
        lighting_period_s: period of that drift [s].
        tremor_mm: amplitude of hand tremor, per camera axis [mm].
        tremor_deg: amplitude of rotational tremor, per marker axis [deg].
        tremor_band_hz: (low, high) band each tremor component's frequency is drawn from [Hz].
        lost_frame_probability: chance a frame shows no marker (occluded).
        seed: seed of the background, tremor, losses and noise.

    Raises:
        InputError: a value out of range, naming the field.
    """

    rate_hz: float = 30.0
    width: int = 640
    height: int = 480
    hfov_deg: float = 60.0
    marker_id: int = 0
    dictionary: str = "DICT_4X4_50"
    marker_length_m: float = 0.05
    background: Background = "textured"
    supersample: int = 2
    blur_sigma_px: float = 0.6
    noise_sigma: float = 2.0
    lighting_drift: float = 0.08
    lighting_period_s: float = 7.0
    tremor_mm: float = 0.3
    tremor_deg: float = 0.2
    tremor_band_hz: tuple[float, float] = (8.0, 12.0)
    lost_frame_probability: float = 0.0
    seed: int = 0

    def __post_init__(self) -> None:
        def positive(name: str) -> None:
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float) or not 0.0 < v < math.inf:
                raise InputError(f"must be a finite number > 0, got {v!r}", field=name)

        def non_negative(name: str) -> None:
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float) or not 0.0 <= v < math.inf:
                raise InputError(f"must be a finite number >= 0, got {v!r}", field=name)

        for name in ("rate_hz", "marker_length_m", "lighting_period_s"):
            positive(name)
        for name in ("blur_sigma_px", "noise_sigma", "tremor_mm", "tremor_deg"):
            non_negative(name)
        for name in ("width", "height", "supersample"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise InputError(f"must be a positive integer, got {v!r}", field=name)
        if self.width < 32 or self.height < 32:
            raise InputError(
                f"image must be at least 32x32 px, got {self.width}x{self.height}", field="width"
            )
        if not 0.0 < self.hfov_deg < 180.0:
            raise InputError(f"must be in (0, 180), got {self.hfov_deg!r}", field="hfov_deg")
        if not 0.0 <= self.lighting_drift < 1.0:
            raise InputError(
                f"must be in [0, 1), got {self.lighting_drift!r}", field="lighting_drift"
            )
        if not 0.0 <= self.lost_frame_probability <= 1.0:
            raise InputError(
                f"must be in [0, 1], got {self.lost_frame_probability!r}",
                field="lost_frame_probability",
            )
        lo, hi = self.tremor_band_hz
        if not 0.0 <= lo <= hi < math.inf:
            raise InputError(f"expected 0 <= low <= high, got {(lo, hi)!r}", field="tremor_band_hz")
        if self.background not in ("textured", "plain"):
            raise InputError(
                f"{self.background!r}; expected 'textured' or 'plain'", field="background"
            )
        dictionary = get_dictionary(self.dictionary)  # raises naming the valid names
        n_markers = int(dictionary.bytesList.shape[0])
        if isinstance(self.marker_id, bool) or not 0 <= self.marker_id < n_markers:
            raise InputError(
                f"must be in 0..{n_markers - 1} for {self.dictionary}, got {self.marker_id!r}",
                field="marker_id",
            )

    def camera(self) -> CameraModel:
        """The ideal camera the images are made with (no distortion)."""
        return CameraModel.synthetic(self.width, self.height, self.hfov_deg)

    def frame_count(self, script: Poses) -> int:
        """Frames of `script`: one every 1 / rate_hz from 0 to its end, inclusive."""
        return int(math.floor(script.duration_s * self.rate_hz + 1e-9)) + 1


class SynthMarkerFrame(NamedTuple):
    """One synthetic image and the truth behind it.

    Attributes:
        frame_index: 0, 1, ...
        t_s: frame_index / rate_hz [s].
        image: (H, W, 3) uint8 BGR.
        rvec: (3,) true rotation marker -> camera, tremor included [rad].
        tvec_m: (3,) true marker centre in the camera frame, tremor included [m].
        visible: False for a lost frame (the image shows the background alone).
    """

    frame_index: int
    t_s: float
    image: npt.NDArray[np.uint8]
    rvec: npt.NDArray[np.float64]
    tvec_m: npt.NDArray[np.float64]
    visible: bool


def synthesize_markers(
    script: Poses, config: MarkerSynthConfig | None = None
) -> Iterator[SynthMarkerFrame]:
    """The frames of `script` as the synthetic camera sees them, deterministically.

    Args:
        script: the marker's motion.
        config: camera, marker and perturbations (default `MarkerSynthConfig()`).

    Raises:
        InputError: the marker leaves the space in front of the camera.
    """
    cfg = config or MarkerSynthConfig()
    camera = cfg.camera()
    rng = np.random.default_rng(cfg.seed)
    lo, hi = cfg.tremor_band_hz
    # Tremor: per component (x, y, z, rx, ry, rz) one frequency and phase for the session.
    tremor_hz = rng.uniform(lo, hi, size=6)
    tremor_phase = rng.uniform(0.0, 2.0 * math.pi, size=6)
    light_phase = float(rng.uniform(0.0, 2.0 * math.pi))
    # The background texture is the same every frame: a fixed render seed.
    render_seed = int(rng.integers(0, 2**31 - 1))
    amp = np.array([cfg.tremor_mm * 1e-3] * 3 + [math.radians(cfg.tremor_deg)] * 3)
    for i in range(cfg.frame_count(script)):
        t_s = i / cfg.rate_hz
        rvec, tvec_m = script.pose_at(t_s)
        wobble = amp * np.sin(2.0 * math.pi * tremor_hz * t_s + tremor_phase)
        tvec_m = tvec_m + wobble[:3]
        rvec = rotation_vector(rotation_matrix(rvec) @ rotation_matrix(wobble[3:]))
        # Draw in a fixed order every frame, so losses do not shift the noise.
        visible = bool(rng.random() >= cfg.lost_frame_probability)
        if isinstance(script, RecordedPoses) and not script.visible_at(t_s):
            visible = False
        gain = 1.0 + cfg.lighting_drift * math.sin(
            2.0 * math.pi * t_s / cfg.lighting_period_s + light_phase
        )
        render = RenderConfig(
            dictionary=cfg.dictionary,
            background=cfg.background,
            supersample=cfg.supersample,
            blur_sigma_px=cfg.blur_sigma_px,
            gain=gain,
            seed=render_seed,
        )
        try:
            img = render_marker(
                camera,
                cfg.marker_id,
                cfg.marker_length_m,
                rvec if visible else rotation_vector(FACING),
                tvec_m if visible else _OFF_SCREEN_TVEC_M,
                render,
            )
        except ValueError as e:
            raise InputError(f"frame {i} (t = {t_s:.3f} s): {e}", field="script") from None
        if cfg.noise_sigma > 0.0:
            noise = rng.standard_normal(size=img.shape, dtype=np.float32)
            img = np.clip(np.rint(img + noise * np.float32(cfg.noise_sigma)), 0, 255).astype(
                np.uint8
            )
        yield SynthMarkerFrame(i, t_s, img, rvec, tvec_m, visible)


@dataclass(frozen=True)
class MarkerSession:
    """What `write_marker_session` wrote.

    Attributes:
        images: the video file, or the folder of PNG images.
        camera: the camera calibration YAML.
        truth: the ground-truth JSON Lines file.
        frames: number of frames.
        visible_frames: frames that show the marker.
        codec: the video's fourcc, or "png" for a folder.
        bytes: total size of the images [bytes].
    """

    images: Path
    camera: Path
    truth: Path
    frames: int
    visible_frames: int
    codec: str
    bytes: int


def session_paths(out: str | Path) -> tuple[Path, Path, Path]:
    """(images, camera YAML, truth JSONL) of a session written to `out`."""
    out = Path(out)
    base = out.with_suffix("") if out.suffix.lower() in VIDEO_FOURCC else out
    return (
        out,
        base.with_name(base.name + "_camera.yaml"),
        base.with_name(base.name + "_truth.jsonl"),
    )


class _Writer:
    def write(self, image: npt.NDArray[np.uint8]) -> None: ...
    def close(self) -> None: ...


class _VideoWriter(_Writer):
    def __init__(self, path: Path, fourcc: str, rate_hz: float, size: tuple[int, int]) -> None:
        self.path = path
        # MJPG through OpenCV's built-in writer: the FFmpeg one ignores the quality.
        api = cv2.CAP_OPENCV_MJPEG if fourcc == "MJPG" else cv2.CAP_FFMPEG
        self._w = cv2.VideoWriter(
            str(path), api, cv2.VideoWriter.fourcc(*fourcc), float(rate_hz), size
        )
        if not self._w.isOpened():
            self._w.release()
            raise InputError(f"cannot write a {fourcc} video here", path=path)
        if fourcc == "MJPG":
            self._w.set(cv2.VIDEOWRITER_PROP_QUALITY, MJPG_QUALITY)

    def write(self, image: npt.NDArray[np.uint8]) -> None:
        self._w.write(image)

    def close(self) -> None:
        self._w.release()


class _FolderWriter(_Writer):
    def __init__(self, folder: Path) -> None:
        if folder.exists() and not folder.is_dir():
            raise InputError("exists and is not a folder", path=folder)
        folder.mkdir(exist_ok=True)
        if any(p.suffix.lower() in (".png", ".jpg", ".jpeg") for p in folder.iterdir()):
            raise InputError(
                "folder already holds images; give an empty or new folder", path=folder
            )
        self.folder = folder
        self.i = 0

    def write(self, image: npt.NDArray[np.uint8]) -> None:
        path = self.folder / f"{self.i:06d}.png"
        if not cv2.imwrite(str(path), image):
            raise InputError("cannot write image", path=path)
        self.i += 1


def write_marker_session(
    out: str | Path,
    script: Poses,
    config: MarkerSynthConfig | None = None,
    *,
    header_extra: Mapping[str, Any] | None = None,
) -> MarkerSession:
    """Render `script` and write the images, the camera and the ground truth.

    Args:
        out: a video file (`.mkv`: FFV1, lossless; `.avi`: MJPG, smaller, lossy) or a
            folder (PNG per frame; created if missing, must hold no images). The camera and truth files go
            beside it (see `session_paths`).
        script: the marker's motion.
        config: camera, marker and perturbations.
        header_extra: more keys for the truth file's header line.

    Raises:
        InputError: `out` has another suffix, its folder does not exist, or a file cannot
            be written; naming it.
    """
    cfg = config or MarkerSynthConfig()
    images, camera_path, truth_path = session_paths(out)
    if not images.parent.is_dir():
        raise InputError(f"folder {images.parent} does not exist", path=images)
    suffix = images.suffix.lower()
    fourcc = VIDEO_FOURCC.get(suffix)
    if suffix and fourcc is None:
        raise InputError(
            f"unknown suffix {images.suffix!r}: a video ({', '.join(sorted(VIDEO_FOURCC))}) "
            "or a folder (no suffix)",
            path=images,
        )
    camera = cfg.camera()
    writer: _Writer
    if fourcc is not None:
        writer = _VideoWriter(images, fourcc, cfg.rate_hz, camera.image_size)
    else:
        writer = _FolderWriter(images)
    save_camera(
        camera_path,
        camera,
        comment=f"synthetic camera of {images.name}: {cfg.width}x{cfg.height}, "
        f"hfov {cfg.hfov_deg:g} deg, no distortion",
    )
    n = cfg.frame_count(script)
    header = {
        "format": TRUTH_FORMAT,
        "version": TRUTH_VERSION,
        "images": images.name,
        "camera": camera_path.name,
        "codec": fourcc or "png",
        "frames": n,
        "script": script.name,
        "config": {k: v for k, v in asdict(cfg).items()},
        **dict(header_extra or {}),
    }
    visible = 0
    try:
        with truth_path.open("w", encoding="utf-8") as f:
            f.write(json.dumps(header) + "\n")
            for fr in synthesize_markers(script, cfg):
                writer.write(fr.image)
                visible += fr.visible
                line = {
                    "frame_index": fr.frame_index,
                    "t_s": fr.t_s,
                    "rvec": [float(v) for v in fr.rvec],
                    "tvec_m": [float(v) for v in fr.tvec_m],
                    "visible": fr.visible,
                }
                f.write(json.dumps(line) + "\n")
    finally:
        writer.close()
    size = (
        images.stat().st_size
        if fourcc is not None
        else sum(p.stat().st_size for p in images.glob("*.png"))
    )
    return MarkerSession(images, camera_path, truth_path, n, visible, fourcc or "png", size)


def read_truth(path: str | Path) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    """(header, per-frame lines) of a ground-truth file.

    Raises:
        InputError: missing file, bad JSON or not a truth file; naming the line.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError("no such ground-truth file", path=path)
    rows: list[dict[str, Any]] = []
    with path.open(encoding="utf-8") as f:
        for lineno, text in enumerate(f, 1):
            try:
                rows.append(json.loads(text))
            except json.JSONDecodeError as e:
                raise InputError(f"bad JSON: {e.msg}", path=path, line=lineno) from None
    if not rows or rows[0].get("format") != TRUTH_FORMAT:
        raise InputError(f"not a {TRUTH_FORMAT} file", path=path, line=1)
    return rows[0], rows[1:]


__all__ = [
    "ALL_COMMAND_MOVES",
    "BUILTIN_SCRIPTS",
    "MarkerPose",
    "MarkerScript",
    "MarkerSession",
    "MarkerSynthConfig",
    "Segment",
    "SynthMarkerFrame",
    "VIDEO_FOURCC",
    "all_commands_script",
    "minimum_jerk",
    "neutral_rvec",
    "read_truth",
    "session_paths",
    "synthesize_markers",
    "write_marker_session",
]
