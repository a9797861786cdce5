"""The coarse mapping: directions, speed, ramps, and its YAML."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from mapping.coarse import CoarseConfig, CoarseMapper, load_coarse_config
from sim.errors import ConfigError

DT = 1 / 60


def run(mapper, command, frames):
    tw = None
    for _ in range(frames):
        tw = mapper.update(command, DT)
    return tw


@pytest.mark.parametrize(
    "command, axis, sign",
    [
        ("forward", 0, 1),
        ("backward", 0, -1),
        ("left", 1, 1),
        ("right", 1, -1),
        ("up", 2, 1),
        ("down", 2, -1),
    ],
)
def test_each_command_reaches_half_a_metre_per_second_along_its_axis(command, axis, sign):
    m = CoarseMapper(load_coarse_config())
    tw = run(m, command, 60)
    v = np.array(tw.linear_m_s)
    expected = np.zeros(3)
    expected[axis] = 0.5 * sign
    np.testing.assert_allclose(v, expected, atol=1e-12)
    assert tw.frame == "base" and tw.angular_rad_s == (0.0, 0.0, 0.0)


def test_ramps_up_at_the_acceleration_limit_and_down_at_the_deceleration_limit():
    cfg = CoarseConfig(speed_m_s=0.5, accel_m_s2=2.0, decel_m_s2=4.0)
    m = CoarseMapper(cfg)
    speeds = [np.linalg.norm(m.update("forward", DT).linear_m_s) for _ in range(30)]
    assert speeds[0] == pytest.approx(2.0 * DT)
    assert np.all(np.diff(speeds) <= 2.0 * DT + 1e-12)
    down = []
    for _ in range(20):
        tw = m.update(None, DT)
        down.append(np.linalg.norm(tw.linear_m_s))
    assert down[0] == pytest.approx(0.5 - 4.0 * DT)
    assert down[-1] == 0.0 and m.update(None, DT).is_zero


def test_reset_stops_at_once():
    m = CoarseMapper()
    run(m, "up", 60)
    m.reset()
    assert m.update(None, DT).is_zero


@given(st.lists(st.sampled_from(["forward", "left", "down", None]), max_size=200))
def test_speed_and_acceleration_never_exceed_the_configuration(seq):
    cfg = CoarseConfig()
    m = CoarseMapper(cfg)
    prev = np.zeros(3)
    for c in seq:
        v = np.array(m.update(c, DT).linear_m_s)
        assert np.linalg.norm(v) <= cfg.speed_m_s + 1e-9
        assert np.linalg.norm(v - prev) <= max(cfg.accel_m_s2, cfg.decel_m_s2) * DT + 1e-9
        prev = v


def test_bad_mapping_yaml_names_file_line_and_field(tmp_path):
    p = tmp_path / "mapping.yaml"
    p.write_text("coarse:\n  speed_m_s: 0.5\n  accel_m_s2: fast\n  decel_m_s2: 4\n")
    with pytest.raises(ConfigError) as e:
        load_coarse_config(p)
    msg = str(e.value)
    assert str(p) in msg and ":3" in msg and "coarse.accel_m_s2" in msg


def test_speed_above_the_franka_cartesian_limit_is_refused(tmp_path):
    p = tmp_path / "mapping.yaml"
    p.write_text("coarse:\n  speed_m_s: 2.0\n  accel_m_s2: 2\n  decel_m_s2: 4\n")
    with pytest.raises(ConfigError, match="speed_m_s"):
        load_coarse_config(p)
