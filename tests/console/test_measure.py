"""`contactless measure`: finding sessions, time to target, the three table formats, failures."""

from __future__ import annotations

import argparse
import csv
import io
import json
import shutil
from pathlib import Path

import pytest

import inputs
import recordings
from console.errors import ConsoleError
from console.measure import (
    JSON_KEYS,
    ROW_KEYS,
    find_sessions,
    format_rows,
    measure_all,
    measure_session,
    run_measure,
    time_to_target_s,
)
from console.session import SETTLE_MAX_S, Session, SessionConfig
from sim.errors import SimError

SHIPPED = {p.stem for p in recordings.sessions()}


def measure_args(*paths: Path, **overrides) -> argparse.Namespace:
    values = dict(
        paths=list(paths),
        plan=None,
        target=None,
        format="md",
        progress=False,
        gestures=None,
        mapping=None,
        robot_config=None,
        debounce_frames=30,
        timeout_s=0.25,
    )
    values.update(overrides)
    return argparse.Namespace(**values)


@pytest.fixture(scope="module")
def shipped_rows() -> list[dict]:
    """Every shipped session measured once (about 1.5 s)."""
    return measure_all(find_sessions([recordings.FOLDER]), SessionConfig())


def write_broken_session(path: Path) -> Path:
    """A file with a session header of a known format that its driver refuses."""
    path.write_text(
        '{"format": "hand-frames", "version": 99, "units": "mm", "source": "test"}\n'
        '{"frame_id": 0, "timestamp_us": 0, "hands": []}\n'
    )
    return path


# -- time to target ------------------------------------------------------------------------


def test_time_to_target_is_when_the_tip_enters_the_final_band_for_good():
    # final 2.0 mm, band 2.5 mm: last outside at t=2 (3.0 mm), inside from t=3 (2.2 mm);
    # the crossing of 2.5 mm is interpolated: 2 + (3.0 - 2.5) / (3.0 - 2.2) = 2.625.
    t = [0.0, 1.0, 2.0, 3.0, 4.0]
    assert time_to_target_s(t, [20.0, 10.0, 3.0, 2.2, 2.0]) == pytest.approx(2.625)


def test_time_to_target_counts_a_late_excursion_but_not_a_small_correction():
    t = [0.0, 1.0, 2.0, 3.0, 4.0, 5.0]
    # Inside at t=1, out again at t=3 (an overshoot corrected back): arrival is after it,
    # where the error falls back through the 1.5 mm band: 3 + (4.0 - 1.5) / (4.0 - 1.0).
    assert time_to_target_s(t, [9.0, 1.0, 1.2, 4.0, 1.0, 1.0]) == pytest.approx(3.0 + 2.5 / 3)
    # Corrections by less than the margin after t=1 do not move the arrival.
    assert time_to_target_s(t, [9.0, 1.4, 1.2, 1.3, 1.1, 1.0]) == pytest.approx(
        0.0 + (9.0 - 1.5) / (9.0 - 1.4)
    )


def test_time_to_target_edge_cases():
    assert time_to_target_s([0.5, 1.0], [2.0, 2.0]) == 0.5  # there from the first sample
    assert time_to_target_s([0.0, 1.0], [50.0, 6.0]) is None  # ended 6 mm away: not reached
    assert time_to_target_s([], []) is None
    with pytest.raises(ValueError):
        time_to_target_s([0.0], [])


def test_time_to_target_of_a_replay_lies_after_its_first_move_and_before_it_settled(
    shipped_rows,
):
    for r in shipped_rows:
        if r["session"] == "all_commands":  # scripted, ends 366 mm from T1
            assert r["time_to_target_s"] is None
            continue
        assert r["tip_error_mm"] < 5.0
        assert 1.0 < r["time_to_target_s"] <= r["duration_s"] + SETTLE_MAX_S


# -- the rows and formats --------------------------------------------------------------------


def test_rows_cover_every_shipped_session_with_the_summary_figures(shipped_rows):
    assert {r["session"] for r in shipped_rows} == SHIPPED
    default = next(r for r in shipped_rows if r["session"] == "default")
    assert default["target"] == "T1" and default["error"] is None
    assert default["commands"] == len(default["commands_used"]) > 0
    # The same figures as the session's own replay.
    replayed = Session(SessionConfig(), driver=inputs.for_file(recordings.DEFAULT_SESSION)).run()
    assert default["tip_error_mm"] == pytest.approx(replayed["tip_error_mm"], abs=0.01)


def test_markdown_is_a_pipe_table_per_target_with_one_row_per_session_and_a_summary(
    shipped_rows,
):
    text = format_rows(shipped_rows, "md")
    targets = sorted({r["target"] for r in shipped_rows})
    headings = [ln for ln in text.splitlines() if ln.startswith("### Target ")]
    assert headings == [f"### Target {t}" for t in targets]
    table = [ln for ln in text.splitlines() if ln.startswith("|")]
    headers = [ln for ln in table if ln.startswith("| session |")]
    separators = [ln for ln in table if ln.startswith("|---")]
    summaries = [ln for ln in table if ln.startswith("| **mean (max)")]
    body = [ln for ln in table if ln not in headers + separators + summaries]
    assert len(headers) == len(separators) == len(summaries) == len(targets)
    assert sorted(ln.split("|")[1].strip() for ln in body) == sorted(SHIPPED)
    assert all(ln.count("|") == headers[0].count("|") for ln in table)
    t2 = [ln for ln in summaries if "of 2" in ln]
    assert t2, "T2 has two shipped sessions"


