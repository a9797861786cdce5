"""`contactless measure`: replay recorded sessions and tabulate how well each reached its target.

Each session is replayed headless through the whole pipeline (as `contactless replay
--headless` does) and measured against its target:

- tip error [mm] and axis error [deg]: at the end of the replay, after the robot has come
  to rest (the figures of `Session.summary()`);
- time to target [s]: see `time_to_target_s`;
- commands: how many commands engaged, and which.

Rows are grouped by target; Markdown (the default) adds a summary row per target. The
configuration files (gestures, mapping, plan, robot) are read once, before any replay, so
a bad one stops the command at once; a session that cannot be read is reported in its row
and on stderr, the others are still measured, and the exit code is then 2.
"""

from __future__ import annotations

import argparse
import csv
import io
import json
import statistics
import sys
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any, Literal

import inputs
from console.cli import PROG, _session_config
from console.commands import EventKind
from console.errors import ConsoleError
from console.machines import Event
from console.session import Loaded, Session, SessionConfig
from inputs.errors import InputError
from inputs.registry import entry, kinds, read_header

Format = Literal["md", "csv", "json"]

# The tip counts as arrived once it stays within the final tip error plus this [mm].
ARRIVAL_MARGIN_MM = 0.5
# A session that ends farther than this from its target never reached it [mm]: no time.
REACHED_MM = 5.0
# A progress bar is drawn only for batches of more than this many sessions.
PROGRESS_MIN_SESSIONS = 3
PROGRESS_WIDTH = 20

# The keys every JSON row starts with, in this order (the contract); extras follow.
JSON_KEYS = ("session", "target", "tip_error_mm", "axis_error_deg", "time_to_target_s")
ROW_KEYS = (
    *JSON_KEYS,
    "commands",
    "commands_used",
    "frames",
    "duration_s",
    "path",
    "error",
)

__all__ = [
    "ARRIVAL_MARGIN_MM",
    "JSON_KEYS",
    "REACHED_MM",
    "ROW_KEYS",
    "find_sessions",
    "format_rows",
    "measure_all",
    "measure_session",
    "run_measure",
    "target_summary",
    "time_to_target_s",
]


# -- finding sessions ---------------------------------------------------------------------


def _known_formats() -> set[str]:
    return {f for k in kinds() if (f := entry(k).file_format) is not None}


def find_sessions(
    paths: Iterable[str | Path], *, note: Callable[[str], None] | None = None
) -> list[Path]:
    """The session files named by `paths`.

    A file is taken as given (if it is not a session, measuring it reports why). A folder
    is searched recursively for `*.jsonl` files whose line 1 is the header of a known
    session format; other `.jsonl` files are skipped with a note.

    Args:
        paths: session files and folders.
        note: called with one line per skipped file (default: printed on stderr).

    Returns:
        The files, sorted by path, each once (files reached twice count once).

    Raises:
        ConsoleError: a path does not exist, or no session was found at all.
    """
    say = note or (lambda text: print(f"{PROG}: note: {text}", file=sys.stderr))
    formats: set[str] | None = None
    found: dict[Path, Path] = {}  # resolved -> as found
    given = [Path(p) for p in paths]
    if not given:
        raise ConsoleError("give at least one session file or folder")
    for p in given:
        if not p.exists():
            raise ConsoleError(f"{p}: no such file or folder")
        if not p.is_dir():
            found.setdefault(p.resolve(), p)
            continue
        if formats is None:
            formats = _known_formats()
        for f in sorted(p.rglob("*.jsonl")):
            if not f.is_file() or f.resolve() in found:
                continue
            try:
                fmt = read_header(f)["format"]
            except InputError as e:
                say(f"skipped {e}")
                continue
            if fmt not in formats:
                say(
                    f"skipped {f}: format {fmt!r} is not a session format "
                    f"(known: {', '.join(sorted(formats))})"
                )
                continue
            found[f.resolve()] = f
    if not found:
        raise ConsoleError(
            "no sessions found under " + ", ".join(str(p) for p in given) + " (looked for "
            "*.jsonl files whose first line is a session header)"
        )
    return sorted(found.values())


