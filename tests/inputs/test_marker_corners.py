"""The "marker-corners" format: observer, header checks, per-line rejections, round trips,
and agreement with the image-based marker driver."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from inputs import registry
from inputs.errors import InputError
from inputs.frames import MarkerFrame, MarkerObservation, RejectedFrame
from inputs.marker.camera import CameraModel, save_camera
from inputs.marker.corners import (
    CornersObserver,
    CornersRejected,
    MarkerCornersConfig,
    MarkerCornersDriver,
    MarkerCornersWriter,
    corners_frame_from_json,
    corners_frame_to_json,
    corners_header_json,
)
from inputs.marker.driver import MarkerDriver, MarkerSourceConfig
from inputs.marker.pose import PoseTracker, rotation_angle_deg
from inputs.marker.render import RenderConfig, project_corners_px, render_marker
from tests.inputs.test_marker_pose import marker_pose

CAMERA = CameraModel.synthetic(640, 480, 60.0)
LENGTH_M = 0.05
PERIOD_US = 33_333


def _pose(k: int) -> tuple[np.ndarray, np.ndarray]:
    return marker_pose(0.4, 20.0, (0, 1, 0), spin_deg=3.0 * k)


def _detections(k: int, ids: tuple[int, ...] = (3,)) -> list[tuple[int, np.ndarray]]:
    out = []
    for j, mid in enumerate(ids):
        rv, tv = _pose(k)
        tv = tv + np.array([0.08 * j, 0.0, 0.0])
        out.append((mid, project_corners_px(CAMERA, LENGTH_M, rv, tv)))
    return out


def _frames(n: int = 4, ids: tuple[int, ...] = (3,)) -> list[MarkerFrame]:
    obs = CornersObserver(CAMERA, LENGTH_M)
    return [obs.observe(k, k * PERIOD_US, _detections(k, ids), "synthetic") for k in range(n)]


def _header(**changes: Any) -> dict[str, Any]:
    h = corners_header_json(CAMERA, LENGTH_M, "DICT_4X4_50", "test", {"target": "t1"}, 30.0)
    for k, v in changes.items():
        if v is _DELETE:
            h.pop(k)
        else:
            h[k] = v
    return h


def _line(obj: Any) -> str:
    return json.dumps(obj, separators=(",", ":"))  # allow_nan: NaN literals written


def _write(path: Path, lines: list[str], header: dict[str, Any] | None = None) -> Path:
    text = _line(header or _header()) + "\n" + "".join(line + "\n" for line in lines)
    path.write_text(text, encoding="utf-8")
    return path


def _read(path: Path, **cfg: Any) -> list[MarkerFrame | RejectedFrame]:
    with MarkerCornersDriver(MarkerCornersConfig(path, **cfg)) as d:
        return list(d.frames())  # type: ignore[arg-type]


def _obj(k: int = 0, ids: tuple[int, ...] = (3,)) -> dict[str, Any]:
    return corners_frame_to_json(_frames(k + 1, ids)[k])


_DELETE = object()


# --- the observer ---------------------------------------------------------------------


def test_observer_recovers_a_projected_pose_within_a_micrometre():
    for k in range(3):
        rv, tv = _pose(k)
        frame = CornersObserver(CAMERA, LENGTH_M).observe(k, 0, _detections(k))
        (m,) = frame.markers
        assert np.linalg.norm(m.tvec_m - tv) < 1e-6
        assert rotation_angle_deg(m.rvec, rv) < 1e-4
        assert (frame.image_width_px, frame.image_height_px) == (640, 480)


def test_observer_filters_by_id_and_rejects_degenerate_corners_before_tracking():
    tracker = PoseTracker()
    obs = CornersObserver(CAMERA, LENGTH_M, marker_id=7, tracker=tracker)
    frame = obs.observe(0, 0, _detections(0, (3, 7)))
    assert [m.id for m in frame.markers] == [7]
    good = _detections(1, (3,))
    with pytest.raises(CornersRejected) as e:
        CornersObserver(CAMERA, LENGTH_M, tracker=tracker).observe(
            1, 1, [*good, (4, np.zeros((4, 2)))]
        )
    assert e.value.marker_id == 4 and "degenerate" in e.value.reason
    assert tracker.reference(3) is None  # no pose of the frame reached the tracker


def test_marker_driver_observe_is_the_observer_on_the_detected_corners_and_uses_its_tracker():
    rv, tv = _pose(0)
    img = render_marker(CAMERA, 3, LENGTH_M, rv, tv, RenderConfig(seed=1, noise_sigma=1.0))
    tracker = PoseTracker()
    d = MarkerDriver(
        MarkerSourceConfig("x", marker_length_m=LENGTH_M), camera=CAMERA, tracker=tracker
    )
    frame = d.observe(img, 5, 1000, "x")
    assert tracker.reference(3) is not None  # the injected tracker was used
    same = CornersObserver(CAMERA, LENGTH_M).observe(5, 1000, d.detector.detect(img), "x")
    (a,), (b,) = frame.markers, same.markers
    assert np.array_equal(a.corners_px, b.corners_px)
    assert np.array_equal(a.tvec_m, b.tvec_m) and np.array_equal(a.rvec, b.rvec)
    assert np.array_equal(a.tvec_alt_m, b.tvec_alt_m) and a.ambiguous == b.ambiguous


# --- round trips ----------------------------------------------------------------------


def test_write_read_gives_the_rounded_corners_the_same_poses_and_the_same_bytes(tmp_path):
    frames = _frames(5, ids=(2, 3))
    path = tmp_path / "m.jsonl"
    with MarkerCornersWriter(
        path, CAMERA, LENGTH_M, "DICT_4X4_50", "synthetic", {"target": "t1"}, 30.0
    ) as w:
        w.write_all(frames)
    assert w.frames_written == 5
    d = MarkerCornersDriver(MarkerCornersConfig(path))
    got = list(d.frames())
    assert d.header is not None and d.header.extra == {"target": "t1"}
    assert d.header.source == "synthetic" and d.camera == CAMERA
    assert (d.marker_length_m, d.dictionary, d.rate_hz) == (LENGTH_M, "DICT_4X4_50", 30.0)
    assert d.streams == ("marker",) and d.description == f"marker-corners:{path}"
    # The same poses as the observer gives on the rounded corners, one tracker throughout.
    obs = CornersObserver(CAMERA, LENGTH_M)
    for f, g in zip(frames, got, strict=True):
        assert isinstance(g, MarkerFrame)
        assert (g.frame_id, g.timestamp_us, g.source) == (f.frame_id, f.timestamp_us, str(path))
        assert (g.image_width_px, g.image_height_px) == (640, 480)
        rounded = [(m.id, np.round(m.corners_px, 3)) for m in f.markers]
        want = obs.observe(f.frame_id, f.timestamp_us, rounded)
        for m, gm, wm in zip(f.markers, g.markers, want.markers, strict=True):
            assert gm.id == m.id and np.array_equal(gm.corners_px, np.round(m.corners_px, 3))
            assert np.array_equal(gm.tvec_m, wm.tvec_m) and np.array_equal(gm.rvec, wm.rvec)
            assert np.linalg.norm(gm.tvec_m - m.tvec_m) < 1e-4  # 0.001 px costs microns
    again = tmp_path / "again.jsonl"
    assert d.camera is not None and d.marker_length_m is not None and d.dictionary is not None
    h = d.header
    with MarkerCornersWriter(
        again, d.camera, d.marker_length_m, d.dictionary, h.source, h.extra, d.rate_hz
    ) as w:
        w.write_all(f for f in got if isinstance(f, MarkerFrame))
    assert again.read_bytes() == path.read_bytes()
    assert [type(f) for f in d.frames()] == [MarkerFrame] * 5  # again, from the start


def _observation(mid: int, corners: np.ndarray) -> MarkerObservation:
    z = np.zeros(3)
    return MarkerObservation(mid, corners, z, z, 0.0, z, z, 0.0)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(-1e5, 1e5, allow_nan=False), min_size=8, max_size=8))
def test_corners_round_trip_to_three_decimals(values):
    corners = np.array(values).reshape(4, 2)
    obj = corners_frame_to_json(MarkerFrame(0, 0, (_observation(7, corners),)))
    back = corners_frame_from_json(json.loads(json.dumps(obj)))
    ((mid, c),) = back.detections
    assert mid == 7 and np.array_equal(c, np.round(corners, 3))
    assert corners_frame_to_json(MarkerFrame(0, 0, (_observation(7, c),))) == obj


def test_marker_driver_records_what_it_saw_and_the_recording_replays_to_the_same_poses(tmp_path):
    folder = tmp_path / "images"
    folder.mkdir()
    for k in range(3):
        rv, tv = _pose(k)
        img = render_marker(CAMERA, 3, LENGTH_M, rv, tv, RenderConfig(seed=k, noise_sigma=1.0))
        cv2.imwrite(str(folder / f"{k:03d}.png"), img)
    calib = save_camera(tmp_path / "camera.yaml", CAMERA)
    out = tmp_path / "rec.jsonl"
    live = registry.create(f"marker:{folder},camera={calib},length_m={LENGTH_M},record={out}")
    assert isinstance(live, MarkerDriver) and live.config.record_path == out
    with live:
        seen = list(live.frames())
    replay = registry.for_file(out)
    assert isinstance(replay, MarkerCornersDriver)
    with replay:
        again = list(replay.frames())
    assert replay.header is not None and replay.header.source == str(folder)
    assert replay.header.extra["refine"] == "subpix"
    assert len(seen) == len(again) == 3
    for a, b in zip(seen, again, strict=True):
        assert isinstance(a, MarkerFrame) and isinstance(b, MarkerFrame)
        assert a.timestamp_us == b.timestamp_us and [m.id for m in b.markers] == [3]
        (ma,), (mb,) = a.markers, b.markers
        assert np.array_equal(mb.corners_px, np.round(ma.corners_px, 3))
        assert np.linalg.norm(ma.tvec_m - mb.tvec_m) < 1e-4
        assert rotation_angle_deg(ma.rvec, mb.rvec) < 0.1


def test_registry_opens_a_corners_file_by_format_and_by_spec(tmp_path):
    path = _write(tmp_path / "m.jsonl", [_line(_obj(0))])
    assert isinstance(registry.for_file(path), MarkerCornersDriver)
    d = registry.create(f"marker-corners:{path}", marker_id=5)
    assert isinstance(d, MarkerCornersDriver) and d.config.marker_id == 5
    assert all(isinstance(f, MarkerFrame) and f.markers == () for f in d.frames())
    with pytest.raises(InputError, match="marker-corners:FILE"):
        registry.create("marker-corners")
    with pytest.raises(InputError) as e:
        MarkerCornersConfig(path, max_gap_s=0.0)
    assert e.value.field == "max_gap_s"


# --- header errors --------------------------------------------------------------------

HEADER_ERRORS = [
    ("wrong format", {"format": "hand-frames"}, "format"),
    ("no format", {"format": _DELETE}, "format"),
    ("version", {"version": 2}, "version"),
    ("units", {"units": "mm"}, "units"),
    ("source", {"source": 3}, "source"),
    ("no camera", {"camera": _DELETE}, "camera"),
    ("camera not an object", {"camera": [1, 2]}, "camera"),
    ("camera matrix 2x3", {"camera.camera_matrix": [[1, 0, 0], [0, 1, 0]]}, "camera.camera_matrix"),
    ("camera matrix NaN", {"camera.camera_matrix[0][0]": math.nan}, "camera.camera_matrix"),
    ("camera matrix string", {"camera.camera_matrix[1][1]": "500"}, "camera.camera_matrix"),
    ("camera matrix form", {"camera.camera_matrix[2][0]": 1.0}, "camera.camera_matrix"),
    ("focal length", {"camera.camera_matrix[0][0]": -5.0}, "camera.camera_matrix"),
    ("principal point", {"camera.camera_matrix[0][2]": 900.0}, "camera.camera_matrix"),
    ("no matrix", {"camera.camera_matrix": _DELETE}, "camera.camera_matrix"),
    (
        "3 distortion coefficients",
        {"camera.distortion_coefficients": [0, 0, 0]},
        "camera.distortion_coefficients",
    ),
    (
        "null distortion coefficient",
        {"camera.distortion_coefficients[1]": None},
        "camera.distortion_coefficients",
    ),
    ("zero width", {"camera.image_width": 0}, "camera.image_width"),
    ("float height", {"camera.image_height": 480.0}, "camera.image_height"),
    ("bool width", {"camera.image_width": True}, "camera.image_width"),
    ("no marker length", {"marker_length_m": _DELETE}, "marker_length_m"),
    ("zero marker length", {"marker_length_m": 0.0}, "marker_length_m"),
    ("negative marker length", {"marker_length_m": -0.05}, "marker_length_m"),
    ("string marker length", {"marker_length_m": "0.05"}, "marker_length_m"),
    ("bool marker length", {"marker_length_m": True}, "marker_length_m"),
    ("infinite marker length", {"marker_length_m": math.inf}, "marker_length_m"),
    ("unknown dictionary", {"dictionary": "DICT_9X9_1"}, "dictionary"),
    ("no dictionary", {"dictionary": _DELETE}, "dictionary"),
    ("zero rate", {"rate_hz": 0}, "rate_hz"),
]


def _set(obj: dict[str, Any], dotted: str, value: Any) -> None:
    parts: list[str | int] = []
    for token in dotted.replace("]", "").split("."):
        name, *idx = token.split("[")
        parts.append(name)
        parts.extend(int(i) for i in idx)
    target: Any = obj
    for p in parts[:-1]:
        target = target[p]
    if value is _DELETE:
        del target[parts[-1]]
    else:
        target[parts[-1]] = value


@pytest.mark.parametrize(
    ("name", "changes", "field"), HEADER_ERRORS, ids=[c[0] for c in HEADER_ERRORS]
)
def test_a_bad_header_is_an_input_error_naming_the_file_line_1_and_the_field(
    tmp_path, name, changes, field
):
    header = _header()
    for dotted, value in changes.items():
        _set(header, dotted, value)
    path = _write(tmp_path / "m.jsonl", [_line(_obj(0))], header)
    with pytest.raises(InputError) as e:
        MarkerCornersDriver(MarkerCornersConfig(path)).open()
    assert (e.value.path, e.value.line, e.value.field) == (str(path), 1, field), e.value
    assert str(path) in str(e.value) and f"field '{field}'" in str(e.value)


def test_a_missing_file_or_a_folder_is_an_input_error_naming_it(tmp_path):
    for path, words in ((tmp_path / "none.jsonl", "no such file"), (tmp_path, "folder")):
        with pytest.raises(InputError, match=words) as e:
            MarkerCornersDriver(MarkerCornersConfig(path)).open()
        assert e.value.path == str(path)


def test_a_header_that_is_not_json_names_line_1(tmp_path):
    path = tmp_path / "m.jsonl"
    path.write_text("not json\n")
    with pytest.raises(InputError) as e:
        MarkerCornersDriver(MarkerCornersConfig(path)).open()
    assert (e.value.line, e.value.field) == (1, "format")


# --- bad lines ------------------------------------------------------------------------

# (name, path in the frame object to change, new value or _DELETE, expected field, words)
BAD_LINES = [
    ("missing frame_id", "frame_id", _DELETE, "frame_id", "missing"),
    ("float frame_id", "frame_id", 1.0, "frame_id", "integer"),
    ("string time", "timestamp_us", "40000", "timestamp_us", "integer"),
    ("time backwards", "timestamp_us", -5, "timestamp_us", "does not increase"),
    ("time repeated", "timestamp_us", 0, "timestamp_us", "does not increase"),
    ("time too far", "timestamp_us", 10**12, "timestamp_us", "max_gap_s"),
    ("time out of int64", "timestamp_us", 1 << 70, "timestamp_us", "64-bit"),
    ("missing markers", "markers", _DELETE, "markers", "missing"),
    ("markers not a list", "markers", {}, "markers", "list"),
    ("marker not an object", "markers[0]", [1, 2], "markers[0]", "object"),
    ("missing id", "markers[0].id", _DELETE, "markers[0].id", "missing"),
    ("negative id", "markers[0].id", -1, "markers[0].id", ">= 0"),
    ("bool id", "markers[0].id", True, "markers[0].id", "integer"),
    ("duplicate id", "markers[1].id", 2, "markers[1].id", "second marker with id 2"),
    ("descending ids", "markers[1].id", 1, "markers[1].id", "ascending"),
    ("missing corners", "markers[1].corners_px", _DELETE, "markers[1].corners_px", "missing"),
    ("three corners", "markers[0].corners_px", [[1, 2]] * 3, "markers[0].corners_px", "4 corners"),
    ("corners not a list", "markers[0].corners_px", "tl", "markers[0].corners_px", "list"),
    ("corner of 3", "markers[1].corners_px[2]", [1, 2, 3], "markers[1].corners_px[2]", "[x, y]"),
    ("string coordinate", "markers[0].corners_px[1][0]", "4", "markers[0].corners_px[1]", "number"),
    ("NaN corner", "markers[0].corners_px[3][1]", math.nan, "markers[0].corners_px[3]", "finite"),
    ("infinite", "markers[1].corners_px[0][0]", -math.inf, "markers[1].corners_px[0]", "finite"),
    ("huge int", "markers[1].corners_px[0][0]", 10**400, "markers[1].corners_px[0]", "range"),
    (
        "degenerate",
        "markers[1].corners_px",
        [[5.0, 5.0]] * 4,
        "markers[1].corners_px",
        "degenerate",
    ),
]


@pytest.mark.parametrize(
    ("name", "dotted", "value", "field", "words"), BAD_LINES, ids=[c[0] for c in BAD_LINES]
)
def test_a_bad_line_is_rejected_naming_line_and_field_and_reading_goes_on(
    tmp_path, name, dotted, value, field, words
):
    ids = (2, 3)
    good = [_obj(k, ids) for k in range(3)]
    bad = json.loads(json.dumps(good[1]))
    _set(bad, dotted, value)
    path = _write(tmp_path / "m.jsonl", [_line(good[0]), _line(bad), _line(good[2])])
    frames = _read(path)
    assert [type(f) for f in frames] == [MarkerFrame, RejectedFrame, MarkerFrame]
    r = frames[1]
    assert isinstance(r, RejectedFrame)
    assert (r.path, r.line, r.field, r.stream) == (str(path), 3, field, "marker"), r.message
    assert words in r.reason, r.reason
    assert f"{path}:3: field '{field}'" in r.message
    assert r.timestamp_us is not None and r.timestamp_us <= good[2]["timestamp_us"]
    # The rejected line left the tracker alone: the next frame is as if it were not there.
    clean = _read(_write(tmp_path / "clean.jsonl", [_line(good[0]), _line(good[2])]))
    a, b = frames[2], clean[1]
    assert isinstance(a, MarkerFrame) and isinstance(b, MarkerFrame)
    for ma, mb in zip(a.markers, b.markers, strict=True):
        assert np.array_equal(ma.rvec, mb.rvec) and ma.ambiguous == mb.ambiguous


def test_lines_that_are_not_frames_are_rejected_with_the_last_good_time(tmp_path):
    good = [_line(_obj(k)) for k in range(2)]
    path = tmp_path / "m.jsonl"
    path.write_bytes(
        (_line(_header()) + "\n" + good[0] + "\n").encode()
        + b"\xff\xfe\n"
        + b"{not json\n"
        + b"[1, 2]\n"
        + b"\n   \n"
        + (good[1] + "\n").encode()
    )
    frames = _read(path)
    kinds = [type(f).__name__ for f in frames]
    assert kinds == [
        "MarkerFrame",
        "RejectedFrame",
        "RejectedFrame",
        "RejectedFrame",
        "MarkerFrame",
    ]
    rej = [f for f in frames if isinstance(f, RejectedFrame)]
    assert [r.line for r in rej] == [3, 4, 5]
    assert all(r.field is None and r.timestamp_us == 0 for r in rej)
    assert "UTF-8" in rej[0].reason and "not valid JSON" in rej[1].reason
    assert "JSON object" in rej[2].reason


def test_corners_frame_from_json_raises_naming_the_field():
    obj = _obj(0)
    obj["markers"][0]["corners_px"][2] = [1.0]
    with pytest.raises(InputError) as e:
        corners_frame_from_json(obj, line=7)
    assert (e.value.line, e.value.field) == (7, "markers[0].corners_px[2]")


# --- writer errors --------------------------------------------------------------------


def test_the_writer_refuses_what_the_reader_would_reject(tmp_path):
    frames = _frames(2, ids=(2, 3))
    with MarkerCornersWriter(tmp_path / "m.jsonl", CAMERA, LENGTH_M) as w:
        w.write(frames[1])
        with pytest.raises(InputError) as e:
            w.write(frames[0])
        assert e.value.field == "timestamp_us"
        twice = MarkerFrame(9, 10**6, (frames[0].markers[0], frames[0].markers[0]))
        with pytest.raises(InputError) as e:
            w.write(twice)
        assert e.value.field == "markers"
        nan = MarkerFrame(8, 2 * 10**6, (_observation(2, np.full((4, 2), np.nan)),))
        with pytest.raises(InputError, match="frame 8"):
            w.write(nan)
    with pytest.raises(InputError) as e:
        MarkerCornersWriter(tmp_path / "x.jsonl", CAMERA, LENGTH_M, header_extra={"camera": 1})
    assert e.value.field == "camera"
    with pytest.raises(InputError) as e:
        MarkerCornersWriter(tmp_path / "x.jsonl", CAMERA, 0.0)
    assert e.value.field == "marker_length_m"
    with pytest.raises(InputError, match="does not exist"):
        MarkerCornersWriter(tmp_path / "no" / "x.jsonl", CAMERA, LENGTH_M).open()
