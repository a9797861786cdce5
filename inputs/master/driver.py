"""Recorded master-tool sessions (JSON Lines, format "master-tool"): read, write, register.

A master console (the da Vinci Research Kit's two MTMs and its foot pedals, or a data
set recorded on one) gives, at each sample, each tool's tip pose and gripper angle and
the pedals. The format, and how it maps onto the dVRK's CRTK topics and the JIGSAWS
kinematics, is described in `inputs/master/FORMAT.md`.

Reading streams the file line by line; a bad line (not JSON, a missing or ill-typed
field, a non-finite number, a quaternion that is not of unit norm, a time that does not
increase) becomes a `RejectedFrame` naming the file, the line and the field, and reading
goes on, as for "hand-frames".
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import msgspec
import numpy as np

from inputs.errors import InputError
from inputs.frames import MasterArm, MasterFrame, RejectedFrame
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

FORMAT = "master-tool"
VERSION = 1
UNITS = "m"
STREAM = "master"
ARMS = ("left", "right")
# A quaternion whose norm is within this of 1 is accepted (and normalised); further off,
# the line is rejected: it is not a rotation.
QUATERNION_TOLERANCE = 1e-3
# Within this of 1 a quaternion is kept as written: a writer rounding to 7 decimals leaves
# the norm off by up to ~2e-7, and normalising that would change the rounded digits, so a
# file read and written again would not be the same bytes.
_QUATERNION_KEPT = 1e-6
# Decimal places the writer keeps: positions 1e-6 m, quaternions 1e-7, gripper 1e-5 rad.
POSITION_DECIMALS = 6
QUATERNION_DECIMALS = 7
GRIPPER_DECIMALS = 5
_HEADER_KEYS = ("format", "version", "units", "rate_hz", "source")
_ARM_KEYS = "{position_m, orientation_wxyz, gripper_rad}"
# Decodes a line to the same dicts as `json.loads`, about three times faster. It refuses
# the non-standard literals NaN and Infinity and integers beyond 64 bits; such a line is
# decoded again with `json`, and then rejected with the reason the checks below give.
_decode = msgspec.json.Decoder().decode


@dataclass(frozen=True)
class MasterHeader:
    """Line 1 of a master-tool session, checked.

    Attributes:
        format: "master-tool".
        version: 1.
        units: "m".
        source: what produced the samples ("dvrk:...", "jigsaws:FILE", "synthetic").
        rate_hz: the nominal sample rate [Hz] (the dVRK publishes at 100 Hz, JIGSAWS 30).
        extra: the keys this format does not know, as written (e.g. "operator", "skill",
            "task", "target", "imported_from").
    """

    format: str
    version: int
    units: str
    source: str
    rate_hz: float
    extra: dict[str, object] = field(default_factory=dict)


@dataclass(frozen=True)
class MasterFileConfig:
    """Configuration of `MasterFileDriver`.

    Attributes:
        path: the session file (JSON Lines, header format "master-tool").
        max_gap_s: largest forward jump of `timestamp_us` after the last accepted sample
            [s]; a sample further ahead is rejected. `math.inf` turns the check off.

    Raises:
        InputError: `max_gap_s` is not a number > 0 (field "max_gap_s").
    """

    path: Path
    max_gap_s: float = DEFAULT_MAX_GAP_S

    def __post_init__(self) -> None:
        object.__setattr__(self, "path", Path(self.path))
        check_max_gap_s(self.max_gap_s)


# --- header ---------------------------------------------------------------------------


def _rate_hz(v: Any) -> float | None:
    """`v` as a rate [Hz] if it is a finite JSON number > 0 (not a boolean), else None."""
    if type(v) is not int and type(v) is not float:
        return None
    try:
        x = float(v)
    except OverflowError:
        return None
    return x if math.isfinite(x) and x > 0.0 else None


def parse_header(raw: bytes, path: str | Path) -> MasterHeader:
    """Check line 1 of a master-tool session.

    Args:
        raw: the line's bytes.
        path: the file, for error messages.

    Raises:
        InputError: with `line=1` and the field at fault, when this is not a master-tool
            session this reader can read.
    """
    return header_from_json(decode_header(raw, Path(path), expected=FORMAT), path)


def header_from_json(header: dict[str, Any], path: str | Path, prefix: str = "") -> MasterHeader:
    """Check a decoded master-tool header object.

    Args:
        header: the decoded JSON object.
        path: the file, for error messages.
        prefix: prepended to the field names in errors (e.g. "streams.master.").

    Raises:
        InputError: with `line=1` and the field at fault (`prefix` + key).
    """
    base = check_session_header(
        header, path, fmt=FORMAT, version=VERSION, units=UNITS, keys=_HEADER_KEYS, prefix=prefix
    )
    if "rate_hz" not in header:
        raise InputError(
            "header has no 'rate_hz' (the sample rate [Hz], e.g. 100 for the dVRK)",
            path=path,
            line=1,
            field=prefix + "rate_hz",
        )
    rate_hz = _rate_hz(header["rate_hz"])
    if rate_hz is None:
        raise InputError(
            f"'rate_hz' must be a finite number > 0 [Hz], got {header['rate_hz']!r}",
            path=path,
            line=1,
            field=prefix + "rate_hz",
        )
    return MasterHeader(
        format=base.format,
        version=base.version,
        units=base.units,
        source=base.source,
        rate_hz=rate_hz,
        extra=base.extra,
    )


def master_header_json(
    rate_hz: float,
    source: str = "synthetic",
    header_extra: dict[str, Any] | None = None,
    path: str | Path | None = None,
) -> dict[str, Any]:
    """The header object of a master-tool session (what `MasterSessionWriter` writes).

    Args:
        rate_hz: the nominal sample rate [Hz], > 0.
        source: what produced the samples.
        header_extra: more keys (e.g. "operator", "task"), after the fixed ones.
        path: the file, for error messages.

    Raises:
        InputError: `rate_hz` is not a finite number > 0, `source` is not a string, or
            `header_extra` sets one of the fixed keys (naming it).
    """
    rate = _rate_hz(rate_hz)
    if rate is None:
        raise InputError(
            f"rate_hz must be a finite number > 0 [Hz], got {rate_hz!r}", path=path, field="rate_hz"
        )
    if not isinstance(source, str):
        raise InputError(f"source must be a string, got {source!r}", path=path, field="source")
    extra = check_header_extra(header_extra, _HEADER_KEYS, path)
    # Always a float, so a file read and written again has the same bytes.
    return {
        "format": FORMAT,
        "version": VERSION,
        "units": UNITS,
        "rate_hz": rate,
        "source": source,
        **extra,
    }


# --- sample lines ---------------------------------------------------------------------


def _numbers(arm: dict[str, Any], side: str, key: str, n: int) -> list[float]:
    """`arm[key]` as `n` finite floats, or BadField naming the first bad component."""
    name = f"{side}.{key}"
    if key not in arm:
        raise BadField(name, "missing")
    v = arm[key]
    if type(v) is not list:
        raise BadField(name, f"expected a list of {n} numbers, got {json_kind(v)}")
    if len(v) != n:
        raise BadField(name, f"expected {n} numbers, got {len(v)}")
    out = []
    for i, x in enumerate(v):
        out.append(_finite(x, f"{name}[{i}]"))
    return out


def _finite(x: Any, name: str) -> float:
    t = type(x)
    if t is float:
        if math.isfinite(x):
            return x
        raise BadField(name, f"not finite: {x!r} (NaN and infinity are not accepted)")
    if t is not int:
        raise BadField(name, f"expected a number, got {json_kind(x)}")
    try:
        return float(x)
    except OverflowError:
        raise BadField(name, "number out of range") from None


def _arm(obj: dict[str, Any], side: str) -> MasterArm | None:
    if side not in obj:
        raise BadField(side, f"missing (an object {_ARM_KEYS}, or null when not reported)")
    a = obj[side]
    if a is None:
        return None
    if type(a) is not dict:
        raise BadField(side, f"expected an object {_ARM_KEYS} or null, got {json_kind(a)}")
    pos = np.array(_numbers(a, side, "position_m", 3), dtype=np.float64)
    w, x, y, z = _numbers(a, side, "orientation_wxyz", 4)
    norm = math.sqrt(w * w + x * x + y * y + z * z)
    off = abs(norm - 1.0)
    if off > QUATERNION_TOLERANCE:
        raise BadField(
            f"{side}.orientation_wxyz",
            f"not a unit quaternion: norm {norm:.6g} (a rotation's quaternion has norm 1, "
            f"within {QUATERNION_TOLERANCE:g})",
        )
    q = np.array((w, x, y, z), dtype=np.float64)
    if off > _QUATERNION_KEPT:
        q /= norm
    if "gripper_rad" not in a:
        raise BadField(f"{side}.gripper_rad", "missing")
    g = _finite(a["gripper_rad"], f"{side}.gripper_rad")
    pos.setflags(write=False)
    q.setflags(write=False)
    return MasterArm(position_m=pos, orientation_wxyz=q, gripper_rad=g)


def _flag(obj: dict[str, Any], key: str) -> bool:
    if key not in obj:
        raise BadField(key, "missing")
    v = obj[key]
    if type(v) is not bool:
        raise BadField(key, f"expected true or false, got {json_kind(v)}")
    return v


def _parse_frame(obj: Any, line: int, last_ts: int | None, max_gap_s: float) -> MasterFrame:
    """A `MasterFrame` from a decoded line, or BadField for the first thing wrong."""
    if type(obj) is not dict:
        raise BadField(None, f"expected a JSON object per line, got {json_kind(obj)}")
    if "frame_id" not in obj:
        raise BadField("frame_id", "missing")
    fid = obj["frame_id"]
    if type(fid) is not int:
        raise BadField("frame_id", f"expected an integer, got {json_kind(fid)}")
    if "timestamp_us" not in obj:
        raise BadField("timestamp_us", "missing")
    ts = obj["timestamp_us"]
    if type(ts) is not int:
        raise BadField("timestamp_us", f"expected an integer [us], got {json_kind(ts)}")
    check_ts(ts, last_ts, max_gap_s)
    left = _arm(obj, "left")
    right = _arm(obj, "right")
    clutch = _flag(obj, "clutch")
    present = _flag(obj, "operator_present")
    surgeme = obj.get("surgeme")
    if surgeme is not None and (type(surgeme) is not str or not surgeme):
        raise BadField("surgeme", f"expected a non-empty string or null, got {json_kind(surgeme)}")
    return MasterFrame(
        frame_id=fid,
        timestamp_us=ts,
        left=left,
        right=right,
        clutch=clutch,
        operator_present=present,
        surgeme=surgeme,
        line=line,
    )


def frame_from_json(
    obj: Any,
    line: int = 0,
    last_timestamp_us: int | None = None,
    max_gap_s: float = DEFAULT_MAX_GAP_S,
) -> MasterFrame:
    """A `MasterFrame` from one decoded sample line.

    Quaternions within `QUATERNION_TOLERANCE` of unit norm are normalised.

    Args:
        obj: the decoded JSON object.
        line: the line number to record in the frame.
        last_timestamp_us: the last accepted sample's time; this one must be later, by at
            most `max_gap_s`.
        max_gap_s: largest forward jump of the time after `last_timestamp_us` [s].

    Raises:
        InputError: naming the first offending field (e.g. "right.orientation_wxyz[2]").
    """
    try:
        return _parse_frame(obj, line, last_timestamp_us, max_gap_s)
    except BadField as bad:
        raise InputError(bad.reason, line=line or None, field=bad.field) from None


class MasterLineParser(LineParser[MasterFrame]):
    """Parses the sample lines of one master-tool stream in file order.

    A bad line gives a `RejectedFrame` (stream "master"), never an exception. Arguments
    and attributes: those of `LineParser`.
    """

    stream = STREAM

    def parse_text(self, text: str, line: int) -> MasterFrame | RejectedFrame:
        """One line's text (a sample object) -> its frame or its rejection."""
        try:
            obj = _decode(text)
        except (msgspec.DecodeError, RecursionError):
            return super().parse_text(text, line)
        return self.parse_obj(obj, line)

    def frame_from_obj(self, obj: Any, line: int) -> MasterFrame:
        return _parse_frame(obj, line, self.last_timestamp_us, self.max_gap_s)


