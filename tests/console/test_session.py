"""The whole pipeline over recorded sessions: events, limits, determinism, bad input."""

from __future__ import annotations

import json

import numpy as np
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
    recorded = {k: v for k, v in recorded.items() if k not in ("wall_s", "moves", "session")}
    replayed = {k: v for k, v in replayed.items() if k not in ("wall_s", "session")}
    assert replayed == recorded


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
    # ...and the robot, which was speeding up, slows down from that frame on.
    session = Session(SessionConfig(), driver=inputs.for_file(p))
    speeds = []
    while session.step():
        if session.t_s >= rel["t"]:
            speeds.append(float(np.linalg.norm(session.robot_state().tip_vel_base_m_s)))
        if len(speeds) == 20:
            break
    # (at most a 2 mm/s wobble between frames while it brakes from ~0.1 m/s)
    assert all(b <= a + 2e-3 for a, b in zip(speeds[2:], speeds[3:], strict=False))
    assert speeds[-1] < 0.5 * max(speeds)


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
    assert s.last_stop is not None and s.last_stop.kind == "estop"
    # Cleared, the gesture held engages again after N fresh frames.
    s.clear_emergency_stop()
    engaged_at = None
    for i in range(40):
        s.step()
        if s.engaged is not None:
            engaged_at = i
            break
    if s.last_candidate.command is not None:  # the gesture was still held
        assert engaged_at == 29


def _scripted(tmp_path, name, steps, seed=0):
    """A session of held gestures: steps are (seconds, command or None)."""
    from console.operator import LEFT_PALM_MM, RIGHT_PALM_MM, pose_for_rule
    from inputs.hands.model import HandPose
    from inputs.hands.synth import SynthConfig, synthesize, write_session

    table = load_gesture_table()
    left = pose_for_rule(table.enabling, LEFT_PALM_MM)
    rest = HandPose(type="right", palm_position_mm=RIGHT_PALM_MM, flexion=(0.6, 1, 1, 1, 1))
    script = [
        (sec, left, rest if c is None else pose_for_rule(table.rule_for(c), RIGHT_PALM_MM))
        for sec, c in steps
    ]
    path = tmp_path / f"{name}.jsonl"
    write_session(path, synthesize(script, SynthConfig(seed=seed)))
    return path


def test_a_command_the_robot_cannot_follow_stops_it_and_does_not_re_engage(tmp_path):
    from console.commands import Command

    path = _scripted(
        tmp_path,
        "too_far",
        [(0.5, None), (4.0, Command.FORWARD), (0.5, None), (1.0, Command.BACKWARD)],
    )
    s = replay(path)
    rel = [e for e in s["events"] if e["event"] == "release"]
    assert rel[0]["command"] == "forward" and rel[0]["reason"] == "not_reachable"
    forwards = [e for e in s["events"] if e["command"] == "forward" and e["event"] == "engage"]
    assert len(forwards) == 1  # held on, it never engages again
    assert s["stops"][0]["kind"] == "not_reachable"
    assert s["stops"][0]["message"].startswith("not reachable")
    assert any(m["level"] == "warning" for m in s["messages"])
    # backing out afterwards works
    backs = [e for e in s["events"] if e["command"] == "backward"]
    assert backs[0]["event"] == "engage"
    assert s["robot_status"] == "ok" and s["max_joint_speed_ratio"] <= 1.0


def test_the_end_of_a_recording_releases_and_lets_the_robot_come_to_rest(tmp_path):
    from console.commands import Command

    path = _scripted(tmp_path, "ends_moving", [(0.5, None), (1.0, Command.UP)])
    s = Session(SessionConfig(), driver=inputs.for_file(path))
    summary = s.run()
    last = summary["events"][-1]
    assert (last["event"], last["command"], last["reason"]) == ("release", "up", "end")
    assert float(np.linalg.norm(s.robot_state().tip_vel_base_m_s)) < 1e-3


def test_a_header_target_the_plan_lacks_is_a_clear_error(tmp_path, all_commands_session):
    from console.errors import ConsoleError

    lines = all_commands_session.read_text().splitlines()
    header = json.loads(lines[0])
    header["target"] = "T99"
    p = tmp_path / "t99.jsonl"
    p.write_text("\n".join([json.dumps(header), *lines[1:]]) + "\n")
    with pytest.raises(ConsoleError, match="T99"):
        Session(SessionConfig(), driver=inputs.for_file(p))
    # naming a target explicitly overrides the header
    assert replay(p, target="T2")["target"] == "T2"


def test_a_mapping_without_a_direction_for_a_command_is_refused(tmp_path):
    from console.session import Loaded
    from sim.errors import ConfigError

    m = tmp_path / "m.yaml"
    m.write_text(
        "coarse:\n  speed_m_s: 0.5\n  accel_m_s2: 1\n  decel_m_s2: 1\n  directions:\n"
        "    forward: [1, 0, 0]\n    foward: [1, 0, 0]\n"
    )
    with pytest.raises(ConfigError) as e:
        Loaded.from_config(SessionConfig(mapping_path=m))
    assert "foward" in str(e.value) and ":7" in str(e.value)
