"""The adaptive command speed in sessions: off is today's behaviour, on is deterministic,
the recording says how it was made, the live switch never steps, the CLI and the bench."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

import inputs
import recordings
from console.cli import main
from console.errors import ConsoleError
from console.operator import OperatorConfig
from console.session import Session, SessionConfig
from console.synth import closed_loop
from inputs.hands.synth import SynthConfig
from mapping.coarse import CoarseMapper
from mapping.command_scaling import load_command_scaling_config


def _bounds() -> tuple[float, float]:
    """The gestures' bounds of the multiplier, as shipped."""
    c = load_command_scaling_config()
    return c.gesture.minimum, c.gesture.maximum


def _replay(path: Path, **kw) -> dict:
    s = Session(SessionConfig(**kw), driver=inputs.for_file(path), name=path.stem).run()
    s.pop("wall_s")
    return s


@pytest.fixture(scope="module")
def adaptive_session(tmp_path_factory) -> tuple[Path, dict]:
    """A closed-loop gesture session to T1 with the adaptive command speed on."""
    out = tmp_path_factory.mktemp("cmdscale") / "adaptive.jsonl"
    summary = closed_loop(
        out,
        SynthConfig(seed=3),
        OperatorConfig(seed=3, perceive_speed=True),
        SessionConfig(target="T1", command_scaling="adaptive"),
    )
    return out, summary


def test_off_replays_the_default_session_as_before(monkeypatch):
    # The mapper is asked with a multiplier of exactly 1, which is the fixed mapping bit
    # for bit (tests/mapping/test_command_scaling.py); the byte-for-byte regeneration of
    # the shipped sessions (test_recordings.py) checks the whole loop the same way.
    factors: list[float] = []
    update = CoarseMapper.update

    def spy(self, command, dt_s, speed_factor=1.0):
        factors.append(speed_factor)
        return update(self, command, dt_s, speed_factor)

    monkeypatch.setattr(CoarseMapper, "update", spy)
    off = _replay(recordings.DEFAULT_SESSION, command_scaling="off")
    assert factors and set(factors) == {1.0}
    monkeypatch.undo()
    default = _replay(recordings.DEFAULT_SESSION)
    assert default == off
    assert off["command_scaling"] == "off" and "speed_factor" not in off


def test_off_never_computes_a_multiplier():
    s = Session(SessionConfig(), driver=inputs.for_file(recordings.DEFAULT_SESSION))
    while s.step():
        assert s.speed_factor == 1.0 and s.command_scaler is None
    s.finish()


def test_the_recording_says_it_was_made_adaptive_and_replays_identically(adaptive_session):
    path, made = adaptive_session
    d = inputs.for_file(path)
    d.open()
    assert d.header.extra["command_scaling"] == "adaptive"
    d.close()
    first, second = _replay(path), _replay(path)
    assert first == second  # determinism
    assert first["command_scaling"] == "adaptive"
    made = {k: v for k, v in made.items() if k not in ("wall_s", "moves", "operator_done_s")}
    assert first == made  # the replay is the run that made it
    sf = first["speed_factor"]
    lo, hi = _bounds()
    assert lo - 1e-9 <= sf["min"] < sf["mean"] < sf["max"] <= hi + 1e-9
    assert first["robot_status"] == "ok" and first["max_tip_speed_m_s"] <= 1.7
    # The option overrides the header: the same hands, the configured speeds.
    off = _replay(path, command_scaling="off")
    assert off["command_scaling"] == "off" and "speed_factor" not in off
    assert off["tip_pos_base_m"] != first["tip_pos_base_m"]


def test_the_live_switch_never_steps_and_off_returns_to_one():
    s = Session(SessionConfig(), driver=inputs.for_file(recordings.DEFAULT_SESSION))
    rate = s._command_scaling_config().rate_limit_per_s
    prev_t, prev_m = 0.0, 1.0
    switched_off = False
    while s.step():
        if s.command_scaler is None and not switched_off and s.t_s > 0.5:
            s.set_command_scaling("adaptive")
        if s.t_s > 4.0 and not switched_off:
            s.set_command_scaling("off")
            switched_off = True
        m = s.speed_factor
        assert abs(m - prev_m) <= rate * (s.t_s - prev_t) + 1e-9
        prev_t, prev_m = s.t_s, m
    summary = s.finish()
    assert switched_off and s.command_scaler is None and s.speed_factor == 1.0
    assert summary["command_scaling"] == "off" and summary["speed_factor"]["min"] < 1.0
    with pytest.raises(ConsoleError, match="adaptive"):
        s.set_command_scaling("fast")


