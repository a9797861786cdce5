"""The `contactless` command: outputs users script against, and bad input -> exit code 2."""

from __future__ import annotations

import json

import mujoco
import pytest

from console.cli import main


def run(capsys, *argv) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_replay_headless_json_prints_the_documented_summary(capsys, all_commands_session):
    code, out, _ = run(capsys, "replay", str(all_commands_session), "--headless", "--json")
    assert code == 0
    s = json.loads(out)
    for key in (
        "session",
        "frames",
        "duration_s",
        "events",
        "target",
        "tip_error_mm",
        "axis_error_deg",
        "max_tip_speed_m_s",
        "max_joint_speed_ratio",
        "wall_s",
    ):
        assert key in s
    assert s["frames"] > 0 and len(s["events"]) == 12


def test_decode_json_prints_one_event_per_line(capsys, all_commands_session):
    code, out, _ = run(capsys, "decode", str(all_commands_session), "--json")
    assert code == 0
    events = [json.loads(line) for line in out.splitlines()]
    assert len(events) == 12
    assert set(events[0]) == {"frame_id", "t", "event", "command", "source"}
    assert events[0]["event"] == "engage" and events[0]["source"] == "gesture"
    assert [e["t"] for e in events] == sorted(e["t"] for e in events)


def test_decode_matches_the_full_replay(capsys, all_commands_session):
    _, out, _ = run(capsys, "decode", str(all_commands_session), "--json")
    decoded = [json.loads(line) for line in out.splitlines()]
    _, out, _ = run(capsys, "replay", str(all_commands_session), "--headless", "--json")
    replayed = [
        {k: e[k] for k in ("frame_id", "t", "event", "command", "source")}
        for e in json.loads(out)["events"]
    ]
    assert decoded == replayed


def test_rrd_recording_is_written_and_holds_the_session(capsys, all_commands_session, tmp_path):
    rrd = tmp_path / "s.rrd"
    code, _, _ = run(capsys, "replay", str(all_commands_session), "--headless", "--rrd", str(rrd))
    assert code == 0 and rrd.stat().st_size > 0
    from rerun.chunk import RrdReader

    schema = str(RrdReader(rrd).store().schema())
    for entity in ("/hands/left", "/robot/tip", "/metrics/tip_error_mm", "/commands/events"):
        assert entity in schema


def test_export_mjcf_loads_in_plain_mujoco(capsys, tmp_path):
    path = tmp_path / "scene.xml"
    code, _, _ = run(capsys, "sim", "export-mjcf", str(path))
    assert code == 0
    m = mujoco.MjModel.from_xml_path(str(path))
    assert m.site("needle_tip") is not None and m.site("flange") is not None
    assert [m.joint(i).name for i in range(7)] == [f"joint{i}" for i in range(1, 8)]


@pytest.mark.parametrize(
    "content, needle",
    [
        (None, "no such file"),
        ("", ":1: field 'format'"),
        ("this is not json\n", ":1"),
        ('{"format": "csv", "version": 1}\n', "format"),
        ('{"format": "hand-frames", "version": 9, "units": "mm", "source": "x"}\n', "version"),
    ],
)
def test_a_file_that_is_not_a_hand_session_is_one_clear_error(capsys, tmp_path, content, needle):
    p = tmp_path / "x.jsonl"
    if content is not None:
        p.write_text(content)
    for cmd in (["replay", str(p), "--headless", "--json"], ["decode", str(p), "--json"]):
        code, out, err = run(capsys, *cmd)
        assert code == 2, err
        assert "Traceback" not in err and str(p) in err and needle in err
        assert out == ""


def test_bad_config_file_is_exit_2_with_file_line_field(capsys, tmp_path, all_commands_session):
    plan = tmp_path / "plan.yaml"
    plan.write_text("name: p\nphantom: 3\n")
    code, _, err = run(
        capsys, "replay", str(all_commands_session), "--headless", "--plan", str(plan)
    )
    assert code == 2 and str(plan) in err and "phantom" in err and "Traceback" not in err


def test_unknown_target_lists_the_valid_ones(capsys, all_commands_session):
    code, _, err = run(
        capsys, "replay", str(all_commands_session), "--headless", "--target", "nope"
    )
    assert code == 2 and "nope" in err


def test_unknown_input_kind_lists_the_kinds(capsys):
    code, _, err = run(capsys, "decode", "--input", "webcam:0", "--json")
    assert code == 2 and "hands" in err
