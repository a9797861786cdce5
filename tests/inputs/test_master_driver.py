"""The master-tool session driver: header checks, per-line rejections, round trips."""

from __future__ import annotations

import copy
import json
import math
import re
import time
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import inputs
from inputs import registry
from inputs.errors import InputError
from inputs.frames import MasterArm, MasterFrame, RejectedFrame
from inputs.jsonl import compact_json
from inputs.master import (
    MasterFileConfig,
    MasterFileDriver,
    MasterHeader,
    MasterSessionWriter,
    frame_from_json,
    frame_to_json,
)

HEADER = {"format": "master-tool", "version": 1, "units": "m", "rate_hz": 100.0, "source": "test"}
_DELETE = object()


def _unit(v: npt.ArrayLike) -> np.ndarray:
    q = np.asarray(v, dtype=np.float64)
    return q / np.linalg.norm(q)


def _arm(i: int, side: str) -> MasterArm:
    s = 1.0 if side == "left" else -1.0
    return MasterArm(
        position_m=np.array([0.1 * s + 1e-4 * i, 0.02, -0.05 - 2e-4 * i]),
        orientation_wxyz=_unit([1.0, 0.01 * i, -0.02 * s, 0.005 * i]),
        gripper_rad=0.3 + 0.001 * i,
    )


def _frames(n: int = 5) -> list[MasterFrame]:
    return [
        MasterFrame(
            frame_id=i,
            timestamp_us=10_000 * i,
            left=_arm(i, "left"),
            right=None if i == 2 else _arm(i, "right"),
            clutch=i == 3,
            operator_present=i != 4,
            surgeme=None if i == 0 else f"S{1 + i % 7}",
        )
        for i in range(n)
    ]


def _obj(i: int) -> dict[str, Any]:
    return frame_to_json(_frames(5)[i])


def _line(obj: Any) -> str:
    return json.dumps(obj, separators=(",", ":"))  # allow_nan: NaN literals written


def _write(path: Path, lines: list[str], header: dict[str, Any] | None = None) -> Path:
    head = _line(HEADER if header is None else header)
    path.write_text(head + "\n" + "".join(line + "\n" for line in lines), encoding="utf-8")
    return path


def _read(path: Path, **config: Any) -> list[MasterFrame | RejectedFrame]:
    with MasterFileDriver(MasterFileConfig(path, **config)) as d:
        return list(d.frames())  # type: ignore[arg-type]


def _set(obj: dict[str, Any], dotted: str, value: Any) -> None:
    """obj at a path like 'right.orientation_wxyz[2]' = value (or delete it)."""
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


def _same(a: MasterFrame, b: MasterFrame) -> bool:
    return json.dumps(frame_to_json(a)) == json.dumps(frame_to_json(b))


# --- round trips --------------------------------------------------------------------------


def test_write_read_gives_the_frames_back(tmp_path: Path) -> None:
    frames = _frames(5)
    path = tmp_path / "s.jsonl"
    with MasterSessionWriter(path, 100.0, "test", {"operator": "B", "task": "ring"}) as w:
        assert w.write_all(frames) == 5
    with inputs.for_file(path) as d:
        assert isinstance(d, MasterFileDriver)
        read = list(d.frames())
        assert d.header == MasterHeader(
            "master-tool", 1, "m", "test", 100.0, {"operator": "B", "task": "ring"}
        )
    got = [f for f in read if isinstance(f, MasterFrame)]
    assert len(got) == len(read)
    for a, b in zip(frames, got, strict=True):
        assert (a.frame_id, a.timestamp_us, a.clutch, a.operator_present, a.surgeme) == (
            b.frame_id,
            b.timestamp_us,
            b.clutch,
            b.operator_present,
            b.surgeme,
        )
        for side in ("left", "right"):
            x, y = a.arm(side), b.arm(side)
            assert (x is None) == (y is None)
            if x is not None and y is not None:
                np.testing.assert_allclose(y.position_m, x.position_m, atol=5e-7)
                np.testing.assert_allclose(y.orientation_wxyz, x.orientation_wxyz, atol=1e-7)
                assert abs(y.gripper_rad - x.gripper_rad) <= 5e-6
                assert not y.position_m.flags.writeable
    assert [f.line for f in got] == [2, 3, 4, 5, 6]
    assert got[2].right is None and got[0].surgeme is None and got[3].clutch


