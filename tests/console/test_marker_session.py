"""A marker video drives the robot through the whole session: fine commands in the tool frame."""

from __future__ import annotations

import math

import numpy as np
import pytest

from console.session import Session, SessionConfig
from inputs.marker.driver import MarkerDriver, MarkerSourceConfig
from tests.fakes.marker_takes import write_x_plus_take


@pytest.fixture(scope="module")
def x_plus_take(tmp_path_factory):
    """Held still (neutral), then 30 mm along camera x and back, at 192x144."""
    out = tmp_path_factory.mktemp("marker") / "take.mkv"
    return write_x_plus_take(
        out, [(1.5, "neutral"), (0.4, "x"), (1.5, "x"), (0.4, "neutral"), (1.0, "neutral")]
    )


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
