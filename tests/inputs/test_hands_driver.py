"""The hand session driver: header checks, per-line rejections, streaming, round trip."""

from __future__ import annotations

import copy
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import inputs.hands.driver as drv
import inputs.header as header_mod
from inputs import registry
from inputs.errors import InputError
from inputs.frames import HandFrame, RejectedFrame
from inputs.hands import (
    HandFileConfig,
    HandFileDriver,
    HandPose,
    HandSessionWriter,
    SynthConfig,
    frame_from_json,
    frame_to_json,
    hand_from_json,
    hand_to_json,
    synthesize,
    write_session,
)

HEADER = {"format": "hand-frames", "version": 1, "units": "mm", "source": "test"}
ENGINES = ["json"] + (["msgspec"] if drv.msgspec is not None else [])


@pytest.fixture(params=ENGINES)
def engine(request: pytest.FixtureRequest, monkeypatch: pytest.MonkeyPatch) -> str:
    """Run the test with each line parser; both must accept and reject the same lines."""
    monkeypatch.setattr(drv, "ENGINE", request.param)
    return request.param


def _frames(n: int = 3, seed: int = 1) -> list[HandFrame]:
    right = HandPose("right", (80.0, 200.0, 0.0), flexion=(0.2, 0.0, 0.1, 0.9, 1.0))
    script = [(n / 60.0, right.mirrored(), right)]
    return list(synthesize(script, SynthConfig(seed=seed)))


def _frame_obj(i: int = 0) -> dict[str, Any]:
    return frame_to_json(_frames(3)[i])


def _line(obj: Any) -> str:
    return json.dumps(obj, separators=(",", ":"))  # allow_nan: NaN/Infinity literals written


def _write(path: Path, lines: list[str], header: dict[str, Any] | None = None) -> Path:
    text = _line(header or HEADER) + "\n" + "".join(line + "\n" for line in lines)
    path.write_text(text, encoding="utf-8")
    return path


def _read(path: Path) -> list[HandFrame | RejectedFrame]:
    with HandFileDriver(HandFileConfig(path)) as d:
        return list(d.frames())


def _set(obj: dict[str, Any], dotted: str, value: Any) -> None:
    """obj at a path like 'hands[1].digits[2].bones[3].next_joint[1]' = value (or delete)."""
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


_DELETE = object()

