"""The simulated needle holder: Panda + needle in MuJoCo, driven by tip twists.

One `NeedleHolder` owns a MuJoCo model and data. `step_to(t_s)` advances physics at
1 kHz; every `1 / control_rate_hz` seconds a control tick runs:

1. sample the state (joint speeds, tip speed, joint-limit check) for the running
   maxima: these samples are taken at control ticks only (set
   ``control_rate_hz: 1000`` to sample every physics step);
2. clamp the held twist to the Cartesian limits and its change to the Cartesian
   accelerations, integrate the reference tip pose with it;
3. check reachability (reference outside the reach sphere, tracking error, near
   singularity) and stop with NOT_REACHABLE if it fails;
4. differential IK (`sim.ik.DlsIk`, feed-forward twist + pose-error feedback,
   home posture in the null space), then uniform joint-speed scaling, per-tick
   joint-acceleration limiting and position-limit braking, in that order;
5. the joint velocities go to the integrated-velocity servos (see `sim.scene`) as a
   ramp over the tick, one value per physics step, with the joint torques that ramp
   needs fed forward (see `NeedleHolder._apply`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from pathlib import Path

import mujoco
import numpy as np
import numpy.typing as npt

from sim.command import HOLD, RobotState, RobotStatus, TipTwist
from sim.errors import SimError
from sim.ik import DlsIk, DlsParams, so3_exp, so3_log
from sim.panda import (
    CART_ANG_ACC_MAX_RAD_S2,
    CART_ANG_VEL_MAX_RAD_S,
    CART_LIN_ACC_MAX_M_S2,
    CART_LIN_VEL_MAX_M_S,
    DDQ_MAX_RAD_S2,
    DQ_MAX_RAD_S,
    FLANGE_REACH_FROM_SHOULDER_M,
    HOME_Q_RAD,
    N_JOINTS,
    Q_MAX_RAD,
    Q_MIN_RAD,
    SHOULDER_POS_BASE_M,
)
from sim.plan import NavigationPlan
from sim.scene import FLANGE_TO_TIP_M, JOINT_NAMES, TIP_SITE, build_scene_xml
from sim.yamlio import YamlDoc

# Control (IK) rate, chosen by measurement (`python -m sim.bench`, 2-core VM, with the
# per-tick command ramps of `_apply`; bare mj_step 4-5 us, figures vary by ~20 %).
# Cost: 2 s driven by a 60 Hz twist stream. Deviation: straight move at 0.5 m/s
# along (1, 1, -1)/sqrt(3) for 0.3 s, tip sampled every physics step.
#   rate [Hz]  cost [ms/sim s]  x bare   max line dev [mm]  max axis dev [deg]
#     1000         84            15.5        0.141              0.026
#      500         52             9.6        0.148              0.027
#      250         24.5           4.5        0.155              0.029
#      200         20.3           3.7        0.160              0.030
#      125         15.6           2.9        0.175              0.033
#      100         14.3           2.6        0.187              0.035
#       50         11.4           2.1        0.326              0.046
# The whole replay (reading and decoding 60 frames/s on top) must stay within 3x a bare
# mj_step loop: on the default session 100 Hz measured 3.3x, 50 Hz 2.8x, for 0.14 mm more
# path deviation. So 50 Hz: a 60 Hz frame sees 0-1 ticks, and a new command takes effect
# within 20 ms.
DEFAULT_CONTROL_RATE_HZ = 50.0

# A robot holding still within these of its reference, with no twist asked, holds on its
# servos alone and the control ticks pause until the next command (most of a session is
# spent so: the operator watching, deciding, changing gesture).
IDLE_POS_ERR_M = 5e-5
IDLE_ROT_ERR_DEG = 1e-2
IDLE_JOINT_SPEED_RAD_S = 2e-3
# After a stop, a new command starts once the joints are this slow [rad/s].
RESYNC_JOINT_SPEED_RAD_S = 1e-2

# How the joints come to see the acceleration they are commanded (`NeedleHolder._apply`):
# peak joint acceleration over ddq_max at every physics step, worst of 1000-example
# hypothesis sweeps (several seeds, searching for the maximum) of random twist sequences up
# to 0.5 m/s and 1 rad/s with stops, at the 0.55 budget:
# - the servos' command stepped to the tick's value: 4.4 on one 0.5 m/s move (47 halting);
# - ramped over the tick in 10 pieces of 2 ms (and the budget shrunk near the speed
#   limit): 1.23. Each piece steps the velocity servo's command, a torque step kv du on its
#   stiff loop, which the inertia couples into the other joints (joints 1 and 3 are nearly
#   coaxial at small q2: the steps of joint 1 alone gave joint 3 +0.36);
# - ramped one value per physics step (budget still shrunk): 0.97. The servos are
#   independent per joint: the torque that one joint's acceleration takes reaches its
#   neighbours through the inertia matrix as a disturbance they correct with a lag (joint
#   2, at 0.55 of its own, saw 0.97 when the other joints turned round at a tick);
# - ramped per physics step with the torque the ramp takes fed forward: 0.62 (10 000
#   examples), the joints following the command within 0.07 ddq_max; the rest is the
#   torque held over the tick while the joint speeds change.


@dataclass(frozen=True)
class RobotConfig:
    """Controller settings; every number carries its unit.

    Attributes:
        physics_dt_s: physics time step [s].
        control_rate_hz: IK / control tick rate [Hz]; 1/rate must be a whole number
            of physics steps.
        joint_speed_fraction: joints are scaled to at most this fraction of dq_max.
        joint_accel_fraction: per-tick joint velocity change at most this fraction
            of ddq_max * tick. The joints see what they are commanded (the torque the
            command needs is fed forward, see `NeedleHolder._apply`; measured at every
            physics step: at most 0.62 ddq_max with 0.55). 0.55 keeps the Cartesian
            acceleration defaults below reachable.
        joint_limit_margin_rad: joints brake to stay this far inside [q_min, q_max].
        cart_lin_vel_max_m_s / cart_ang_vel_max_rad_s: twist clamp.
        cart_lin_acc_max_m_s2 / cart_ang_acc_max_rad_s2: twist change clamp.
        pos_gain_1_s / rot_gain_1_s: pose-error feedback gains [1/s].
        damping_max: DLS damping at a singularity (see `sim.ik.DlsParams`).
        sigma_damping_start: DLS damping starts below this smallest singular value.
        nullspace_gain_1_s: pull toward the home posture in the null space [1/s].
        unreachable_pos_err_m: tracking error that stops the robot [m].
        unreachable_rot_err_deg: orientation tracking error that stops it [deg].
        unreachable_sigma_min: smallest singular value below which motion stops.
        reach_margin_m: the flange reference must stay this far inside the reach
            sphere about the shoulder [m].
    """

    physics_dt_s: float = 0.001
    control_rate_hz: float = DEFAULT_CONTROL_RATE_HZ
    joint_speed_fraction: float = 0.9
    joint_accel_fraction: float = 0.55
    joint_limit_margin_rad: float = 0.05
    cart_lin_vel_max_m_s: float = CART_LIN_VEL_MAX_M_S
    cart_ang_vel_max_rad_s: float = CART_ANG_VEL_MAX_RAD_S
    # The Panda's Cartesian spec (13 m/s^2, 25 rad/s^2) is the upper bound, but with the
    # joints kept under 55 % of ddq_max (joint 2: 4.1 rad/s^2) the tip manages about
    # 1.5 m/s^2 over most of the workspace (less stretched upward); a reachable default
    # keeps the velocity ramps symmetric (a commanded move lands where the integrated
    # twist says) instead of being time-scaled by the joint limits.
    cart_lin_acc_max_m_s2: float = 1.5
    cart_ang_acc_max_rad_s2: float = 8.0
    pos_gain_1_s: float = 30.0
    rot_gain_1_s: float = 30.0
    damping_max: float = 0.05
    sigma_damping_start: float = 0.06
    nullspace_gain_1_s: float = 2.0
    unreachable_pos_err_m: float = 0.005
    unreachable_rot_err_deg: float = 3.0
    unreachable_sigma_min: float = 0.02
    reach_margin_m: float = 0.01

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if not isinstance(v, (int, float)) or isinstance(v, bool) or not math.isfinite(v):
                raise SimError(f"RobotConfig.{f.name} must be a finite number, got {v!r}")
            if v < 0 or (
                v == 0
                and f.name not in ("nullspace_gain_1_s", "reach_margin_m", "joint_limit_margin_rad")
            ):
                raise SimError(f"RobotConfig.{f.name} must be positive, got {v!r}")
        for name in ("joint_speed_fraction", "joint_accel_fraction"):
            if getattr(self, name) > 1.0:
                raise SimError(f"RobotConfig.{name} must be in (0, 1], got {getattr(self, name)}")
        for name, cap in (
            ("cart_lin_vel_max_m_s", CART_LIN_VEL_MAX_M_S),
            ("cart_ang_vel_max_rad_s", CART_ANG_VEL_MAX_RAD_S),
            ("cart_lin_acc_max_m_s2", CART_LIN_ACC_MAX_M_S2),
            ("cart_ang_acc_max_rad_s2", CART_ANG_ACC_MAX_RAD_S2),
        ):
            if getattr(self, name) > cap:
                raise SimError(
                    f"RobotConfig.{name} may not exceed the Panda's {cap}, got {getattr(self, name)}"
                )
        _ = self.steps_per_tick  # validates the rate

    @property
    def steps_per_tick(self) -> int:
        """Physics steps per control tick."""
        k = 1.0 / (self.control_rate_hz * self.physics_dt_s)
        n = round(k)
        if n < 1 or abs(k - n) > 1e-6:
            raise SimError(
                f"control_rate_hz {self.control_rate_hz} must divide the physics rate "
                f"{1.0 / self.physics_dt_s:g} Hz (e.g. 1000, 500, 250, 200, 125, 100)"
            )
        return n

    @classmethod
    def from_yaml(cls, path: str | Path) -> RobotConfig:
        """Load a config from YAML: a mapping of any of the attribute names.

        Raises:
            ConfigError: naming file, line and field (unknown keys list the valid ones).
        """
        doc = YamlDoc.from_file(path)
        names = [f.name for f in fields(cls)]
        root = doc.root()
        if root.value is None:
            return cls()
        root.mapping(allowed=names)
        kwargs = {n: root.key(n).number() for n in names if root.has(n)}
        try:
            return cls(**kwargs)
        except SimError as exc:
            bad = next(
                (n for n in kwargs if f"RobotConfig.{n}" in str(exc) or f"{n} " in str(exc)), None
            )
            where = root.key(bad) if bad else root
            raise where.error(str(exc)) from exc


def _clamp_norm(v: npt.NDArray[np.float64], max_norm: float) -> npt.NDArray[np.float64]:
    n2 = float(v @ v)
    return v * (max_norm / math.sqrt(n2)) if n2 > max_norm * max_norm else v


class NeedleHolder:
    """The simulated robot: takes `TipTwist` commands, reports `RobotState`.

    Attributes:
        model, data: the MuJoCo model and data (read them, do not step them).
        config: the controller settings.
        plan: the plan placed in the scene (or None).
        max_joint_speed_ratio: running max over control-tick samples since reset of
            max_i |dq_i| / dq_max_i.
        max_tip_speed_m_s: running max tip speed over the same samples [m/s].
        joint_limit_violations: samples with some q_i outside [q_min_i, q_max_i].
    """

    def __init__(
        self, config: RobotConfig | None = None, plan: NavigationPlan | None = None
    ) -> None:
        self.config = config or RobotConfig()
        self.plan = plan
        self.model = mujoco.MjModel.from_xml_string(build_scene_xml(plan))
        self.model.opt.timestep = self.config.physics_dt_s
        self.data = mujoco.MjData(self.model)
        c = self.config
        self._k = c.steps_per_tick
        self._tick_dt_s = self._k * c.physics_dt_s
        # The servos' command ramps over each tick, one value per physics step (see `_apply`).
        self._ramp_frac = np.arange(1, self._k + 1) / self._k  # (k,)
        self._ramp_mean = float(self._ramp_frac.mean())
        self._tau_ff = np.zeros(N_JOINTS)
        self._site = self.model.site(TIP_SITE).id
        # Activations of the position servos (their integrated targets), joint order.
        self._pos_act = np.array(
            [self.model.actuator_actadr[self.model.actuator(f"{j}_pos").id] for j in JOINT_NAMES]
        )
        self._ik = DlsIk(
            self.model,
            TIP_SITE,
            HOME_Q_RAD,
            DlsParams(c.damping_max, c.sigma_damping_start, c.nullspace_gain_1_s),
        )
        self._inv_dq_max = 1.0 / DQ_MAX_RAD_S
        self._inv_dq_lim = 1.0 / (c.joint_speed_fraction * DQ_MAX_RAD_S)
        self._dv_tick = c.joint_accel_fraction * DDQ_MAX_RAD_S2 * self._tick_dt_s  # (7,)
        self._inv_ddq_tick = 1.0 / self._dv_tick
        self._inv_tick_dt = 1.0 / self._tick_dt_s
        self._lin_dv_tick = c.cart_lin_acc_max_m_s2 * self._tick_dt_s
        self._ang_dv_tick = c.cart_ang_acc_max_rad_s2 * self._tick_dt_s
        self._q_lo = Q_MIN_RAD + c.joint_limit_margin_rad
        self._q_hi = Q_MAX_RAD - c.joint_limit_margin_rad
        # Position-limit braking (`_within_position_limits`) plans its stops at half the
        # acceleration budget: the plan is continuous, the ticks are not, and the slack
        # keeps it within the budget. Both limits at once: row 0 the upper one, row 1 the
        # lower one, distances and speeds signed toward each.
        a_brake = 0.5 * c.joint_accel_fraction * DDQ_MAX_RAD_S2  # (7,)
        self._brake_c = a_brake * self._tick_dt_s * self._ramp_mean
        self._brake_c2 = self._brake_c * self._brake_c
        self._brake_two_a = 2.0 * a_brake
        self._brake_ahead_s = self._tick_dt_s * (1.0 - self._ramp_mean)
        self._toward_limit = np.array([[1.0], [-1.0]])
        self._limits_toward = np.stack([self._q_hi, -self._q_lo])  # (2, 7)
        self._reach_m = FLANGE_REACH_FROM_SHOULDER_M - c.reach_margin_m
        self.reset()

    # -- lifecycle ----------------------------------------------------------------

    def reset(self, q_rad: npt.ArrayLike | None = None) -> None:
        """Put the robot at `q_rad` (home by default), at rest, t = 0, status OK.

        Clears the e-stop, the NOT_REACHABLE latch, the held command and the running
        maxima.

        Raises:
            SimError: if q_rad is not 7 finite angles inside the joint limits.
        """
        q = HOME_Q_RAD if q_rad is None else np.asarray(q_rad, dtype=np.float64)
        if q.shape != (N_JOINTS,) or not np.all(np.isfinite(q)):
            raise SimError(f"reset needs 7 finite joint angles, got {q!r}")
        if np.any(q < Q_MIN_RAD) or np.any(q > Q_MAX_RAD):
            raise SimError(f"reset pose outside the joint limits: {q.tolist()}")
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        d.qpos[:] = q
        d.act[:] = 0.0
        d.act[self._pos_act] = q
        d.ctrl[:] = 0.0
        mujoco.mj_forward(m, d)
        self._steps = 0
        self._set_twist(HOLD)
        self._v_applied = np.zeros(6)
        self._dq_cmd = np.zeros(N_JOINTS)
        self._u_from = np.zeros(N_JOINTS)
        self._ctrl_rows = np.zeros((self._k, 2 * N_JOINTS))
        self._status = RobotStatus.OK
        self._message = ""
        self._stopped_twist: TipTwist | None = None
        self._sigma_prev = float("inf")
        self._resync_pending = False
        self._idle = False
        self._p_ref = d.site_xpos[self._site].copy()
        self._R_ref = d.site_xmat[self._site].reshape(3, 3).copy()
        self.max_joint_speed_ratio = 0.0
        self.max_tip_speed_m_s = 0.0
        self.joint_limit_violations = 0

    @property
    def t_s(self) -> float:
        """Simulated time [s]."""
        return self._steps * self.config.physics_dt_s

    @property
    def at_rest(self) -> bool:
        """Settled and holding on its servos, with nothing asked of it."""
        return self._idle

    @property
    def status(self) -> RobotStatus:
        return self._status

    # -- commands -----------------------------------------------------------------

    def command(self, twist: TipTwist) -> None:
        """Hold `twist` until the next command.

        Ignored while the e-stop is latched. After a NOT_REACHABLE stop, a different
        twist (or HOLD) clears the status and restarts from the actual pose; the
        same twist again keeps the robot stopped.

        Raises:
            SimError: if the twist is not finite or its frame unknown.
        """
        if twist == self._twist and self._status is not RobotStatus.NOT_REACHABLE:
            return  # the same twist again (the per-frame common case): nothing to do
        lin = tuple(float(x) for x in twist.linear_m_s)
        ang = tuple(float(x) for x in twist.angular_rad_s)
        if len(lin) != 3 or len(ang) != 3 or not all(math.isfinite(x) for x in lin + ang):
            raise SimError(f"twist must hold two finite 3-vectors, got {twist!r}")
        if twist.frame not in ("base", "tool"):
            raise SimError(f"twist frame must be 'base' or 'tool', got {twist.frame!r}")
        twist = TipTwist(lin, ang, twist.frame)  # type: ignore[arg-type]
        if self._status is RobotStatus.ESTOP:
            return
        if self._status is RobotStatus.NOT_REACHABLE:
            if twist == self._stopped_twist:
                return
            self._status = RobotStatus.OK
            self._message = ""
            self._resync_pending = True
        if not twist.is_zero:
            self._idle = False
        self._set_twist(twist)

    def _set_twist(self, twist: TipTwist) -> None:
        self._twist = twist
        self._twist_lin = np.array(twist.linear_m_s, dtype=np.float64)
        self._twist_ang = np.array(twist.angular_rad_s, dtype=np.float64)

    def emergency_stop(self) -> None:
        """Stop now, braking at the joint deceleration limits from this instant; latched
        (ESTOP) until `clear_estop`."""
        self._status = RobotStatus.ESTOP
        self._message = "emergency stop"
        self._halt()

    def clear_estop(self) -> None:
        """Release the e-stop. The robot finishes braking and holds where it comes to rest
        until the next command."""
        if self._status is RobotStatus.ESTOP:
            self._status = RobotStatus.OK
            self._message = ""
            self._set_twist(HOLD)
            self._resync_pending = True

    def _halt(self) -> None:
        """Start a stop now: from this instant the joint velocities ramp down at the joint
        deceleration limits, for the rest of the current tick and then at every tick
        (see `_brake_tick`)."""
        self._idle = False
        self._v_applied[:] = 0.0
        u_now = self.data.ctrl[0::2].copy()  # the command of the last physics step
        phase = self._steps % self._k
        self._u_from = u_now
        if phase == 0:
            # at a tick boundary: the coming tick brakes
            self._dq_cmd = u_now
            self._ctrl_rows[:] = np.repeat(u_now, 2)
            self.data.ctrl[:] = self._ctrl_rows[0]
            return
        # brake over the physics steps left in this tick, with the budget of that part of it
        left = self._k - phase
        over = float((np.abs(u_now) * self._inv_ddq_tick).max()) * self._k / left
        target = u_now * max(0.0, 1.0 - 1.0 / over) if over > 0.0 else u_now
        frac = np.arange(1, left + 1) / left
        self._ctrl_rows[phase:] = np.repeat(u_now + (target - u_now) * frac[:, None], 2, axis=1)
        self._dq_cmd = target
        self._feed_forward((target - u_now) / (left * self.config.physics_dt_s))

    def _brake_tick(self) -> None:
        """Bring the joints to rest at the joint deceleration limits, along the current
        joint-space direction (every joint scaled alike), then hold.

        A stop is never delayed, and never exceeds the limits either: it starts at once
        and decelerates at `joint_accel_fraction` of ddq_max.
        """
        dq = self._dq_cmd
        over = float((np.abs(dq) * self._inv_ddq_tick).max())
        if over <= 0.05:
            self._settle_to_rest()
            return
        # Full deceleration while far from rest, then halving per tick: the deceleration
        # fades out instead of ending in a step, which would make the servos rebound.
        self._apply(
            self._within_position_limits(dq * (1.0 - 1.0 / over) if over > 2.0 else dq * 0.5)
        )

    def _settle_to_rest(self) -> None:
        """Ramp the command to zero over this tick, then hold it there (a held command is
        a ramp from zero to zero: the last ramp is not run again); once the joints are
        still too, hold on the servos alone (see `step_to`): the command is exactly zero
        then, so nothing creeps while no tick runs."""
        ramping = bool(self._dq_cmd.any())
        self._apply(np.zeros(N_JOINTS))
        if ramping:
            return
        if (
            float(np.abs(self.data.qvel).max()) < IDLE_JOINT_SPEED_RAD_S
            and not self._resync_pending
        ):
            self._idle = True
            self.data.qfrc_applied[:] = 0.0

    def _within_position_limits(self, dq: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        """Brake joints near a position limit so the servo target stays inside the margins.

        The speed toward a limit at the end of this tick is at most the one from which a
        stop at half the acceleration budget fits in the room left once this tick's ramp
        (from the present command to `dq`) has run, but never less than the budget allows
        from the present command: a `dq` within the budget stays so.
        """
        u0 = self._dq_cmd  # this tick's ramp starts here
        # Along this tick's ramp the servo target moves by ahead_s * u0 + c / a * dq; a stop
        # from dq at a takes dq ** 2 / (2 a): the largest dq that fits solves a quadratic.
        toward = self._toward_limit * u0  # (2, 7)
        ahead = self._toward_limit * (self.data.act[self._pos_act] + self._brake_ahead_s * u0)
        room = np.maximum(self._limits_toward - ahead, 0.0)
        v_max = np.sqrt(self._brake_c2 + self._brake_two_a * room) - self._brake_c
        v_max = np.maximum(v_max, toward - self._dv_tick)
        return np.minimum(np.maximum(dq, -v_max[1]), v_max[0])

    def _feed_forward(self, ddq_rad_s2: npt.NDArray[np.float64]) -> None:
        """Hold, until the next call, the joint torques that accelerating the joints at
        `ddq_rad_s2` (7,) takes from the present state: M(q) ddq plus the Coriolis and
        centrifugal torques (gravity is compensated in the model, see `sim.scene`)."""
        d = self.data
        mujoco.mj_mulM(self.model, d, self._tau_ff, ddq_rad_s2)
        d.qfrc_applied[:] = self._tau_ff + d.qfrc_bias - d.qfrc_gravcomp

    def _apply(self, dq: npt.NDArray[np.float64]) -> None:
        """Command joint velocities `dq` for the coming tick.

        Both servos (position and velocity, see `sim.scene`) get a command that ramps from
        the previous tick's value to `dq`, one value per physics step (see `step_to`), and
        the torque that the ramp's constant acceleration takes is fed forward for the tick
        (`_feed_forward`), so the joints see the acceleration commanded rather than the
        servos' response to it. The servos are independent per joint: without the feed
        forward the torque one joint's acceleration needs reaches its neighbours through
        the inertia as a disturbance, and a step in the velocity servo's command is a
        torque step on its stiff loop (measured: see above `RobotConfig`).
        """
        self._u_from = self._dq_cmd  # where the previous tick's ramp ended
        self._dq_cmd = dq
        ramp = self._u_from + (dq - self._u_from) * self._ramp_frac[:, None]  # (k, 7)
        # actuators interleave per joint: joint1_pos, joint1_vel, joint2_pos, ...
        self._ctrl_rows = np.repeat(ramp, 2, axis=1)
        self.data.ctrl[:] = self._ctrl_rows[0]
        self._feed_forward((dq - self._u_from) * self._inv_tick_dt)

    # -- stepping -----------------------------------------------------------------

    def step_to(self, t_s: float) -> None:
        """Advance physics to simulated time `t_s`, running control ticks on the way.

        Args:
            t_s: target time [s], >= the current time (rounded to a physics step).

        Raises:
            SimError: if t_s is not finite or lies in the past.
        """
        if not math.isfinite(t_s):
            raise SimError(f"step_to needs a finite time, got {t_s}")
        target = round(t_s / self.config.physics_dt_s)
        if target < self._steps:
            raise SimError(f"step_to({t_s}) is before the current time {self.t_s}")
        m, d, k = self.model, self.data, self._k
        step, ctrl, rows = mujoco.mj_step, d.ctrl, self._ctrl_rows
        while self._steps < target:
            if self._idle:
                # At rest and asked to hold: the servos hold the joints, so the physics
                # runs in one call with no control ticks until the next command.
                n = target - self._steps
                d.ctrl[:] = 0.0
                mujoco.mj_step(m, d, nstep=n)
                self._steps += n
                self._sample(self._ik.jacobian(d))
                break
            phase = self._steps % k
            if phase == 0:
                mujoco.mj_step1(m, d)
                self._control_tick()
                mujoco.mj_step2(m, d)
                self._steps += 1
                rows = self._ctrl_rows  # the tick may have replaced the ramp
                continue
            # the rest of the tick (or up to the target), each step at its value of the ramp
            end = min(k, phase + target - self._steps)
            for i in range(phase, end):
                ctrl[:] = rows[i]
                step(m, d)
            self._steps += end - phase

    def _tip_pose(self) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
        d = self.data
        return d.site_xpos[self._site].copy(), d.site_xmat[self._site].reshape(3, 3).copy()

    def _stop_not_reachable(self, message: str) -> None:
        self._status = RobotStatus.NOT_REACHABLE
        self._message = message
        self._stopped_twist = self._twist
        self._halt()
        self._brake_tick()  # called at a control tick: braking starts now
        self._p_ref, self._R_ref = self._tip_pose()

    def _control_tick(self) -> None:
        # Hot path (runs at the control rate): few numpy calls, floats where possible.
        d, c = self.data, self.config
        q = d.qpos
        dq_act = d.qvel
        J = self._ik.jacobian(d)
        self._sample(J)

        if self._status is not RobotStatus.OK:
            self._brake_tick()
            return
        if self._resync_pending:
            # Restarting after a stop: first finish braking, then take the pose at rest
            # as the new reference (a reference taken while moving opens a tracking error).
            if self._dq_cmd.any() or float(np.abs(dq_act).max()) >= RESYNC_JOINT_SPEED_RAD_S:
                self._brake_tick()
                return
            self._p_ref = d.site_xpos[self._site].copy()
            self._R_ref = d.site_xmat[self._site].reshape(3, 3).copy()
            self._resync_pending = False
            self._sigma_prev = float("inf")
        p = d.site_xpos[self._site]
        R = d.site_xmat[self._site].reshape(3, 3)

        dt = self._tick_dt_s
        lin, ang = self._twist_lin, self._twist_ang
        if self._twist.frame == "tool":
            lin = self._R_ref @ lin
            ang = self._R_ref @ ang
        va_prev = self._v_applied
        va = va_prev.copy()
        va[:3] += _clamp_norm(lin - va[:3], self._lin_dv_tick)
        va[3:] += _clamp_norm(ang - va[3:], self._ang_dv_tick)

        # pose error against the reference at this instant
        e_p = self._p_ref - p
        e_r = so3_log(self._R_ref @ R.T)
        err_m = math.sqrt(float(e_p @ e_p))
        err_deg = math.degrees(math.sqrt(float(e_r @ e_r)))

        # reachability
        flange_ref = self._p_ref - self._R_ref[:, 2] * FLANGE_TO_TIP_M - SHOULDER_POS_BASE_M
        reach = math.sqrt(float(flange_ref @ flange_ref))
        if reach > self._reach_m:
            self._stop_not_reachable(
                f"not reachable: target {reach:.3f} m from the shoulder, reach {self._reach_m:.3f} m"
            )
            return
        if err_m > c.unreachable_pos_err_m or err_deg > c.unreachable_rot_err_deg:
            why = f"tracking error {err_m * 1e3:.1f} mm, {err_deg:.2f} deg"
            if self._sigma_prev < c.sigma_damping_start:
                why = f"near singularity (sigma_min={self._sigma_prev:.4f}), {why}"
            self._stop_not_reachable(f"not reachable: {why}{self._limited_joints_note(q)}")
            return

        if (
            self._twist.is_zero
            and not va.any()
            and err_m < IDLE_POS_ERR_M
            and err_deg < IDLE_ROT_ERR_DEG
            and float(np.abs(dq_act).max()) < IDLE_JOINT_SPEED_RAD_S
        ):
            # Settled on the reference with nothing asked: hold (see step_to). The
            # null-space pull toward the home posture stops here too.
            self._v_applied = va
            self._settle_to_rest()
            return

        twist = np.empty(6)
        twist[:3] = _clamp_norm(va[:3] + c.pos_gain_1_s * e_p, c.cart_lin_vel_max_m_s)
        twist[3:] = _clamp_norm(va[3:] + c.rot_gain_1_s * e_r, c.cart_ang_vel_max_rad_s)
        # The posture is pulled toward home only while the tip moves: holding still means
        # no internal motion either (near a singularity it would leak into the tip).
        dq = self._ik.solve(d, twist, J, nullspace=not (self._twist.is_zero and not va.any()))
        sigma = self._ik.sigma_min
        moving = bool(va.any())
        # Near a singularity, motion that goes deeper stops, early enough that the stop
        # itself (braking at the joint limits, see `_brake_tick`) ends above the minimum:
        # the smallest singular value expected at rest is extrapolated over half the
        # braking time. Motion that leaves the singularity (sigma growing, e.g. backing
        # out after a stop) is allowed; the first tick after a (re)start only measures.
        if moving and self._sigma_prev != float("inf") and sigma < self._sigma_prev:
            sigma_rate = (sigma - self._sigma_prev) * self._inv_tick_dt
            t_brake_s = float((np.abs(self._dq_cmd) * self._inv_ddq_tick).max()) * dt
            sigma_at_rest = sigma + sigma_rate * 0.5 * t_brake_s
            if sigma_at_rest < c.unreachable_sigma_min:
                self._sigma_prev = sigma
                self._stop_not_reachable(
                    f"not reachable: near singularity (sigma_min={sigma:.4f}, "
                    f"{sigma_at_rest:.4f} once stopped)"
                )
                return
        self._sigma_prev = sigma

        # Joint speed, then joint acceleration: uniform scaling keeps the tip direction.
        # The reference is time-scaled with the joints (the applied twist scaled by the
        # same factor), so a joint limit slows the tip instead of opening a tracking error.
        over = float((np.abs(dq) * self._inv_dq_lim).max())
        if over > 1.0:
            dq /= over
            va /= over
        delta = dq - self._dq_cmd
        over = float((np.abs(delta) * self._inv_ddq_tick).max())
        if over > 1.0:
            dq = self._dq_cmd + delta / over
            va = va_prev + (va - va_prev) / over
        self._v_applied = va
        self._apply(self._within_position_limits(dq))
        # advance the reference over this tick
        self._p_ref = self._p_ref + va[:3] * dt
        if va[3:].any():
            self._R_ref = so3_exp(va[3:] * dt) @ self._R_ref

    def _sample(self, J: npt.NDArray[np.float64]) -> None:
        """One sample for the running maxima and the joint-limit count."""
        d = self.data
        q, dq_act = d.qpos, d.qvel
        ratio = float((np.abs(dq_act) * self._inv_dq_max).max())
        if ratio > self.max_joint_speed_ratio:
            self.max_joint_speed_ratio = ratio
        v_tip = J[:3] @ dq_act
        tip_speed = math.sqrt(float(v_tip @ v_tip))
        if tip_speed > self.max_tip_speed_m_s:
            self.max_tip_speed_m_s = tip_speed
        if (q < Q_MIN_RAD).any() or (q > Q_MAX_RAD).any():
            self.joint_limit_violations += 1

    def _limited_joints_note(self, q: npt.NDArray[np.float64]) -> str:
        near = [
            f"joint{i + 1}"
            for i in range(N_JOINTS)
            if q[i] >= self._q_hi[i] - 0.02 or q[i] <= self._q_lo[i] + 0.02
        ]
        return f" ({', '.join(near)} at its limit)" if near else ""

    # -- observation --------------------------------------------------------------

    def state(self) -> RobotState:
        """Snapshot of the robot now (kinematics recomputed for the current qpos)."""
        m, d = self.model, self.data
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        J = self._ik.jacobian(d)
        p, R = self._tip_pose()
        return RobotState(
            t_s=self.t_s,
            q_rad=d.qpos.copy(),
            dq_rad_s=d.qvel.copy(),
            tip_pos_base_m=p,
            tip_axis_base=R[:, 2].copy(),
            tip_vel_base_m_s=J[:3] @ d.qvel,
            status=self._status,
            message=self._message,
        )

    @property
    def tip_pos_base_m(self) -> npt.NDArray[np.float64]:
        """(3,) tip position [m] as of the last physics step (cheap: no kinematics run)."""
        return self.data.site_xpos[self._site].copy()

    @property
    def tip_rot_base(self) -> npt.NDArray[np.float64]:
        """(3, 3) tool frame in the base frame (z along the needle) as of the last physics step."""
        return self.data.site_xmat[self._site].reshape(3, 3).copy()

    @property
    def reference_tip_pos_base_m(self) -> npt.NDArray[np.float64]:
        """(3,) the controller's reference tip position [m]."""
        return self._p_ref.copy()

    @property
    def reference_tip_rot_base(self) -> npt.NDArray[np.float64]:
        """(3, 3) the controller's reference tip orientation."""
        return self._R_ref.copy()
