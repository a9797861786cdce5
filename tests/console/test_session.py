"""The whole pipeline over recorded sessions: events, limits, determinism, bad input."""

from __future__ import annotations

import json

import pytest

import inputs
from console.decode.gestures import load_gesture_table
from console.session import Session, SessionConfig


def replay(path, **config) -> dict:
    s = Session(SessionConfig(**config), driver=inputs.for_file(path), name=path.stem)
    return s.run()


def test_scripted_session_engages_every_command_once_in_order(all_commands_session):
    summary = replay(all_commands_session)
    engages = [e["command"] for e in summary["events"] if e["event"] == "engage"]
    assert engages == [c.value for c in load_gesture_table().commands]
    releases = [e for e in summary["events"] if e["event"] == "release"]
    assert len(releases) == 6 and all(e["reason"] == "no_match" for e in releases)


def test_no_limit_is_exceeded_along_a_replay(all_commands_session):
    summary = replay(all_commands_session)
    assert 0.0 < summary["max_joint_speed_ratio"] <= 1.0
    assert summary["max_tip_speed_m_s"] <= 0.5 * 1.05  # the commanded 0.5 m/s, small overshoot
    assert summary["robot_status"] == "ok"


def test_two_replays_give_identical_summaries(all_commands_session):
    a = replay(all_commands_session)
    b = replay(all_commands_session)
    a.pop("wall_s"), b.pop("wall_s")
    assert json.dumps(a, sort_keys=True) == json.dumps(b, sort_keys=True)


def test_closed_loop_recording_replays_to_the_same_run(closed_loop_session):
    path, recorded = closed_loop_session
    replayed = replay(path)
    for key in ("frames", "events", "tip_error_mm", "axis_error_deg", "tip_pos_base_m", "target"):
        assert replayed[key] == recorded[key], key


def test_closed_loop_operator_reaches_its_target(closed_loop_session):
    _, summary = closed_loop_session
    assert summary["tip_error_mm"] < 5.0
    assert summary["robot_status"] == "ok"


def _lines(path):
    return path.read_text().splitlines()


def test_bad_lines_are_rejected_and_a_moving_robot_stops(all_commands_session, tmp_path):
    lines = _lines(all_commands_session)
    good = replay(all_commands_session)
    first_engage = next(e for e in good["events"] if e["event"] == "engage")
    # Corrupt the frame right after the first engage (line = frame index + 2).
    bad_line = first_engage["frame_id"] + 1 + 2
    obj = json.loads(lines[bad_line - 1])
    obj["hands"][0]["palm"]["position"][0] = "NaN-ish"
    lines[bad_line - 1] = json.dumps(obj)
    p = tmp_path / "bad.jsonl"
    p.write_text("\n".join(lines) + "\n")
    s = replay(p)
    assert s["rejected_frames"] == 1
    rel = [e for e in s["events"] if e["event"] == "release"][0]
    assert rel["frame_id"] == first_engage["frame_id"] + 1 and rel["reason"] == "rejected"
    msg = s["messages"][0]["text"]
    assert f"{p}:{bad_line}" in msg and "palm.position" in msg


def test_a_gap_in_frames_releases_at_the_timeout(all_commands_session, tmp_path):
    lines = _lines(all_commands_session)
    good = replay(all_commands_session)
    eng = next(e for e in good["events"] if e["event"] == "engage")
    cut = eng["frame_id"] + 2 + 5  # keep 5 frames after the engage, then drop 0.5 s
    p = tmp_path / "gap.jsonl"
    p.write_text("\n".join(lines[:cut] + lines[cut + 30 :]) + "\n")
    s = replay(p, timeout_s=0.25)
    rel = next(e for e in s["events"] if e["event"] == "release")
    assert rel["reason"] == "timeout"
    assert rel["t"] == pytest.approx(eng["t"] + 5 / 60 + 0.25, abs=1e-6)


def test_emergency_stop_halts_and_nothing_engages_until_cleared(all_commands_session):
    s = Session(SessionConfig(), driver=inputs.for_file(all_commands_session))
    while s.engaged is None:
        assert s.step()
    for _ in range(10):
        s.step()
    s.emergency_stop()
    assert s.engaged is None
    assert s.stats.events[-1].reason.value == "estop"
    n = len(s.stats.events)
    for _ in range(120):
        s.step()
    assert len(s.stats.events) == n  # nothing engages while latched
    assert s.robot_state().status.value == "estop"
    assert float((s.robot_state().tip_vel_base_m_s ** 2).sum()) ** 0.5 < 1e-3
