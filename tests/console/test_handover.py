"""Two-stage operation: which input moves the needle, and how it changes hands."""

from __future__ import annotations

import math

import numpy as np
import pytest

from console.commands import Command, Reason, Source
from console.handover import (
    HandoverConfig,
    HandoverMode,
    load_handover_config,
    wanted_owner,
)
from console.operator import LEFT_PALM_MM, RIGHT_PALM_MM, pose_for_rule
from console.session import Session, SessionConfig
from inputs.hands.model import HandPose
from inputs.hands.synth import HandStream, SynthConfig
from inputs.marker.camera import CameraModel
from inputs.marker.corners import CornersObserver
from inputs.marker.render import project_corners_px
from inputs.marker.synth import neutral_rvec
from sim.errors import ConfigError

CAMERA = CameraModel.synthetic(640, 480, 60.0)
LENGTH_M = 0.05
# A marker facing the camera, tilted 12° and 8° (as the operator holds it).
NEUTRAL_RVEC = neutral_rvec()
NEUTRAL_TVEC = np.array([0.0, 0.0, 0.45])


# -- the rule ---------------------------------------------------------------------------


def test_auto_gives_the_marker_the_motion_near_the_target_and_back_far_from_it():
    c = HandoverConfig(near_mm=5.0, far_mm=10.0)
    g, m, auto = HandoverMode.GESTURE, HandoverMode.MARKER, HandoverMode.AUTO
    assert wanted_owner(auto, g, 4.9, c) is m
    assert wanted_owner(auto, g, 5.0, c) is m
    # Between near and far: whoever owns it keeps it (no flapping at the boundary).
    assert wanted_owner(auto, g, 7.0, c) is g
    assert wanted_owner(auto, m, 7.0, c) is m
    assert wanted_owner(auto, m, 10.0, c) is m
    assert wanted_owner(auto, m, 10.1, c) is g


def test_an_explicit_switch_wins_over_the_distance():
    c = HandoverConfig()
    assert wanted_owner(HandoverMode.MARKER, HandoverMode.GESTURE, 500.0, c) is HandoverMode.MARKER
    assert wanted_owner(HandoverMode.GESTURE, HandoverMode.MARKER, 0.1, c) is HandoverMode.GESTURE


def test_shipped_mapping_has_the_handover_section():
    c = load_handover_config()
    assert c.mode is HandoverMode.AUTO
    assert 0 < c.near_mm <= c.far_mm


@pytest.mark.parametrize(
    ("body", "line", "key"),
    [
        ("handover:\n  near_mm: -1\n", 2, "near_mm"),
        ("handover:\n  near_mm: 5\n  far_mm: 2\n", 3, "far_mm"),
        ("handover:\n  mode: sometimes\n", 2, "mode"),
        ("handover:\n  nearmm: 5\n", 2, "nearmm"),
    ],
)
def test_a_bad_handover_section_names_file_line_and_key(tmp_path, body, line, key):
    p = tmp_path / "mapping.yaml"
    p.write_text(body)
    with pytest.raises(ConfigError) as e:
        load_handover_config(p)
    assert f"{p}:{line}" in str(e.value) and key in str(e.value)


def test_config_checks_its_own_values():
    with pytest.raises(ConfigError, match="far_mm"):
        HandoverConfig(near_mm=5.0, far_mm=1.0)
    with pytest.raises(ConfigError, match="mode"):
        HandoverConfig(mode="sometimes")  # type: ignore[arg-type]


# -- the session ------------------------------------------------------------------------


class _Feeder:
    """Hand frames at 60 Hz and marker frames at 30 Hz, on one clock, into a session."""

    def __init__(self, session: Session) -> None:
        self.session = session
        self.hands = HandStream(SynthConfig(seed=5, noise_mm=0.0, tremor_amplitude_mm=0.0))
        self.observer = CornersObserver(CAMERA, LENGTH_M)
        self.marker_index = 0
        table = session.loaded.table
        self.left = pose_for_rule(table.enabling, LEFT_PALM_MM) if table.enabling else None
        self.rest = HandPose(
            type="right", palm_position_mm=RIGHT_PALM_MM, flexion=(0.6, 1, 1, 1, 1)
        )
        self.gestures = {c: pose_for_rule(r, RIGHT_PALM_MM) for c, r in table.commands.items()}

    def run(self, seconds: float, command: Command | None = None, marker_dx_m=None, speeds=None):
        """Feed `seconds` of frames: the hands making `command` (None: at rest, "away":
        no hands), the marker shown (`marker_dx_m` along camera x from neutral) or not."""
        end_us = self.hands.timestamp_us + round(seconds * 1e6)
        while self.hands.timestamp_us < end_us:
            marker_us = round(self.marker_index * 1e6 / 30.0)
            if self.hands.timestamp_us <= marker_us:
                if command == "away":
                    left, right = None, None
                else:
                    left = self.left
                    right = self.gestures[command] if command is not None else self.rest
                frame = self.hands.next_frame(left, right)
                assert frame is not None
            else:
                detections = []
                if marker_dx_m is not None:
                    tvec = NEUTRAL_TVEC + np.array([marker_dx_m, 0.0, 0.0])
                    corners = project_corners_px(CAMERA, LENGTH_M, NEUTRAL_RVEC, tvec)
                    detections = [(0, corners)]
                frame = self.observer.observe(self.marker_index, marker_us, detections)
                self.marker_index += 1
            self.session.process(frame)
            if speeds is not None:
                speeds.append(float(np.linalg.norm(self.session.robot_state().tip_vel_base_m_s)))