def test_a_bad_mode_in_the_config_is_a_clear_error():
    with pytest.raises(ConsoleError, match="off, adaptive"):
        Session(
            SessionConfig(command_scaling="fast"),
            driver=inputs.for_file(recordings.DEFAULT_SESSION),
        )


def test_the_cli_option_rejects_a_bad_value_with_exit_2(capsys):
    with pytest.raises(SystemExit) as e:
        main(["replay", str(recordings.DEFAULT_SESSION), "--headless", "--command-scaling", "fast"])
    assert e.value.code == 2
    err = capsys.readouterr().err
    assert "--command-scaling" in err and "adaptive" in err


def test_a_bad_command_scaling_yaml_is_exit_2(tmp_path, capsys):
    bad = tmp_path / "cs.yaml"
    bad.write_text("mode: sometimes\n")
    code = main(
        [
            "replay",
            str(recordings.DEFAULT_SESSION),
            "--headless",
            "--command-scaling-config",
            str(bad),
        ]
    )
    assert code == 2 and "mode" in capsys.readouterr().err


def test_replay_json_reports_the_multiplier(adaptive_session, capsys):
    path, _ = adaptive_session
    assert main(["replay", str(path), "--headless", "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["command_scaling"] == "adaptive" and set(s["speed_factor"]) == {"min", "max", "mean"}


def test_the_bench_runs_one_trial(capsys):
    code = main(
        ["bench", "commands", "--trials", "1", "--kind", "hands", "--targets", "T4", "--json"]
    )
    assert code == 0
    out = json.loads(capsys.readouterr().out)
    table = out["hands"]
    assert table["runs"] == 1
    for mode in ("off", "adaptive"):
        assert table[mode]["time_to_target_s"]["mean"] > 0
        assert table[mode]["commands"]["mean"] >= 1
    assert table["robot_ok"] == {"off": 1, "adaptive": 1}


def test_the_bench_rejects_an_unknown_target(capsys):
    assert main(["bench", "commands", "--trials", "1", "--targets", "T9"]) == 2
    assert "T9" in capsys.readouterr().err


def test_the_rerun_recording_holds_the_multiplier(adaptive_session, tmp_path, capsys):
    from rerun.chunk import RrdReader

    path, _ = adaptive_session
    rrd = tmp_path / "a.rrd"
    assert main(["replay", str(path), "--headless", "--rrd", str(rrd)]) == 0
    capsys.readouterr()
    entities = set()
    values = []
    for chunk in RrdReader(rrd).store().stream().to_chunks():
        batch = chunk.to_record_batch()
        name = batch.schema.metadata[b"rerun:entity_path"].decode()
        entities.add(name)
        if name == "/command_scaling/multiplier":
            values += [row[0] for row in batch.column("Scalars:scalars").to_pylist()]
    for name in ("multiplier", "goal", "distance_mm", "ratio", "beta_r", "gamma_d"):
        assert f"/command_scaling/{name}" in entities, name
    lo, hi = _bounds()
    assert values and lo - 1e-9 <= min(values) and max(values) <= hi + 1e-9


def test_an_unknown_mode_in_a_recordings_header_is_exit_2_naming_it(
    adaptive_session, tmp_path, capsys
):
    path, _ = adaptive_session
    lines = path.read_text().splitlines(keepends=True)
    assert '"command_scaling":"adaptive"' in lines[0]
    bad = tmp_path / "bad.jsonl"
    bad.write_text(lines[0].replace('"adaptive"', '"turbo"') + "".join(lines[1:]))
    assert main(["replay", str(bad), "--headless"]) == 2
    err = capsys.readouterr().err
    assert str(bad) in err and "command_scaling" in err and "turbo" in err


def test_a_scripted_synth_session_refuses_the_command_speed(tmp_path, capsys):
    out = tmp_path / "s.jsonl"
    args = ["synth", "hands", "--script", "all-commands", "--out", str(out)]
    assert main([*args, "--command-scaling", "adaptive"]) == 2
    assert "--command-scaling needs --target" in capsys.readouterr().err
    assert not out.exists()
