"""`contactless train surgemes`: runs, writes a loadable model, is deterministic."""

from __future__ import annotations

import json

import pytest

import console.train_cmd as train_cmd
from console.cli import main
from console.master_operator import MasterOperatorConfig
from console.synth_master import run_trial
from mapping.surgemes import load_surgeme_model

CALLS: list[tuple[float, int, str | None]] = []


def _short_trial(skill, seed, config):
    # The first 12 s of each trial: a few moves, locates and grasps of the right arm,
    # about a second of simulation each, instead of a whole 50-110 s transfer.
    CALLS.append((skill, seed, config.scaling))
    return run_trial(
        skill, seed, config, operator=MasterOperatorConfig(seed=seed, max_duration_s=12.0)
    )


@pytest.fixture
def short_trials(monkeypatch):
    CALLS.clear()
    monkeypatch.setattr(train_cmd, "run_trial", _short_trial)
    return CALLS


def test_train_surgemes_is_deterministic_and_holds_out_whole_trials(short_trials, tmp_path, capsys):
    argv = ["train", "surgemes", "--trials", "2", "--test-trials", "1", "--seed", "3"]
    a, b = tmp_path / "a.json", tmp_path / "sub" / "b.json"
    assert main([*argv, "--out", str(a), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert main([*argv, "--out", str(b)]) == 0
    text = capsys.readouterr().out
    assert a.read_bytes() == b.read_bytes()
    # Simulated twice, from scratch, with the same skills and seeds, at fixed scaling.
    assert short_trials[:3] == short_trials[3:]
    assert [c[1] for c in short_trials[:3]] == [3, 4, 10_003]
    assert [c[0] for c in short_trials[:3]] == [0.0, 1.0, 0.5]
    assert {c[2] for c in short_trials} == {"fixed"}

    model = load_surgeme_model(a)
    info = model.training
    train_seeds = {t["seed"] for t in info["train_trials"]}
    test_seeds = {t["seed"] for t in info["test_trials"]}
    assert train_seeds and test_seeds and not train_seeds & test_seeds
    assert out["out"] == str(a) and out["bytes"] == a.stat().st_size
    assert out["classes"] == list(model.classes)
    held = out["held_out"]
    assert 0.0 <= held["accuracy"] <= 1.0 and held["windows"] > 0
    assert set(held["recall"]) >= set(model.classes)
    assert "overall accuracy" in text and "recall %" in text and str(b) in text


@pytest.mark.parametrize("flag", ["--trials", "--test-trials"])
def test_train_surgemes_needs_a_trial_of_each_kind(short_trials, tmp_path, capsys, flag):
    out = tmp_path / "m.json"
    assert main(["train", "surgemes", flag, "0", "--out", str(out)]) == 2
    assert f"{flag} must be at least 1" in capsys.readouterr().err
    assert not out.exists() and not short_trials
