"""Several streams in one session: the contactless-session file and the merged driver."""

from __future__ import annotations

import json
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import inputs.hands.driver as hands_drv
from inputs import registry
from inputs.driver import Driver
from inputs.errors import InputError
from inputs.frames import Frame, HandFrame, MarkerFrame, RejectedFrame, SessionHeader
from inputs.hands import HandFileConfig, HandFileDriver, HandPose, SynthConfig, synthesize
from inputs.hands.driver import frame_to_json, hands_header_json
from inputs.marker.corners import (
    CornersObserver,
    MarkerCornersDriver,
    corners_frame_to_json,
    corners_header_json,
)
from inputs.marker.driver import MarkerDriver, MarkerSourceConfig
from inputs.streams import (
    HANDS_LINE_PREFIX,
    MergedDriver,
    SessionStreamsConfig,
    SessionStreamsDriver,
    SessionStreamsWriter,
)
from tests.inputs.test_marker_corners import CAMERA, LENGTH_M, PERIOD_US, _detections

ENGINES = ["json"] + (["msgspec"] if hands_drv.msgspec is not None else [])


@pytest.fixture(params=ENGINES)
def engine(request: pytest.FixtureRequest, monkeypatch: pytest.MonkeyPatch) -> str:
    """Run the test with each hands line parser; both must give the same frames."""
    monkeypatch.setattr(hands_drv, "ENGINE", request.param)
    return request.param


def _hands(duration_s: float = 0.1) -> list[HandFrame]:
    right = HandPose("right", (80.0, 200.0, 0.0), flexion=(0.2, 0.0, 0.1, 0.9, 1.0))
    return list(synthesize([(duration_s, right.mirrored(), right)], SynthConfig(seed=1)))


def _markers(n: int = 4) -> list[MarkerFrame]:
    obs = CornersObserver(CAMERA, LENGTH_M)
    return [obs.observe(k, k * PERIOD_US, _detections(k)) for k in range(n)]


def _interleaved() -> list[HandFrame | MarkerFrame]:
    """Hands at 60 Hz and the marker at 30 Hz on one clock; hands first at equal times."""
    frames: list[HandFrame | MarkerFrame] = [*_hands(), *_markers()]
    return sorted(frames, key=lambda f: (f.timestamp_us, isinstance(f, MarkerFrame)))


STREAMS = {
    "marker": corners_header_json(CAMERA, LENGTH_M, "DICT_4X4_50", "camera:0", rate_hz=30.0),
    "hands": hands_header_json("leap", {"rate_hz": 60.0}),
}


def _header(**changes: Any) -> dict[str, Any]:
    h = {
        "format": "contactless-session",
        "version": 1,
        "units": "mixed",
        "source": "test",
        "streams": json.loads(json.dumps(STREAMS)),
        "target": "t1",
    }
    h.update(changes)
    return h


def _write(path: Path, frames: Sequence[HandFrame | MarkerFrame], **extra: Any) -> Path:
    with SessionStreamsWriter(path, "test", STREAMS, {"target": "t1", **extra}) as w:
        w.write_all(frames)
    return path


def _lines(path: Path) -> list[str]:
    return path.read_text(encoding="utf-8").splitlines()


def _rewrite(path: Path, lines: list[str]) -> Path:
    path.write_text("".join(line + "\n" for line in lines), encoding="utf-8")
    return path


def _read(path: Path, **cfg: Any) -> list[Frame]:
    with SessionStreamsDriver(SessionStreamsConfig(path, **cfg)) as d:
        return list(d.frames())


def _same(a: Frame, b: Frame) -> bool:
    if isinstance(a, HandFrame) and isinstance(b, HandFrame):
        return frame_to_json(a) == frame_to_json(b)
    if isinstance(a, MarkerFrame) and isinstance(b, MarkerFrame):
        return corners_frame_to_json(a) == corners_frame_to_json(b) and all(
            np.array_equal(x.tvec_m, y.tvec_m) for x, y in zip(a.markers, b.markers, strict=True)
        )
    return False


# --- the file -------------------------------------------------------------------------


