"""`contactless bench marker`: it runs and reports the documented figures (never timed here)."""

from __future__ import annotations

import json
import math

import pytest

from console.cli import build_parser, main

RESOLUTIONS = ("640x480", "1280x720")


def test_bench_marker_json_reports_both_resolutions(capsys):
    code = main(["bench", "marker", "--frames", "3", "--repeat", "1", "--json"])
    out, _ = capsys.readouterr()
    assert code == 0
    r = json.loads(out)
    for key in ("machine", "python", "opencv"):
        assert isinstance(r[key], str) and r[key]
    assert r["corner_refinement"] == "subpix"
    assert r["frames"] == 3 and r["repeat"] == 1
    for res in RESOLUTIONS:
        for key in ("bare_fps", "pipeline_fps", "ratio"):
            value = r[res][key]
            assert isinstance(value, float) and math.isfinite(value) and value > 0.0


def test_bench_marker_prints_a_table(capsys):
    code = main(["bench", "marker", "--frames", "2", "--repeat", "1"])
    out, _ = capsys.readouterr()
    assert code == 0
    assert "sub-pixel corner refinement on" in out
    for res in RESOLUTIONS:
        assert any(line.startswith(res) for line in out.splitlines())


def test_bench_keeps_taking_a_session_path():
    ap = build_parser()
    assert ap.parse_args(["bench"]).session is None
    assert str(ap.parse_args(["bench", "some/session.jsonl"]).session) == "some/session.jsonl"
    # A session file named "marker" is reached as ./marker.
    assert ap.parse_args(["bench", "./marker"]).session != "marker"
    assert ap.parse_args(["bench", "marker"]).session == "marker"


@pytest.mark.parametrize(
    "argv",
    [
        ["bench", "marker", "--frames", "0"],
        ["bench", "marker", "--repeat", "0"],
        ["bench", "--frames", "10"],
    ],
)
def test_bench_rejects_bad_marker_options(capsys, argv):
    assert main(argv) == 2
    assert "--" in capsys.readouterr().err
