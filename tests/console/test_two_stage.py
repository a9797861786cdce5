"""A two-stage session end to end: gestures approach, the marker fine-tunes, one file."""

from __future__ import annotations

import json

import pytest

import inputs
from console.cli import main
from console.decode_only import decode_events
from console.marker_operator import MarkerOperatorConfig
from console.operator import OperatorConfig
from console.session import Session, SessionConfig
from console.synth_two_stage import CameraSynthConfig, two_stage
from inputs.hands.synth import SynthConfig

SKIP = ("wall_s", "moves", "jogs", "missed", "session")


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    """A two-stage session to T2 (tilted 8°, so the marker must turn the needle too)."""
    out = tmp_path_factory.mktemp("two_stage") / "to_T2.jsonl"
    summary = two_stage(
        out,
        SynthConfig(seed=4),
        OperatorConfig(seed=4),
        MarkerOperatorConfig(seed=4),
        CameraSynthConfig(seed=4),
        SessionConfig(target="T2"),
    )
    return out, summary


def _replay(path, **config):
    return Session(SessionConfig(**config), driver=inputs.for_file(path), name=path.stem).run()


def test_the_operator_reaches_the_target_under_half_a_millimetre_and_a_degree(recorded):
    _, summary = recorded
    assert summary["target"] == "T2"
    assert summary["tip_error_mm"] < 0.5
    assert summary["axis_error_deg"] < 1.0
    assert summary["robot_status"] == "ok" and summary["settled"]
    assert summary["missed"] == 0 and summary["jogs"] > 5  # it had to turn the needle


def test_the_file_replays_to_the_recorded_run_and_two_replays_agree(recorded):
    path, summary = recorded
    a, b = _replay(path), _replay(path)
    want = {k: v for k, v in summary.items() if k not in SKIP}
    assert {k: v for k, v in a.items() if k not in SKIP} == want
    assert {k: v for k, v in b.items() if k not in SKIP} == want
    assert a["inputs"] == ["gesture", "marker"]


def test_gestures_move_the_needle_until_the_hand_over_and_the_marker_after_it(recorded):
    _, summary = recorded
    (h,) = summary["handovers"]
    assert (h["from"], h["to"], h["why"]) == ("gesture", "marker", "distance")
    assert h["distance_mm"] <= 5.0 and h["tip_speed_m_s"] < 1e-3
    engages = [e for e in summary["events"] if e["event"] == "engage"]
    assert {e["source"] for e in engages if e["t"] < h["t"]} == {"gesture"}
    assert {e["source"] for e in engages if e["t"] > h["t"]} == {"marker"}
    fine = {e["command"] for e in engages if e["source"] == "marker"}
    assert fine & {"pitch+", "pitch-", "yaw+", "yaw-"} and fine & {
        "x+",
        "x-",
        "y+",
        "y-",
        "z+",
        "z-",
    }


def test_forcing_gestures_keeps_the_marker_from_moving_the_needle(recorded):
    path, _ = recorded
    s = _replay(path, handover_mode="gesture")
    assert s["handovers"] == []
    assert not [e for e in s["events"] if e["source"] == "marker"]
    assert s["tip_error_mm"] > 0.5  # the gestures alone stop short


def test_decode_reports_the_events_of_both_streams(recorded):
    path, summary = recorded
    events = list(decode_events(inputs.for_file(path), SessionConfig()))
    sources = {e.source.value for e in events}
    assert sources == {"gesture", "marker"}
    # The marker's own events are a superset of what the session let through.
    n_marker = sum(1 for e in summary["events"] if e["source"] == "marker")
    assert sum(1 for e in events if e.source.value == "marker") >= n_marker