class MasterFileDriver(JsonlFileDriver[MasterHeader]):
    """Replays a recorded master-tool session, streaming it line by line.

    Args:
        config: which file.

    Attributes:
        header: the session header, once `open` has run.
    """

    kind = "master"

    def __init__(self, config: MasterFileConfig) -> None:
        super().__init__(config.path)
        self.config = config
        self.header: MasterHeader | None = None

    @property
    def streams(self) -> tuple[str, ...]:
        return (STREAM,)

    def _parse_header(self, raw: bytes) -> MasterHeader:
        return parse_header(raw, self.config.path)

    def _set_header(self, parsed: MasterHeader) -> None:
        super()._set_header(parsed)
        self.header = parsed

    def _line_parser(self, parsed: MasterHeader) -> LineParse:
        return MasterLineParser(self.config.path, self.config.max_gap_s).parse_line


# --- writing --------------------------------------------------------------------------


def _r(values: Any, decimals: int) -> Any:
    # + 0.0 turns -0.0 into 0.0, so equal values always give the same text.
    return (np.round(np.asarray(values, dtype=np.float64), decimals) + 0.0).tolist()


def arm_to_json(arm: MasterArm) -> dict[str, Any]:
    """The JSON object of one master tool, rounded (positions 1e-6 m, quaternion 1e-7,
    gripper 1e-5 rad)."""
    return {
        "position_m": _r(arm.position_m, POSITION_DECIMALS),
        "orientation_wxyz": _r(arm.orientation_wxyz, QUATERNION_DECIMALS),
        "gripper_rad": _r(arm.gripper_rad, GRIPPER_DECIMALS),
    }


