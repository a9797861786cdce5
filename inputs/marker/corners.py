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

import json
import math
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
from typing import IO, Any, NamedTuple

import numpy as np
import numpy.typing as npt

from inputs.driver import Driver
from inputs.errors import InputError
from inputs.frames import Frame, MarkerFrame, MarkerObservation, RejectedFrame, SessionHeader
from inputs.header import MAX_HEADER_BYTES, decode_header, open_session_file
from inputs.marker.camera import VALID_DIST_COEFF_COUNTS, CameraModel
from inputs.marker.detect import get_dictionary
from inputs.marker.pose import PoseTracker, estimate_pose
from inputs.registry import DriverEntry, register

FORMAT = "marker-corners"
VERSION = 1
UNITS = "px"
STREAM = "marker"
# Decimal places the writer keeps of each corner coordinate [px] (0.001 px).
DECIMALS = 3
# Largest forward jump of `timestamp_us` after the last accepted frame [s] (default).
DEFAULT_MAX_GAP_S = 600.0
# `timestamp_us` is a signed 64-bit integer [us].
_TS_MIN_US = -(1 << 63)
_TS_MAX_US = (1 << 63) - 1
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


def _kind(v: Any) -> str:
    if v is None:
        return "null"
    if isinstance(v, bool):
        return f"a boolean ({'true' if v else 'false'})"
    if isinstance(v, str):
        return f"a string ({v[:20]!r})"
    if isinstance(v, list):
        return f"a list of {len(v)}"
    if isinstance(v, dict):
        return "an object"
    return type(v).__name__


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
        raise bad(f"expected an object {{{', '.join(_CAMERA_KEYS)}}}, got {_kind(obj)}")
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
        got = f"{len(d)} values" if type(d) is list else _kind(d)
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
            raise bad(f"expected a positive integer [px], got {_kind(v)}", key)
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

    if "format" not in header:
        raise bad(f"header has no 'format'; expected {FORMAT!r}", "format")
    if header["format"] != FORMAT:
        raise bad(f"format is {header['format']!r}; this driver reads {FORMAT!r}", "format")
    version = header.get("version")
    if type(version) is not int or version != VERSION:
        raise bad(f"unsupported version {version!r}; this reader supports {VERSION}", "version")
    if header.get("units") != UNITS:
        raise bad(f"units are {header.get('units')!r}; expected {UNITS!r}", "units")
    source = header.get("source")
    if not isinstance(source, str):
        raise bad(f"'source' must be a string, got {_kind(source)}", "source")
    if "camera" not in header:
        raise bad("missing; the header holds the camera model the corners were seen with", "camera")
    camera = camera_from_json(header["camera"], path, prefix + "camera")
    if "marker_length_m" not in header:
        raise bad("missing; the side of the marker's black square [m]", "marker_length_m")
    length_m = _positive(header["marker_length_m"])
    if length_m is None:
        got = header["marker_length_m"]
        raise bad(f"expected a finite number > 0 [m], got {_kind(got)} {got!r}", "marker_length_m")
    dictionary = header.get("dictionary")
    if not isinstance(dictionary, str):
        raise bad(f"expected an ArUco dictionary name, got {_kind(dictionary)}", "dictionary")
    try:
        get_dictionary(dictionary)
    except InputError as e:
        raise bad(e.reason, "dictionary") from None
    rate_hz = None
    if "rate_hz" in header:
        rate_hz = _positive(header["rate_hz"])
        if rate_hz is None:
            raise bad(f"expected a finite number > 0 [Hz], got {header['rate_hz']!r}", "rate_hz")
    extra = {k: v for k, v in header.items() if k not in _HEADER_KEYS}
    return CornersHeader(
        SessionHeader(format=FORMAT, version=VERSION, units=UNITS, source=source, extra=extra),
        camera,
        length_m,
        dictionary,
        rate_hz,
    )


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
    extra = dict(header_extra or {})
    clash = sorted(set(extra) & set(_HEADER_KEYS))
    if clash:
        raise InputError(f"header_extra may not set {clash}", path=path, field=clash[0])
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


class _Bad(Exception):
    """One field of a line is wrong (internal; becomes a RejectedFrame)."""

    def __init__(self, field: str | None, reason: str) -> None:
        super().__init__(reason)
        self.field = field
        self.reason = reason