# -- measuring one session ----------------------------------------------------------------


def time_to_target_s(
    t_s: Sequence[float],
    tip_error_mm: Sequence[float],
    *,
    margin_mm: float = ARRIVAL_MARGIN_MM,
    reached_mm: float = REACHED_MM,
) -> float | None:
    """When the tip arrived: the session time from which its error stays within the final
    error plus `margin_mm`, to the end.

    That is the end of the approach: the moment the tip entered, for good, the neighbourhood
    of where it finally stopped. Later corrections that move it by less than the margin do
    not count; an overshoot that left the neighbourhood does. The crossing is interpolated
    linearly between samples. The time is measured from the first frame (t = 0), and can
    exceed the session's duration when the tip was still coasting after the last frame.

    Args:
        t_s: sample times [s], increasing.
        tip_error_mm: the tip error at each sample [mm]; the last is the final error.
        margin_mm: how far above the final error still counts as arrived [mm].
        reached_mm: a final error above this means the target was never reached [mm].

    Returns:
        The time [s], or None when there are no samples or the final error exceeds
        `reached_mm`.

    Raises:
        ValueError: the sequences differ in length.
    """
    if len(t_s) != len(tip_error_mm):
        raise ValueError(f"{len(t_s)} times but {len(tip_error_mm)} errors")
    if not t_s:
        return None
    final_mm = tip_error_mm[-1]
    if final_mm > reached_mm:
        return None
    band_mm = final_mm + margin_mm
    for i in range(len(t_s) - 1, -1, -1):
        if tip_error_mm[i] > band_mm:
            # Sample i is outside, i + 1 (and everything after) inside: interpolate.
            t0, t1 = t_s[i], t_s[i + 1]
            e0, e1 = tip_error_mm[i], tip_error_mm[i + 1]
            return t0 + (e0 - band_mm) / (e0 - e1) * (t1 - t0)
    return t_s[0]


@dataclass
class _TipTrace:
    """Observer: the tip error after every frame and every settling step."""

    t_s: list[float] = field(default_factory=list)
    tip_error_mm: list[float] = field(default_factory=list)

    def on_frame(self, session: Session) -> None:
        tip_mm, _ = session.errors()
        self.t_s.append(session.t_s)
        self.tip_error_mm.append(tip_mm)

    def on_event(self, session: Session, event: Event) -> None:
        pass

    def on_end(self, session: Session, summary: dict[str, Any]) -> None:
        pass


def measure_session(
    path: str | Path, config: SessionConfig, *, loaded: Loaded | None = None
) -> dict[str, Any]:
    """Replay one session and measure it.

    Args:
        path: the session file (its header picks the driver).
        config: the replay's configuration.
        loaded: its configuration files, already read (default: read them from `config`).

    Returns:
        The row: "session" (file stem), "target", "tip_error_mm", "axis_error_deg",
        "time_to_target_s" (see `time_to_target_s`; None when not reached), "commands"
        (number of engages), "commands_used" (the engaged commands, in order), "frames",
        "duration_s" (last frame's time), "path", "error" (None).

    Raises:
        InputError: the session cannot be read.
        ConsoleError: its header names a target the plan does not have.
    """
    p = Path(path)
    trace = _TipTrace()
    session = Session(
        config, driver=inputs.for_file(p), loaded=loaded, observers=[trace], name=p.stem
    )
    summary = session.run()
    engaged = [e["command"] for e in summary["events"] if e["event"] == EventKind.ENGAGE.value]
    # The trace ends with the state the summary measures (the robot at rest, or the end
    # of settling), so its last error is the reported final error.
    ttt = time_to_target_s(trace.t_s, trace.tip_error_mm)
    return {
        "session": summary["session"],
        "target": summary["target"],
        "tip_error_mm": summary["tip_error_mm"],
        "axis_error_deg": summary["axis_error_deg"],
        "time_to_target_s": None if ttt is None else round(ttt, 3),
        "commands": len(engaged),
        "commands_used": engaged,
        "frames": summary["frames"],
        "duration_s": summary["duration_s"],
        "path": str(p),
        "error": None,
    }


