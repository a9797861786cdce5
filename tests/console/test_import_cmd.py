"""`contactless import jigsaws`: what it prints, and bad input as one message, exit 2."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

import inputs
from console.cli import main
from inputs.frames import MasterFrame
from tests.fakes.jigsaws_files import kinematics_line, write_kinematics


def run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture
def trial(tmp_path: Path) -> tuple[Path, Path]:
    kin = write_kinematics(tmp_path / "Needle_Passing_D005.txt", 60)
    tr = tmp_path / "Needle_Passing_D005_tr.txt"
    tr.write_text("1 30 G1\n31 50 G2\n", encoding="utf-8")
    return kin, tr


def test_import_prints_what_it_wrote(capsys, trial, tmp_path: Path) -> None:
    kin, tr = trial
    out = tmp_path / "s.jsonl"
    code, text, err = run(
        capsys, "import", "jigsaws", str(kin), "--out", str(out), "--transcription", str(tr)
    )
    assert code == 0 and err == ""
    assert f"wrote {out}" in text
    assert "frames             60 at 30 Hz (jigsaws:Needle_Passing_D005.txt)" in text
    assert "duration           1.967 s" in text
    assert "labelled frames    50 (G1 30, G2 20)" in text
    with inputs.for_file(out) as d:
        frames = list(d.frames())
    assert len(frames) == 60 and all(isinstance(f, MasterFrame) for f in frames)


def test_import_json(capsys, trial, tmp_path: Path) -> None:
    kin, _ = trial
    out = tmp_path / "s.jsonl"
    code, text, _ = run(capsys, "import", "jigsaws", str(kin), "--out", str(out), "--json")
    assert code == 0
    info = json.loads(text)
    assert info == {
        "out": str(out),
        "source": "jigsaws:Needle_Passing_D005.txt",
        "frames": 60,
        "rate_hz": 30.0,
        "duration_s": pytest.approx(59 / 30, abs=1e-6),
        "labelled_frames": 0,
        "surgemes": {},
    }


def _fails(capsys, *argv: str) -> str:
    code, text, err = run(capsys, *argv)
    assert code == 2 and text == ""
    assert err.startswith("contactless: error: ") and "Traceback" not in err
    assert err.count("\n") == 1
    return err


def test_a_75_column_line_is_exit_2_naming_the_line(capsys, tmp_path: Path) -> None:
    short = " ".join(kinematics_line(12).split()[:75])
    kin = write_kinematics(tmp_path / "k.txt", 20, {12: short})
    out = tmp_path / "s.jsonl"
    err = _fails(capsys, "import", "jigsaws", str(kin), "--out", str(out))
    assert f"{kin}:12: 75 columns" in err
    assert not out.exists()


def test_a_non_number_is_exit_2_naming_line_and_column(capsys, tmp_path: Path) -> None:
    tokens = kinematics_line(3).split()
    tokens[18] = "0.1.2"
    kin = write_kinematics(tmp_path / "k.txt", 5, {3: " ".join(tokens)})
    err = _fails(capsys, "import", "jigsaws", str(kin), "--out", str(tmp_path / "s.jsonl"))
    assert f"{kin}:3: column 19 (left master gripper angle): '0.1.2' is not a number" in err


@pytest.mark.parametrize(
    "case,words",
    [
        ("missing", "no such file"),
        ("transcription", "overlap"),
        ("out-folder", "does not exist"),
        ("same", "input file itself"),
    ],
)
def test_other_bad_input_is_exit_2(capsys, trial, tmp_path: Path, case: str, words: str) -> None:
    kin, tr = trial
    out = tmp_path / "s.jsonl"
    argv = ["import", "jigsaws", str(kin), "--out", str(out)]
    if case == "missing":
        argv[2] = str(tmp_path / "nope.txt")
    elif case == "transcription":
        tr.write_text("1 30 G1\n30 40 G2\n", encoding="utf-8")
        argv += ["--transcription", str(tr)]
    elif case == "out-folder":
        argv[4] = str(tmp_path / "no" / "s.jsonl")
    else:
        argv[4] = str(kin)
    assert words in _fails(capsys, *argv)


def test_import_needs_a_format_and_out(capsys) -> None:
    with pytest.raises(SystemExit) as e:
        main(["import"])
    assert e.value.code == 2
    with pytest.raises(SystemExit):
        main(["import", "jigsaws", "k.txt"])
    assert "--out" in capsys.readouterr().err