def test_rewrite_is_byte_identical(tmp_path: Path) -> None:
    rng = np.random.default_rng(7)
    frames = [
        MasterFrame(
            i,
            1000 + 10_000 * i,
            MasterArm(rng.normal(size=3) * 0.1, _unit(rng.normal(size=4)), float(rng.normal())),
            MasterArm(rng.normal(size=3) * 0.1, _unit(rng.normal(size=4)), -0.0),
            bool(rng.integers(2)),
            True,
            "G3" if i % 2 else None,
        )
        for i in range(300)
    ]
    a, b = tmp_path / "a.jsonl", tmp_path / "b.jsonl"
    with MasterSessionWriter(a, 100, "test", {"skill": "expert"}) as w:
        w.write_all(frames)
    with MasterFileDriver(MasterFileConfig(a)) as d:
        got = [f for f in d.frames() if isinstance(f, MasterFrame)]
        header = d.header
    assert header is not None and len(got) == 300
    with MasterSessionWriter(b, header.rate_hz, header.source, dict(header.extra)) as w:
        w.write_all(got)
    assert a.read_bytes() == b.read_bytes()
    assert '"rate_hz":100.0' in a.read_text().splitlines()[0]
    assert not re.search(r"-0\.0[,\]}]", a.read_text())  # -0.0 is written as 0.0


_num = st.floats(min_value=-10.0, max_value=10.0, allow_nan=False)
_quat = st.lists(st.floats(-1.0, 1.0), min_size=4, max_size=4).filter(
    lambda v: math.sqrt(sum(x * x for x in v)) > 0.1
)
_arms = st.builds(
    lambda p, q, g: MasterArm(np.array(p), _unit(q), g),
    st.lists(_num, min_size=3, max_size=3),
    _quat,
    _num,
)


@settings(max_examples=200, deadline=None)
@given(
    st.none() | _arms,
    st.none() | _arms,
    st.booleans(),
    st.booleans(),
    st.none() | st.sampled_from(["S1", "S7", "G15"]),
)
def test_json_round_trip_is_a_fixed_point(
    left: MasterArm | None, right: MasterArm | None, clutch: bool, present: bool, s: str | None
) -> None:
    frame = MasterFrame(3, 42, left, right, clutch, present, s)
    text = compact_json(frame_to_json(frame))
    again = frame_from_json(json.loads(text))
    assert compact_json(frame_to_json(again)) == text
    for arm in (again.left, again.right):
        if arm is not None:
            assert abs(np.linalg.norm(arm.orientation_wxyz) - 1.0) <= 1e-6


def test_frames_again_starts_over(tmp_path: Path) -> None:
    path = _write(tmp_path / "s.jsonl", [_line(_obj(0)), _line(_obj(1))])
    with MasterFileDriver(MasterFileConfig(path)) as d:
        first = list(d.frames())
        second = list(d.frames())
    assert len(first) == len(second) == 2
    assert all(_same(a, b) for a, b in zip(first, second, strict=True))  # type: ignore[arg-type]


def test_a_minute_at_100_hz_reads_well_under_a_second(tmp_path: Path) -> None:
    frames = [
        MasterFrame(i, 10_000 * i, _arm(i % 50, "left"), _arm(i % 50, "right"), False, True)
        for i in range(6000)
    ]
    path = tmp_path / "s.jsonl"
    with MasterSessionWriter(path, 100.0, "test") as w:
        w.write_all(frames)
    t0 = time.perf_counter()
    out = _read(path)
    wall_s = time.perf_counter() - t0
    assert len(out) == 6000 and all(isinstance(f, MasterFrame) for f in out)
    assert wall_s < 1.0