# (name, path to change, new value or _DELETE, expected field)
BAD_FIELDS = [
    ("missing frame_id", "frame_id", _DELETE, "frame_id"),
    ("missing palm width", "hands[0].palm.width", _DELETE, "hands[0].palm.width"),
    ("missing digits", "hands[1].digits", _DELETE, "hands[1].digits"),
    ("bool for number", "hands[0].confidence", True, "hands[0].confidence"),
    ("bool in vector", "hands[0].wrist[0]", False, "hands[0].wrist"),
    (
        "string for number",
        "hands[1].digits[2].bones[3].next_joint[1]",
        "1.5",
        "hands[1].digits[2].bones[3].next_joint",
    ),
    ("null for number", "hands[0].grab_strength", None, "hands[0].grab_strength"),
    ("NaN", "hands[0].palm.position[0]", math.nan, "hands[0].palm.position"),
    ("Infinity", "hands[1].wrist[2]", math.inf, "hands[1].wrist"),
    (
        "-Infinity width",
        "hands[1].digits[0].bones[1].width",
        -math.inf,
        "hands[1].digits[0].bones[1].width",
    ),
    ("short vector", "hands[0].palm.normal", [0.0, -1.0], "hands[0].palm.normal"),
    (
        "long vector",
        "hands[1].digits[4].bones[0].prev_joint",
        [1.0, 2.0, 3.0, 4.0],
        "hands[1].digits[4].bones[0].prev_joint",
    ),
    ("vector not a list", "hands[0].palm.velocity", {"x": 1}, "hands[0].palm.velocity"),
    ("float frame_id", "frame_id", 3.0, "frame_id"),
    ("string timestamp", "timestamp_us", "100", "timestamp_us"),
    ("hands not a list", "hands", {}, "hands"),
    ("bad hand type", "hands[0].type", "middle", "hands[0].type"),
    ("bool hand id", "hands[0].id", True, "hands[0].id"),
    ("confidence > 1", "hands[0].confidence", 1.5, "hands[0].confidence"),
    ("negative pinch", "hands[1].pinch_strength", -0.1, "hands[1].pinch_strength"),
    ("non-unit normal", "hands[0].palm.normal", [0.0, -2.0, 0.0], "hands[0].palm.normal"),
    (
        "direction along normal",
        "hands[0].palm.direction",
        [0.0, -1.0, 0.0],
        "hands[0].palm.direction",
    ),
    ("four digits", "hands[0].digits[4]", _DELETE, "hands[0].digits"),
    ("digit out of order", "hands[0].digits[1].finger", "middle", "hands[0].digits[1].finger"),
    ("digit index wrong", "hands[1].digits[3].finger", 2, "hands[1].digits[3].finger"),
    ("three bones", "hands[0].digits[2].bones[3]", _DELETE, "hands[0].digits[2].bones"),
    ("is_extended not bool", "hands[0].digits[1].is_extended", 1, "hands[0].digits[1].is_extended"),
    ("zero palm width", "hands[1].palm.width", 0.0, "hands[1].palm.width"),
    (
        "negative bone width",
        "hands[0].digits[3].bones[2].width",
        -1.0,
        "hands[0].digits[3].bones[2].width",
    ),
]


@pytest.mark.parametrize("name,where,value,field", BAD_FIELDS, ids=[b[0] for b in BAD_FIELDS])
def test_bad_field_is_rejected_and_reading_goes_on(
    tmp_path: Path, engine: str, name: str, where: str, value: Any, field: str
) -> None:
    good1, bad, good2 = (_frame_obj(i) for i in range(3))
    _set(bad, where, value)
    path = _write(tmp_path / "s.jsonl", [_line(good1), _line(bad), _line(good2)])
    out = _read(path)
    assert [type(f) for f in out] == [HandFrame, RejectedFrame, HandFrame]
    rej = out[1]
    assert isinstance(rej, RejectedFrame)
    assert (rej.path, rej.line, rej.field) == (str(path), 3, field)
    assert rej.reason
    assert out[0].line == 2 and out[2].line == 4
    # The line's own time is usable (it increases), so the rejection carries it.
    if field != "timestamp_us":
        assert rej.timestamp_us == bad["timestamp_us"]
    if field not in ("frame_id",):
        assert rej.frame_id == bad["frame_id"]


@pytest.mark.parametrize(
    "text",
    ['{"frame_id": 1, "timestamp_us": ', "not json at all", "[1, 2, 3]", '"a string"', "{} {}"],
)
def test_malformed_line_is_rejected(tmp_path: Path, engine: str, text: str) -> None:
    path = _write(tmp_path / "s.jsonl", [_line(_frame_obj(0)), text, _line(_frame_obj(1))])
    out = _read(path)
    assert [type(f) for f in out] == [HandFrame, RejectedFrame, HandFrame]
    assert out[1].line == 3 and out[1].field is None
    assert out[1].timestamp_us == out[0].timestamp_us  # the last good frame's time


def test_invalid_utf8_line_is_rejected(tmp_path: Path, engine: str) -> None:
    path = _write(tmp_path / "s.jsonl", [_line(_frame_obj(0))])
    with open(path, "ab") as f:
        f.write(b'{"frame_id": \xff\xfe}\n' + _line(_frame_obj(1)).encode() + b"\n")
    out = _read(path)
    assert [type(f) for f in out] == [HandFrame, RejectedFrame, HandFrame]
    assert out[1].line == 3 and "UTF-8" in out[1].reason


