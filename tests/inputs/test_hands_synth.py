"""The synthetic hand session generator and its step-by-step stream."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from inputs.frames import HandFrame
from inputs.hands import (
    HandFileConfig,
    HandFileDriver,
    HandPose,
    HandStream,
    PoseError,
    SynthConfig,
    synthesize,
    write_session,
)

OPEN = HandPose("right", (80.0, 200.0, 0.0))
FIST = OPEN.replace(flexion=(1.0, 1.0, 1.0, 1.0, 1.0))
SCRIPT = [(0.5, OPEN.mirrored(), OPEN), (0.5, None, FIST), (0.5, OPEN.mirrored(), OPEN)]


def test_same_seed_same_bytes(tmp_path: Path) -> None:
    cfg = SynthConfig(seed=11, lost_frame_probability=0.05, lost_hand_probability=0.05)
    a, b, c = tmp_path / "a.jsonl", tmp_path / "b.jsonl", tmp_path / "c.jsonl"
    write_session(a, synthesize(SCRIPT, cfg), header_extra={"rate_hz": cfg.rate_hz})
    write_session(b, synthesize(SCRIPT, cfg), header_extra={"rate_hz": cfg.rate_hz})
    write_session(c, synthesize(SCRIPT, SynthConfig(seed=12)), header_extra={"rate_hz": 60.0})
    assert a.read_bytes() == b.read_bytes()
    assert a.read_bytes() != c.read_bytes()
    with HandFileDriver(HandFileConfig(a)) as d:
        frames = list(d.frames())
    assert frames and all(isinstance(f, HandFrame) for f in frames)


def test_rate_and_strictly_increasing_time() -> None:
    frames = list(synthesize(SCRIPT, SynthConfig(rate_hz=60.0)))
    assert len(frames) == 90
    ts = np.array([f.timestamp_us for f in frames])
    assert (np.diff(ts) > 0).all()
    assert np.abs(np.diff(ts) - 1e6 / 60).max() <= 1
    assert [f.frame_id for f in frames] == list(range(90))
    # The middle step shows the right hand only.
    assert [h.type for h in frames[45].hands] == ["right"]


@pytest.mark.parametrize("mode", ["empty", "missing"])
def test_lost_frames_at_the_configured_rate(mode: str) -> None:
    cfg = SynthConfig(
        lost_frame_probability=0.2,
        lost_frame_mode=mode,
        seed=3,
        noise_mm=0.0,
        tremor_amplitude_mm=0.0,
    )
    n = 2000
    frames = list(synthesize([(n / 60.0, None, OPEN)], cfg))
    if mode == "empty":
        assert len(frames) == n
        lost = sum(1 for f in frames if not f.hands) / n
    else:
        assert all(f.hands for f in frames)
        lost = 1 - len(frames) / n
        ids = [f.frame_id for f in frames]
        assert max(np.diff(ids)) > 1  # gaps where frames went missing
    assert 0.17 < lost < 0.23
    assert (np.diff([f.timestamp_us for f in frames]) > 0).all()


def test_lost_hands_and_new_ids() -> None:
    cfg = SynthConfig(lost_hand_probability=0.1, seed=4)
    frames = list(synthesize([(1000 / 60.0, OPEN.mirrored(), OPEN)], cfg))
    lost = sum(2 - len(f.hands) for f in frames) / (2 * len(frames))
    assert 0.07 < lost < 0.13
    # A hand that comes back gets a new id; one that stays keeps it.
    ids = [f.hand("right").id for f in frames if f.hand("right") is not None]
    assert len(set(ids)) > 10
    assert all(a <= b for a, b in zip(ids, ids[1:], strict=False))


def test_stream_transitions_smoothly() -> None:
    stream = HandStream(SynthConfig(transition_frames=10, noise_mm=0.0, tremor_amplitude_mm=0.0))
    first = stream.next_frame(None, OPEN)
    assert first is not None and first.hands[0].grab_strength == 0.0
    grabs = []
    for _ in range(12):
        frame = stream.next_frame(None, FIST)
        assert frame is not None
        grabs.append(frame.hands[0].grab_strength)
    assert all(a < b for a, b in zip(grabs[:10], grabs[1:10], strict=False))
    assert (
        0.0 < grabs[0] < 0.1 and grabs[9] == pytest.approx(1.0) and grabs[11] == pytest.approx(1.0)
    )
    assert stream.frame_id == 13 and stream.timestamp_us == round(13 * 1e6 / 60)
    with pytest.raises(PoseError):
        stream.next_frame(OPEN, None)  # a right pose as the left hand


def test_noise_tremor_and_velocity() -> None:
    cfg = SynthConfig(noise_mm=0.0, tremor_amplitude_mm=0.8, tremor_band_hz=(10.0, 10.0), seed=2)
    frames = list(synthesize([(2.0, None, OPEN)], cfg))
    pos = np.array([f.hands[0].palm_position_mm for f in frames])
    dev = np.linalg.norm(pos - np.asarray(OPEN.palm_position_mm), axis=1)
    assert dev.max() <= 0.8 + 1e-3 and dev.max() > 0.3
    vel = np.array([f.hands[0].palm_velocity_mm_s for f in frames])
    np.testing.assert_allclose(vel[1:], np.diff(pos, axis=0) * 60.0, atol=1e-9)

    noisy = list(
        synthesize([(2.0, None, OPEN)], SynthConfig(noise_mm=1.0, tremor_amplitude_mm=0.0))
    )
    tips = np.array([f.hands[0].bones_mm[1, 3, 1] for f in noisy])
    assert 0.6 < tips.std(axis=0).mean() < 1.4


def test_bad_config() -> None:
    for kwargs in (
        {"rate_hz": 0.0},
        {"lost_frame_probability": 1.5},
        {"lost_frame_mode": "gone"},
        {"transition_frames": -1},
    ):
        with pytest.raises(PoseError):
            SynthConfig(**kwargs)