# --- rejected lines -----------------------------------------------------------------------

# (name, path to change, new value or _DELETE, expected field, words in the reason)
BAD_FIELDS = [
    ("missing frame_id", "frame_id", _DELETE, "frame_id", "missing"),
    ("float frame_id", "frame_id", 3.0, "frame_id", "integer"),
    ("bool frame_id", "frame_id", True, "frame_id", "integer"),
    ("missing time", "timestamp_us", _DELETE, "timestamp_us", "missing"),
    ("string time", "timestamp_us", "100", "timestamp_us", "integer"),
    ("missing arm", "left", _DELETE, "left", "missing"),
    ("arm not an object", "right", [1, 2, 3], "right", "expected an object"),
    ("missing position", "left.position_m", _DELETE, "left.position_m", "missing"),
    ("short position", "left.position_m", [0.0, 1.0], "left.position_m", "3 numbers"),
    ("position not a list", "right.position_m", {"x": 1}, "right.position_m", "list of 3"),
    ("string component", "left.position_m[1]", "0.1", "left.position_m[1]", "a string"),
    ("null component", "right.position_m[0]", None, "right.position_m[0]", "null"),
    ("NaN component", "left.position_m[2]", math.nan, "left.position_m[2]", "finite"),
    ("Infinity gripper", "right.gripper_rad", math.inf, "right.gripper_rad", "finite"),
    ("huge integer", "left.position_m[0]", 10**400, "left.position_m[0]", "out of range"),
    ("bool gripper", "left.gripper_rad", True, "left.gripper_rad", "boolean"),
    ("missing gripper", "right.gripper_rad", _DELETE, "right.gripper_rad", "missing"),
    (
        "string in quaternion",
        "right.orientation_wxyz[2]",
        "0",
        "right.orientation_wxyz[2]",
        "expected a number",
    ),
    (
        "three-component quaternion",
        "left.orientation_wxyz",
        [1.0, 0.0, 0.0],
        "left.orientation_wxyz",
        "4 numbers",
    ),
    (
        "non-unit quaternion",
        "right.orientation_wxyz",
        [1.0, 0.0, 0.0, 0.5],
        "right.orientation_wxyz",
        "norm 1.11803",
    ),
    (
        "zero quaternion",
        "left.orientation_wxyz",
        [0, 0, 0, 0],
        "left.orientation_wxyz",
        "not a unit quaternion: norm 0",
    ),
    ("clutch not bool", "clutch", "yes", "clutch", "true or false"),
    ("clutch missing", "clutch", _DELETE, "clutch", "missing"),
    ("presence as int", "operator_present", 1, "operator_present", "true or false"),
    ("surgeme number", "surgeme", 3, "surgeme", "string"),
    ("empty surgeme", "surgeme", "", "surgeme", "non-empty"),
]


@pytest.mark.parametrize("name,where,value,field,words", BAD_FIELDS, ids=[b[0] for b in BAD_FIELDS])
def test_bad_field_is_rejected_and_reading_goes_on(
    tmp_path: Path, name: str, where: str, value: Any, field: str, words: str
) -> None:
    good1, bad, good2 = _obj(1), _obj(3), _obj(4)
    _set(bad, where, value)
    path = _write(tmp_path / "s.jsonl", [_line(good1), _line(bad), _line(good2)])
    out = _read(path)
    assert [type(f) for f in out] == [MasterFrame, RejectedFrame, MasterFrame]
    rej = out[1]
    assert isinstance(rej, RejectedFrame)
    assert (rej.path, rej.line, rej.field, rej.stream) == (str(path), 3, field, "master")
    assert words in rej.reason, rej.reason
    assert rej.message.startswith(f"{path}:3: field '{field}': ")
    # The line's own time is usable (it increases), so the rejection carries it.
    if field != "timestamp_us":
        assert rej.timestamp_us == bad["timestamp_us"]
    else:
        assert rej.timestamp_us == good1["timestamp_us"]
    if field != "frame_id":
        assert rej.frame_id == bad["frame_id"]
    assert isinstance(out[2], MasterFrame) and out[2].line == 4