def frame_to_json(frame: MasterFrame) -> dict[str, Any]:
    """The JSON object of one sample (see `arm_to_json`); "surgeme" only when labelled.

    `frame_from_json(frame_to_json(f))` equals `f` after that rounding, and writing the
    result again gives the same text.
    """
    obj: dict[str, Any] = {
        "frame_id": int(frame.frame_id),
        "timestamp_us": int(frame.timestamp_us),
        "left": None if frame.left is None else arm_to_json(frame.left),
        "right": None if frame.right is None else arm_to_json(frame.right),
        "clutch": bool(frame.clutch),
        "operator_present": bool(frame.operator_present),
    }
    if frame.surgeme is not None:
        obj["surgeme"] = frame.surgeme
    return obj


class MasterSessionWriter(JsonlWriter[MasterFrame]):
    """Writes a master-tool session: the header on entry, then one line per `write`.

    The bytes depend only on the frames and the arguments (floats rounded as
    `arm_to_json` says), so a session read and written again is the same file.

    Args:
        path: the file to (over)write.
        rate_hz: the header's nominal sample rate [Hz].
        source: the header's "source" (what produced the samples).
        header_extra: more header keys (e.g. "operator", "task", "imported_from").

    Raises:
        InputError: `rate_hz` is not a finite number > 0, or `header_extra` sets a fixed key.

    Example:
        with MasterSessionWriter(tmp / "s.jsonl", rate_hz=100.0, source="dvrk") as w:
            for frame in frames:
                w.write(frame)
    """

    def __init__(
        self,
        path: str | Path,
        rate_hz: float,
        source: str = "synthetic",
        header_extra: dict[str, Any] | None = None,
    ) -> None:
        path = Path(path)
        super().__init__(path, master_header_json(rate_hz, source, header_extra, path))
        self._last_ts: int | None = None

    def write(self, frame: MasterFrame) -> None:
        """Append one sample.

        Raises:
            InputError: the sample is not later than the previous one, or is one the
                reader would reject (a NaN, a non-unit quaternion, a wrong shape), naming
                the frame and the field.
        """
        self.open()
        check_later(frame.timestamp_us, self._last_ts, self.path)
        obj = frame_to_json(frame)
        try:
            _parse_frame(obj, 0, None, math.inf)
        except BadField as bad:
            raise InputError(
                f"frame {frame.frame_id}: {bad.reason}", path=self.path, field=bad.field
            ) from None
        self._write_line(self._encode(frame.frame_id, lambda: obj))
        self._last_ts = frame.timestamp_us


# --- registration ---------------------------------------------------------------------


register_file_driver(
    "master",
    MasterFileConfig,
    MasterFileDriver,
    FORMAT,
    "replay a recorded master-tool session (dVRK MTMs, JIGSAWS): --input master:FILE.jsonl",
)