def test_frames_of_both_streams_come_back_in_file_order_with_their_line_numbers(tmp_path, engine):
    frames = _interleaved()
    path = _write(tmp_path / "s.jsonl", frames)
    lines = _lines(path)
    assert all(
        line.startswith(HANDS_LINE_PREFIX) == isinstance(f, HandFrame)
        for line, f in zip(lines[1:], frames, strict=True)
    )
    d = SessionStreamsDriver(SessionStreamsConfig(path))
    assert d.streams == ("hands", "marker")  # before open: from line 1, hands first
    got = list(d.frames())
    assert [type(f) for f in got] == [type(f) for f in frames]
    assert [f.timestamp_us for f in got] == [f.timestamp_us for f in frames]
    assert [f.line for f in got if isinstance(f, HandFrame)] == [
        i + 2 for i, f in enumerate(frames) if isinstance(f, HandFrame)
    ]
    # Hand frames as hand-frames gives them; marker poses as the corners driver gives them.
    obs = CornersObserver(CAMERA, LENGTH_M)
    for f, g in zip(frames, got, strict=True):
        if isinstance(f, HandFrame):
            assert _same(f, g)
        else:
            assert isinstance(g, MarkerFrame) and g.source == str(path)
            rounded = [(m.id, np.round(m.corners_px, 3)) for m in f.markers]
            assert _same(g, obs.observe(f.frame_id, f.timestamp_us, rounded))
    assert d.header is not None and d.header.extra == {"target": "t1"}
    assert (d.header.format, d.header.units, d.header.source) == (
        "contactless-session",
        "mixed",
        "test",
    )
    assert d.stream_headers["hands"].extra == {"rate_hz": 60.0}
    assert d.stream_headers["marker"].source == "camera:0"
    assert d.camera == CAMERA and d.marker_length_m == LENGTH_M and d.dictionary == "DICT_4X4_50"
    # Writing what was read gives the same bytes.
    again = tmp_path / "again.jsonl"
    with SessionStreamsWriter(again, "test", STREAMS, {"target": "t1"}) as w:
        w.write_all(f for f in got if isinstance(f, HandFrame | MarkerFrame))
    assert again.read_bytes() == path.read_bytes()
    assert [type(f) for f in d.frames()] == [type(f) for f in frames]  # again from the start


def test_the_writers_hand_lines_skip_the_json_decoder(tmp_path, monkeypatch):
    if hands_drv.ENGINE != "msgspec":
        pytest.skip("msgspec not installed")
    path = _write(tmp_path / "s.jsonl", _hands())
    calls = []
    real = json.loads
    monkeypatch.setattr(json, "loads", lambda *a, **k: calls.append(1) or real(*a, **k))
    got = _read(path)
    assert len(got) == 6 and all(isinstance(f, HandFrame) for f in got)
    assert calls == [1]  # line 1, the header; no frame line went through json


def test_a_wrapper_with_other_spacing_or_key_order_is_read_the_slow_way(tmp_path, engine):
    frames = _interleaved()
    path = _write(tmp_path / "s.jsonl", frames)
    lines = _lines(path)
    spaced = [lines[0]]
    for i, line in enumerate(lines[1:]):
        obj = json.loads(line)
        if i % 3 == 0:
            spaced.append(json.dumps(obj))  # ", " and ": "
        elif i % 3 == 1:
            spaced.append(json.dumps({"frame": obj["frame"], "stream": obj["stream"]}))
        else:
            spaced.append(line[:-1] + ',"note":"x"}')  # the prefix, but more after the frame
    got = _read(_rewrite(tmp_path / "spaced.jsonl", spaced))
    want = _read(path)
    assert [type(g) for g in got] == [type(f) for f in frames]
    assert all(_same(g, w) for g, w in zip(got, want, strict=True))
    assert [g.line for g in got if isinstance(g, HandFrame)] == [
        w.line for w in want if isinstance(w, HandFrame)
    ]


def test_a_corrupted_hand_line_names_the_file_line_and_field_and_reading_goes_on(tmp_path, engine):
    frames = _interleaved()
    path = _write(tmp_path / "s.jsonl", frames)
    lines = _lines(path)
    i = next(k for k, f in enumerate(frames) if isinstance(f, HandFrame) and f.timestamp_us > 0)
    obj = json.loads(lines[i + 1])
    obj["frame"]["hands"][0]["palm"]["normal"] = [0.0, -1.0]
    lines[i + 1] = HANDS_LINE_PREFIX + json.dumps(obj["frame"], separators=(",", ":")) + "}"
    got = _read(_rewrite(path, lines))
    assert len(got) == len(frames)
    r = got[i]
    assert isinstance(r, RejectedFrame)
    assert (r.path, r.line, r.field, r.stream) == (
        str(path),
        i + 2,
        "frame.hands[0].palm.normal",
        "hands",
    )
    assert f"{path}:{i + 2}: field 'frame.hands[0].palm.normal'" in r.message
    assert r.timestamp_us == frames[i].timestamp_us
    assert all(not isinstance(g, RejectedFrame) for k, g in enumerate(got) if k != i)


