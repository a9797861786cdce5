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