def _failed_row(path: Path, config: SessionConfig, error: Exception) -> dict[str, Any]:
    target = config.target
    if target is None:
        try:
            wanted = read_header(path).get("target")
            target = wanted if isinstance(wanted, str) else None
        except InputError:
            pass
    return {
        "session": path.stem,
        "target": target,
        "tip_error_mm": None,
        "axis_error_deg": None,
        "time_to_target_s": None,
        "commands": None,
        "commands_used": [],
        "frames": None,
        "duration_s": None,
        "path": str(path),
        "error": str(error),
    }


# -- output -------------------------------------------------------------------------------


def _by_target(rows: Sequence[dict[str, Any]]) -> list[tuple[str, list[dict[str, Any]]]]:
    groups: dict[str, list[dict[str, Any]]] = {}
    for r in rows:
        groups.setdefault(r["target"] or "unknown", []).append(r)
    return [(t, sorted(groups[t], key=lambda r: (r["session"], r["path"]))) for t in sorted(groups)]


def _commands_text(used: Sequence[str]) -> str:
    counts: dict[str, int] = {}
    for c in used:
        counts[c] = counts.get(c, 0) + 1
    return ", ".join(c if n == 1 else f"{c} ×{n}" for c, n in counts.items())


def _num(x: float | None, digits: int = 2) -> str:
    return "—" if x is None else f"{x:.{digits}f}"


