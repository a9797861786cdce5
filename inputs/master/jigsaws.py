"""Import JIGSAWS kinematics as a master-tool session.

JIGSAWS (the JHU-ISI Gesture and Skill Assessment Working Set) recorded a da Vinci's
masters and patient-side arms at 30 Hz. Each trial's `kinematics/AllGestures/*.txt` is
one line a frame, 76 whitespace-separated numbers, no header:

| columns (1-based) | what |
| --- | --- |
| 1-3 | left master tool tip position x, y, z [m] |
| 4-12 | left master tool tip rotation matrix R11 R12 R13 R21 ... R33 (row-major) |
| 13-15 | left master tool tip linear velocity [m/s] |
| 16-18 | left master tool tip angular velocity [rad/s] |
| 19 | left master gripper angle [rad] |
| 20-38 | right master, the same 19 |
| 39-76 | the two patient-side (slave) arms, the same layout: read, checked, not used |

A trial's `transcriptions/*.txt` labels frames with gestures, a line `START END G#`
(1-based, inclusive frame numbers).

The importer keeps the positions, the rotations (as unit quaternions, w first) and the
gripper angles; the velocities are dropped (they follow from the positions). JIGSAWS
recorded no pedals: every sample has the clutch released and the operator present.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from inputs.errors import InputError
from inputs.frames import MasterArm, MasterFrame
from inputs.master.driver import MasterSessionWriter

COLUMNS = 76
RATE_HZ = 30
# Columns of one master arm, and where each arm starts (0-based offsets).
ARM_COLUMNS = 19
ARM_OFFSETS = {"left": 0, "right": 19}
# Largest ||R^T R - I|| (Frobenius) accepted of a JIGSAWS rotation matrix; within it the
# matrix is replaced by the nearest rotation (JIGSAWS matrices are slightly
# non-orthonormal, from the recording's rounding and the kinematic chain's calibration).
ROTATION_TOLERANCE = 0.05
_ARM_FIELDS = (
    *(f"position {a}" for a in "xyz"),
    *(f"rotation R{i}{j}" for i in "123" for j in "123"),
    *(f"linear velocity {a}" for a in "xyz"),
    *(f"angular velocity {a}" for a in "xyz"),
    "gripper angle",
)
# JIGSAWS trial names: Suturing_B001, Knot_Tying_C003, Needle_Passing_D005.
_TRIAL_NAME = re.compile(r"^(?P<task>[A-Za-z_]+?)_(?P<operator>[A-Z])(?P<trial>\d{3})$")


def column_name(column: int) -> str:
    """What a 1-based JIGSAWS kinematics column holds, e.g. 23 -> "right master rotation R11"."""
    if not 1 <= column <= COLUMNS:
        raise ValueError(f"JIGSAWS kinematics have columns 1..{COLUMNS}, not {column}")
    arm, offset = divmod(column - 1, ARM_COLUMNS)
    who = ("left master", "right master", "left slave", "right slave")[arm]
    return f"{who} {_ARM_FIELDS[offset]}"


class Segment(NamedTuple):
    """One labelled stretch of a transcription: frames `start_frame`..`end_frame`
    (1-based, inclusive) are `label`."""

    start_frame: int
    end_frame: int
    label: str


@dataclass(frozen=True)
class JigsawsImport:
    """What `import_jigsaws` wrote.

    Attributes:
        out: the session file written.
        source: its header's "source".
        frames: samples written.
        rate_hz: their rate [Hz].
        duration_s: time from the first sample to the last [s].
        labelled_frames: samples with a surgeme label.
        surgemes: samples per label, in order of first appearance.
    """

    out: Path
    source: str
    frames: int
    rate_hz: float
    duration_s: float
    labelled_frames: int
    surgemes: dict[str, int] = field(default_factory=dict)

    def to_json(self) -> dict[str, object]:
        return {
            "out": str(self.out),
            "source": self.source,
            "frames": self.frames,
            "rate_hz": self.rate_hz,
            "duration_s": self.duration_s,
            "labelled_frames": self.labelled_frames,
            "surgemes": dict(self.surgemes),
        }


def _read_text(path: Path, what: str) -> str:
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise InputError("no such file", path=path) from None
    except IsADirectoryError:
        raise InputError(f"is a folder, not a {what}", path=path) from None
    except OSError as e:
        raise InputError(f"cannot be read: {e.strerror}", path=path) from None
    if b"\x00" in data:
        raise InputError(f"binary data, not a {what}", path=path)
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError:
        raise InputError(f"not UTF-8 text, so not a {what}", path=path) from None


def frame_timestamp_us(frame: int) -> int:
    """The time of 1-based JIGSAWS frame `frame` [us]: (frame - 1) / 30 s, rounded."""
    # Integer arithmetic, rounding half up: the same on every machine.
    return ((frame - 1) * 2_000_000 + RATE_HZ) // (2 * RATE_HZ)


def read_kinematics(path: str | Path) -> tuple[npt.NDArray[np.float64], list[int]]:
    """The numbers of a JIGSAWS kinematics file.

    Blank lines are skipped; every other line is one frame.

    Returns:
        (N, 76) values, one row a frame, and the file's 1-based line number of each row.

    Raises:
        InputError: naming the file, and the line and column at fault: a line without 76
            columns, a column that is not a finite number, a file with no frames.
    """
    p = Path(path)
    text = _read_text(p, "JIGSAWS kinematics file")
    rows: list[list[float]] = []
    lines: list[int] = []
    for lineno, raw in enumerate(text.splitlines(), start=1):
        tokens = raw.split()
        if not tokens:
            continue
        if len(tokens) != COLUMNS:
            raise InputError(
                f"{len(tokens)} columns; a JIGSAWS kinematics line has {COLUMNS} (left master "
                "1-19, right master 20-38, slave arms 39-76)",
                path=p,
                line=lineno,
            )
        try:
            rows.append([float(t) for t in tokens])
        except ValueError:
            col, tok = next((i + 1, t) for i, t in enumerate(tokens) if not _is_float(t))
            raise InputError(
                f"column {col} ({column_name(col)}): {tok[:20]!r} is not a number",
                path=p,
                line=lineno,
            ) from None
        lines.append(lineno)
    if not rows:
        raise InputError("no kinematics lines (expected 76 numbers a line)", path=p)
    values = np.array(rows, dtype=np.float64)
    bad = ~np.isfinite(values)
    if bad.any():
        r, c = (int(i) for i in np.argwhere(bad)[0])
        raise InputError(
            f"column {c + 1} ({column_name(c + 1)}): {float(values[r, c])!r} is not a finite number",
            path=p,
            line=lines[r],
        )
    return values, lines


def _is_float(token: str) -> bool:
    try:
        float(token)
    except ValueError:
        return False
    return True


def read_transcription(path: str | Path, n_frames: int | None = None) -> list[Segment]:
    """The labelled segments of a JIGSAWS transcription (`START END G#` a line).

    Args:
        path: the transcription file.
        n_frames: the kinematics' frame count; a segment past it is an error.

    Raises:
        InputError: naming the file and line: not three fields, a frame number that is
            not an integer >= 1, an end before its start, a segment past the last frame,
            or one that overlaps an earlier one.
    """
    p = Path(path)
    text = _read_text(p, "JIGSAWS transcription")
    segments: list[Segment] = []
    seg_lines: list[int] = []
    for lineno, raw in enumerate(text.splitlines(), start=1):
        tokens = raw.split()
        if not tokens:
            continue

        def bad(reason: str, lineno: int = lineno) -> InputError:
            return InputError(reason, path=p, line=lineno)

        if len(tokens) != 3:
            raise bad(f"expected 'START END GESTURE' (e.g. '1 85 G1'), got {raw.strip()[:40]!r}")
        start_s, end_s, label = tokens
        try:
            start, end = int(start_s), int(end_s)
        except ValueError:
            raise bad(
                f"frame numbers must be integers, got {start_s[:20]!r} and {end_s[:20]!r}"
            ) from None
        if start < 1:
            raise bad(f"start frame {start}; frames are numbered from 1")
        if end < start:
            raise bad(f"end frame {end} is before start frame {start}")
        if n_frames is not None and end > n_frames:
            raise bad(f"frames {start}..{end} run past the kinematics' last frame, {n_frames}")
        for other, other_line in zip(segments, seg_lines, strict=True):
            if start <= other.end_frame and other.start_frame <= end:
                raise bad(
                    f"frames {start}..{end} overlap frames {other.start_frame}.."
                    f"{other.end_frame} ({other.label}, line {other_line})"
                )
        segments.append(Segment(start, end, label))
        seg_lines.append(lineno)
    return segments


def _rotations(
    values: npt.NDArray[np.float64],
    offset: int,
    side: str,
    lines: list[int],
    path: Path,
    tolerance: float,
) -> npt.NDArray[np.float64]:
    """(N, 3, 3) rotations of one arm's columns, each the nearest to its matrix."""
    m = values[:, offset + 3 : offset + 12].reshape(-1, 3, 3)  # row-major R11 R12 R13 ...
    eye = np.eye(3)
    err = np.linalg.norm(np.einsum("nki,nkj->nij", m, m) - eye, axis=(1, 2))
    det = np.linalg.det(m)
    bad = ~((err <= tolerance) & (det > 0.0))
    if bad.any():
        k = int(np.argmax(bad))
        cols = f"columns {offset + 4}-{offset + 12} ({side} master rotation)"
        if det[k] <= 0.0:
            why = f"determinant {det[k]:.3g}; a rotation's is +1"
        else:
            why = f"||R^T R - I|| = {err[k]:.3g}, more than the {tolerance:g} accepted"
        raise InputError(f"{cols}: not a rotation matrix: {why}", path=path, line=lines[k])
    u, _, vt = np.linalg.svd(m)
    return u @ vt  # det(m) > 0, so this is the nearest proper rotation