@pytest.mark.parametrize(
    "text", ['{"frame_id": 1, "timestamp_us": ', "not json", "[1, 2]", '"a string"', "{} {}"]
)
def test_malformed_line_is_rejected(tmp_path: Path, text: str) -> None:
    path = _write(tmp_path / "s.jsonl", [_line(_obj(0)), text, _line(_obj(1))])
    out = _read(path)
    assert [type(f) for f in out] == [MasterFrame, RejectedFrame, MasterFrame]
    rej = out[1]
    assert isinstance(rej, RejectedFrame)
    assert rej.line == 3 and rej.field is None and rej.stream == "master"
    assert rej.timestamp_us == out[0].timestamp_us  # the last good sample's time


def test_invalid_utf8_line_is_rejected(tmp_path: Path) -> None:
    path = _write(tmp_path / "s.jsonl", [_line(_obj(0))])
    with open(path, "ab") as f:
        f.write(b'{"frame_id": \xff}\n' + _line(_obj(1)).encode() + b"\n")
    out = _read(path)
    assert [type(f) for f in out] == [MasterFrame, RejectedFrame, MasterFrame]
    assert out[1].line == 3 and "UTF-8" in out[1].reason  # type: ignore[union-attr]


def test_nan_and_overflow_literals_in_text(tmp_path: Path) -> None:
    # Written by hand, as a foreign writer would: NaN, and a number that overflows.
    nan, big = _obj(1), _obj(3)
    nan["left"]["gripper_rad"] = 12345.5
    big["right"]["position_m"][1] = 12345.5
    lines = [_line(nan).replace("12345.5", "NaN"), _line(big).replace("12345.5", "1e999")]
    path = _write(tmp_path / "s.jsonl", [_line(_obj(0)), *lines])
    out = _read(path)
    assert [type(f) for f in out] == [MasterFrame, RejectedFrame, RejectedFrame]
    assert out[1].field == "left.gripper_rad" and "finite" in out[1].reason  # type: ignore[union-attr]
    assert out[2].field == "right.position_m[1]" and "finite" in out[2].reason  # type: ignore[union-attr]


def test_time_going_backwards_compares_with_last_accepted(tmp_path: Path) -> None:
    f0, f1, f2 = _obj(1), _obj(2), _obj(3)
    broken = copy.deepcopy(f1)
    broken["clutch"] = "no"  # rejected, so its time does not count
    same = copy.deepcopy(f1)
    same["timestamp_us"] = f0["timestamp_us"]
    back = copy.deepcopy(f1)
    back["timestamp_us"] = f0["timestamp_us"] - 5
    lines = [_line(f0), _line(broken), _line(same), "", "  ", _line(back), _line(f1), _line(f2)]
    out = _read(_write(tmp_path / "s.jsonl", lines))
    assert [type(f).__name__ for f in out] == [
        "MasterFrame",
        "RejectedFrame",
        "RejectedFrame",
        "RejectedFrame",
        "MasterFrame",
        "MasterFrame",
    ]
    assert out[1].timestamp_us == f1["timestamp_us"]  # its own, usable time
    for rej, line in ((out[2], 4), (out[3], 7)):  # blank lines 5 and 6 skipped
        assert isinstance(rej, RejectedFrame)
        assert rej.field == "timestamp_us" and rej.line == line
        assert "does not increase" in rej.reason
        assert rej.timestamp_us == f0["timestamp_us"]  # the last accepted sample's
    assert [f.line for f in out if isinstance(f, MasterFrame)] == [2, 8, 9]