def _ts_fine(ts: int, last_ts: int | None, max_gap_s: float) -> bool:
    if not _TS_MIN_US <= ts <= _TS_MAX_US:
        return False
    return last_ts is None or 0 < ts - last_ts <= max_gap_s * 1e6


def _check_ts(ts: int, last_ts: int | None, max_gap_s: float) -> None:
    if not _TS_MIN_US <= ts <= _TS_MAX_US:
        raise _Bad("timestamp_us", "out of range; a time is a signed 64-bit integer [us]")
    if last_ts is None:
        return
    if ts <= last_ts:
        raise _Bad(
            "timestamp_us", f"{ts} does not increase (last accepted frame was at {last_ts} us)"
        )
    gap_us = ts - last_ts
    if gap_us > max_gap_s * 1e6:
        raise _Bad(
            "timestamp_us",
            f"{ts} jumps {gap_us / 1e6:.1f} s after the last accepted frame (at {last_ts} us);"
            f" the most allowed is max_gap_s = {max_gap_s:g} s",
        )


def _corners(v: Any, field: str) -> Corners:
    if type(v) is not list:
        raise _Bad(field, f"expected a list of 4 corners [[x, y], ...] [px], got {_kind(v)}")
    if len(v) != 4:
        raise _Bad(
            field,
            f"expected 4 corners (top-left, top-right, bottom-right, bottom-left), got {len(v)}",
        )
    out = []
    for j, c in enumerate(v):
        cf = f"{field}[{j}]"
        if type(c) is not list or len(c) != 2:
            got = f"{len(c)} numbers" if type(c) is list else _kind(c)
            raise _Bad(cf, f"expected [x, y] [px], got {got}")
        for x in c:
            if type(x) not in _NUM_TYPES:
                raise _Bad(cf, f"expected a number, got {_kind(x)}")
            if _finite(x) is None:
                what = "out of range" if type(x) is int else f"not finite: {x!r}"
                raise _Bad(cf, f"{what} (NaN and infinity are not accepted)")
        out.append(c)
    arr = np.array(out, dtype=np.float64)
    arr.setflags(write=False)
    return arr


