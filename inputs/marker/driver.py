"""ArUco marker input: images from a video file, an image folder or a live camera ->
`MarkerFrame`s with each marker's pose; registered as input kind "marker".

    --input marker:SOURCE[,camera=CALIB.yaml][,length_m=0.05][,dictionary=DICT_4X4_50][,id=3]
                         [,record=OUT.jsonl]

SOURCE is a camera index ("0"), a video file, or a folder of *.png / *.jpg images (read
in sorted name order). Options after SOURCE are comma-separated `key=value` pairs, so a
SOURCE path may not contain a comma. `record=OUT.jsonl` writes what the detector saw as
a "marker-corners" file (`inputs.marker.corners`) while the driver runs; replaying it
gives the same frames without the images.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import numpy.typing as npt

from inputs.driver import Driver
from inputs.errors import InputError
from inputs.frames import Frame, MarkerFrame, RejectedFrame
from inputs.marker.camera import CameraModel, load_camera
from inputs.marker.corners import STREAM, CornersObserver, CornersRejected, MarkerCornersWriter
from inputs.marker.detect import MarkerDetector, Refine, get_dictionary
from inputs.marker.pose import PoseTracker
from inputs.registry import DriverEntry, register

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg")
DEFAULT_MARKER_LENGTH_M = 0.05
DEFAULT_FOLDER_RATE_HZ = 30.0


@dataclass(frozen=True)
class MarkerSourceConfig:
    """Configuration of `MarkerDriver`.

    Attributes:
        source: a camera index ("0"), a video file, or a folder of images.
        camera_path: the camera calibration (OpenCV FileStorage YAML, see
            `inputs.marker.camera`); required to open the driver.
        marker_length_m: side of the marker's black square [m].
        dictionary: predefined ArUco dictionary name.
        marker_id: report only this marker; None reports all markers of the dictionary.
        folder_rate_hz: frame rate given to an image folder (timestamp = index / rate) [Hz];
            also used for a video whose file gives no frame rate.
        refine: corner refinement ("subpix" unless measuring).
        record_path: write the frames' markers (ids and image corners) to this
            "marker-corners" file while `frames` runs (None: do not record).

    Raises:
        InputError: a value out of range or an unknown dictionary, naming the field.
    """

    source: str
    camera_path: Path | None = None
    marker_length_m: float = DEFAULT_MARKER_LENGTH_M
    dictionary: str = "DICT_4X4_50"
    marker_id: int | None = None
    folder_rate_hz: float = DEFAULT_FOLDER_RATE_HZ
    refine: Refine = "subpix"
    record_path: Path | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "source", str(self.source))
        if not self.source:
            raise InputError("marker source is empty", field="source")
        if self.camera_path is not None:
            object.__setattr__(self, "camera_path", Path(self.camera_path))
        if self.record_path is not None:
            object.__setattr__(self, "record_path", Path(self.record_path))
        for name in ("marker_length_m", "folder_rate_hz"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float) or not (0.0 < v < math.inf):
                raise InputError(f"must be a finite number > 0, got {v!r}", field=name)
        mid = self.marker_id
        if mid is not None and (isinstance(mid, bool) or not isinstance(mid, int) or mid < 0):
            raise InputError(f"must be an integer >= 0 or None, got {mid!r}", field="marker_id")
        get_dictionary(self.dictionary)  # raises naming the valid dictionaries


class _Source:
    """Images with their times: (frame_id, timestamp_us, name, image or None)."""

    def open(self) -> None: ...
    def close(self) -> None: ...
    def images(self) -> Iterator[tuple[int, int, str, npt.NDArray[np.uint8] | None]]:
        raise NotImplementedError


class _Folder(_Source):
    def __init__(self, folder: Path, rate_hz: float) -> None:
        self.folder = folder
        self.rate_hz = rate_hz
        self.files: list[Path] = []

    def open(self) -> None:
        self.files = sorted(
            p for p in self.folder.iterdir() if p.is_file() and p.suffix.lower() in IMAGE_SUFFIXES
        )
        if not self.files:
            raise InputError(
                f"no images ({', '.join('*' + s for s in IMAGE_SUFFIXES)}) in folder",
                path=self.folder,
            )

    def images(self) -> Iterator[tuple[int, int, str, npt.NDArray[np.uint8] | None]]:
        for i, p in enumerate(self.files):
            raw = cv2.imread(str(p), cv2.IMREAD_COLOR)
            img = None if raw is None else np.asarray(raw, dtype=np.uint8)
            yield i, round(i * 1e6 / self.rate_hz), str(p), img


class _Capture(_Source):
    """A video file (times from its frame rate) or a camera (times from `clock`)."""

    def __init__(
        self,
        target: str | int,
        name: str,
        fallback_rate_hz: float,
        clock: Callable[[], float] | None,
    ) -> None:
        self.target = target
        self.name = name
        self.fallback_rate_hz = fallback_rate_hz
        self.clock = clock  # None: a file, timed by its frame index
        self._cap: Any = None

    def open(self) -> None:
        if self._cap is not None:
            return
        cap = cv2.VideoCapture(self.target)
        if not cap.isOpened():
            cap.release()
            what = "camera" if isinstance(self.target, int) else "video file"
            raise InputError(f"cannot open {what}", path=self.name)
        self._cap = cap

    def close(self) -> None:
        if self._cap is not None:
            self._cap.release()
            self._cap = None

    def images(self) -> Iterator[tuple[int, int, str, npt.NDArray[np.uint8] | None]]:
        cap = self._cap
        fps = float(cap.get(cv2.CAP_PROP_FPS) or 0.0)
        if not (0.0 < fps < math.inf):
            fps = self.fallback_rate_hz
        t0 = self.clock() if self.clock is not None else 0.0
        i = 0
        while True:
            ok, img = cap.read()
            if not ok:
                if i == 0 and self.clock is None:
                    raise InputError("cannot read any frame from video file", path=self.name)
                return
            if self.clock is not None:
                ts = round((self.clock() - t0) * 1e6)
            else:
                ts = round(i * 1e6 / fps)
            yield i, ts, self.name, np.asarray(img, dtype=np.uint8)
            i += 1


class MarkerDriver(Driver):
    """Detects ArUco markers in a video, an image folder or a camera, and yields their poses.

    Each image becomes one `MarkerFrame` (possibly with no markers); an image file that
    cannot be read becomes a `RejectedFrame` naming it (as does an image whose marker
    corners give no pose at all). Poses are chosen between IPPE's two solutions by a
    `PoseTracker` (see there: an ambiguous or flipped pose is reported with
    `ambiguous=True`); corners become poses in `CornersObserver`, which
    `MarkerCornersDriver` shares, so a recording of the corners (`record_path`) replays
    to the same frames.

    Args:
        config: source, calibration, marker.
        camera: a camera model to use instead of loading `config.camera_path`.
        clock: monotonic clock for a live camera [s] (default `time.monotonic`).
        tracker: the pose tracker (default: a `PoseTracker()` per `frames` call).
    """

    kind = "marker"

    def __init__(
        self,
        config: MarkerSourceConfig,
        *,
        camera: CameraModel | None = None,
        clock: Callable[[], float] = time.monotonic,
        tracker: PoseTracker | None = None,
    ) -> None:
        self.config = config
        self.camera = camera
        self._clock = clock
        self._tracker = tracker
        self.detector = MarkerDetector(config.dictionary, config.refine)
        self._source: _Source | None = None
        self._last_image: npt.NDArray[np.uint8] | None = None
        self._recorder: MarkerCornersWriter | None = None

    @property
    def last_image(self) -> npt.NDArray[np.uint8] | None:
        """The BGR image of the latest frame `frames` yielded, or None (read-only; for viewers)."""
        return self._last_image

    @property
    def streams(self) -> tuple[str, ...]:
        return (STREAM,)

    @property
    def description(self) -> str:
        return f"marker:{self.config.source}"

    def _make_source(self) -> _Source:
        src = self.config.source
        if src.strip().isdigit():
            return _Capture(int(src), f"camera:{int(src)}", self.config.folder_rate_hz, self._clock)
        path = Path(src)
        if path.is_dir():
            return _Folder(path, self.config.folder_rate_hz)
        if not path.is_file():
            raise InputError("no such video file, image folder or camera index", path=src)
        return _Capture(str(path), src, self.config.folder_rate_hz, None)

    def open(self) -> None:
        """Load the calibration and open the source.

        Raises:
            InputError: no or a bad calibration, a missing or unreadable video, an empty
                folder, or a camera that cannot be opened; naming it.
        """
        if self._source is not None:
            return
        if self.camera is None:
            if self.config.camera_path is None:
                raise InputError(
                    "marker input needs a camera calibration: --input marker:SOURCE,camera=FILE.yaml",
                    path=self.config.source,
                    field="camera_path",
                )
            self.camera = load_camera(self.config.camera_path)
        source = self._make_source()
        source.open()
        self._source = source

    def close(self) -> None:
        if self._source is not None:
            self._source.close()
            self._source = None
        if self._recorder is not None:
            self._recorder.close()
            self._recorder = None

    def _open_recorder(self, camera: CameraModel) -> MarkerCornersWriter | None:
        path = self.config.record_path
        if path is None:
            return None
        c = self.config
        writer = MarkerCornersWriter(
            path,
            camera,
            c.marker_length_m,
            c.dictionary,
            source=c.source,
            header_extra={"generator": "marker driver", "refine": c.refine},
        )
        writer.open()
        return writer

    def frames(self) -> Iterator[Frame]:
        """Frames in source order; calling it again starts the source again (and
        rewrites `config.record_path`, when it is set)."""
        self.close()
        self.open()
        source, camera = self._source, self.camera
        if source is None or camera is None:  # pragma: no cover - open() sets both or raises
            return
        tracker = self._tracker or PoseTracker()
        last_ts: int | None = None
        self._last_image = None
        recorder = self._recorder = self._open_recorder(camera)
        for fid, ts, name, img in source.images():
            if img is None:
                self._last_image = None
                yield RejectedFrame(name, 0, None, "cannot read image", last_ts, fid, STREAM)
                continue
            try:
                frame = self.observe(img, fid, ts, name, tracker)
            except CornersRejected as e:
                self._last_image = img
                yield RejectedFrame(name, 0, "corners_px", str(e), last_ts, fid, STREAM)
                continue
            last_ts = ts
            if recorder is not None:
                recorder.write(_first_of_each_id(frame))
            self._last_image = img
            yield frame
        if recorder is not None:
            recorder.close()

    def observe(
        self,
        image: npt.NDArray[np.uint8],
        frame_id: int,
        timestamp_us: int,
        source: str = "",
        tracker: PoseTracker | None = None,
    ) -> MarkerFrame:
        """One image -> its `MarkerFrame` (detection, both poses, the tracker's choice).

        Raises:
            CornersRejected: a detected marker's corners give no pose (see
                `CornersObserver.observe`).
        """
        camera = self.camera
        if camera is None:
            raise InputError("driver not opened: no camera model", path=self.config.source)
        observer = CornersObserver(
            camera,
            self.config.marker_length_m,
            self.config.marker_id,
            tracker or self._tracker or PoseTracker(),
        )
        h, w = image.shape[:2]
        return observer.observe(
            frame_id, timestamp_us, self.detector.detect(image), source, (int(w), int(h))
        )


def _first_of_each_id(frame: MarkerFrame) -> MarkerFrame:
    """`frame` with only the first observation of each marker id (the one
    `MarkerFrame.marker` returns): a recording lists each id once per frame."""
    ids = [m.id for m in frame.markers]
    if len(set(ids)) == len(ids):
        return frame
    seen: set[int] = set()
    kept = []
    for m in frame.markers:
        if m.id not in seen:
            seen.add(m.id)
            kept.append(m)
    return dataclasses.replace(frame, markers=tuple(kept))


# --- registration ---------------------------------------------------------------------

_OPTION_FIELDS = {
    "camera": "camera_path",
    "camera_path": "camera_path",
    "length_m": "marker_length_m",
    "marker_length_m": "marker_length_m",
    "dictionary": "dictionary",
    "dict": "dictionary",
    "id": "marker_id",
    "marker_id": "marker_id",
    "rate_hz": "folder_rate_hz",
    "refine": "refine",
    "record": "record_path",
    "record_path": "record_path",
}


def _from_arg(arg: str | None) -> MarkerSourceConfig:
    usage = (
        "--input marker:SOURCE[,camera=CALIB.yaml][,length_m=0.05][,dictionary=DICT_4X4_50]"
        "[,id=N][,record=OUT.jsonl]"
    )
    if not arg:
        raise InputError(f"marker needs a source: {usage}")
    source, *options = arg.split(",")
    kwargs: dict[str, Any] = {}
    for opt in options:
        key, sep, value = opt.partition("=")
        key = key.strip()
        if not sep or key not in _OPTION_FIELDS:
            raise InputError(
                f"bad marker option {opt!r}; options: {', '.join(sorted(_OPTION_FIELDS))}. {usage}",
                field=key or None,
            )
        field = _OPTION_FIELDS[key]
        value = value.strip()
        try:
            if field in ("marker_length_m", "folder_rate_hz"):
                kwargs[field] = float(value)
            elif field == "marker_id":
                kwargs[field] = None if value.lower() in ("", "none", "any") else int(value)
            elif field in ("camera_path", "record_path"):
                kwargs[field] = Path(value)
            else:
                kwargs[field] = value
        except ValueError:
            raise InputError(f"{key}={value!r} is not a number", field=field) from None
    return MarkerSourceConfig(source.strip(), **kwargs)


register(
    DriverEntry(
        kind="marker",
        config_cls=MarkerSourceConfig,
        driver_cls=MarkerDriver,
        from_arg=_from_arg,
        help="ArUco marker poses from a camera, video or image folder: "
        "--input marker:SOURCE,camera=CALIB.yaml[,length_m=0.05][,id=N][,record=OUT.jsonl]",
    )
)
