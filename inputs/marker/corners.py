"""Recorded marker input (JSON Lines, format "marker-corners"): what the detector saw.

A video of the marker is about 0.5 MB a frame; what the pose needs of each image is far
less: each marker's four image corners. This format keeps those, with the camera model,
the marker's size and its dictionary in the header, and the reader re-runs the pose
(`estimate_pose`) and one `PoseTracker` over them, exactly as `MarkerDriver` does on
images: both drive `CornersObserver`. The format is described in
`inputs/marker/FORMAT.md`.

Reading streams the file line by line; a bad line becomes a `RejectedFrame` naming the
file, the line and the field, and reading goes on (as for "hand-frames").
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import numpy.typing as npt

from inputs.errors import InputError
from inputs.frames import MarkerFrame, MarkerObservation, RejectedFrame, SessionHeader
from inputs.header import decode_header
from inputs.jsonl import (
    DEFAULT_MAX_GAP_S,
    BadField,
    JsonlFileDriver,
    JsonlWriter,
    LineParse,
    LineParser,
    check_header_extra,
    check_later,
    check_max_gap_s,
    check_session_header,
    check_ts,
    json_kind,
    register_file_driver,
)
from inputs.marker.camera import VALID_DIST_COEFF_COUNTS, CameraModel
from inputs.marker.detect import get_dictionary
from inputs.marker.pose import PoseTracker, estimate_pose

FORMAT = "marker-corners"
VERSION = 1
UNITS = "px"
STREAM = "marker"
# Decimal places the writer keeps of each corner coordinate [px] (0.001 px).
DECIMALS = 3
_FIXED_KEYS = ("format", "version", "units", "source")
_HEADER_KEYS = (*_FIXED_KEYS, "camera", "marker_length_m", "dictionary", "rate_hz")
_CAMERA_KEYS = ("camera_matrix", "distortion_coefficients", "image_width", "image_height")
_NUM_TYPES = (int, float)

Corners = npt.NDArray[np.float64]  # (4, 2) [px]
Detection = tuple[int, Corners]  # (marker id, corners)


# --- observing: corners -> poses -> MarkerFrame ---------------------------------------


class CornersRejected(ValueError):
    """One detection's corners give no usable pose.

    Attributes:
        marker_id: the detection's marker id.
        reason: why, in words.
    """

    def __init__(self, marker_id: int, reason: str) -> None:
        super().__init__(f"marker {marker_id}: {reason}")
        self.marker_id = marker_id
        self.reason = reason


class CornersObserver:
    """Detected corners -> a `MarkerFrame`: both IPPE poses, the tracker's choice.

    The one place where the marker input turns corners into poses: `MarkerDriver` calls
    it on what its detector finds in an image, `MarkerCornersDriver` on what a recording
    says the detector found, so the two give the same frames for the same corners.

    Args:
        camera: intrinsics and distortion.
        marker_length_m: side of the marker's black square [m].
        marker_id: report only this marker; None reports all.
        tracker: the pose tracker (default: a new `PoseTracker()`); it holds the marker's
            last accepted pose, so one observer serves one stream of frames.
    """

    def __init__(
        self,
        camera: CameraModel,
        marker_length_m: float,
        marker_id: int | None = None,
        tracker: PoseTracker | None = None,
    ) -> None:
        self.camera = camera
        self.marker_length_m = marker_length_m
        self.marker_id = marker_id
        self.tracker = tracker if tracker is not None else PoseTracker()

    def observe(
        self,
        frame_id: int,
        timestamp_us: int,
        detections: Iterable[tuple[int, npt.ArrayLike]],
        source: str = "",
        image_size: tuple[int, int] | None = None,
        *,
        tracker: PoseTracker | None = None,
    ) -> MarkerFrame:
        """One image's detections -> its `MarkerFrame`.

        Every pose is estimated before the tracker sees any, so a detection that is
        rejected leaves the tracker as it was.

        Args:
            frame_id: index of the image in its source.
            timestamp_us: time of the image [us].
            detections: (id, (4, 2) corners [px], TL, TR, BR, BL) per marker, in the
                order they are to be reported (the detector's: ascending id).
            source: where the image came from, for messages.
            image_size: (width, height) of the image [px] (default: the camera's).
            tracker: use this tracker instead of the observer's own, for this frame.

        Raises:
            CornersRejected: a detection's corners are not (4, 2) finite numbers, or give
                no finite pose in front of the camera (a degenerate quadrilateral).
        """
        kept: list[tuple[int, Corners]] = []
        for mid, corners in detections:
            if self.marker_id is None or mid == self.marker_id:
                kept.append((mid, np.asarray(corners, dtype=np.float64)))
        poses = []
        for mid, corners in kept:
            try:
                best, alt = estimate_pose(corners, self.marker_length_m, self.camera)
            except ValueError as e:
                raise CornersRejected(mid, str(e)) from None
            if not (
                np.isfinite(best.rvec).all()
                and np.isfinite(best.tvec_m).all()
                and np.isfinite(alt.rvec).all()
                and np.isfinite(alt.tvec_m).all()
                and math.isfinite(best.reprojection_error_px)
            ):
                raise CornersRejected(mid, "no pose for these corners (a degenerate quadrilateral)")
            if not best.tvec_m[2] > 0.0:
                raise CornersRejected(mid, "the pose for these corners lies behind the camera")
            poses.append((best, alt))
        tracker = tracker if tracker is not None else self.tracker
        markers = []
        for (mid, corners), (best, alt) in zip(kept, poses, strict=True):
            t = tracker.update(mid, best, alt, timestamp_us)
            markers.append(
                MarkerObservation(
                    id=mid,
                    corners_px=corners,
                    rvec=t.chosen.rvec,
                    tvec_m=t.chosen.tvec_m,
                    reprojection_error_px=t.chosen.reprojection_error_px,
                    rvec_alt=t.other.rvec,
                    tvec_alt_m=t.other.tvec_m,
                    reprojection_error_alt_px=t.other.reprojection_error_px,
                    ambiguous=t.ambiguous,
                )
            )
        w, h = image_size if image_size is not None else self.camera.image_size
        return MarkerFrame(
            frame_id=frame_id,
            timestamp_us=timestamp_us,
            markers=tuple(markers),
            source=source,
            image_width_px=int(w),
            image_height_px=int(h),
        )


# --- header ---------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class CornersHeader:
    """Line 1 of a marker-corners file, checked.

    Attributes:
        header: format, version, units, source, and the keys this format does not know
            in `extra` (e.g. "target").
        camera: the camera model the corners were seen with.
        marker_length_m: side of the marker's black square [m].
        dictionary: the ArUco dictionary's name.
        rate_hz: the nominal frame rate [Hz], when the header gives one.
    """

    header: SessionHeader
    camera: CameraModel
    marker_length_m: float
    dictionary: str
    rate_hz: float | None = None


def _finite(v: Any) -> float | None:
    """`v` as a float if it is a finite JSON number (not a boolean), else None."""
    if type(v) not in _NUM_TYPES:
        return None
    try:
        x = float(v)
    except OverflowError:
        return None
    return x if math.isfinite(x) else None


def _positive(v: Any) -> float | None:
    x = _finite(v)
    return x if x is not None and x > 0.0 else None


def camera_to_json(camera: CameraModel) -> dict[str, Any]:
    """The header's "camera" object: the camera model at full float64 precision."""
    return {
        "camera_matrix": np.asarray(camera.camera_matrix, dtype=np.float64).tolist(),
        "distortion_coefficients": np.asarray(camera.dist_coeffs, dtype=np.float64).tolist(),
        "image_width": int(camera.image_width),
        "image_height": int(camera.image_height),
    }


def camera_from_json(obj: Any, path: str | Path, prefix: str = "camera") -> CameraModel:
    """A `CameraModel` from the header's "camera" object.

    Args:
        obj: the decoded object.
        path: the file, for error messages.
        prefix: the object's field path (e.g. "streams.marker.camera").

    Raises:
        InputError: with `line=1` and the field at fault (e.g. "camera.camera_matrix").
    """

    def bad(reason: str, key: str | None = None) -> InputError:
        return InputError(reason, path=path, line=1, field=f"{prefix}.{key}" if key else prefix)

    if type(obj) is not dict:
        raise bad(f"expected an object {{{', '.join(_CAMERA_KEYS)}}}, got {json_kind(obj)}")
    for key in _CAMERA_KEYS:
        if key not in obj:
            raise bad("missing", key)
    k = obj["camera_matrix"]
    if type(k) is not list or len(k) != 3 or any(type(r) is not list or len(r) != 3 for r in k):
        raise bad("expected a 3x3 matrix (a list of 3 rows of 3 numbers) [px]", "camera_matrix")
    k_rows = [[_finite(x) for x in row] for row in k]
    if any(x is None for row in k_rows for x in row):
        raise bad("expected finite numbers (NaN and infinity are not accepted)", "camera_matrix")
    d = obj["distortion_coefficients"]
    counts = ", ".join(map(str, VALID_DIST_COEFF_COUNTS))
    if type(d) is not list or len(d) not in VALID_DIST_COEFF_COUNTS:
        got = f"{len(d)} values" if type(d) is list else json_kind(d)
        raise bad(f"expected a list of {counts} numbers, got {got}", "distortion_coefficients")
    d_vals = [_finite(x) for x in d]
    if any(x is None for x in d_vals):
        raise bad(
            "expected finite numbers (NaN and infinity are not accepted)", "distortion_coefficients"
        )
    size = []
    for key in ("image_width", "image_height"):
        v = obj[key]
        if type(v) is not int or v <= 0:
            raise bad(f"expected a positive integer [px], got {json_kind(v)}", key)
        size.append(v)
    try:
        return CameraModel(np.array(k_rows, dtype=np.float64), np.array(d_vals), size[0], size[1])
    except InputError as e:
        key = {"dist_coeffs": "distortion_coefficients"}.get(e.field or "", e.field)
        raise bad(e.reason, key) from None


def corners_header_from_json(
    header: dict[str, Any], path: str | Path, prefix: str = ""
) -> CornersHeader:
    """Check a decoded marker-corners header object (line 1, or a stream of a multi-stream file).

    Args:
        header: the decoded JSON object.
        path: the file, for error messages.
        prefix: prepended to the field names in errors (e.g. "streams.marker.").

    Raises:
        InputError: with `line=1` and the field at fault (`prefix` + key).
    """

    def bad(reason: str, field: str) -> InputError:
        return InputError(reason, path=path, line=1, field=prefix + field)

    session = check_session_header(
        header, path, fmt=FORMAT, version=VERSION, units=UNITS, keys=_HEADER_KEYS, prefix=prefix
    )
    if "camera" not in header:
        raise bad("missing; the header holds the camera model the corners were seen with", "camera")
    camera = camera_from_json(header["camera"], path, prefix + "camera")
    if "marker_length_m" not in header:
        raise bad("missing; the side of the marker's black square [m]", "marker_length_m")
    length_m = _positive(header["marker_length_m"])
    if length_m is None:
        got = header["marker_length_m"]
        raise bad(
            f"expected a finite number > 0 [m], got {json_kind(got)} {got!r}", "marker_length_m"
        )
    dictionary = header.get("dictionary")
    if not isinstance(dictionary, str):
        raise bad(f"expected an ArUco dictionary name, got {json_kind(dictionary)}", "dictionary")
    try:
        get_dictionary(dictionary)
    except InputError as e:
        raise bad(e.reason, "dictionary") from None
    rate_hz = None
    if "rate_hz" in header:
        rate_hz = _positive(header["rate_hz"])
        if rate_hz is None:
            raise bad(f"expected a finite number > 0 [Hz], got {header['rate_hz']!r}", "rate_hz")
    return CornersHeader(session, camera, length_m, dictionary, rate_hz)


def parse_corners_header(raw: bytes, path: Path) -> CornersHeader:
    """Check line 1 of a marker-corners file (its bytes).

    Raises:
        InputError: with `line=1` and the field at fault.
    """
    return corners_header_from_json(decode_header(raw, path, expected=FORMAT), path)


def corners_header_json(
    camera: CameraModel,
    marker_length_m: float,
    dictionary: str = "DICT_4X4_50",
    source: str = "",
    header_extra: dict[str, Any] | None = None,
    rate_hz: float | None = None,
    path: str | Path | None = None,
) -> dict[str, Any]:
    """The header object of a marker-corners file (what `MarkerCornersWriter` writes).

    Args:
        camera: the camera model.
        marker_length_m: side of the marker's black square [m].
        dictionary: the ArUco dictionary's name.
        source: what produced the corners (a video's name, "camera:0", "synthetic").
        header_extra: more keys (e.g. "target", "generator"), written last.
        rate_hz: the nominal frame rate [Hz], or None to leave it out.
        path: the file, for error messages.

    Raises:
        InputError: a value this format's reader would refuse, or `header_extra` setting
            one of this format's own keys (naming the field).
    """
    extra = check_header_extra(header_extra, _HEADER_KEYS, path)
    header: dict[str, Any] = {
        "format": FORMAT,
        "version": VERSION,
        "units": UNITS,
        "source": source,
        "camera": camera_to_json(camera),
        "marker_length_m": float(marker_length_m),
        "dictionary": dictionary,
    }
    if rate_hz is not None:
        header["rate_hz"] = float(rate_hz)
    header.update(extra)
    corners_header_from_json(header, path or "<header>")
    return header


# --- frame lines ----------------------------------------------------------------------


class CornersFrame(NamedTuple):
    """One frame line, checked, before any pose: what the detector saw in one image.

    Attributes:
        frame_id: index of the image in its source.
        timestamp_us: time of the image [us].
        detections: (id, (4, 2) corners [px]) per marker, in ascending id order.
        line: the line number in its file.
    """

    frame_id: int
    timestamp_us: int
    detections: tuple[Detection, ...]
    line: int = 0


def _corners(v: Any, field: str) -> Corners:
    if type(v) is not list:
        raise BadField(
            field, f"expected a list of 4 corners [[x, y], ...] [px], got {json_kind(v)}"
        )
    if len(v) != 4:
        raise BadField(
            field,
            f"expected 4 corners (top-left, top-right, bottom-right, bottom-left), got {len(v)}",
        )
    out = []
    for j, c in enumerate(v):
        cf = f"{field}[{j}]"
        if type(c) is not list or len(c) != 2:
            got = f"{len(c)} numbers" if type(c) is list else json_kind(c)
            raise BadField(cf, f"expected [x, y] [px], got {got}")
        for x in c:
            if type(x) not in _NUM_TYPES:
                raise BadField(cf, f"expected a number, got {json_kind(x)}")
            if _finite(x) is None:
                what = "out of range" if type(x) is int else f"not finite: {x!r}"
                raise BadField(cf, f"{what} (NaN and infinity are not accepted)")
        out.append(c)
    arr = np.array(out, dtype=np.float64)
    arr.setflags(write=False)
    return arr


def _read_frame(obj: Any, line: int, last_ts: int | None, max_gap_s: float) -> CornersFrame:
    """A checked `CornersFrame` from a decoded line, or BadField naming the first fault."""
    if type(obj) is not dict:
        raise BadField(None, f"expected a JSON object per line, got {json_kind(obj)}")
    for key in ("frame_id", "timestamp_us", "markers"):
        if key not in obj:
            raise BadField(key, "missing")
    fid = obj["frame_id"]
    if type(fid) is not int:
        raise BadField("frame_id", f"expected an integer, got {json_kind(fid)}")
    ts = obj["timestamp_us"]
    if type(ts) is not int:
        raise BadField("timestamp_us", f"expected an integer [us], got {json_kind(ts)}")
    check_ts(ts, last_ts, max_gap_s)
    markers = obj["markers"]
    if type(markers) is not list:
        raise BadField("markers", f"expected a list of markers, got {json_kind(markers)}")
    detections: list[Detection] = []
    for i, m in enumerate(markers):
        mp = f"markers[{i}]"
        if type(m) is not dict:
            raise BadField(mp, f"expected an object {{id, corners_px}}, got {json_kind(m)}")
        for key in ("id", "corners_px"):
            if key not in m:
                raise BadField(f"{mp}.{key}", "missing")
        mid = m["id"]
        if type(mid) is not int or mid < 0:
            raise BadField(f"{mp}.id", f"expected an integer >= 0, got {json_kind(mid)} {mid!r}")
        if detections and mid <= detections[-1][0]:
            if mid == detections[-1][0]:
                raise BadField(f"{mp}.id", f"a second marker with id {mid} in one frame")
            raise BadField(
                f"{mp}.id",
                f"{mid} after {detections[-1][0]}; markers are listed in ascending id order",
            )
        detections.append((mid, _corners(m["corners_px"], f"{mp}.corners_px")))
    return CornersFrame(fid, ts, tuple(detections), line)


def corners_frame_from_json(
    obj: Any,
    line: int = 0,
    last_timestamp_us: int | None = None,
    max_gap_s: float = DEFAULT_MAX_GAP_S,
) -> CornersFrame:
    """A `CornersFrame` from one decoded frame line (the inverse of `corners_frame_to_json`).

    Args:
        obj: the decoded JSON object.
        line: the line number to record.
        last_timestamp_us: the last accepted frame's time; this frame must be later, by
            at most `max_gap_s`.
        max_gap_s: largest forward jump of the time after `last_timestamp_us` [s].

    Raises:
        InputError: naming the first offending field (e.g. "markers[1].corners_px[2]").
    """
    try:
        return _read_frame(obj, line, last_timestamp_us, max_gap_s)
    except BadField as bad:
        raise InputError(bad.reason, line=line or None, field=bad.field) from None


def corners_frame_to_json(frame: MarkerFrame, decimals: int = DECIMALS) -> dict[str, Any]:
    """The JSON object of one frame: its markers' ids and corners, rounded to `decimals`.

    `corners_frame_from_json(corners_frame_to_json(f))` gives each marker's corners as
    `np.round(corners_px, decimals)`, and writing that again gives the same text.
    """
    return {
        "frame_id": int(frame.frame_id),
        "timestamp_us": int(frame.timestamp_us),
        "markers": [
            {
                "id": int(m.id),
                "corners_px": np.round(
                    np.asarray(m.corners_px, dtype=np.float64).reshape(4, 2), decimals
                ).tolist(),
            }
            for m in frame.markers
        ],
    }


class CornersLineParser(LineParser[MarkerFrame]):
    """Parses the frame lines of one marker-corners stream in file order.

    Each line is checked (`corners_frame_from_json`'s rules), then observed by one
    `CornersObserver` (pose and tracker). A bad line gives a `RejectedFrame` (stream
    "marker"), never an exception, and leaves the tracker and the last accepted time as
    they were.

    Args:
        path: the file, named in rejections and as each frame's `source`.
        observer: turns the corners into poses; holds the tracker.
        max_gap_s: largest forward jump of `timestamp_us` after the last accepted frame [s].
        field_prefix: prepended to the field named in a rejection (e.g. "frame.").

    Attributes:
        last_timestamp_us: the time of the last accepted frame [us], or None.
    """

    stream = STREAM

    def __init__(
        self,
        path: str | Path,
        observer: CornersObserver,
        max_gap_s: float = DEFAULT_MAX_GAP_S,
        *,
        field_prefix: str = "",
    ) -> None:
        super().__init__(path, max_gap_s, field_prefix=field_prefix)
        self.observer = observer

    def read_obj(self, obj: Any, line: int) -> CornersFrame | RejectedFrame:
        """Check a decoded line (no pose yet, nothing changes): its corners or its rejection."""
        try:
            return _read_frame(obj, line, self.last_timestamp_us, self.max_gap_s)
        except BadField as bad:
            return self.reject_bad(obj, line, bad)

    def observe(self, frame: CornersFrame) -> MarkerFrame | RejectedFrame:
        """Poses for a checked frame; it becomes the last accepted frame unless rejected."""
        try:
            out = self.observer.observe(
                frame.frame_id, frame.timestamp_us, frame.detections, self.path
            )
        except CornersRejected as e:
            index = [d[0] for d in frame.detections].index(e.marker_id)
            return self.reject(
                frame.line,
                f"markers[{index}].corners_px",
                f"marker {e.marker_id}: {e.reason}",
                self.last_timestamp_us,
                frame.frame_id,
            )
        self.last_timestamp_us = frame.timestamp_us
        return out

    def parse_obj(self, obj: Any, line: int) -> MarkerFrame | RejectedFrame:
        """A decoded frame object -> its frame or its rejection."""
        checked = self.read_obj(obj, line)
        if isinstance(checked, RejectedFrame):
            return checked
        return self.observe(checked)


# --- the driver -----------------------------------------------------------------------


def check_marker_id(marker_id: Any) -> None:
    """A reader configuration's `marker_id`: an integer >= 0, or None (every marker).

    Raises:
        InputError: it is neither (field "marker_id").
    """
    mid = marker_id
    if mid is not None and (isinstance(mid, bool) or not isinstance(mid, int) or mid < 0):
        raise InputError(f"must be an integer >= 0 or None, got {mid!r}", field="marker_id")


@dataclass(frozen=True)
class MarkerCornersConfig:
    """Configuration of `MarkerCornersDriver`.

    Attributes:
        path: the file (JSON Lines, header format "marker-corners").
        marker_id: report only this marker; None reports all.
        max_gap_s: largest forward jump of `timestamp_us` after the last accepted frame
            [s]; `math.inf` turns the check off.

    Raises:
        InputError: a value out of range, naming the field.
    """

    path: Path
    marker_id: int | None = None
    max_gap_s: float = DEFAULT_MAX_GAP_S

    def __post_init__(self) -> None:
        object.__setattr__(self, "path", Path(self.path))
        check_max_gap_s(self.max_gap_s)
        check_marker_id(self.marker_id)


class MarkerCornersDriver(JsonlFileDriver[CornersHeader]):
    """Replays a marker-corners recording: poses re-run from the recorded corners.

    Frames are those `MarkerDriver` gives for the images the corners were detected in
    (same `CornersObserver`, one `PoseTracker` per `frames` call), with `source` = the
    file's path and the image size of the header's camera.

    Args:
        config: which file.
        tracker: the pose tracker (default: a new `PoseTracker()` per `frames` call).

    Attributes:
        header: the session header, once `open` has run.
        camera: the header's camera model, once `open` has run.
        marker_length_m: the header's marker size [m], once `open` has run.
        dictionary: the header's dictionary name, once `open` has run.
        rate_hz: the header's frame rate [Hz], or None.
    """

    kind = "marker-corners"

    def __init__(self, config: MarkerCornersConfig, *, tracker: PoseTracker | None = None) -> None:
        super().__init__(config.path)
        self.config = config
        self._tracker = tracker
        self.header: SessionHeader | None = None
        self.camera: CameraModel | None = None
        self.marker_length_m: float | None = None
        self.dictionary: str | None = None
        self.rate_hz: float | None = None

    @property
    def streams(self) -> tuple[str, ...]:
        return (STREAM,)

    def _parse_header(self, raw: bytes) -> CornersHeader:
        return parse_corners_header(raw, self.config.path)

    def _set_header(self, parsed: CornersHeader) -> None:
        super()._set_header(parsed)
        self.header = parsed.header
        self.camera = parsed.camera
        self.marker_length_m = parsed.marker_length_m
        self.dictionary = parsed.dictionary
        self.rate_hz = parsed.rate_hz

    def _line_parser(self, parsed: CornersHeader) -> LineParse:
        # A fresh tracker per pass, unless one was given.
        tracker = self._tracker if self._tracker is not None else PoseTracker()
        observer = CornersObserver(
            parsed.camera, parsed.marker_length_m, self.config.marker_id, tracker
        )
        return CornersLineParser(self.config.path, observer, self.config.max_gap_s).parse_line


# --- writing --------------------------------------------------------------------------


def check_marker_frame(frame: MarkerFrame, path: Path, last_timestamp_us: int | None) -> None:
    """What a writer checks of a frame before writing it (so the reader will accept it).

    Raises:
        InputError: the frame is not later than `last_timestamp_us`, or two of its markers
            share an id (field "timestamp_us" / "markers").
    """
    check_later(frame.timestamp_us, last_timestamp_us, path)
    ids = [m.id for m in frame.markers]
    if len(set(ids)) != len(ids):
        raise InputError(
            f"frame {frame.frame_id}: two markers with one id ({sorted(ids)})",
            path=path,
            field="markers",
        )


class MarkerCornersWriter(JsonlWriter[MarkerFrame]):
    """Writes a marker-corners file: the header on entry, then one line per `write`.

    Args:
        path: the file to (over)write.
        camera: the camera model the corners are seen with.
        marker_length_m: side of the marker's black square [m].
        dictionary: the ArUco dictionary's name.
        source: the header's "source" (what produced the frames).
        header_extra: more header keys (e.g. "target", "generator").
        rate_hz: the nominal frame rate [Hz], or None.

    Raises:
        InputError: a header value the reader would refuse (naming the field).

    Example:
        with MarkerCornersWriter(tmp / "m.jsonl", camera, 0.05, source="take.mkv") as w:
            for frame in frames:
                w.write(frame)
    """

    def __init__(
        self,
        path: str | Path,
        camera: CameraModel,
        marker_length_m: float,
        dictionary: str = "DICT_4X4_50",
        source: str = "",
        header_extra: dict[str, Any] | None = None,
        rate_hz: float | None = None,
    ) -> None:
        path = Path(path)
        header = corners_header_json(
            camera, marker_length_m, dictionary, source, header_extra, rate_hz, path
        )
        super().__init__(path, header)
        self._last_ts: int | None = None

    def write(self, frame: MarkerFrame) -> None:
        """Append one frame (its markers' ids and corners).

        Raises:
            InputError: the frame is not later than the previous one, two markers share an
                id, or a corner is not finite.
        """
        self.open()
        check_marker_frame(frame, self.path, self._last_ts)
        self._write_line(self._encode(frame.frame_id, lambda: corners_frame_to_json(frame)))
        self._last_ts = frame.timestamp_us


# --- registration ---------------------------------------------------------------------


register_file_driver(
    "marker-corners",
    MarkerCornersConfig,
    MarkerCornersDriver,
    FORMAT,
    "replay recorded marker corners (poses re-run): --input marker-corners:FILE.jsonl",
)