def test_a_jump_past_max_gap_is_rejected(tmp_path: Path) -> None:
    f0, f1, f2 = _obj(0), _obj(1), _obj(2)
    f1["timestamp_us"] = f0["timestamp_us"] + 601_000_000
    out = _read(_write(tmp_path / "s.jsonl", [_line(f0), _line(f1), _line(f2)]))
    assert isinstance(out[1], RejectedFrame) and out[1].field == "timestamp_us"
    assert "max_gap_s = 600 s" in out[1].reason
    assert isinstance(out[2], MasterFrame)
    # The check can be widened, or turned off.
    out = _read(_write(tmp_path / "t.jsonl", [_line(f0), _line(f1)]), max_gap_s=math.inf)
    assert all(isinstance(f, MasterFrame) for f in out)
    with pytest.raises(InputError, match="max_gap_s"):
        MasterFileConfig(tmp_path / "t.jsonl", max_gap_s=0)


def test_nearly_unit_quaternion_is_normalised(tmp_path: Path) -> None:
    near, kept = _obj(1), _obj(2)
    near["left"]["orientation_wxyz"] = [1.0009, 0.0, 0.0, 0.0]
    kept["left"]["orientation_wxyz"] = [1.0000004, 0.0, 0.0, 0.0]
    out = _read(_write(tmp_path / "s.jsonl", [_line(near), _line(kept)]))
    a, b = out
    assert isinstance(a, MasterFrame) and isinstance(b, MasterFrame)
    assert a.left is not None and b.left is not None
    assert a.left.orientation_wxyz.tolist() == [1.0, 0.0, 0.0, 0.0]
    # Within the writer's rounding, the quaternion is kept as written.
    assert b.left.orientation_wxyz.tolist() == [1.0000004, 0.0, 0.0, 0.0]


def test_null_arms_unknown_keys_and_integers(tmp_path: Path) -> None:
    obj = {
        "frame_id": 9,
        "timestamp_us": 5,
        "left": None,
        "right": {"position_m": [0, 1, 2], "orientation_wxyz": [0, 0, 1, 0], "gripper_rad": 0},
        "clutch": False,
        "operator_present": False,
        "surgeme": None,
        "comment": {"ignored": True},
    }
    (frame,) = _read(_write(tmp_path / "s.jsonl", [_line(obj)]))
    assert isinstance(frame, MasterFrame)
    assert frame.left is None and frame.surgeme is None and frame.arm("left") is None
    assert frame.right is not None and frame.right.position_m.dtype == np.float64
    assert frame.right.position_m.tolist() == [0.0, 1.0, 2.0]
    assert isinstance(frame.right.gripper_rad, float)


def test_frame_from_json_raises_naming_the_field() -> None:
    obj = _obj(1)
    obj["right"]["orientation_wxyz"][2] = "x"
    with pytest.raises(InputError) as e:
        frame_from_json(obj, line=7)
    assert (e.value.line, e.value.field) == (7, "right.orientation_wxyz[2]")
    assert "7: field 'right.orientation_wxyz[2]'" in str(e.value)


# --- header -------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "change,field,words",
    [
        ({"format": "hand-frames"}, "format", "this driver reads 'master-tool'"),
        ({"version": 2}, "version", "unsupported version 2"),
        ({"units": "mm"}, "units", "expected 'm'"),
        ({"source": 3}, "source", "must be a string"),
        ({"rate_hz": _DELETE}, "rate_hz", "no 'rate_hz'"),
        ({"rate_hz": 0}, "rate_hz", "> 0"),
        ({"rate_hz": -100.0}, "rate_hz", "> 0"),
        ({"rate_hz": "100"}, "rate_hz", "'100'"),
        ({"rate_hz": True}, "rate_hz", "True"),
        ({"rate_hz": math.inf}, "rate_hz", "finite"),
    ],
)
def test_bad_header_names_line_1_and_the_field(
    tmp_path: Path, change: dict[str, Any], field: str, words: str
) -> None:
    header = dict(HEADER)
    for k, v in change.items():
        if v is _DELETE:
            del header[k]
        else:
            header[k] = v
    path = _write(tmp_path / "s.jsonl", [_line(_obj(0))], header=header)
    with pytest.raises(InputError) as e:
        MasterFileDriver(MasterFileConfig(path)).open()
    assert (e.value.path, e.value.line, e.value.field) == (str(path), 1, field)
    assert words in e.value.reason, e.value.reason


