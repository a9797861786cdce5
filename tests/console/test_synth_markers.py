"""`contactless synth markers`: the all-commands video decodes to the twelve commands."""

from __future__ import annotations

import contextlib
import io
import json

import pytest

from console.cli import main
from console.commands import FineCommand
from inputs.marker.synth import read_truth

# Small images keep the ~35 s, 1054-frame script quick to render and decode.
SMALL = ["--size", "192x144", "--hfov-deg", "30", "--seed", "1"]


@pytest.fixture(scope="module")
def take(tmp_path_factory):
    out = tmp_path_factory.mktemp("markers") / "take.mkv"
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        rc = main(["synth", "markers", "--out", str(out), *SMALL, "--json"])
    assert rc == 0
    return out, json.loads(buf.getvalue())


def test_writes_the_video_camera_and_truth_and_says_so(take):
    out, info = take
    assert info["images"] == str(out) and info["codec"] == "FFV1"
    assert info["camera"] == str(out.with_name("take_camera.yaml"))
    assert info["frames"] == info["visible_frames"] == 1054 and info["bytes"] > 0
    header, rows = read_truth(info["truth"])
    assert header["script"] == "all-commands" and header["generator"] == "contactless synth markers"
    assert header["config"]["rate_hz"] == 30.0 and len(rows) == 1054
    assert rows[-1]["t_s"] == pytest.approx(1053 / 30)
    assert "--input marker --camera" in info["decode"]


def test_all_commands_decodes_to_the_twelve_engages_in_order(take, capsys):
    out, info = take
    argv = ["decode", str(out), "--input", "marker", "--camera", info["camera"]]
    assert main([*argv, "--marker-length-mm", "50", "--json"]) == 0
    events = [json.loads(line) for line in capsys.readouterr().out.splitlines()]
    engages = [e["command"] for e in events if e["event"] == "engage"]
    assert engages == [c.value for c in FineCommand]
    assert [e["event"] for e in events] == ["engage", "release"] * 12


def test_prints_what_it_wrote(tmp_path, capsys):
    out = tmp_path / "frames"
    argv = ["synth", "markers", "--out", str(out), "--size", "64x48", "--hold-s", "0.05"]
    assert main([*argv, "--rate-hz", "10", "--lost-frames", "0.5"]) == 0
    text = capsys.readouterr().out
    assert f"wrote {out} (" in text and "png" in text
    assert f"wrote {tmp_path / 'frames_camera.yaml'}" in text
    assert "rate_hz=10" in text  # a folder decodes at its rate only when told
    assert len(list(out.glob("*.png"))) > 0


@pytest.mark.parametrize(
    "extra, message",
    [
        (["--size", "640"], "--size must be WIDTHxHEIGHT"),
        (["--size", "8x8"], "--size"),
        (["--rate-hz", "0"], "--rate-hz"),
        (["--noise", "-1"], "--noise"),
        (["--lost-frames", "2"], "--lost-frames"),
        (["--marker-id", "99"], "--marker-id"),
        (["--dictionary", "DICT_NOPE"], "DICT_NOPE"),
        (["--marker-length-mm", "0"], "--marker-length-mm"),
        (["--hold-s", "0"], "--hold-s"),
        (["--hfov-deg", "200"], "--hfov-deg"),
    ],
)
def test_bad_options_exit_2_naming_them(tmp_path, capsys, extra, message):
    assert main(["synth", "markers", "--out", str(tmp_path / "t.mkv"), *extra]) == 2
    err = capsys.readouterr().err
    assert "error" in err and message in err
    assert not (tmp_path / "t.mkv").exists()


@pytest.mark.parametrize("out", ["t.mp4", "missing/t.mkv"])
def test_bad_outputs_exit_2(tmp_path, capsys, out):
    assert main(["synth", "markers", "--out", str(tmp_path / out), "--size", "64x48"]) == 2
    assert str(tmp_path / out) in capsys.readouterr().err


def test_unknown_script_is_a_usage_error(tmp_path):
    with pytest.raises(SystemExit) as e:
        main(["synth", "markers", "--out", str(tmp_path / "t.mkv"), "--script", "nope"])
    assert e.value.code == 2