def _read_frame(obj: Any, line: int, last_ts: int | None, max_gap_s: float) -> CornersFrame:
    """A checked `CornersFrame` from a decoded line, or _Bad naming the first fault."""
    if type(obj) is not dict:
        raise _Bad(None, f"expected a JSON object per line, got {_kind(obj)}")
    for key in ("frame_id", "timestamp_us", "markers"):
        if key not in obj:
            raise _Bad(key, "missing")
    fid = obj["frame_id"]
    if type(fid) is not int:
        raise _Bad("frame_id", f"expected an integer, got {_kind(fid)}")
    ts = obj["timestamp_us"]
    if type(ts) is not int:
        raise _Bad("timestamp_us", f"expected an integer [us], got {_kind(ts)}")
    _check_ts(ts, last_ts, max_gap_s)
    markers = obj["markers"]
    if type(markers) is not list:
        raise _Bad("markers", f"expected a list of markers, got {_kind(markers)}")
    detections: list[Detection] = []
    for i, m in enumerate(markers):
        mp = f"markers[{i}]"
        if type(m) is not dict:
            raise _Bad(mp, f"expected an object {{id, corners_px}}, got {_kind(m)}")
        for key in ("id", "corners_px"):
            if key not in m:
                raise _Bad(f"{mp}.{key}", "missing")
        mid = m["id"]
        if type(mid) is not int or mid < 0:
            raise _Bad(f"{mp}.id", f"expected an integer >= 0, got {_kind(mid)} {mid!r}")
        if detections and mid <= detections[-1][0]:
            if mid == detections[-1][0]:
                raise _Bad(f"{mp}.id", f"a second marker with id {mid} in one frame")
            raise _Bad(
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
    except _Bad as bad:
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


def _best_time(obj: Any, last_ts: int | None, max_gap_s: float) -> tuple[int | None, int | None]:
    """(timestamp_us, frame_id) to give a rejected line: its own time only if plausible."""
    if type(obj) is not dict:
        return last_ts, None
    ts = obj.get("timestamp_us")
    fid = obj.get("frame_id")
    fid = fid if type(fid) is int else None
    if type(ts) is int and _ts_fine(ts, last_ts, max_gap_s):
        return ts, fid
    return last_ts, fid


class CornersLineParser:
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
        self.path = str(path)
        self.observer = observer
        self.max_gap_s = max_gap_s
        self.field_prefix = field_prefix
        self.last_timestamp_us: int | None = None

    def reject(
        self,
        line: int,
        field: str | None,
        reason: str,
        timestamp_us: int | None,
        frame_id: int | None = None,
    ) -> RejectedFrame:
        """A `RejectedFrame` of this stream, its field under `field_prefix`."""
        prefix = self.field_prefix
        if prefix:
            field = prefix + field if field else prefix.rstrip(".")
        return RejectedFrame(self.path, line, field, reason, timestamp_us, frame_id, self.stream)

    def parse_line(self, raw: bytes, line: int) -> MarkerFrame | RejectedFrame | None:
        """One line's bytes -> its frame, its rejection, or None for a blank line."""
        try:
            text = raw.decode("utf-8")
        except UnicodeDecodeError as e:
            return self.reject(line, None, f"not UTF-8 text ({e.reason})", self.last_timestamp_us)
        if not text or text.isspace():
            return None
        try:
            obj = json.loads(text)
        except RecursionError:
            return self.reject(
                line, None, "not valid JSON: nested too deeply", self.last_timestamp_us
            )
        except ValueError as e:
            msg = getattr(e, "msg", str(e))
            col = getattr(e, "colno", None)
            where = f" at column {col}" if col is not None else ""
            return self.reject(line, None, f"not valid JSON: {msg}{where}", self.last_timestamp_us)
        return self.parse_obj(obj, line)

    def read_obj(self, obj: Any, line: int) -> CornersFrame | RejectedFrame:
        """Check a decoded line (no pose yet, nothing changes): its corners or its rejection."""
        last_ts = self.last_timestamp_us
        try:
            return _read_frame(obj, line, last_ts, self.max_gap_s)
        except _Bad as bad:
            ts, fid = _best_time(obj, last_ts, self.max_gap_s)
            return self.reject(line, bad.field, bad.reason, ts, fid)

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
        gap = self.max_gap_s
        if isinstance(gap, bool) or not isinstance(gap, int | float) or not gap > 0.0:
            raise InputError(
                f"max_gap_s must be a number of seconds > 0, got {gap!r}", field="max_gap_s"
            )
        mid = self.marker_id
        if mid is not None and (isinstance(mid, bool) or not isinstance(mid, int) or mid < 0):
            raise InputError(f"must be an integer >= 0 or None, got {mid!r}", field="marker_id")


class MarkerCornersDriver(Driver):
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
        self.config = config
        self._tracker = tracker
        self.header: SessionHeader | None = None
        self.camera: CameraModel | None = None
        self.marker_length_m: float | None = None
        self.dictionary: str | None = None
        self.rate_hz: float | None = None
        self._file: IO[bytes] | None = None
        self._started = False

    @property
    def streams(self) -> tuple[str, ...]:
        return (STREAM,)

    @property
    def description(self) -> str:
        return f"marker-corners:{self.config.path}"

    def open(self) -> None:
        """Open the file and check its header.

        Raises:
            InputError: the file is missing, a folder, unreadable, or not a marker-corners
                file (then with `line=1` and the header field at fault).
        """
        if self._file is not None:
            return
        path = self.config.path
        f = open_session_file(path)  # closed in close()
        try:
            h = parse_corners_header(f.readline(MAX_HEADER_BYTES), path)
        except BaseException:
            f.close()
            raise
        self.header = h.header
        self.camera = h.camera
        self.marker_length_m = h.marker_length_m
        self.dictionary = h.dictionary
        self.rate_hz = h.rate_hz
        self._file = f
        self._started = False

    def close(self) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None

    def frames(self) -> Iterator[Frame]:
        """Frames in file order; a bad line becomes a `RejectedFrame` and reading goes on.

        Calling it again starts again from the first frame, with a fresh tracker.
        """
        if self._started:
            self.close()
        self.open()
        self._started = True
        f, camera, length_m = self._file, self.camera, self.marker_length_m
        if f is None or camera is None or length_m is None:  # pragma: no cover - open() sets them
            return
        tracker = self._tracker if self._tracker is not None else PoseTracker()
        observer = CornersObserver(camera, length_m, self.config.marker_id, tracker)
        parse = CornersLineParser(self.config.path, observer, self.config.max_gap_s).parse_line
        lineno = 1
        for raw in f:
            lineno += 1
            frame = parse(raw, lineno)
            if frame is not None:
                yield frame


# --- writing --------------------------------------------------------------------------


def _dumps(obj: Any) -> str:
    return json.dumps(obj, separators=(",", ":"), allow_nan=False)


def create_session_file(path: Path) -> IO[str]:
    """Create (or truncate) a session file for writing UTF-8 text with `\\n` line ends.

    Raises:
        InputError: a folder, a missing folder, no permission; naming `path`.
    """
    try:
        return open(path, "w", encoding="utf-8", newline="\n")  # noqa: SIM115 - caller closes
    except IsADirectoryError:
        raise InputError("cannot write: is a folder", path=path) from None
    except FileNotFoundError:
        raise InputError(f"cannot write: folder {path.parent} does not exist", path=path) from None
    except OSError as e:
        raise InputError(f"cannot write: {e.strerror}", path=path) from None


def check_marker_frame(frame: MarkerFrame, path: Path, last_timestamp_us: int | None) -> None:
    """What a writer checks of a frame before writing it (so the reader will accept it).

    Raises:
        InputError: the frame is not later than `last_timestamp_us`, or two of its markers
            share an id (field "timestamp_us" / "markers").
    """
    if last_timestamp_us is not None and frame.timestamp_us <= last_timestamp_us:
        raise InputError(
            f"timestamp {frame.timestamp_us} us is not after {last_timestamp_us} us",
            path=path,
            field="timestamp_us",
        )
    ids = [m.id for m in frame.markers]
    if len(set(ids)) != len(ids):
        raise InputError(
            f"frame {frame.frame_id}: two markers with one id ({sorted(ids)})",
            path=path,
            field="markers",
        )


class MarkerCornersWriter:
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
        self.path = Path(path)
        self.header = corners_header_json(
            camera, marker_length_m, dictionary, source, header_extra, rate_hz, self.path
        )
        self._file: IO[str] | None = None
        self._last_ts: int | None = None
        self.frames_written = 0

    def __enter__(self) -> MarkerCornersWriter:
        self.open()
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    def open(self) -> IO[str]:
        """Create the file and write the header (once); returns the open file.

        Raises:
            InputError: the file cannot be written, naming `path`.
        """
        if self._file is None:
            f = create_session_file(self.path)
            try:
                f.write(_dumps(self.header) + "\n")
            except OSError as e:
                f.close()
                raise InputError(f"cannot write: {e.strerror}", path=self.path) from None
            self._file = f
        return self._file

    def write(self, frame: MarkerFrame) -> None:
        """Append one frame (its markers' ids and corners).

        Raises:
            InputError: the frame is not later than the previous one, two markers share an
                id, or a corner is not finite.
        """
        f = self.open()
        check_marker_frame(frame, self.path, self._last_ts)
        try:
            text = _dumps(corners_frame_to_json(frame))
        except ValueError as e:
            raise InputError(f"frame {frame.frame_id}: {e}", path=self.path) from None
        f.write(text + "\n")
        self._last_ts = frame.timestamp_us
        self.frames_written += 1

    def write_all(self, frames: Iterable[MarkerFrame]) -> int:
        for frame in frames:
            self.write(frame)
        return self.frames_written

    def close(self) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None


# --- registration ---------------------------------------------------------------------


def _from_arg(arg: str | None) -> MarkerCornersConfig:
    if not arg:
        raise InputError("marker-corners needs a path: --input marker-corners:FILE.jsonl")
    return MarkerCornersConfig(Path(arg))


register(
    DriverEntry(
        kind="marker-corners",
        config_cls=MarkerCornersConfig,
        driver_cls=MarkerCornersDriver,
        from_arg=_from_arg,
        file_format=FORMAT,
        help="replay recorded marker corners (poses re-run): --input marker-corners:FILE.jsonl",
    )
)