def test_nan_literal_in_text_is_rejected_with_field(tmp_path: Path, engine: str) -> None:
    good = _line(_frame_obj(1))
    # Write the literals by hand, as a foreign writer would.
    bad = good.replace('"confidence":0.98', '"confidence":NaN', 1)
    big = _line(_frame_obj(2)).replace('"grab_strength":', '"grab_strength":1e999,"x":', 1)
    assert bad != good
    path = _write(tmp_path / "s.jsonl", [_line(_frame_obj(0)), bad, big])
    out = _read(path)
    assert [type(f) for f in out] == [HandFrame, RejectedFrame, RejectedFrame]
    assert out[1].field == "hands[0].confidence" and "finite" in out[1].reason
    assert out[2].field == "hands[0].grab_strength"


def test_more_than_two_hands(tmp_path: Path, engine: str) -> None:
    bad = _frame_obj(1)
    bad["hands"].append(copy.deepcopy(bad["hands"][0]))
    path = _write(tmp_path / "s.jsonl", [_line(bad), _line(_frame_obj(2))])
    out = _read(path)
    assert isinstance(out[0], RejectedFrame) and out[0].field == "hands"
    assert isinstance(out[1], HandFrame)


def test_two_hands_of_one_type(tmp_path: Path, engine: str) -> None:
    bad = _frame_obj(1)
    bad["hands"][1] = copy.deepcopy(bad["hands"][0])
    bad["hands"][1]["id"] = 99
    path = _write(tmp_path / "s.jsonl", [_line(bad)])
    (rej,) = _read(path)
    assert isinstance(rej, RejectedFrame) and rej.field == "hands[1].type"
    assert "second left" in rej.reason


def test_non_increasing_timestamp_compares_with_last_accepted(tmp_path: Path, engine: str) -> None:
    f0, f1, f2 = (_frame_obj(i) for i in range(3))
    broken = copy.deepcopy(f1)
    broken["hands"][0]["confidence"] = "high"  # rejected, so its time does not count
    same = copy.deepcopy(f1)
    same["timestamp_us"] = f0["timestamp_us"]
    back = copy.deepcopy(f1)
    back["timestamp_us"] = f0["timestamp_us"] - 5
    lines = [_line(f0), _line(broken), _line(same), "", "   ", _line(back), _line(f1), _line(f2)]
    path = _write(tmp_path / "s.jsonl", lines)
    out = _read(path)
    kinds = [type(f).__name__ for f in out]
    assert kinds == [
        "HandFrame",
        "RejectedFrame",
        "RejectedFrame",
        "RejectedFrame",
        "HandFrame",
        "HandFrame",
    ]
    assert out[1].timestamp_us == f1["timestamp_us"]  # its own, usable time
    for rej, line in ((out[2], 4), (out[3], 7)):  # blank lines 5 and 6 skipped
        assert rej.field == "timestamp_us" and rej.line == line
        assert rej.timestamp_us == f0["timestamp_us"]  # the last accepted frame's
    assert [f.line for f in out if isinstance(f, HandFrame)] == [2, 8, 9]


def test_empty_frame_and_digit_numbers(tmp_path: Path, engine: str) -> None:
    empty = {"frame_id": 7, "timestamp_us": 10, "hands": []}
    numbered = _frame_obj(1)
    for i, d in enumerate(numbered["hands"][0]["digits"]):
        d["finger"] = i
    numbered["extra_key"] = {"ignored": True}
    path = _write(tmp_path / "s.jsonl", [_line(empty), _line(numbered)])
    out = _read(path)
    assert all(isinstance(f, HandFrame) for f in out)
    assert out[0].hands == () and out[0].frame_id == 7
    assert len(out[1].hands) == 2


# --- header -----------------------------------------------------------------------------


