"""The needle holder: IK tracking, limits, stops, determinism, config."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from sim.command import HOLD, RobotStatus, TipTwist
from sim.errors import ConfigError, SimError
from sim.panda import CART_LIN_VEL_MAX_M_S
from sim.robot import NeedleHolder, RobotConfig


def angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    return math.degrees(math.acos(float(np.clip(a @ b, -1.0, 1.0))))


@pytest.fixture(scope="module")
def robot() -> NeedleHolder:
    return NeedleHolder()


@pytest.mark.parametrize("axis", [0, 1, 2])
@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_axis_moves_reach_the_commanded_displacement(robot, axis, sign) -> None:
    robot.reset()
    s0 = robot.state()
    v = [0.0, 0.0, 0.0]
    v[axis] = 0.3 * sign
    robot.command(TipTwist(tuple(v)))
    robot.step_to(0.5)
    robot.command(HOLD)
    robot.step_to(1.2)
    s = robot.state()
    assert s.status is RobotStatus.OK, s.message
    # The ramps up and down are alike, so the distance is speed x commanded time.
    expected = np.zeros(3)
    expected[axis] = 0.15 * sign
    moved = s.tip_pos_base_m - s0.tip_pos_base_m
    assert np.linalg.norm(moved - expected) < 1e-3
    assert angle_deg(s.tip_axis_base, s0.tip_axis_base) < 0.5
    assert robot.joint_limit_violations == 0


def test_zero_twist_holds_without_drift(robot) -> None:
    robot.reset()
    s0 = robot.state()
    robot.step_to(2.0)
    s = robot.state()
    assert np.linalg.norm(s.tip_pos_base_m - s0.tip_pos_base_m) < 1e-6


def test_tool_frame_twist_moves_along_the_needle(robot) -> None:
    robot.reset()
    s0 = robot.state()
    robot.command(TipTwist((0.0, 0.0, 0.1), frame="tool"))
    robot.step_to(0.3)
    robot.command(HOLD)
    robot.step_to(0.6)
    s = robot.state()
    moved = s.tip_pos_base_m - s0.tip_pos_base_m
    # at home the needle points down: 3 cm along the needle is 3 cm down
    np.testing.assert_allclose(moved, 0.03 * s0.tip_axis_base, atol=1e-3)


def test_rotation_about_the_tip_keeps_the_tip(robot) -> None:
    robot.reset()
    s0 = robot.state()
    robot.command(TipTwist(angular_rad_s=(0.0, 0.5, 0.0)))
    robot.step_to(0.4)
    robot.command(HOLD)
    robot.step_to(0.8)
    s = robot.state()
    assert s.status is RobotStatus.OK, s.message
    assert np.linalg.norm(s.tip_pos_base_m - s0.tip_pos_base_m) < 1e-3
    assert angle_deg(s.tip_axis_base, s0.tip_axis_base) == pytest.approx(math.degrees(0.2), abs=0.5)


twists = st.tuples(
    st.tuples(*[st.floats(-1.0, 1.0)] * 3),
    st.tuples(*[st.floats(-1.0, 1.0)] * 3),
    st.sampled_from(["base", "tool"]),
    st.floats(0.0, 1.5),  # speed as a fraction of the Cartesian limit (above 1: clamped)
    st.floats(0.02, 1.0),  # hold time [s]
)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(twists, min_size=1, max_size=5))
def test_no_limit_is_ever_exceeded(seq) -> None:
    r = NeedleHolder(RobotConfig(control_rate_hz=1000.0))  # every physics step sampled
    t = 0.0
    for lin, ang, frame, frac, hold_s in seq:
        lin = np.array(lin)
        ang = np.array(ang)
        nl, na = float(np.linalg.norm(lin)), float(np.linalg.norm(ang))
        lin = lin / nl * frac * CART_LIN_VEL_MAX_M_S if nl > 1e-9 else lin * 0
        ang = ang / na * frac * 2.5 if na > 1e-9 else ang * 0
        r.command(TipTwist(tuple(lin), tuple(ang), frame))
        t += hold_s
        r.step_to(t)
    r.command(HOLD)
    r.step_to(t + 0.3)
    assert r.max_joint_speed_ratio <= 1.0
    assert r.joint_limit_violations == 0
    assert r.max_tip_speed_m_s <= CART_LIN_VEL_MAX_M_S
    assert r.state().status in (RobotStatus.OK, RobotStatus.NOT_REACHABLE)


def tip_speeds(r: NeedleHolder, t_end_s: float, dt_s: float = 0.01) -> list[float]:
    out = []
    t = r.t_s
    while t < t_end_s - 1e-9:
        t += dt_s
        r.step_to(t)
        out.append(float(np.linalg.norm(r.state().tip_vel_base_m_s)))
    return out


def test_unreachable_stops_with_a_message_and_stays_still(robot) -> None:
    robot.reset()
    robot.command(TipTwist((0.5, 0.0, 0.0)))
    t_stop = None
    t = 0.0
    while t < 3.0:
        t += 0.01
        robot.step_to(t)
        if t_stop is None and robot.status is RobotStatus.NOT_REACHABLE:
            t_stop = t
    s = robot.state()
    assert t_stop is not None
    assert s.status is RobotStatus.NOT_REACHABLE
    assert s.message.startswith("not reachable:")
    robot.command(TipTwist((0.5, 0.0, 0.0)))  # the same command again: stays stopped
    p_before = robot.state().tip_pos_base_m
    speeds = tip_speeds(robot, 4.0)
    assert max(speeds) < 1e-3
    assert np.linalg.norm(robot.state().tip_pos_base_m - p_before) < 1e-4
    assert robot.joint_limit_violations == 0
    # right after the stop the speed decays without oscillating back up
    robot.reset()
    robot.command(TipTwist((0.5, 0.0, 0.0)))
    robot.step_to(t_stop)
    after = tip_speeds(robot, t_stop + 1.0, 0.005)
    assert after[-1] < 1e-3
    crossings = [i for i in range(1, len(after)) if after[i - 1] < 1e-3 <= after[i]]
    assert not crossings, "tip speed rose again after settling"
    # a different command (moving back) is accepted
    robot.command(TipTwist((-0.1, 0.0, 0.0)))
    robot.step_to(robot.t_s + 0.3)
    assert robot.state().status is RobotStatus.OK


def test_emergency_stop_halts_at_once_and_latches(robot) -> None:
    robot.reset()
    robot.command(TipTwist((0.0, 0.3, 0.0)))
    robot.step_to(0.4)
    assert np.linalg.norm(robot.state().tip_vel_base_m_s) > 0.2
    robot.emergency_stop()
    t0 = robot.t_s
    # It brakes at once, within the joint deceleration limits: 0.3 m/s to rest in 0.3 s.
    speeds = tip_speeds(robot, t0 + 0.3, 0.005)
    assert speeds[-1] < 1e-3
    robot.command(TipTwist((0.0, -0.3, 0.0)))  # ignored while latched
    p = robot.state().tip_pos_base_m
    later = tip_speeds(robot, t0 + 1.0)
    assert max(later) < 1e-3
    assert np.linalg.norm(robot.state().tip_pos_base_m - p) < 1e-4
    assert robot.state().status is RobotStatus.ESTOP
    robot.clear_estop()
    assert robot.state().status is RobotStatus.OK
    robot.step_to(robot.t_s + 0.2)  # holds until a new command
    assert max(tip_speeds(robot, robot.t_s + 0.2)) < 1e-3
    robot.command(TipTwist((0.0, -0.1, 0.0)))
    robot.step_to(robot.t_s + 0.3)
    assert robot.state().tip_vel_base_m_s[1] < -0.05


def test_runs_are_deterministic() -> None:
    def run() -> np.ndarray:
        r = NeedleHolder()
        for i, v in enumerate([(0.2, 0.1, 0.0), (0.0, -0.3, 0.1), (0.1, 0.1, -0.2)]):
            r.command(TipTwist(v, (0.0, 0.3, 0.0), "tool"))
            r.step_to(0.25 * (i + 1) + 1 / 60)
        return r.data.qpos.copy()

    a, b = run(), run()
    assert a.tobytes() == b.tobytes()


def test_step_to_rejects_the_past(robot) -> None:
    robot.reset()
    robot.step_to(0.1)
    with pytest.raises(SimError):
        robot.step_to(0.05)


def test_config_from_yaml(tmp_path) -> None:
    p = tmp_path / "robot.yaml"
    p.write_text("control_rate_hz: 250\npos_gain_1_s: 20\n")
    cfg = RobotConfig.from_yaml(p)
    assert cfg.control_rate_hz == 250 and cfg.steps_per_tick == 4
    p.write_text("control_rate_hz: 300\n")
    with pytest.raises(ConfigError, match="control_rate_hz") as info:
        RobotConfig.from_yaml(p)
    assert info.value.line == 1
    p.write_text("pos_gain_1_s: 20\ncontrol_hz: 100\n")
    with pytest.raises(ConfigError, match="valid keys") as info:
        RobotConfig.from_yaml(p)
    assert info.value.line == 2 and info.value.field == "control_hz"


def test_compare_ik_backends_converges() -> None:
    pytest.importorskip("mink")
    from sim.ik import compare_ik_backends

    out = compare_ik_backends(n=20)
    assert out["ours_iters"] >= 0 and out["mink_iters"] >= 0
    assert out["ours_final_pos_err_mm"] < 0.1 and out["mink_final_pos_err_mm"] < 0.1


def _step_and_watch(r: NeedleHolder, t_end_s: float, worst: dict[str, float]) -> None:
    """Advance 1 ms at a time, measuring the real joint speed, acceleration and position."""
    from sim.panda import DDQ_MAX_RAD_S2, DQ_MAX_RAD_S, Q_MAX_RAD, Q_MIN_RAD

    while r.t_s < t_end_s - 1e-9:
        dq0 = r.data.qvel.copy()
        r.step_to(r.t_s + 0.001)
        dq = r.data.qvel
        worst["speed"] = max(worst["speed"], float((np.abs(dq) / DQ_MAX_RAD_S).max()))
        accel = np.abs(dq - dq0) / 0.001
        worst["accel"] = max(worst["accel"], float((accel / DDQ_MAX_RAD_S2).max()))
        q = r.data.qpos
        worst["outside"] += int(bool((q < Q_MIN_RAD).any() or (q > Q_MAX_RAD).any()))


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(twists, min_size=1, max_size=4))
def test_default_controller_keeps_joint_speed_and_acceleration_limits(seq) -> None:
    """The shipped configuration (50 Hz control), measured at every 1 kHz physics step,
    through twists up to the Cartesian limit, stops at the workspace edge, and a final stop."""
    r = NeedleHolder()
    worst = {"speed": 0.0, "accel": 0.0, "outside": 0}
    for lin, ang, frame, frac, hold_s in seq:
        lin, ang = np.array(lin), np.array(ang)
        nl, na = float(np.linalg.norm(lin)), float(np.linalg.norm(ang))
        lin = lin / nl * min(frac, 1.0) * 0.5 if nl > 1e-9 else lin * 0
        ang = ang / na * min(frac, 1.0) * 1.0 if na > 1e-9 else ang * 0
        r.command(TipTwist(tuple(lin), tuple(ang), frame))
        _step_and_watch(r, r.t_s + hold_s, worst)
    r.command(HOLD)
    _step_and_watch(r, r.t_s + 0.4, worst)
    assert worst["speed"] <= 1.0
    assert worst["accel"] <= 1.0, worst
    assert worst["outside"] == 0


def test_emergency_stop_keeps_the_acceleration_limits() -> None:
    r = NeedleHolder()
    worst = {"speed": 0.0, "accel": 0.0, "outside": 0}
    r.command(TipTwist((0.0, 0.5, 0.0)))
    _step_and_watch(r, 0.5, worst)
    r.emergency_stop()
    _step_and_watch(r, 1.0, worst)
    assert worst["accel"] <= 1.0, worst
    assert float(np.linalg.norm(r.state().tip_vel_base_m_s)) < 1e-3


# Twist sequences (as drawn from `twists`, speed fractions clamped to 1) that sweeps of the
# property test above found to be the hardest on the joint accelerations. With the servos'
# command ramped in 2 ms pieces and no torque fed forward, the first reached 1.23 ddq_max
# (joint 3, through joint 1, nearly coaxial at small q2) and the second 1.11 (joint 2, its
# neighbours turning round at a tick; still 0.97 with the command ramped every physics
# step). The third starts joint 2 inside its position-limit braking zone, which once asked
# for 1.24x the acceleration budget.
ACCEL_WORST_CASES = {
    "coupled_joints_1_3": [
        ((0.456, 0.796, 0.0), (-0.191, 0.0, -0.126), "base", 1.0, 0.532),
        ((0.209, -1.0, 0.594), (-0.43, 0.745, -1.0), "base", 0.902, 0.733),
        ((-0.544, 0.796, 0.0), (-0.191, -1.0, 0.874), "base", 1.0, 0.532),
        ((0.0, -0.41, -0.0667), (0.995, 0.0, 0.0), "base", 1.0, 0.0822),
    ],
    "coupled_joint_2": [
        ((-0.319, -0.348, 0.856), (-0.737, 0.0, 0.055), "base", 0.196, 0.737),
        ((0.0, -0.0306, 0.934), (0.0, -0.479, 0.0), "base", 0.701, 0.985),
        ((0.0, -0.257, 0.315), (0.0, 0.0, 0.483), "tool", 1.0, 0.698),
        ((0.0208, 0.352, 0.254), (1.0, 0.682, -1.0), "base", 1.0, 0.698),
    ],
    "position_limit_braking": [
        ((-0.43, 0.0753, 0.0), (0.808, 0.0, 0.711), "base", 0.772, 0.803),
        ((-0.43, -0.925, 0.0), (0.808, 0.0, 0.0), "base", 0.772, 0.803),
        ((-0.43, -0.925, 0.0), (0.808, -1.0, -0.289), "base", 0.772, 0.803),
    ],
}


@pytest.mark.parametrize("seq", ACCEL_WORST_CASES.values(), ids=list(ACCEL_WORST_CASES))
def test_hardest_found_twist_sequences_keep_the_acceleration_limit(seq) -> None:
    r = NeedleHolder()
    worst = {"speed": 0.0, "accel": 0.0, "outside": 0}
    for lin, ang, frame, frac, hold_s in seq:
        lin = np.array(lin) / np.linalg.norm(lin) * frac * 0.5
        ang = np.array(ang) / np.linalg.norm(ang) * frac * 1.0
        r.command(TipTwist(tuple(lin), tuple(ang), frame))
        _step_and_watch(r, r.t_s + hold_s, worst)
    r.command(HOLD)
    _step_and_watch(r, r.t_s + 0.4, worst)
    assert worst["accel"] <= 0.95, worst  # the limit, with a margin
    # The joints see the acceleration commanded (the budget at most), give or take the
    # torque fed forward being held over a tick (measured: 0.57 with 0.55).
    assert worst["accel"] <= 1.2 * r.config.joint_accel_fraction, worst
    assert worst["speed"] <= 1.0
    assert worst["outside"] == 0