def test_the_command_line_writes_and_replays_a_two_stage_session(tmp_path, capsys):
    out = tmp_path / "s.jsonl"
    assert main(["synth", "two-stage", "--out", str(out), "--target", "T1", "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["target"] == "T1" and info["tip_error_mm"] < 0.5
    assert main(["replay", str(out), "--headless", "--json"]) == 0
    replayed = json.loads(capsys.readouterr().out)
    assert replayed["tip_error_mm"] == info["tip_error_mm"]
    assert len(replayed["handovers"]) == 1


@pytest.mark.parametrize(
    ("option", "value"),
    [("--reaction-delay-s", "0"), ("--tremor-mm", "-1"), ("--hand-size", "3")],
)
def test_bad_synth_options_exit_2_naming_the_option(tmp_path, capsys, option, value):
    code = main(["synth", "two-stage", "--out", str(tmp_path / "s.jsonl"), option, value])
    assert code == 2
    assert option in capsys.readouterr().err


def test_the_rendered_video_decodes_to_the_same_marker_commands_as_the_corners(tmp_path):
    """What the shipped files keep (the corners) is what the detector finds in the images."""
    from inputs.marker.driver import MarkerDriver, MarkerSourceConfig

    out, video = tmp_path / "s.jsonl", tmp_path / "s.avi"
    summary = two_stage(
        out,
        SynthConfig(seed=7),
        OperatorConfig(seed=7),
        MarkerOperatorConfig(seed=7),
        CameraSynthConfig(seed=7, width=480, height=360),
        SessionConfig(target="T1"),
        video=video,
    )
    assert summary["video"]["frames"] > 100
    from_video = [
        (e.frame_id, e.kind.value, e.command.value)
        for e in decode_events(
            MarkerDriver(
                MarkerSourceConfig(
                    str(video), camera_path=tmp_path / "s_camera.yaml", marker_length_m=0.05
                )
            ),
            SessionConfig(),
        )
    ]
    from_corners = [
        (e.frame_id, e.kind.value, e.command.value)
        for e in decode_events(inputs.for_file(out), SessionConfig())
        if e.source.value == "marker"
    ]
    # The same commands in the same order; an edge may fall a frame apart where the moving
    # marker crosses a threshold (the renderer's noise is not the corners' 0.08 px).
    assert from_video
    assert [e[1:] for e in from_video] == [e[1:] for e in from_corners]
    assert max(abs(a[0] - b[0]) for a, b in zip(from_video, from_corners, strict=True)) <= 2


def test_a_bad_marker_line_is_rejected_naming_it_and_its_command_never_moves_the_needle(
    recorded, tmp_path
):
    path, summary = recorded
    first = next(e for e in summary["events"] if e["source"] == "marker" and e["event"] == "engage")
    lines = path.read_text().splitlines()
    prefix = '{"stream":"marker","frame":{"frame_id":' + f"{first['frame_id']},"
    (n,) = [i for i, line in enumerate(lines) if line.startswith(prefix)]
    obj = json.loads(lines[n])
    obj["frame"]["markers"][0]["corners_px"][2] = ["x", 1.0]
    lines[n] = json.dumps(obj)
    bad = tmp_path / "bad.jsonl"
    bad.write_text("\n".join(lines) + "\n")
    s = _replay(bad)
    assert s["rejected_frames"] == 1
    (msg,) = [m["text"] for m in s["messages"] if m["level"] == "error"]
    assert f"{bad}:{n + 1}" in msg and "corners_px" in msg
    engages = [e for e in s["events"] if e["source"] == "marker" and e["event"] == "engage"]
    assert engages[0]["t"] > first["t"]  # that hold never reached 30 frames in a row
    assert len(engages) == summary["jogs"] - 1  # ...and every later command still engaged
    assert s["robot_status"] == "ok"


def test_a_session_file_with_a_bad_camera_is_exit_2_naming_file_line_and_field(
    recorded, tmp_path, capsys
):
    path, _ = recorded
    lines = path.read_text().splitlines()
    header = json.loads(lines[0])
    header["streams"]["marker"]["camera"]["camera_matrix"][0][0] = -5
    lines[0] = json.dumps(header)
    bad = tmp_path / "bad_camera.jsonl"
    bad.write_text("\n".join(lines) + "\n")
    assert main(["replay", str(bad), "--headless"]) == 2
    err = capsys.readouterr().err
    assert f"{bad}:1" in err and "camera" in err and "Traceback" not in err