@pytest.mark.parametrize(
    "first_line,field",
    [
        ("not json", "format"),
        ("", "format"),
        ("[1]", "format"),
        ('{"version": 1, "units": "mm", "source": "x"}', "format"),
        ('{"format": "marker-frames", "version": 1, "units": "mm", "source": "x"}', "format"),
        ('{"format": "hand-frames", "version": 2, "units": "mm", "source": "x"}', "version"),
        ('{"format": "hand-frames", "version": "1", "units": "mm", "source": "x"}', "version"),
        ('{"format": "hand-frames", "units": "mm", "source": "x"}', "version"),
        ('{"format": "hand-frames", "version": 1, "units": "m", "source": "x"}', "units"),
        ('{"format": "hand-frames", "version": 1, "source": "x"}', "units"),
        ('{"format": "hand-frames", "version": 1, "units": "mm", "source": 3}', "source"),
    ],
)
def test_header_errors_name_file_line_and_field(
    tmp_path: Path, first_line: str, field: str
) -> None:
    path = tmp_path / "s.jsonl"
    path.write_text(first_line + "\n" + _line(_frame_obj(0)) + "\n", encoding="utf-8")
    with pytest.raises(InputError) as e:
        HandFileDriver(HandFileConfig(path)).open()
    assert (e.value.path, e.value.line, e.value.field) == (str(path), 1, field)
    assert str(path) in str(e.value)


def test_binary_file_is_not_a_session(tmp_path: Path) -> None:
    path = tmp_path / "blob.jsonl"
    path.write_bytes(bytes(range(256)) * 4)
    with pytest.raises(InputError) as e:
        HandFileDriver(HandFileConfig(path)).open()
    assert (e.value.path, e.value.line, e.value.field) == (str(path), 1, "format")


def test_missing_file_and_folder(tmp_path: Path) -> None:
    for path, words in ((tmp_path / "nope.jsonl", "no such file"), (tmp_path, "folder")):
        with pytest.raises(InputError) as e:
            with HandFileDriver(HandFileConfig(path)) as d:
                list(d.frames())
        assert e.value.path == str(path) and words in str(e.value)


def test_header_extra_keys_are_kept(tmp_path: Path) -> None:
    path = _write(tmp_path / "s.jsonl", [], header={**HEADER, "rate_hz": 60, "generator": "g"})
    d = HandFileDriver(HandFileConfig(path))
    d.open()
    assert d.header is not None and d.header.extra == {"rate_hz": 60, "generator": "g"}
    assert d.header.source == "test"
    d.close()


# --- streaming --------------------------------------------------------------------------


def test_frames_are_yielded_before_the_rest_of_the_file_exists(tmp_path: Path, engine: str) -> None:
    path = _write(tmp_path / "s.jsonl", [_line(_frame_obj(0))])
    with HandFileDriver(HandFileConfig(path)) as d:
        it = d.frames()
        first = next(it)
        assert isinstance(first, HandFrame) and first.line == 2
        # Only now do the later lines (a bad one, then a good one) get written.
        with open(path, "a", encoding="utf-8") as f:
            f.write("{broken\n" + _line(_frame_obj(1)) + "\n")
        rest = list(it)
    assert [type(f) for f in rest] == [RejectedFrame, HandFrame]
    assert rest[0].line == 3


def test_frames_can_be_read_twice(tmp_path: Path) -> None:
    path = tmp_path / "s.jsonl"
    write_session(path, _frames(4))
    d = HandFileDriver(HandFileConfig(path))
    with d:
        a = [f.timestamp_us for f in d.frames()]
        b = [f.timestamp_us for f in d.frames()]
    assert a == b and len(a) == 4


# --- round trip -------------------------------------------------------------------------

HAND_ARRAYS = (
    "palm_position_mm",
    "palm_normal",
    "palm_direction",
    "palm_velocity_mm_s",
    "wrist_mm",
    "bones_mm",
    "bone_widths_mm",
)
HAND_SCALARS = ("confidence", "palm_width_mm", "grab_strength", "pinch_strength")