def quaternions_wxyz(rotations: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    """(N, 3, 3) rotation matrices -> (N, 4) unit quaternions (w, x, y, z), w >= 0.

    Shepperd's method: each row is computed from the largest of 4w², 4x², 4y², 4z², so
    no division is by a small number.
    """
    r = np.asarray(rotations, dtype=np.float64)
    m00, m01, m02 = r[:, 0, 0], r[:, 0, 1], r[:, 0, 2]
    m10, m11, m12 = r[:, 1, 0], r[:, 1, 1], r[:, 1, 2]
    m20, m21, m22 = r[:, 2, 0], r[:, 2, 1], r[:, 2, 2]
    t = m00 + m11 + m22
    four_sq = np.stack([1.0 + t, 1.0 + 2.0 * m00 - t, 1.0 + 2.0 * m11 - t, 1.0 + 2.0 * m22 - t])
    k = np.argmax(four_sq, axis=0)
    s = 2.0 * np.sqrt(np.maximum(four_sq[k, np.arange(len(k))], 1e-300))  # 4 * the largest
    a, b, c = m21 - m12, m02 - m20, m10 - m01  # 4w·(x, y, z)
    d, e, f = m01 + m10, m02 + m20, m12 + m21  # 4x·y, 4x·z, 4y·z
    q = np.select(
        [k[:, None] == 0, k[:, None] == 1, k[:, None] == 2],
        [
            np.stack([s / 4, a / s, b / s, c / s], axis=1),
            np.stack([a / s, s / 4, d / s, e / s], axis=1),
            np.stack([b / s, d / s, s / 4, f / s], axis=1),
        ],
        np.stack([c / s, e / s, f / s, s / 4], axis=1),
    )
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    q *= np.where(q[:, :1] < 0.0, -1.0, 1.0)
    return q


def read_frames(
    path: str | Path,
    transcription: str | Path | None = None,
    *,
    rotation_tolerance: float = ROTATION_TOLERANCE,
) -> list[MasterFrame]:
    """The master-tool samples of a JIGSAWS kinematics file.

    Sample k (1-based, the k-th non-blank line) has `frame_id` k and `timestamp_us`
    (k - 1) / 30 s; its `line` is the kinematics file's line.

    Args:
        path: the kinematics file.
        transcription: a transcription labelling the frames' `surgeme`; frames in no
            segment are unlabelled.
        rotation_tolerance: largest ||R^T R - I|| accepted of a rotation matrix.

    Raises:
        InputError: naming the file, line and column (or column range) at fault.
    """
    p = Path(path)
    values, lines = read_kinematics(p)
    n = len(values)
    labels: list[str | None] = [None] * n
    if transcription is not None:
        for seg in read_transcription(transcription, n):
            labels[seg.start_frame - 1 : seg.end_frame] = [seg.label] * (
                seg.end_frame - seg.start_frame + 1
            )
    arms: dict[str, list[MasterArm]] = {}
    for side, offset in ARM_OFFSETS.items():
        rot = _rotations(values, offset, side, lines, p, rotation_tolerance)
        quat = quaternions_wxyz(rot)
        pos = np.ascontiguousarray(values[:, offset : offset + 3])
        pos.setflags(write=False)
        quat.setflags(write=False)
        grip = values[:, offset + 18].tolist()
        arms[side] = [
            MasterArm(position_m=pos[i], orientation_wxyz=quat[i], gripper_rad=grip[i])
            for i in range(n)
        ]
    return [
        MasterFrame(
            frame_id=i + 1,
            timestamp_us=frame_timestamp_us(i + 1),
            left=arms["left"][i],
            right=arms["right"][i],
            clutch=False,
            operator_present=True,
            surgeme=labels[i],
            line=lines[i],
        )
        for i in range(n)
    ]


def import_jigsaws(
    kinematics: str | Path,
    out: str | Path,
    *,
    transcription: str | Path | None = None,
    rotation_tolerance: float = ROTATION_TOLERANCE,
) -> JigsawsImport:
    """Convert a JIGSAWS kinematics file (and its transcription) to a master-tool session.

    Everything is read and checked before `out` is created, so a bad input leaves no
    half-written session. The header's source is "jigsaws:NAME" (the file's name), rate
    30 Hz, with "imported_from": "jigsaws", the transcription's name when one is given,
    and the task, operator and trial when the name is a JIGSAWS trial's
    (e.g. "Suturing_B001").

    Raises:
        InputError: a bad input (naming file, line and column), `out` the input itself,
            or `out` cannot be written.
    """
    src = Path(kinematics)
    dst = Path(out)
    for given in (src, Path(transcription) if transcription is not None else None):
        if given is not None and dst.resolve() == given.resolve():
            raise InputError(
                "the session to write is an input file itself; give another --out", path=dst
            )
    frames = read_frames(src, transcription, rotation_tolerance=rotation_tolerance)
    extra: dict[str, object] = {"imported_from": "jigsaws"}
    if transcription is not None:
        extra["transcription"] = Path(transcription).name
    trial = _TRIAL_NAME.match(src.stem)
    if trial:
        extra.update(task=trial["task"], operator=trial["operator"], trial=int(trial["trial"]))
    source = f"jigsaws:{src.name}"
    with MasterSessionWriter(dst, RATE_HZ, source, extra) as w:
        w.write_all(frames)
    surgemes: dict[str, int] = {}
    for fr in frames:
        if fr.surgeme is not None:
            surgemes[fr.surgeme] = surgemes.get(fr.surgeme, 0) + 1
    return JigsawsImport(
        out=dst,
        source=source,
        frames=len(frames),
        rate_hz=float(RATE_HZ),
        duration_s=(frames[-1].timestamp_us - frames[0].timestamp_us) / 1e6,
        labelled_frames=sum(surgemes.values()),
        surgemes=surgemes,
    )