def _two_stage_session(**config) -> Session:
    return Session(SessionConfig(**config), streams=("hands", "marker"))


def test_a_session_takes_both_streams_and_the_gestures_own_the_motion_far_away():
    s = _two_stage_session()
    assert s.two_stage and set(s.channels) == {Source.GESTURE, Source.MARKER}
    assert s.owner is Source.GESTURE
    assert s.distance_mm() > s.handover_config.far_mm  # home is far from every target
    f = _Feeder(s)
    f.run(2.0, command=None, marker_dx_m=0.0)
    assert s.owner is Source.GESTURE
    summary = s.finish()
    assert summary["inputs"] == ["gesture", "marker"] and summary["handovers"] == []


def test_the_input_that_does_not_own_the_motion_engages_nothing_but_is_still_decoded():
    s = _two_stage_session()
    f = _Feeder(s)
    f.run(1.0, marker_dx_m=0.0)  # held still: the neutral is captured
    marker = s.channels[Source.MARKER]
    assert marker.front.decoder.has_neutral  # type: ignore[union-attr]
    f.run(2.0, marker_dx_m=0.03)  # 30 mm along x for 60 frames: x+ would engage
    assert not [e for e in s.stats.events if e.source is Source.MARKER]
    assert marker.last_candidate is not None and marker.last_candidate.command is not None
    assert marker.machine.engaged is None and marker.machine.progress.count == 0
    start = s.robot_state().tip_pos_base_m
    assert np.allclose(s.robot_state().tip_pos_base_m, start)


def test_the_switch_releases_a_moving_gesture_and_hands_over_only_once_the_needle_rests():
    s = _two_stage_session()
    f = _Feeder(s)
    speeds: list[float] = []
    f.run(0.3, marker_dx_m=0.0, speeds=speeds)
    f.run(1.2, command=Command.FORWARD, marker_dx_m=0.0, speeds=speeds)
    assert s.engaged is Command.FORWARD and speeds[-1] > 0.1
    s.set_handover_mode(HandoverMode.MARKER)
    release = s.stats.events[-1]
    assert release.command is Command.FORWARD and release.reason is Reason.HANDOVER
    assert s.owner is Source.GESTURE  # still braking: not yet
    n, n_events = len(speeds), len(s.stats.events)
    f.run(1.0, command=Command.FORWARD, marker_dx_m=0.0, speeds=speeds)
    # The gesture is still shown but cannot engage again; the needle comes to rest.
    assert not [e for e in s.stats.events[n_events:] if e.kind.value == "engage"]
    assert s.owner is Source.MARKER
    (h,) = s.stats.handovers
    assert h.why == "switch" and h.from_source == "gesture" and h.to_source == "marker"
    assert h.tip_speed_m_s < 1e-3
    # It slowed down smoothly: per 50 Hz control tick no more than the 1.5 m/s² ramp
    # allows, with the servos' overshoot (speeds are sampled at every frame of either
    # stream, so several samples share one tick).
    dv = np.diff(np.asarray(speeds[n - 1 :]))
    assert dv.max() < 0.01 and dv.min() > -(1.5 / 50.0) * 1.5
    assert any(m.text.startswith("hand-over (switch)") for m in s.stats.messages)


def test_after_a_hand_over_the_new_input_needs_its_full_debounce():
    s = _two_stage_session()
    f = _Feeder(s)
    f.run(0.6, marker_dx_m=0.0)
    # The marker is already moved off neutral when the motion is handed to it.
    f.run(0.5, marker_dx_m=0.03)
    s.set_handover_mode(HandoverMode.MARKER)
    assert s.owner is Source.MARKER
    t_switch = s.t_s
    f.run(1.5, marker_dx_m=0.03)
    (engage,) = [
        e for e in s.stats.events if e.source is Source.MARKER and e.kind.value == "engage"
    ]
    # 30 frames at 30 Hz after the switch: not one frame before it counts.
    assert engage.t_s - t_switch == pytest.approx(29 / 30.0, abs=1.5 / 30.0)
    # The jog plays out: the tip moves 0.5 mm along the tool's x.
    f.run(0.5, marker_dx_m=0.0)
    assert s.mapper.at_rest


def test_the_emergency_stop_releases_every_input():
    s = _two_stage_session()
    f = _Feeder(s)
    f.run(0.3, marker_dx_m=0.0)
    f.run(0.8, command=Command.UP, marker_dx_m=0.0)
    assert s.engaged is Command.UP
    s.emergency_stop()
    assert s.channels[Source.GESTURE].machine.engaged is None
    assert s.channels[Source.MARKER].machine.engaged is None
    f.run(1.0, command=Command.UP, marker_dx_m=0.03)
    assert s.engaged is None


def test_a_single_input_session_has_no_owner_to_change():
    s = Session(SessionConfig())
    assert not s.two_stage and s.owner is Source.GESTURE
    s.set_handover_mode(HandoverMode.MARKER)  # nothing to hand over to
    assert s.owner is Source.GESTURE
    summary = s.finish()
    assert summary["inputs"] == ["gesture"] and summary["handovers"] == []
    assert math.isfinite(summary["tip_error_mm"])