def test_header_that_is_not_json(tmp_path: Path) -> None:
    path = tmp_path / "s.jsonl"
    path.write_text("hello\n", encoding="utf-8")
    with pytest.raises(InputError) as e:
        MasterFileDriver(MasterFileConfig(path)).open()
    assert (e.value.line, e.value.field) == (1, "format")


def test_extra_header_keys_are_kept(tmp_path: Path) -> None:
    header = {**HEADER, "operator": "C", "skill": "novice", "target": "t1"}
    path = _write(tmp_path / "s.jsonl", [], header=header)
    with MasterFileDriver(MasterFileConfig(path)) as d:
        assert list(d.frames()) == []
        assert d.header is not None
        assert d.header.extra == {"operator": "C", "skill": "novice", "target": "t1"}
        assert d.header.rate_hz == 100.0 and d.header.source == "test"


# --- registry -----------------------------------------------------------------------------


def test_registry_picks_the_master_driver(tmp_path: Path) -> None:
    path = _write(tmp_path / "s.jsonl", [_line(_obj(0))])
    assert "master" in inputs.kinds()
    e = registry.entry("master")
    assert e.file_format == "master-tool" and e.config_cls is MasterFileConfig
    d = registry.for_file(path)
    assert isinstance(d, MasterFileDriver) and d.kind == "master"
    assert d.streams == ("master",)
    assert d.description == f"master:{path}"
    d2 = inputs.create(f"master:{path}")
    assert isinstance(d2, MasterFileDriver)
    with d2:
        assert len(list(d2.frames())) == 1
    with pytest.raises(InputError, match="needs a path"):
        inputs.create("master")


# --- writer -------------------------------------------------------------------------------


def test_writer_refuses_what_the_reader_would_reject(tmp_path: Path) -> None:
    path = tmp_path / "s.jsonl"
    bad_q = MasterArm(np.zeros(3), np.array([1.0, 0.0, 0.0, 0.1]), 0.0)
    nan = MasterArm(np.array([0.0, math.nan, 0.0]), np.array([1.0, 0.0, 0.0, 0.0]), 0.0)
    with MasterSessionWriter(path, 100.0, "test") as w:
        w.write(_frames(2)[0])
        with pytest.raises(InputError) as e:
            w.write(MasterFrame(1, 20_000, bad_q, None, False, True))
        assert e.value.field == "left.orientation_wxyz" and "frame 1" in e.value.reason
        with pytest.raises(InputError) as e:
            w.write(MasterFrame(2, 30_000, None, nan, False, True))
        assert e.value.field == "right.position_m[1]"
        with pytest.raises(InputError, match="not after"):
            w.write(_frames(2)[0])
        w.write(_frames(2)[1])
    assert len(_read(path)) == 2


@pytest.mark.parametrize(
    "kwargs,field",
    [
        ({"rate_hz": 0.0}, "rate_hz"),
        ({"rate_hz": math.nan}, "rate_hz"),
        ({"header_extra": {"rate_hz": 5}}, "rate_hz"),
        ({"header_extra": {"format": "x"}}, "format"),
    ],
)
def test_writer_arguments_are_checked(tmp_path: Path, kwargs: dict[str, Any], field: str) -> None:
    args: dict[str, Any] = {"rate_hz": 100.0, "source": "test", **kwargs}
    with pytest.raises(InputError) as e:
        MasterSessionWriter(tmp_path / "s.jsonl", **args)
    assert e.value.field == field


def test_writer_names_an_unwritable_path(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="does not exist"):
        with MasterSessionWriter(tmp_path / "no" / "s.jsonl", 100.0, "test"):
            pass