BAD_LINES = [
    ("not JSON", "{nope", None, "", "not valid JSON"),
    ("not an object", "[1]", None, "", "JSON object"),
    ("no stream", '{"frame": {}}', "stream", "", "missing"),
    ("unknown stream", '{"stream": "master", "frame": {}}', "stream", "", "hands, marker"),
    ("stream not a string", '{"stream": 1, "frame": {}}', "stream", "", "not a stream"),
    ("no frame", '{"stream": "marker"}', "frame", "marker", "missing"),
    ("hands frame not an object", '{"stream": "hands", "frame": 3}', "frame", "hands", "object"),
    (
        "bad marker corners",
        '{"stream":"marker","frame":{"frame_id":9,"timestamp_us":50000,"markers":'
        '[{"id":3,"corners_px":[[1,2],[3,4],[5,6]]}]}}',
        "frame.markers[0].corners_px",
        "marker",
        "4 corners",
    ),
    (
        "marker before the last hands frame",
        '{"stream":"marker","frame":{"frame_id":9,"timestamp_us":40000,"markers":[]}}',
        "frame.timestamp_us",
        "marker",
        "before the last accepted frame of this session",
    ),
    (
        "hands before the last hands frame",
        None,  # a copy of the first hands line
        "frame.timestamp_us",
        "hands",
        "does not increase",
    ),
]


@pytest.mark.parametrize(
    ("name", "text", "field", "stream", "words"), BAD_LINES, ids=[b[0] for b in BAD_LINES]
)
def test_a_bad_line_is_rejected_naming_line_field_and_stream(
    tmp_path, engine, name, text, field, stream, words
):
    frames = _interleaved()
    path = _write(tmp_path / "s.jsonl", frames)
    lines = _lines(path)
    # After the frames at 0 (hands, marker), 16667, 33333 (hands, marker), 50000 us: line 8.
    at = 7
    assert frames[at - 2].timestamp_us == 50_000
    lines.insert(at, text if text is not None else lines[1])
    got = _read(_rewrite(path, lines))
    assert len(got) == len(frames) + 1
    r = got[at - 1]
    assert isinstance(r, RejectedFrame), r
    assert (r.line, r.field, r.stream) == (at + 1, field, stream), r.message
    assert words in r.reason, r.reason
    assert r.timestamp_us == 50_000  # the session's last accepted time
    assert sum(isinstance(g, RejectedFrame) for g in got) == 1


def test_a_hand_frame_earlier_than_a_marker_frame_is_rejected_and_undone(tmp_path, engine):
    hands, markers = _hands(), _markers()
    # marker at 33333, then a hands frame at 30000 (after its own last, 16667): too early
    # for the session; the hands stream then goes on from 16667.
    late = HandFrame(99, 30_000, hands[1].hands)
    path = tmp_path / "s.jsonl"
    with SessionStreamsWriter(path, "test", STREAMS) as w:
        for f in (hands[0], markers[0], hands[1], markers[1]):
            w.write(f)
    lines = _lines(path)
    lines.append(HANDS_LINE_PREFIX + json.dumps(frame_to_json(late), separators=(",", ":")) + "}")
    lines.append(
        HANDS_LINE_PREFIX + json.dumps(frame_to_json(hands[2]), separators=(",", ":")) + "}"
    )
    got = _read(_rewrite(path, lines))
    assert [type(g) for g in got] == [
        HandFrame,
        MarkerFrame,
        HandFrame,
        MarkerFrame,
        RejectedFrame,
        HandFrame,
    ]
    r = got[4]
    assert isinstance(r, RejectedFrame) and (r.line, r.field, r.stream) == (
        6,
        "frame.timestamp_us",
        "hands",
    )
    assert r.timestamp_us == 33_333 and r.frame_id == 99
    assert got[5].timestamp_us == 33_333


def test_a_hands_only_session(tmp_path, engine):
    path = tmp_path / "s.jsonl"
    with SessionStreamsWriter(path, "test", {"hands": STREAMS["hands"]}) as w:
        w.write_all(_hands())
        with pytest.raises(InputError) as e:
            w.write_marker(_markers(1)[0])
        assert e.value.field == "stream"
    d = registry.for_file(path)
    assert isinstance(d, SessionStreamsDriver) and d.streams == ("hands",)
    assert d.camera is None and d.marker_length_m is None
    lines = _lines(path)
    lines.append('{"stream":"marker","frame":{"frame_id":0,"timestamp_us":900000,"markers":[]}}')
    got = _read(_rewrite(path, lines))
    r = got[-1]
    assert isinstance(r, RejectedFrame) and r.field == "stream" and "Its streams: hands" in r.reason


