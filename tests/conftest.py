"""Shared fixtures: small synthetic sessions made in tmp_path, never read from the working directory."""

from __future__ import annotations

import argparse
from pathlib import Path

import pytest

from console.session import SessionConfig


@pytest.fixture(scope="session")
def all_commands_session(tmp_path_factory) -> Path:
    """A scripted session: each of the six commands held for 0.8 s, hands at rest between."""
    from console.synth import scripted_all_commands

    out = tmp_path_factory.mktemp("sessions") / "all_commands.jsonl"
    args = argparse.Namespace(
        out=out,
        hold_s=0.8,
        seed=3,
        rate_hz=60.0,
        hand_size=1.0,
        noise_mm=0.7,
        tremor_mm=0.4,
        lost_frames=0.0,
        lost_hands=0.0,
        transition_frames=6,
    )
    scripted_all_commands(args)
    return out


@pytest.fixture(scope="session")
def closed_loop_session(tmp_path_factory) -> tuple[Path, dict]:
    """A closed-loop session to the plan's first target, and the summary made while recording it."""
    from console.operator import OperatorConfig
    from console.synth import closed_loop
    from inputs.hands.synth import SynthConfig

    out = tmp_path_factory.mktemp("sessions") / "to_target.jsonl"
    summary = closed_loop(out, SynthConfig(seed=11), OperatorConfig(seed=11), SessionConfig())
    return out, summary


@pytest.fixture(scope="session")
def short_master_file(tmp_path_factory) -> Path:
    """The first 9 s of an expert's adaptive ring-transfer trial, as a master-tool file:
    long enough for the first task step (the right tool grasps the ring at A), a few
    clutches and the surgeme recognizer's first window; short to replay."""
    from console.master_operator import MasterOperatorConfig
    from console.synth_master import run_trial

    out = tmp_path_factory.mktemp("master") / "trial.jsonl"
    run_trial(
        1.0,
        0,
        SessionConfig(scaling="adaptive"),
        out=out,
        operator=MasterOperatorConfig(seed=0, max_duration_s=9.0),
        name="short",
    )
    return out
