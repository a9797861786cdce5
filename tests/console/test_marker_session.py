"""A marker video drives the robot through the whole session: fine commands in the tool frame."""

from __future__ import annotations

import math

import numpy as np
import pytest

from console.session import Session, SessionConfig
from inputs.marker.driver import MarkerDriver, MarkerSourceConfig
from inputs.marker.synth import (
    NEUTRAL_DISTANCE_M,
    MarkerScript,
    MarkerSynthConfig,
    Segment,
    neutral_rvec,
    write_marker_session,
)


@pytest.fixture(scope="module")
def x_plus_take(tmp_path_factory):
    """Held still (neutral), then 30 mm along camera x and back, at 192x144."""
    rv = np.asarray(neutral_rvec())
    t_n = np.array([0.0, 0.0, NEUTRAL_DISTANCE_M])
    t_x = t_n + np.array([0.03, 0.0, 0.0])
    script = MarkerScript.from_segments(
        rv,
        t_n,
        [
            Segment(1.5, rv, t_n),
            Segment(0.4, rv, t_x),
            Segment(1.5, rv, t_x),
            Segment(0.4, rv, t_n),
            Segment(1.0, rv, t_n),
        ],
        name="x+",
    )
    out = tmp_path_factory.mktemp("marker") / "take.mkv"
    config = MarkerSynthConfig(width=192, height=144, hfov_deg=30.0, seed=4)
    written = write_marker_session(out, script, config)
    return written


def _session(take) -> Session:
    driver = MarkerDriver(MarkerSourceConfig(str(take.images), camera_path=take.camera))
    return Session(SessionConfig(), driver=driver, name="x+")


def test_a_marker_move_engages_one_fine_command_and_jogs_the_needle_half_a_millimetre(x_plus_take):
    s = _session(x_plus_take)
    start = s.robot_state()
    summary = s.run()
    engages = [e for e in summary["events"] if e["event"] == "engage"]
    assert [(e["command"], e["source"]) for e in engages] == [("x+", "marker")]
    end = s.robot_state()
    moved = end.tip_pos_base_m - start.tip_pos_base_m
    # one jog (mapping/mapping.yaml: 0.5 mm) along the needle frame's x axis
    tool_x = s.robot.data.site_xmat[s.robot.model.site("needle_tip").id].reshape(3, 3)[:, 0]
    assert np.linalg.norm(moved) == pytest.approx(0.5e-3, abs=0.05e-3)
    assert math.degrees(math.acos(float(moved @ tool_x) / np.linalg.norm(moved))) < 5.0
    assert summary["max_joint_speed_ratio"] <= 1.0 and summary["robot_status"] == "ok"


def test_marker_replays_are_deterministic(x_plus_take):
    a, b = _session(x_plus_take).run(), _session(x_plus_take).run()
    a.pop("wall_s"), b.pop("wall_s")
    assert a == b
