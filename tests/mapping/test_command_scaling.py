"""The adaptive command speed: the multiplier's bounds and smoothness, slower near the
target, and how the coarse and fine mappers apply it."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mapping.coarse import CoarseConfig, CoarseMapper
from mapping.command_scaling import (
    CommandScaler,
    CommandScalingConfig,
    MultiplierBounds,
    load_command_scaling_config,
)
from mapping.fine import FineConfig, FineMapper
from sim.errors import ConfigError

TARGET_M = np.array([0.5, 0.0, 0.11])
EYE = np.eye(3)


def _config() -> CommandScalingConfig:
    return load_command_scaling_config()


def _envelope(c: CommandScalingConfig) -> tuple[float, float]:
    lo = min(c.gesture.minimum, c.marker.minimum, 1.0)
    hi = max(c.gesture.maximum, c.marker.maximum, 1.0)
    return lo, hi


def test_the_shipped_yaml_loads_and_is_off():
    c = _config()
    assert c.mode == "off"
    assert c.gesture.distance_scale > 0 and c.marker.maximum <= 1.0


@settings(max_examples=40, deadline=None)
@given(
    steps=st.lists(
        st.tuples(
            st.floats(0.001, 0.1),  # dt [s]
            st.floats(-0.05, 0.05),  # dx [m]
            st.floats(-0.05, 0.05),  # dy
            st.floats(-0.05, 0.05),  # dz
            st.booleans(),  # marker owns
            st.floats(0.0, 0.3),  # turn [rad]
        ),
        min_size=1,
        max_size=120,
    ),
    start=st.tuples(st.floats(-0.3, 0.3), st.floats(-0.3, 0.3), st.floats(-0.3, 0.3)),
)
def test_the_multiplier_stays_within_its_bounds_and_never_steps(steps, start):
    c = _config()
    lo, hi = _envelope(c)
    scaler = CommandScaler(c, [TARGET_M])
    p = TARGET_M + np.asarray(start)
    t, m_prev, angle = 0.0, scaler.multiplier, 0.0
    for dt, dx, dy, dz, marker, turn in steps:
        t += dt
        p = p + (dx, dy, dz)
        angle += turn
        rot = np.array(
            [
                [math.cos(angle), -math.sin(angle), 0],
                [math.sin(angle), math.cos(angle), 0],
                [0, 0, 1],
            ]
        )
        m = scaler.update(t, p, rot, "marker" if marker else "gesture")
        assert lo - 1e-12 <= m <= hi + 1e-12
        assert abs(m - m_prev) <= c.rate_limit_per_s * dt + 1e-9
        m_prev = m


def _run(offset_m: np.ndarray, source: str = "gesture", speed_m_s: float = 0.05) -> float:
    """The multiplier after the same motion (5 s along x, then 1 s at rest) at an offset
    from the target."""
    scaler = CommandScaler(_config(), [TARGET_M])
    t, dt = 0.0, 1 / 60
    p = TARGET_M + offset_m
    for i in range(360):
        t = i * dt
        moving = i < 300
        q = p + (np.array([speed_m_s * (t - 2.5), 0, 0]) if moving else np.zeros(3))
        if not moving:
            q = p + np.array([speed_m_s * 2.5, 0, 0])
        scaler.update(t, q, EYE, source)  # type: ignore[arg-type]
    return scaler.multiplier


def test_the_same_motion_is_slower_near_the_target_than_far_from_it():
    near = _run(np.array([-0.125, 0.0, 0.002]))  # ends 2 mm from the target
    far = _run(np.array([-0.125, 0.0, 0.25]))  # ends 25 cm above it
    c = _config()
    assert near < far
    assert near == pytest.approx(c.gesture.minimum, abs=0.05)
    near_marker = _run(np.array([-0.005 * 0.5, 0.0, 0.001]), "marker", speed_m_s=0.002)
    far_marker = _run(np.array([-0.005 * 0.5, 0.0, 0.08]), "marker", speed_m_s=0.002)
    assert near_marker < far_marker


def test_bad_yaml_is_one_error_naming_the_key(tmp_path):
    p = tmp_path / "cs.yaml"
    text = (
        'mode: "off"\nreference_ratio: 0.3\ngesture: {minimum: 1.5, maximum: 1.0}\n'
        "marker: {minimum: 0.5, maximum: 1.0}\nprecise_degree: {gesture: 0, marker: 1}\n"
    )
    p.write_text(text)
    with pytest.raises(ConfigError, match="maximum"):
        load_command_scaling_config(p)
    p.write_text(text.replace("minimum: 1.5", "minimum: 0.3").replace('"off"', "fast"))
    with pytest.raises(ConfigError, match="mode"):
        load_command_scaling_config(p)
    p.write_text(text.replace("minimum: 1.5", "minimum: 0.3").replace("marker: 1}", "marker: 4}"))
    with pytest.raises(ConfigError, match="marker"):
        load_command_scaling_config(p)
    with pytest.raises(ConfigError):
        MultiplierBounds(0.0, 1.0)


# -- the coarse mapper ------------------------------------------------------------------------


@settings(max_examples=30, deadline=None)
@given(
    cmds=st.lists(
        st.tuples(st.sampled_from([None, "forward", "left", "down"]), st.floats(0.001, 0.05)),
        min_size=1,
        max_size=60,
    )
)
def test_a_multiplier_of_one_is_the_fixed_mapping_exactly(cmds):
    a, b = CoarseMapper(), CoarseMapper()
    for cmd, dt in cmds:
        assert a.update(cmd, dt) == b.update(cmd, dt, speed_factor=1.0)


@settings(max_examples=30, deadline=None)
@given(
    cmds=st.lists(
        st.tuples(
            st.sampled_from([None, "forward", "forward", "up"]),
            st.floats(0.005, 0.03),
            st.floats(0.3, 1.2),
        ),
        min_size=1,
        max_size=80,
    )
)
def test_coarse_scaling_keeps_the_ramps_and_the_speed_bound(cmds):
    c = CoarseConfig()
    mapper = CoarseMapper(c)
    v_prev = np.zeros(3)
    for cmd, dt, m in cmds:
        tw = mapper.update(cmd, dt, speed_factor=m)
        v = np.asarray(tw.linear_m_s)
        assert float(np.linalg.norm(v - v_prev)) <= max(c.accel_m_s2, c.decel_m_s2) * dt + 1e-12
        assert float(np.linalg.norm(v)) <= c.speed_m_s * 1.2 + 1e-12
        v_prev = v


def test_a_slow_multiplier_slows_the_cruise_but_never_the_stop():
    c = CoarseConfig()
    fast, slow = CoarseMapper(c), CoarseMapper(c)
    dt = 1 / 60
    for _ in range(60):
        fast.update("forward", dt)
        slow.update("forward", dt, speed_factor=0.3)
    assert fast.velocity_m_s[0] == pytest.approx(c.speed_m_s)
    assert slow.velocity_m_s[0] == pytest.approx(0.3 * c.speed_m_s)
    v0 = float(slow.velocity_m_s[0])
    slow.update(None, dt, speed_factor=0.3)  # released: braking at decel, not slowed
    assert v0 - float(slow.velocity_m_s[0]) == pytest.approx(c.decel_m_s2 * dt)


# -- the fine mapper ----------------------------------------------------------------------------


@settings(max_examples=30, deadline=None)
@given(
    m0=st.floats(0.5, 1.0),
    changes=st.lists(st.floats(-1.0, 1.0), min_size=60, max_size=60),
    hz=st.sampled_from([30.0, 60.0]),
)
def test_a_jog_keeps_its_step_whatever_the_multiplier_does(m0, changes, hz):
    cfg = FineConfig()
    mapper = FineMapper(cfg)
    dt, moved = 1 / hz, 0.0
    # As the scaler gives it: within the marker's bounds, changing at most at its rate.
    rate = _config().rate_limit_per_s
    factors = []
    m = m0
    for x in changes:
        m = min(1.0, max(0.5, m + x * rate * dt))
        factors.append(m)
    for i, m in enumerate(factors):
        tw = mapper.update("z+" if i < 5 else None, dt, engaged_now=i == 0, speed_factor=m)
        moved += tw.linear_m_s[2] * dt  # each twist holds until the next frame
    assert mapper.at_rest
    assert moved * 1e3 == pytest.approx(cfg.jog_step_mm, rel=1e-3)


def test_a_slow_jog_takes_longer_and_peaks_lower():
    def play(m: float) -> tuple[int, float]:
        mapper = FineMapper()
        dt = 1 / 60
        n, peak = 0, 0.0
        tw = mapper.update("x+", dt, engaged_now=True, speed_factor=m)
        while not mapper.at_rest:
            peak = max(peak, abs(tw.linear_m_s[0]))
            tw = mapper.update(None, dt, speed_factor=m)
            n += 1
        return n, peak

    n1, p1 = play(1.0)
    n2, p2 = play(0.5)
    assert n2 > 1.7 * n1 and p2 < 0.6 * p1


def test_fine_continuous_speed_scales():
    cfg = FineConfig(mode="continuous")
    mapper = FineMapper(cfg)
    for _ in range(120):
        tw = mapper.update("y+", 1 / 60, speed_factor=0.5)
    assert tw.linear_m_s[1] == pytest.approx(0.5 * cfg.speed_m_s)


def test_a_maximum_above_one_is_refused_naming_the_field(tmp_path):
    # The multiplier only slows commands down: faster would lengthen the stop after a
    # release (never scaled) with m squared.
    p = tmp_path / "cs.yaml"
    p.write_text('mode: "adaptive"\ngesture: {minimum: 0.3, maximum: 1.5, distance_scale: 5.0}\n')
    with pytest.raises(ConfigError, match=r"gesture\.maximum.*at most 1"):
        load_command_scaling_config(p)