# --- header errors --------------------------------------------------------------------


def _sub(stream: str, **changes: Any) -> dict[str, Any]:
    s = json.loads(json.dumps(STREAMS))
    s[stream].update(changes)
    return s


HEADER_ERRORS = [
    ("format", {"format": "hand-frames"}, "format"),
    ("version", {"version": 3}, "version"),
    ("units", {"units": "mm"}, "units"),
    ("source", {"source": None}, "source"),
    ("no streams", {"streams": None}, "streams"),
    ("no stream", {"streams": {}}, "streams"),
    ("streams a list", {"streams": ["hands"]}, "streams"),
    ("unknown stream", {"streams": {**STREAMS, "master": {}}}, "streams.master"),
    ("stream header a list", {"streams": {"hands": []}}, "streams.hands"),
    ("hands units", {"streams": _sub("hands", units="cm")}, "streams.hands.units"),
    ("hands format", {"streams": _sub("hands", format="marker-corners")}, "streams.hands.format"),
    ("marker camera", {"streams": _sub("marker", camera=3)}, "streams.marker.camera"),
    (
        "marker camera matrix",
        {"streams": _sub("marker", camera={**STREAMS["marker"]["camera"], "camera_matrix": [1]})},
        "streams.marker.camera.camera_matrix",
    ),
    (
        "marker length",
        {"streams": _sub("marker", marker_length_m=-1)},
        "streams.marker.marker_length_m",
    ),
    ("marker version", {"streams": _sub("marker", version=0)}, "streams.marker.version"),
]


@pytest.mark.parametrize(
    ("name", "changes", "field"), HEADER_ERRORS, ids=[h[0] for h in HEADER_ERRORS]
)
def test_a_bad_header_names_the_file_line_1_and_the_field(tmp_path, name, changes, field):
    path = tmp_path / "s.jsonl"
    path.write_text(json.dumps(_header(**changes)) + "\n")
    with pytest.raises(InputError) as e:
        SessionStreamsDriver(SessionStreamsConfig(path)).open()
    assert (e.value.path, e.value.line, e.value.field) == (str(path), 1, field), e.value
    with pytest.raises(InputError) as e:
        _ = SessionStreamsDriver(SessionStreamsConfig(path)).streams
    assert e.value.field == field


def test_a_missing_session_file_is_an_input_error_naming_it(tmp_path):
    with pytest.raises(InputError, match="no such file") as e:
        SessionStreamsDriver(SessionStreamsConfig(tmp_path / "none.jsonl")).open()
    assert e.value.path == str(tmp_path / "none.jsonl")


def test_the_writer_refuses_bad_streams_and_times_out_of_order(tmp_path):
    hands, markers = _hands(), _markers()
    with pytest.raises(InputError) as e:
        SessionStreamsWriter(tmp_path / "s.jsonl", "t", {"master": {}})
    assert e.value.field == "streams.master"
    with pytest.raises(InputError) as e:
        SessionStreamsWriter(tmp_path / "s.jsonl", "t", _sub("marker", units="m"))
    assert e.value.field == "streams.marker.units"
    with pytest.raises(InputError) as e:
        SessionStreamsWriter(tmp_path / "s.jsonl", "t", STREAMS, {"streams": 1})
    assert e.value.field == "streams"
    with SessionStreamsWriter(tmp_path / "s.jsonl", "t", STREAMS) as w:
        w.write(markers[1])  # 33333 us
        with pytest.raises(InputError, match="time order across streams"):
            w.write(hands[1])  # 16667 us
        w.write(hands[2])  # 33333 us: equal times across streams are fine
        with pytest.raises(InputError, match="not after"):
            w.write(HandFrame(5, 33_333, hands[3].hands))
        with pytest.raises(InputError, match="not after"):
            w.write(markers[1])


# --- registry, streams, rejected frames -----------------------------------------------


