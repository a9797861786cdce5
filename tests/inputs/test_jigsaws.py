"""The JIGSAWS importer, on kinematics files made in JIGSAWS's layout in the test."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import inputs
from inputs.errors import InputError
from inputs.frames import MasterFrame
from inputs.master import (
    MasterFileConfig,
    MasterFileDriver,
    import_jigsaws,
    read_frames,
    read_transcription,
)
from inputs.master.jigsaws import (
    COLUMNS,
    Segment,
    column_name,
    frame_timestamp_us,
    quaternions_wxyz,
    read_kinematics,
)
from tests.fakes.jigsaws_files import (
    LEFT_AXIS,
    RIGHT_AXIS,
    gripper_rad,
    kinematics_line,
    left_angle_rad,
    left_position_m,
    quaternion_wxyz,
    right_angle_rad,
    right_position_m,
    rotation,
    write_kinematics,
)

TRANSCRIPTION = "1 20 G1 \n25 40 G5\n\n41 60 G11\n"


@pytest.fixture
def kinematics(tmp_path: Path) -> Path:
    return write_kinematics(tmp_path / "Suturing_B001.txt", 60)


def test_positions_rotations_and_grippers_come_back(kinematics: Path) -> None:
    frames = read_frames(kinematics)
    assert len(frames) == 60
    for k, f in enumerate(frames, start=1):
        assert (f.frame_id, f.line) == (k, k)
        assert f.timestamp_us == round((k - 1) * 1e6 / 30)
        assert f.clutch is False and f.operator_present is True and f.surgeme is None
        assert f.left is not None and f.right is not None
        np.testing.assert_allclose(f.left.position_m, left_position_m(k), atol=1e-12)
        np.testing.assert_allclose(f.right.position_m, right_position_m(k), atol=1e-12)
        # The matrices were written non-orthonormal; their nearest rotation is the true one.
        np.testing.assert_allclose(
            f.left.orientation_wxyz, quaternion_wxyz(LEFT_AXIS, left_angle_rad(k)), atol=1e-8
        )
        np.testing.assert_allclose(
            f.right.orientation_wxyz, quaternion_wxyz(RIGHT_AXIS, right_angle_rad(k)), atol=1e-8
        )
        assert f.left.gripper_rad == pytest.approx(gripper_rad("left", k), abs=1e-12)
        assert f.right.gripper_rad == pytest.approx(gripper_rad("right", k), abs=1e-12)
        assert f.left.orientation_wxyz[0] >= 0.0


def test_times_are_frame_numbers_at_30_hz() -> None:
    assert [frame_timestamp_us(k) for k in (1, 2, 3, 4, 31, 61)] == [
        0,
        33_333,
        66_667,
        100_000,
        1_000_000,
        2_000_000,
    ]


def test_transcription_labels_the_right_frames(kinematics: Path, tmp_path: Path) -> None:
    tr = tmp_path / "Suturing_B001_tr.txt"
    tr.write_text(TRANSCRIPTION, encoding="utf-8")
    assert read_transcription(tr, 60) == [
        Segment(1, 20, "G1"),
        Segment(25, 40, "G5"),
        Segment(41, 60, "G11"),
    ]
    labels = [f.surgeme for f in read_frames(kinematics, tr)]
    assert labels == ["G1"] * 20 + [None] * 4 + ["G5"] * 16 + ["G11"] * 20


def test_import_writes_a_master_tool_session(kinematics: Path, tmp_path: Path) -> None:
    tr = tmp_path / "tr.txt"
    tr.write_text(TRANSCRIPTION, encoding="utf-8")
    out = tmp_path / "s.jsonl"
    done = import_jigsaws(kinematics, out, transcription=tr)
    assert (done.frames, done.rate_hz, done.labelled_frames) == (60, 30.0, 56)
    assert done.duration_s == pytest.approx(59 / 30, abs=1e-6)
    assert done.surgemes == {"G1": 20, "G5": 16, "G11": 20}
    assert done.source == "jigsaws:Suturing_B001.txt"
    d = inputs.for_file(out)
    assert isinstance(d, MasterFileDriver)
    with d:
        got = list(d.frames())
        assert d.header is not None
        assert (d.header.rate_hz, d.header.source) == (30.0, "jigsaws:Suturing_B001.txt")
        assert d.header.extra == {
            "imported_from": "jigsaws",
            "transcription": "tr.txt",
            "task": "Suturing",
            "operator": "B",
            "trial": 1,
        }
    direct = read_frames(kinematics, tr)
    assert len(got) == 60
    for a, b in zip(direct, got, strict=True):
        assert isinstance(b, MasterFrame) and a.left is not None and b.left is not None
        assert (a.frame_id, a.timestamp_us, a.surgeme) == (b.frame_id, b.timestamp_us, b.surgeme)
        np.testing.assert_allclose(b.left.position_m, a.left.position_m, atol=5e-7)
        np.testing.assert_allclose(b.left.orientation_wxyz, a.left.orientation_wxyz, atol=1e-7)


def test_a_name_that_is_not_a_trial_adds_no_task(tmp_path: Path) -> None:
    src = write_kinematics(tmp_path / "kin.txt", 3)
    out = tmp_path / "s.jsonl"
    import_jigsaws(src, out)
    with MasterFileDriver(MasterFileConfig(out)) as d:
        assert d.header is not None and d.header.extra == {"imported_from": "jigsaws"}
    # A task name of two words.
    src = write_kinematics(tmp_path / "Knot_Tying_C003.txt", 2)
    import_jigsaws(src, out)
    with MasterFileDriver(MasterFileConfig(out)) as d:
        assert d.header is not None
        assert (d.header.extra["task"], d.header.extra["operator"]) == ("Knot_Tying", "C")


def test_column_names() -> None:
    assert column_name(1) == "left master position x"
    assert column_name(12) == "left master rotation R33"
    assert column_name(19) == "left master gripper angle"
    assert column_name(23) == "right master rotation R11"
    assert column_name(39) == "left slave position x"
    assert column_name(COLUMNS) == "right slave gripper angle"
    with pytest.raises(ValueError):
        column_name(77)


# --- bad input ----------------------------------------------------------------------------


def _error(path: Path, transcription: Path | None = None) -> InputError:
    with pytest.raises(InputError) as e:
        read_frames(path, transcription)
    return e.value


def test_a_line_without_76_columns(tmp_path: Path) -> None:
    short = " ".join(kinematics_line(7).split()[:75])
    e = _error(write_kinematics(tmp_path / "k.txt", 10, {7: short}))
    assert (e.path, e.line) == (str(tmp_path / "k.txt"), 7)
    assert "75 columns" in e.reason and "76" in e.reason


def test_a_column_that_is_not_a_number(tmp_path: Path) -> None:
    tokens = kinematics_line(4).split()
    tokens[22] = "abc"
    e = _error(write_kinematics(tmp_path / "k.txt", 10, {4: " ".join(tokens)}))
    assert e.line == 4
    assert "column 23 (right master rotation R11): 'abc' is not a number" in e.reason


def test_a_column_that_is_not_finite(tmp_path: Path) -> None:
    tokens = kinematics_line(2).split()
    tokens[60] = "nan"
    e = _error(write_kinematics(tmp_path / "k.txt", 5, {2: "\t".join(tokens)}))
    assert e.line == 2 and "column 61" in e.reason and "finite" in e.reason


@pytest.mark.parametrize(
    "matrix,side,words",
    [
        (np.diag([1.0, 1.0, -1.0]), "left", "determinant -1"),
        (1.5 * np.eye(3), "left", "||R^T R - I||"),
        (np.zeros((3, 3)), "right", "determinant 0"),
    ],
)
def test_a_matrix_that_is_not_a_rotation(
    tmp_path: Path, matrix: np.ndarray, side: str, words: str
) -> None:
    tokens = kinematics_line(5).split()
    first = 3 if side == "left" else 22
    tokens[first : first + 9] = [f"{v:.6f}" for v in matrix.reshape(-1)]
    e = _error(write_kinematics(tmp_path / "k.txt", 8, {5: " ".join(tokens)}))
    cols = "columns 4-12 (left" if side == "left" else "columns 23-31 (right"
    assert e.line == 5 and cols in e.reason and words in e.reason, e.reason


def test_blank_lines_are_skipped_and_an_empty_file_is_an_error(tmp_path: Path) -> None:
    path = tmp_path / "k.txt"
    path.write_text(kinematics_line(1) + "\n\n" + kinematics_line(2) + "\n\n", encoding="utf-8")
    values, lines = read_kinematics(path)
    assert values.shape == (2, 76) and lines == [1, 3]
    path.write_text("\n  \n", encoding="utf-8")
    assert "no kinematics lines" in _error(path).reason
    assert "no such file" in _error(tmp_path / "missing.txt").reason
    path.write_bytes(b"\x00\x01")
    assert "binary" in _error(path).reason


@pytest.mark.parametrize(
    "text,line,words",
    [
        ("1 20 G1\n21 30\n", 2, "expected 'START END GESTURE'"),
        ("1 x G1\n", 1, "must be integers"),
        ("0 5 G1\n", 1, "numbered from 1"),
        ("10 5 G1\n", 1, "before start frame"),
        ("1 20 G1\n41 61 G2\n", 2, "past the kinematics' last frame, 60"),
        ("1 20 G1\n\n15 30 G2\n", 3, "overlap frames 1..20 (G1, line 1)"),
    ],
)
def test_bad_transcription_names_the_line(
    kinematics: Path, tmp_path: Path, text: str, line: int, words: str
) -> None:
    tr = tmp_path / "tr.txt"
    tr.write_text(text, encoding="utf-8")
    e = _error(kinematics, tr)
    assert (e.path, e.line) == (str(tr), line)
    assert words in e.reason, e.reason


def test_a_failed_import_writes_nothing(tmp_path: Path) -> None:
    src = write_kinematics(tmp_path / "k.txt", 10, {9: "1 2 3"})
    out = tmp_path / "s.jsonl"
    with pytest.raises(InputError):
        import_jigsaws(src, out)
    assert not out.exists()
    with pytest.raises(InputError, match="input file itself"):
        import_jigsaws(src, src)
    assert src.read_text().count("\n") == 10


# --- the rotation conversion --------------------------------------------------------------


@settings(max_examples=200, deadline=None)
@given(
    st.lists(st.floats(-1.0, 1.0), min_size=4, max_size=4).filter(
        lambda v: math.sqrt(sum(x * x for x in v)) > 0.1
    )
)
def test_matrix_to_quaternion_inverts_quaternion_to_matrix(v: list[float]) -> None:
    q = np.asarray(v) / np.linalg.norm(v)
    w, x, y, z = q
    r = np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )
    (got,) = quaternions_wxyz(r[None])
    expected = q if q[0] >= 0 else -q
    assert np.allclose(got, expected, atol=1e-9) or (
        abs(q[0]) < 1e-9 and np.allclose(got, -expected, atol=1e-9)
    )


@pytest.mark.parametrize("angle", [0.0, 0.5, math.pi / 2, 3.0, math.pi])
@pytest.mark.parametrize("axis", [(1, 0, 0), (0, 1, 0), (0, 0, 1), (1, -2, 0.5)])
def test_rotations_about_known_axes(axis: tuple[float, float, float], angle: float) -> None:
    a = np.asarray(axis, dtype=np.float64) / np.linalg.norm(axis)
    (got,) = quaternions_wxyz(rotation(a, angle)[None])
    exp = quaternion_wxyz(a, angle)
    assert np.allclose(got, exp, atol=1e-12) or np.allclose(got, -exp, atol=1e-12)