def assert_hand_equal_after_rounding(read: Any, orig: Any, decimals: int = 4) -> None:
    assert (read.id, read.type, read.is_extended) == (orig.id, orig.type, orig.is_extended)
    for name in HAND_ARRAYS:
        np.testing.assert_array_equal(getattr(read, name), np.round(getattr(orig, name), decimals))
    for name in HAND_SCALARS:
        assert getattr(read, name) == float(np.round(getattr(orig, name), decimals)), name


def test_round_trip_writer_driver(tmp_path: Path, engine: str) -> None:
    frames = _frames(20)
    path = tmp_path / "s.jsonl"
    with HandSessionWriter(path, source="unit test", header_extra={"rate_hz": 60}) as w:
        for f in frames:
            w.write(f)
    out = _read(path)
    assert len(out) == len(frames) and all(isinstance(f, HandFrame) for f in out)
    for got, want in zip(out, frames, strict=True):
        assert (got.frame_id, got.timestamp_us, len(got.hands)) == (
            want.frame_id,
            want.timestamp_us,
            len(want.hands),
        )
        for gh, wh in zip(got.hands, want.hands, strict=True):
            assert_hand_equal_after_rounding(gh, wh)
    # Writing what was read gives the same bytes.
    again = tmp_path / "again.jsonl"
    write_session(again, out, source="unit test", header_extra={"rate_hz": 60})
    assert again.read_bytes() == path.read_bytes()


def test_hand_json_helpers() -> None:
    hand = _frames(1)[0].hands[1]
    obj = hand_to_json(hand)
    assert_hand_equal_after_rounding(hand_from_json(json.loads(json.dumps(obj))), hand)
    obj["digits"][2]["bones"][1]["width"] = "wide"
    with pytest.raises(InputError) as e:
        hand_from_json(obj, "hands[1]")
    assert e.value.field == "hands[1].digits[2].bones[1].width"


def test_writer_refuses_time_going_back(tmp_path: Path) -> None:
    f0, f1 = _frames(2)
    with HandSessionWriter(tmp_path / "s.jsonl") as w:
        w.write(f1)
        with pytest.raises(InputError) as e:
            w.write(f0)
    assert e.value.field == "timestamp_us"


# --- registry ---------------------------------------------------------------------------


def test_registered_kind_and_format(tmp_path: Path) -> None:
    e = registry.entry("hands")
    assert e.file_format == "hand-frames" and e.config_cls is HandFileConfig
    with pytest.raises(InputError, match="hands needs a path"):
        e.from_arg(None)
    path = tmp_path / "s.jsonl"
    write_session(path, _frames(3))
    for d in (registry.create(f"hands:{path}"), registry.for_file(path)):
        assert isinstance(d, HandFileDriver)
        with d:
            assert sum(isinstance(f, HandFrame) for f in d.frames()) == 3


# --- robustness: nesting, implausible times, unwritable paths ---------------------------

DEEP = "[" * 200_000
DEEP_HEADER = "[" * 60_000  # deeper than the parser's limit, shorter than 64 KiB


@pytest.mark.parametrize(
    "text",
    [DEEP, '{"frame_id": 1, "timestamp_us": 5, "hands": [], "x": ' + DEEP, '{"a":' * 100_000],
    ids=["bare", "in an unknown key", "in an object"],
)
def test_deeply_nested_line_is_rejected(tmp_path: Path, engine: str, text: str) -> None:
    path = _write(tmp_path / "s.jsonl", [_line(_frame_obj(0)), text, _line(_frame_obj(1))])
    out = _read(path)
    assert [type(f) for f in out] == [HandFrame, RejectedFrame, HandFrame]
    assert (out[1].line, out[1].field) == (3, None)
    assert "nested too deeply" in out[1].reason
    assert out[1].timestamp_us == out[0].timestamp_us


