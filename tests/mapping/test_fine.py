"""The fine mapping: tool-frame axes, continuous ramps, jog steps, and its YAML."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mapping.fine import FINE_COMMANDS, FineConfig, FineMapper, load_fine_config
from sim.errors import ConfigError
from sim.robot import NeedleHolder

DT = 1 / 60
CONTINUOUS = FineConfig(mode="continuous")
JOG = FineConfig(mode="jog")

# command -> (kind, tool axis index, sign)
EXPECTED = {
    "x+": ("translate", 0, 1),
    "x-": ("translate", 0, -1),
    "y+": ("translate", 1, 1),
    "y-": ("translate", 1, -1),
    "z+": ("translate", 2, 1),
    "z-": ("translate", 2, -1),
    "pitch+": ("rotate", 0, 1),
    "pitch-": ("rotate", 0, -1),
    "yaw+": ("rotate", 1, 1),
    "yaw-": ("rotate", 1, -1),
    "roll+": ("rotate", 2, 1),
    "roll-": ("rotate", 2, -1),
}


def unit(i: int, sign: int) -> np.ndarray:
    v = np.zeros(3)
    v[i] = sign
    return v


class Rig:
    """A fine mapper driving the real robot at 60 Hz frames, like a session."""

    def __init__(self, config: FineConfig) -> None:
        self.robot = NeedleHolder()
        self.mapper = FineMapper(config)
        self.k = 0

    def frame(self, command: str | None, engaged_now: bool = False) -> None:
        self.k += 1
        self.robot.step_to(self.k * DT)
        self.robot.command(self.mapper.update(command, DT, engaged_now))

    def hold(self, command: str, frames: int) -> None:
        self.frame(command, True)
        for _ in range(frames - 1):
            self.frame(command)

    def rest(self, frames: int = 40) -> None:
        for _ in range(frames):
            self.frame(None)

    def pose(self) -> tuple[np.ndarray, np.ndarray]:
        self.robot.state()  # recomputes the kinematics
        r = self.robot
        return r.data.site_xpos[r._site].copy(), r.data.site_xmat[r._site].reshape(3, 3).copy()


def angle_deg(R0: np.ndarray, R1: np.ndarray) -> float:
    c = (np.trace(R1 @ R0.T) - 1.0) / 2.0
    return math.degrees(math.acos(min(1.0, max(-1.0, c))))


# -- the twist ----------------------------------------------------------------------


def test_the_shipped_yaml_holds_the_dataclass_defaults_and_all_twelve_commands():
    assert load_fine_config(commands=FINE_COMMANDS) == FineConfig()
    assert set(FineConfig().axes) == set(FINE_COMMANDS) == set(EXPECTED)


@pytest.mark.parametrize("command", FINE_COMMANDS)
def test_each_continuous_command_reaches_its_speed_along_its_tool_axis(command):
    kind, i, sign = EXPECTED[command]
    m = FineMapper(CONTINUOUS)
    tw = m.update(command, DT, engaged_now=True)
    for _ in range(60):
        tw = m.update(command, DT)
    assert tw.frame == "tool"
    lin, ang = np.array(tw.linear_m_s), np.array(tw.angular_rad_s)
    if kind == "translate":
        np.testing.assert_allclose(lin, 0.1 * unit(i, sign), atol=1e-12)
        assert not ang.any()
    else:
        np.testing.assert_allclose(ang, math.radians(5.0) * unit(i, sign), atol=1e-12)
        assert not lin.any()


@pytest.mark.parametrize("command", FINE_COMMANDS)
def test_each_jog_moves_its_step_along_its_tool_axis(command):
    kind, i, sign = EXPECTED[command]
    m = FineMapper(JOG)
    total = np.zeros(6)
    tw = m.update(command, DT, engaged_now=True)
    for _ in range(30):
        assert tw.frame == "tool" or tw.is_zero
        total += np.r_[tw.linear_m_s, tw.angular_rad_s] * DT
        tw = m.update(command, DT)
    step = 0.5e-3 if kind == "translate" else math.radians(0.5)
    expected = np.zeros(6)
    expected[i + (0 if kind == "translate" else 3)] = sign * step
    np.testing.assert_allclose(total, expected, rtol=0, atol=step * 1e-3)
    assert m.at_rest


def test_continuous_release_ramps_down_and_reset_stops_at_once():
    m = FineMapper(CONTINUOUS)
    for _ in range(30):
        m.update("z+", DT)
    down = [np.linalg.norm(m.update(None, DT).linear_m_s) for _ in range(10)]
    assert down[0] == pytest.approx(0.1 - 1.5 * DT)
    assert down[-1] == 0.0 and m.at_rest
    for _ in range(30):
        m.update("roll-", DT)
    assert not m.at_rest
    m.reset()
    assert m.at_rest and m.update(None, DT).is_zero


# -- jog ----------------------------------------------------------------------------


def jog_integral(mapper: FineMapper, commands: Sequence[tuple[str | None, bool]]) -> np.ndarray:
    total = np.zeros(6)
    for c, edge in commands:
        tw = mapper.update(c, DT, edge)
        total += np.r_[tw.linear_m_s, tw.angular_rad_s] * DT
    for _ in range(60):
        tw = mapper.update(None, DT)
        total += np.r_[tw.linear_m_s, tw.angular_rad_s] * DT
    return total


@pytest.mark.parametrize("held_frames", [1, 3, 12, 100])
def test_a_jog_does_not_depend_on_how_long_the_command_stays_engaged(held_frames):
    seq = [("x+", True)] + [("x+", False)] * (held_frames - 1)
    total = jog_integral(FineMapper(JOG), seq)
    assert total[0] == pytest.approx(0.5e-3, abs=1e-9)
    assert not total[1:].any()


def test_a_jog_plays_out_whatever_the_command_does_afterwards():
    # released after one frame, then another command engaged without its edge
    seq = [("z+", True), (None, False), ("pitch+", False), ("pitch+", False)]
    total = jog_integral(FineMapper(JOG), seq)
    np.testing.assert_allclose(total, [0, 0, 0.5e-3, 0, 0, 0], atol=1e-9)


def test_an_edge_during_a_jog_queues_one_more_step():
    seq = [("y-", True)] + [("y-", False)] * 3 + [(None, False)] * 2 + [("y-", True)]
    total = jog_integral(FineMapper(JOG), seq)
    assert total[1] == pytest.approx(-1.0e-3, abs=1e-9)


def test_reset_stops_a_jog_at_once():
    m = FineMapper(JOG)
    m.update("z-", DT, True)
    for _ in range(4):
        m.update(None, DT)
    assert not m.at_rest
    m.reset()
    assert m.at_rest
    assert all(m.update(None, DT).is_zero for _ in range(20))


def test_jog_mode_ignores_a_held_command_without_its_engagement_edge():
    m = FineMapper(JOG)
    assert all(m.update("x+", DT).is_zero for _ in range(10))
    assert m.at_rest


# -- on the robot -------------------------------------------------------------------


def test_z_plus_moves_the_tip_along_its_own_needle_axis_on_the_robot():
    rig = Rig(CONTINUOUS)
    p0, R0 = rig.pose()
    rig.hold("z+", 18)
    rig.rest(60)
    p1, _ = rig.pose()
    d = p1 - p0
    along = float(d @ R0[:, 2])
    assert along > 0.02  # 0.3 s at 0.1 m/s plus the stop
    assert np.linalg.norm(d - along * R0[:, 2]) < 1e-4


def test_pitch_plus_turns_the_needle_about_tool_x_with_the_tip_in_place_on_the_robot():
    rig = Rig(CONTINUOUS)
    p0, R0 = rig.pose()
    worst = 0.0
    rig.frame("pitch+", True)
    for _ in range(59):
        rig.frame("pitch+")
        worst = max(worst, float(np.linalg.norm(rig.pose()[0] - p0)))
    for _ in range(30):
        rig.frame(None)
        worst = max(worst, float(np.linalg.norm(rig.pose()[0] - p0)))
    _, R1 = rig.pose()
    assert worst < 2e-4
    # the relative rotation, in the tool frame, is about +x
    Rt = R0.T @ R1
    axis_tool = np.array([Rt[2, 1] - Rt[1, 2], Rt[0, 2] - Rt[2, 0], Rt[1, 0] - Rt[0, 1]])
    axis_tool /= np.linalg.norm(axis_tool)
    assert axis_tool[0] > 0.999
    # 1 s at 5 deg/s plus the stop; the robot settles within 0.01 deg of the command
    assert 4.98 < angle_deg(R0, R1) < 6.0


# Measured (mapping.yaml): worst error of a 0.5 mm jog 0.017 mm, of a 0.5 deg jog 0.010 deg,
# over 20 jogs at every phase of the 50 Hz tick; the bounds leave 3x that.
@pytest.mark.parametrize("command", ["z+", "x-"])
def test_jogs_on_the_robot_land_within_the_measured_bound_however_long_held(command):
    kind, i, sign = EXPECTED[command]
    rig = Rig(JOG)
    for held in (1, 5, 20, 7, 2):
        p0, R0 = rig.pose()
        rig.hold(command, held)
        rig.rest()
        p1, _ = rig.pose()
        d = p1 - p0
        along = float(d @ (sign * R0[:, i]))
        assert along == pytest.approx(0.5e-3, abs=0.05e-3)
        assert np.linalg.norm(d - along * sign * R0[:, i]) < 0.05e-3


def test_a_pitch_jog_on_the_robot_turns_half_a_degree_with_the_tip_in_place():
    rig = Rig(JOG)
    for held in (1, 9, 3):
        p0, R0 = rig.pose()
        rig.hold("pitch+", held)
        rig.rest()
        p1, R1 = rig.pose()
        assert angle_deg(R0, R1) == pytest.approx(0.5, abs=0.05)
        assert np.linalg.norm(p1 - p0) < 2e-4


# -- laws ---------------------------------------------------------------------------

steps = st.lists(
    st.tuples(
        st.sampled_from([*FINE_COMMANDS, None]),
        st.booleans(),
        st.floats(1 / 120, 1 / 30),
    ),
    max_size=150,
)


@settings(max_examples=60, deadline=None)
@given(st.sampled_from(["continuous", "jog"]), steps)
def test_ramps_never_exceed_the_configured_speeds_and_accelerations(mode, seq):
    cfg = FineConfig(mode=mode)
    m = FineMapper(cfg)
    prev_v, prev_w = np.zeros(3), np.zeros(3)
    rate = math.radians(cfg.rotation_rate_deg_s)
    ang_acc = math.radians(cfg.angular_accel_deg_s2)
    for c, edge, dt in seq:
        tw = m.update(c, dt, edge)
        v, w = np.array(tw.linear_m_s), np.array(tw.angular_rad_s)
        assert np.linalg.norm(v) <= cfg.speed_m_s + 1e-12
        assert np.linalg.norm(w) <= rate + 1e-12
        assert np.linalg.norm(v - prev_v) <= cfg.accel_m_s2 * dt + 1e-12
        assert np.linalg.norm(w - prev_w) <= ang_acc * dt + 1e-12
        assert not (v.any() and w.any()) or mode == "continuous"
        prev_v, prev_w = v, w


# -- YAML ---------------------------------------------------------------------------


def write(tmp_path, body: str):
    p = tmp_path / "mapping.yaml"
    p.write_text("coarse:\n  speed_m_s: 0.5\nfine:\n" + body)
    return p


def raises_at(p, line: int, field: str, **kw) -> str:
    with pytest.raises(ConfigError) as e:
        load_fine_config(p, **kw)
    msg = str(e.value)
    assert str(p) in msg and f":{line}:" in msg and f"'{field}'" in msg, msg
    return msg


def test_a_bad_number_names_file_line_and_field(tmp_path):
    p = write(tmp_path, "  mode: jog\n  rotation_rate_deg_s: fast\n")
    raises_at(p, 5, "fine.rotation_rate_deg_s")


def test_an_unknown_key_or_mode_lists_the_valid_ones(tmp_path):
    msg = raises_at(write(tmp_path, "  speed: 0.1\n"), 4, "fine.speed")
    assert "jog_step_mm" in msg
    msg = raises_at(write(tmp_path, "  speed_m_s: 0.1\n  mode: step\n"), 5, "fine.mode")
    assert "'continuous', 'jog'" in msg


def test_a_jog_too_short_for_the_accelerations_is_refused_at_its_duration(tmp_path):
    p = write(tmp_path, "  accel_m_s2: 1.0\n  jog_step_mm: 5\n  jog_duration_s: 0.02\n")
    raises_at(p, 6, "fine.jog_duration_s")


def test_axes_must_cover_the_commands_and_nothing_else(tmp_path):
    body = "  axes:\n    x+: {translate: [1, 0, 0]}\n    z+: {rotate: [0, 0, 1]}\n"
    p = write(tmp_path, body)
    assert load_fine_config(p).axes["z+"].kind == "rotate"
    raises_at(p, 6, "fine.axes.z+", commands=["x+", "y+"])
    msg = raises_at(p, 4, "fine.axes", commands=["x+", "z+", "roll+"])
    assert "roll+" in msg


def test_an_axis_needs_one_nonzero_translate_or_rotate(tmp_path):
    p = write(tmp_path, "  axes:\n    x+: {translate: [1, 0, 0], rotate: [1, 0, 0]}\n")
    raises_at(p, 5, "fine.axes.x+")
    p = write(tmp_path, "  axes:\n    x+:\n      rotate: [0, 0, 0]\n")
    raises_at(p, 6, "fine.axes.x+.rotate")
    p = write(tmp_path, "  axes:\n    x+: {spin: [0, 0, 1]}\n")
    raises_at(p, 5, "fine.axes.x+.spin")