def test_csv_parses_back_with_the_csv_module(shipped_rows):
    parsed = list(csv.DictReader(io.StringIO(format_rows(shipped_rows, "csv"))))
    assert {r["session"] for r in parsed} == SHIPPED
    assert list(parsed[0]) == list(ROW_KEYS)
    by_name = {r["session"]: r for r in shipped_rows}
    for row in parsed:
        want = by_name[row["session"]]
        assert float(row["tip_error_mm"]) == want["tip_error_mm"]
        assert float(row["axis_error_deg"]) == want["axis_error_deg"]
        assert row["time_to_target_s"] == (
            "" if want["time_to_target_s"] is None else str(want["time_to_target_s"])
        )
        assert row["commands_used"].split() == want["commands_used"]


def test_json_is_a_list_of_rows_starting_with_the_documented_keys(shipped_rows, capsys):
    code = run_measure(measure_args(recordings.FOLDER, format="json"))
    out, err = capsys.readouterr()
    assert code == 0
    rows = json.loads(out)
    assert isinstance(rows, list) and len(rows) == len(SHIPPED)
    for r in rows:
        assert tuple(r)[: len(JSON_KEYS)] == JSON_KEYS
        assert tuple(r) == ROW_KEYS
        assert isinstance(r["tip_error_mm"], float) and isinstance(r["axis_error_deg"], float)
    assert "measure [" not in err  # 6 sessions but no --progress and no terminal


# -- finding sessions ------------------------------------------------------------------------


def test_folder_search_finds_nested_sessions_and_skips_other_jsonl(tmp_path):
    nested = tmp_path / "a" / "b"
    nested.mkdir(parents=True)
    shutil.copy(recordings.DEFAULT_SESSION, nested / "one.jsonl")
    shutil.copy(recordings.DEFAULT_SESSION, tmp_path / "two.jsonl")
    (tmp_path / "a" / "log.jsonl").write_text('{"level": "info"}\n')
    (tmp_path / "a" / "other.jsonl").write_text('{"format": "not-a-session"}\n')
    (tmp_path / "empty.jsonl").write_text("")
    (tmp_path / "notes.txt").write_text("not looked at\n")
    notes: list[str] = []
    found = find_sessions([tmp_path], note=notes.append)
    assert found == sorted([nested / "one.jsonl", tmp_path / "two.jsonl"])
    assert len(notes) == 3
    assert any("log.jsonl" in n and "format" in n for n in notes)
    assert any("other.jsonl" in n and "not-a-session" in n for n in notes)


def test_files_are_taken_as_given_and_counted_once(tmp_path):
    f = tmp_path / "s.jsonl"
    shutil.copy(recordings.DEFAULT_SESSION, f)
    odd = tmp_path / "odd.txt"
    odd.write_text("not a session\n")
    assert find_sessions([f, tmp_path, f, odd], note=lambda _: None) == sorted([odd, f])


def test_a_missing_path_or_no_sessions_is_a_console_error(tmp_path):
    with pytest.raises(ConsoleError, match="nowhere.jsonl"):
        find_sessions([recordings.DEFAULT_SESSION, tmp_path / "nowhere.jsonl"])
    (tmp_path / "log.jsonl").write_text("hello\n")
    with pytest.raises(ConsoleError, match="no sessions found"):
        find_sessions([tmp_path], note=lambda _: None)
    with pytest.raises(ConsoleError):
        run_measure(measure_args(tmp_path / "nowhere"))


# -- failures --------------------------------------------------------------------------------


def test_a_broken_session_is_reported_and_the_others_still_measured(tmp_path, capsys):
    for name in ("default", "to_T4", "to_T2_small_hand"):
        shutil.copy(recordings.FOLDER / f"{name}.jsonl", tmp_path / f"{name}.jsonl")
    write_broken_session(tmp_path / "broken.jsonl")
    code = run_measure(measure_args(tmp_path, format="json", progress=True))
    out, err = capsys.readouterr()
    assert code == 2
    rows = {r["session"]: r for r in json.loads(out)}
    assert set(rows) == {"default", "to_T4", "to_T2_small_hand", "broken"}
    assert "version" in rows["broken"]["error"] and rows["broken"]["tip_error_mm"] is None
    for name in ("default", "to_T4", "to_T2_small_hand"):
        assert rows[name]["error"] is None and rows[name]["tip_error_mm"] < 5.0
    assert "broken.jsonl" in err and "error" in err
    # Four sessions and --progress: a bar on stderr, none on stdout.
    assert "measure [" in err and "4/4" in err
    assert "measure [" not in out


def test_a_failed_row_shows_in_markdown_and_csv(tmp_path):
    broken = write_broken_session(tmp_path / "broken.jsonl")
    rows = measure_all([recordings.DEFAULT_SESSION, broken], SessionConfig(), stderr=io.StringIO())
    md = format_rows(rows, "md")
    assert "| broken | — |" in md and "error:" in md
    parsed = list(csv.DictReader(io.StringIO(format_rows(rows, "csv"))))
    assert [r["session"] for r in parsed if r["error"]] == ["broken"]


def test_a_bad_plan_or_target_stops_the_command(tmp_path):
    plan = tmp_path / "plan.yaml"
    plan.write_text("targets: [1, 2\n")
    with pytest.raises((ConsoleError, SimError)):
        run_measure(measure_args(recordings.DEFAULT_SESSION, plan=plan))
    with pytest.raises(SimError, match="T9"):
        run_measure(measure_args(recordings.DEFAULT_SESSION, target="T9"))


def test_measure_session_against_another_target(tmp_path):
    row = measure_session(recordings.DEFAULT_SESSION, SessionConfig(target="T2"))
    assert row["target"] == "T2" and row["session"] == "default"
    assert tuple(row) == ROW_KEYS