def test_the_registry_picks_each_format_by_its_header(tmp_path):
    session = _write(tmp_path / "s.jsonl", _interleaved())
    hands = tmp_path / "h.jsonl"
    with hands_drv.HandSessionWriter(hands) as w:
        w.write_all(_hands())
    corners = tmp_path / "m.jsonl"
    from inputs.marker.corners import MarkerCornersWriter

    with MarkerCornersWriter(corners, CAMERA, LENGTH_M) as mw:
        mw.write_all(_markers())
    picked = {p.name: registry.for_file(p) for p in (session, hands, corners)}
    assert isinstance(picked["s.jsonl"], SessionStreamsDriver)
    assert isinstance(picked["h.jsonl"], HandFileDriver)
    assert isinstance(picked["m.jsonl"], MarkerCornersDriver)
    assert [picked[n].streams for n in ("s.jsonl", "h.jsonl", "m.jsonl")] == [
        ("hands", "marker"),
        ("hands",),
        ("marker",),
    ]
    d = registry.create(f"session:{session}", marker_id=5)
    assert isinstance(d, SessionStreamsDriver) and d.description == f"session:{session}"
    assert all(f.markers == () for f in d.frames() if isinstance(f, MarkerFrame))
    assert MarkerDriver(MarkerSourceConfig("0")).streams == ("marker",)
    with pytest.raises(InputError, match="session:FILE"):
        registry.create("session")


def test_rejected_frames_name_their_stream_and_old_calls_still_work(tmp_path):
    assert RejectedFrame("x.jsonl", 3, "hands", "bad").stream == ""
    assert RejectedFrame("x.jsonl", 3, "hands", "bad", 10, 2).stream == ""
    path = tmp_path / "h.jsonl"
    path.write_text(json.dumps(hands_header_json()) + "\n{}\n")
    with HandFileDriver(HandFileConfig(path)) as d:
        (r,) = list(d.frames())
    assert isinstance(r, RejectedFrame) and r.stream == "hands" and r.field == "frame_id"


# --- the merged driver ----------------------------------------------------------------


class _ListDriver(Driver):
    kind = "list"

    def __init__(self, frames: Sequence[Frame], streams: tuple[str, ...], name: str) -> None:
        self._frames = frames
        self._streams = streams
        self.name = name
        self.header = SessionHeader("list", 1, "", name)
        self.events: list[str] = []

    @property
    def streams(self) -> tuple[str, ...]:
        return self._streams

    @property
    def description(self) -> str:
        return self.name

    def open(self) -> None:
        if self.name == "broken":
            raise InputError("cannot open", path=self.name)
        self.events.append("open")

    def close(self) -> None:
        self.events.append("close")

    def frames(self) -> Iterator[Frame]:
        yield from self._frames


def test_merged_frames_are_rebased_to_zero_and_interleaved_by_time():
    hands = _hands()[:4]  # 0, 16667, 33333, 50000 us
    shifted = [HandFrame(f.frame_id, f.timestamp_us + 5_000_000, f.hands, f.line) for f in hands]
    markers = [
        RejectedFrame("cam", 0, None, "cannot read image", None, 0, "marker"),
        *[MarkerFrame(k, 1_000_000 + k * 20_000, ()) for k in range(4)],
        RejectedFrame("cam", 0, None, "cannot read image", 1_060_000, 9, "marker"),
    ]
    a = _ListDriver(shifted, ("hands",), "hands:h.jsonl")
    b = _ListDriver(markers, ("marker",), "marker:0")
    m = MergedDriver([a, b])
    assert m.streams == ("hands", "marker") and m.description == "hands:h.jsonl + marker:0"
    assert m.header is a.header and m.kind == "merged"
    with m:
        got = list(m.frames())
    assert a.events == ["open", "close"] and b.events == ["open", "close"]
    order = [(type(f).__name__, f.timestamp_us) for f in got]
    assert order == [
        ("HandFrame", 0),
        ("RejectedFrame", None),  # before the marker's first time: at its driver's start
        ("MarkerFrame", 0),
        ("HandFrame", 16_667),
        ("MarkerFrame", 20_000),
        ("HandFrame", 33_333),
        ("MarkerFrame", 40_000),
        ("HandFrame", 50_000),
        ("MarkerFrame", 60_000),
        ("RejectedFrame", 60_000),
    ]
    assert got[0].frame_id == hands[0].frame_id and got[0].hands is hands[0].hands  # type: ignore[union-attr]
    assert MergedDriver([a, b, _ListDriver([], ("hands",), "h2")]).streams == ("hands", "marker")


def test_merged_open_closes_what_it_opened_when_one_fails():
    a = _ListDriver([], ("hands",), "a")
    with pytest.raises(InputError, match="cannot open"):
        MergedDriver([a, _ListDriver([], ("marker",), "broken")]).open()
    assert a.events == ["open", "close"]
    with pytest.raises(InputError):
        MergedDriver([])
