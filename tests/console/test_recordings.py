"""The shipped sessions replay cleanly, within the limits, to what recordings/README.md says."""

from __future__ import annotations

import json

import pytest

import inputs
import recordings
from console.cli import main
from console.session import Session, SessionConfig

CLOSED_LOOP = [p for p in recordings.sessions() if p.stem != "all_commands"]


def replay(path) -> dict:
    return Session(SessionConfig(), driver=inputs.for_file(path), name=path.stem).run()


def test_the_default_session_ships():
    assert recordings.DEFAULT_SESSION.exists()
    assert recordings.DEFAULT_SESSION in CLOSED_LOOP


@pytest.mark.parametrize("path", CLOSED_LOOP, ids=lambda p: p.stem)
def test_closed_loop_sessions_reach_their_target_within_the_limits(path):
    s = replay(path)
    header = inputs.for_file(path)
    header.open()
    assert s["target"] == header.header.extra["target"]
    assert s["rejected_frames"] == 0 and s["robot_status"] == "ok"
    assert s["tip_error_mm"] < 3.0
    assert s["max_joint_speed_ratio"] <= 1.0
    assert s["max_tip_speed_m_s"] <= 1.7


def test_synth_cli_reproduces_the_default_session_byte_for_byte(tmp_path, capsys):
    out = tmp_path / "default.jsonl"
    assert (
        main(["synth", "hands", "--target", "T1", "--seed", "1", "--out", str(out), "--json"]) == 0
    )
    info = json.loads(capsys.readouterr().out)
    assert out.read_bytes() == recordings.DEFAULT_SESSION.read_bytes()
    assert info["tip_error_mm"] == replay(recordings.DEFAULT_SESSION)["tip_error_mm"]


def test_synth_cli_rejects_bad_options_with_exit_2(tmp_path, capsys):
    code = main(
        [
            "synth",
            "hands",
            "--script",
            "all-commands",
            "--hand-size",
            "3",
            "--out",
            str(tmp_path / "x.jsonl"),
        ]
    )
    assert code == 2 and "--hand-size" in capsys.readouterr().err


TWO_STAGE = [p for p in recordings.sessions() if p.stem.startswith("two_stage_")]


def _make_sh_args(out_name: str) -> list[str]:
    """The arguments make.sh gives `contactless` for the file `out_name`."""
    for line in (recordings.FOLDER / "make.sh").read_text().splitlines():
        words = line.split()
        if words[:1] == ["$C"] and out_name in words:
            return words[1:]
    raise AssertionError(f"make.sh does not make {out_name}")


def test_a_two_stage_session_ships_for_every_target_of_the_default_plan():
    from sim.plan import default_plan

    targets = set()
    for path in TWO_STAGE:
        d = inputs.for_file(path)
        d.open()
        assert d.streams == ("hands", "marker")
        targets.add(d.header.extra["target"])
        d.close()
    assert targets == set(default_plan().target_names)


def test_two_stage_sessions_reach_every_target_under_half_a_millimetre_and_a_degree():
    results = [replay(p) for p in TWO_STAGE]
    for s in results:
        assert s["rejected_frames"] == 0 and s["robot_status"] == "ok" and s["settled"]
        assert s["tip_error_mm"] < 0.5, s["session"]
        assert s["axis_error_deg"] < 1.0, s["session"]
        assert [h["to"] for h in s["handovers"]] == ["marker"]
    assert sum(s["tip_error_mm"] for s in results) / len(results) < 0.5


def test_make_sh_reproduces_a_two_stage_session_byte_for_byte(tmp_path, capsys):
    args = _make_sh_args("two_stage_T1.jsonl")
    out = tmp_path / "two_stage_T1.jsonl"
    args[args.index("--out") + 1] = str(out)
    assert main([*args, "--json"]) == 0
    capsys.readouterr()
    assert out.read_bytes() == (recordings.FOLDER / "two_stage_T1.jsonl").read_bytes()