def _md_cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def target_summary(rows: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Mean and max of the tip and axis errors, mean time to target, over the rows that
    were measured (failed rows and, for the time, unreached ones left out)."""
    ok = [r for r in rows if r["error"] is None]
    times = [r["time_to_target_s"] for r in ok if r["time_to_target_s"] is not None]

    def mean(xs: list[float]) -> float | None:
        return statistics.fmean(xs) if xs else None

    tips = [r["tip_error_mm"] for r in ok]
    axes = [r["axis_error_deg"] for r in ok]
    return {
        "sessions": len(rows),
        "measured": len(ok),
        "tip_error_mm_mean": mean(tips),
        "tip_error_mm_max": max(tips) if tips else None,
        "axis_error_deg_mean": mean(axes),
        "axis_error_deg_max": max(axes) if axes else None,
        "time_to_target_s_mean": mean(times),
        "reached": len(times),
    }


def _markdown(rows: Sequence[dict[str, Any]]) -> str:
    out: list[str] = []
    header = (
        "| session | tip error [mm] | axis error [deg] | time to target [s] "
        "| commands | commands used |"
    )
    for target, group in _by_target(rows):
        out += [f"### Target {target}", "", header, "|---|---:|---:|---:|---:|---|"]
        for r in group:
            if r["error"] is not None:
                out.append(
                    f"| {_md_cell(r['session'])} | — | — | — | — | error: {_md_cell(r['error'])} |"
                )
                continue
            out.append(
                f"| {_md_cell(r['session'])} | {_num(r['tip_error_mm'])} "
                f"| {_num(r['axis_error_deg'])} | {_num(r['time_to_target_s'])} "
                f"| {r['commands']} | {_md_cell(_commands_text(r['commands_used']))} |"
            )
        s = target_summary(group)
        out.append(
            f"| **mean (max) of {s['measured']}** "
            f"| {_num(s['tip_error_mm_mean'])} ({_num(s['tip_error_mm_max'])}) "
            f"| {_num(s['axis_error_deg_mean'])} ({_num(s['axis_error_deg_max'])}) "
            f"| {_num(s['time_to_target_s_mean'])} | | |"
        )
        out.append("")
    return "\n".join(out)


def _csv(rows: Sequence[dict[str, Any]]) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(ROW_KEYS)
    for _, group in _by_target(rows):
        for r in group:
            w.writerow(
                [
                    " ".join(r[k]) if k == "commands_used" else ("" if r[k] is None else r[k])
                    for k in ROW_KEYS
                ]
            )
    return buf.getvalue()


def format_rows(rows: Sequence[dict[str, Any]], fmt: Format) -> str:
    """The table, as text.

    Args:
        rows: `measure_session` rows (failed ones have "error" set).
        fmt: "md": per target a heading and a pipe table, one row per session and a summary
            row (mean, with the max in brackets, of the tip and axis errors; mean time to
            target over the sessions that reached it); "csv": a header row (`ROW_KEYS`) and
            one row per session, grouped by target ("commands_used" space-separated, None
            as an empty cell); "json": a list of the rows, keys in `ROW_KEYS` order (the
            first five are `JSON_KEYS`).
    """
    if fmt == "md":
        return _markdown(rows)
    if fmt == "csv":
        return _csv(rows)
    if fmt == "json":
        ordered = [{k: r[k] for k in ROW_KEYS} for _, g in _by_target(rows) for r in g]
        return json.dumps(ordered, indent=2) + "\n"
    raise ConsoleError(f"unknown format {fmt!r}; choose md, csv or json")


# -- progress -----------------------------------------------------------------------------


class _Progress:
    """A progress bar on stderr: redrawn in place on a terminal, one line per step elsewhere."""

    def __init__(self, total: int, stream: IO[str], enabled: bool) -> None:
        self.total = total
        self.stream = stream
        self.enabled = enabled and total > PROGRESS_MIN_SESSIONS
        self.tty = bool(getattr(stream, "isatty", lambda: False)())
        self._drawn = False

    def show(self, done: int, name: str) -> None:
        if not self.enabled:
            return
        filled = PROGRESS_WIDTH * done // self.total
        bar = "#" * filled + "." * (PROGRESS_WIDTH - filled)
        line = f"measure [{bar}] {done}/{self.total} {name}"
        if self.tty:
            self.stream.write("\r\x1b[K" + line)
            self._drawn = True
        else:
            self.stream.write(line + "\n")
        self.stream.flush()

    def clear(self) -> None:
        """Before another line goes to stderr, and at the end."""
        if self.enabled and self.tty and self._drawn:
            self.stream.write("\r\x1b[K")
            self.stream.flush()
            self._drawn = False


# -- the command --------------------------------------------------------------------------


def measure_all(
    paths: Sequence[Path],
    config: SessionConfig,
    *,
    progress: bool = False,
    stderr: IO[str] | None = None,
) -> list[dict[str, Any]]:
    """Measure every session; one that cannot be read gives a row with "error" set.

    Raises:
        ConsoleError, SimError: a configuration file or `config.target` is bad (checked
            before any replay).
    """
    err = stderr or sys.stderr
    loaded = Loaded.from_config(config)
    if config.target is not None:
        loaded.plan.target(config.target)  # a bad --target fails here, once
    bar = _Progress(len(paths), err, progress)
    rows: list[dict[str, Any]] = []
    for i, p in enumerate(paths):
        bar.show(i, p.name)
        try:
            rows.append(measure_session(p, config, loaded=loaded))
        except (InputError, ConsoleError) as e:
            rows.append(_failed_row(p, config, e))
            bar.clear()
            print(f"{PROG}: error: {e}", file=err)
    bar.show(len(paths), "done")
    bar.clear()
    return rows


def run_measure(args: argparse.Namespace) -> int:
    """`contactless measure`: the entry point for the CLI.

    Args:
        args: paths (list[Path]), format ("md" | "csv" | "json"), progress (bool), and the
            session options of `console.cli` (plan, target, gestures, mapping,
            robot_config, debounce_frames, timeout_s).

    Returns:
        0, or 2 when a session could not be read (its row says why).

    Raises:
        ConsoleError, SimError: a bad path, no sessions, or a bad configuration.
    """
    config = _session_config(args)
    paths = find_sessions(args.paths)
    progress = bool(getattr(args, "progress", False)) or sys.stderr.isatty()
    rows = measure_all(paths, config, progress=progress)
    sys.stdout.write(format_rows(rows, getattr(args, "format", "md") or "md"))
    sys.stdout.flush()
    return 2 if any(r["error"] is not None for r in rows) else 0