@pytest.mark.parametrize("reader", ["driver", "registry"])
@pytest.mark.parametrize(
    "first_line,words",
    [
        (DEEP_HEADER, "nested too deeply"),
        ('{"format": "hand-frames", "x": ' + DEEP_HEADER, "nested too deeply"),
        ('{"format": "hand-frames", "pad": "' + "x" * 70_000 + '"}', "longer than"),
    ],
    ids=["deep", "deep in a key", "too long"],
)
def test_bad_header_line_names_file_and_line_1(
    tmp_path: Path, reader: str, first_line: str, words: str
) -> None:
    path = tmp_path / "s.jsonl"
    path.write_text(first_line + "\n" + _line(_frame_obj(0)) + "\n", encoding="utf-8")
    with pytest.raises(InputError) as e:
        if reader == "driver":
            HandFileDriver(HandFileConfig(path)).open()
        else:
            registry.for_file(path)
    assert (e.value.path, e.value.line, e.value.field) == (str(path), 1, "format")
    assert words in e.value.reason


def test_registry_reads_at_most_64_kib_of_line_1(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    path = tmp_path / "s.jsonl"
    path.write_bytes(b"x" * (10 * header_mod.MAX_HEADER_BYTES))  # one long line, no newline
    sizes: list[int] = []
    real_open = open

    class Spy:
        def __init__(self, f: Any) -> None:
            self.f = f

        def __enter__(self) -> Spy:
            return self

        def __exit__(self, *exc: object) -> None:
            self.f.close()

        def readline(self, size: int = -1) -> bytes:
            sizes.append(size)
            return self.f.readline(size)

    monkeypatch.setattr(header_mod, "open", lambda *a, **k: Spy(real_open(*a, **k)), raising=False)
    with pytest.raises(InputError) as e:
        registry.read_header(path)
    assert sizes == [header_mod.MAX_HEADER_BYTES]
    assert (e.value.line, e.value.field) == (1, "format") and "longer than" in e.value.reason


def test_registry_header_errors(tmp_path: Path) -> None:
    cases = [(b"\xff\xfe{}\n", "UTF-8"), (b"[1]\n", "JSON object"), (b"{}\n", "no 'format'")]
    for raw, words in cases:
        path = tmp_path / "s.jsonl"
        path.write_bytes(raw)
        with pytest.raises(InputError) as e:
            registry.read_header(path)
        assert (e.value.path, e.value.line, e.value.field) == (str(path), 1, "format")
        assert words in e.value.reason
    with pytest.raises(InputError, match="folder"):
        registry.read_header(tmp_path)


def _timed(i: int, ts: int) -> dict[str, Any]:
    obj = _frame_obj(i)
    obj["timestamp_us"] = ts
    return obj


def test_timestamp_jump_over_max_gap_is_rejected(tmp_path: Path, engine: str) -> None:
    t0 = 1_000_000
    day_us = 86_400 * 10**6
    lines = [
        _timed(0, t0),
        _timed(1, t0 + day_us),  # a corrupted time: one day later
        _timed(2, t0 + 600 * 10**6),  # exactly the maximum gap after t0: accepted
        _timed(0, t0 + 600 * 10**6 + 700 * 10**6),  # 700 s later: rejected
        _timed(1, t0 + 600 * 10**6 + 1),
    ]
    path = _write(tmp_path / "s.jsonl", [_line(o) for o in lines])
    out = _read(path)
    assert [type(f) for f in out] == [HandFrame, RejectedFrame, HandFrame, RejectedFrame, HandFrame]
    day, late = out[1], out[3]
    assert isinstance(day, RejectedFrame) and isinstance(late, RejectedFrame)
    for rej, gap_s in ((day, "86400.0 s"), (late, "700.0 s")):
        assert rej.field == "timestamp_us"
        assert gap_s in rej.reason and "600 s" in rej.reason
    # The last accepted time stays in force, also as the rejected frames' time.
    assert day.timestamp_us == t0
    assert late.timestamp_us == t0 + 600 * 10**6


def test_max_gap_s_is_configurable_and_validated(tmp_path: Path, engine: str) -> None:
    path = _write(tmp_path / "s.jsonl", [_line(_timed(0, 0)), _line(_timed(1, 2_000_001))])
    with HandFileDriver(HandFileConfig(path, max_gap_s=2.0)) as d:
        out = list(d.frames())
    assert [type(f) for f in out] == [HandFrame, RejectedFrame]
    assert "2.0 s" in out[1].reason and "max_gap_s = 2 s" in out[1].reason
    with HandFileDriver(HandFileConfig(path, max_gap_s=math.inf)) as d:
        assert all(isinstance(f, HandFrame) for f in d.frames())
    assert isinstance(registry.for_file(path, max_gap_s=5.0), HandFileDriver)
    for bad in (0, -1.0, math.nan, "600", True, None):
        with pytest.raises(InputError) as e:
            HandFileConfig(path, max_gap_s=bad)  # type: ignore[arg-type]
        assert e.value.field == "max_gap_s"


@pytest.mark.parametrize("ts", [2**63, -(2**63) - 1, 10**30])
def test_timestamp_outside_int64_is_rejected(tmp_path: Path, engine: str, ts: int) -> None:
    bad = _frame_obj(0)
    bad["timestamp_us"] = ts
    bad["confidence_extra"] = 1
    path = _write(tmp_path / "s.jsonl", [_line(bad), _line(_frame_obj(1))])
    out = _read(path)
    assert [type(f) for f in out] == [RejectedFrame, HandFrame]
    assert out[0].field == "timestamp_us" and "64-bit" in out[0].reason
    assert out[0].timestamp_us is None  # no accepted frame yet, and its own is unusable


def test_other_rejection_does_not_carry_an_implausible_time(tmp_path: Path, engine: str) -> None:
    f0 = _frame_obj(0)
    bad = _timed(1, f0["timestamp_us"] + 10**12)  # 11.6 days later, and a bad field
    bad["frame_id"] = "one"
    path = _write(tmp_path / "s.jsonl", [_line(f0), _line(bad)])
    out = _read(path)
    assert isinstance(out[1], RejectedFrame) and out[1].field == "frame_id"
    assert out[1].timestamp_us == f0["timestamp_us"]


def test_int64_limits_are_accepted(tmp_path: Path, engine: str) -> None:
    lines = [_timed(0, -(2**63)), _timed(1, 2**63 - 1)]
    path = _write(tmp_path / "s.jsonl", [_line(o) for o in lines])
    with HandFileDriver(HandFileConfig(path, max_gap_s=math.inf)) as d:
        out = list(d.frames())
    assert [f.timestamp_us for f in out] == [-(2**63), 2**63 - 1]
    assert all(isinstance(f, HandFrame) for f in out)


def test_frame_from_json_checks_time_like_the_driver() -> None:
    obj = _timed(1, 601 * 10**6)
    with pytest.raises(InputError) as e:
        frame_from_json(obj, 3, last_timestamp_us=0)
    assert (e.value.line, e.value.field) == (3, "timestamp_us") and "601.0 s" in e.value.reason
    assert (
        frame_from_json(obj, 3, last_timestamp_us=0, max_gap_s=700.0).timestamp_us
        == obj["timestamp_us"]
    )


@pytest.mark.parametrize("where", ["folder", "missing folder"])
def test_writer_open_names_an_unwritable_path(tmp_path: Path, where: str) -> None:
    path = tmp_path if where == "folder" else tmp_path / "nope" / "s.jsonl"
    w = HandSessionWriter(path)
    with pytest.raises(InputError) as e:
        with w:
            pass
    assert e.value.path == str(path) and e.value.reason.startswith("cannot write")
    assert ("is a folder" if where == "folder" else "does not exist") in e.value.reason
    with pytest.raises(InputError):
        w.write(_frames(1)[0])
