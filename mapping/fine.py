"""The fine mapping (paper 2.5.3, Fig. 7): an engaged command moves or turns the needle.

The 12 fine commands act in the tool frame (z along the needle toward its tip): `x± y± z±`
translate the tip along the tool axes, `pitch± yaw± roll±` turn the needle about tool x, y
and z (the needle axis) about its tip, so the tip itself stays put while it turns.

Two modes:

* continuous: an engaged command asks for `speed_m_s` (or `rotation_rate_deg_s`) along
  its axis, ramped at `accel_m_s2` (`angular_accel_deg_s2`) up while engaged and down to
  rest once released, like the coarse mapping; the release is never delayed.
* jog: each engagement edge starts one fixed step (`jog_step_mm` or `jog_step_deg`)
  played out over `jog_duration_s` as a trapezoidal velocity profile (a triangle with
  `jog_ramp_fraction` 0.5), so the velocity never steps; the step does not depend on how
  long the command stays engaged. Only `FineMapper.reset()` (emergency stop) cuts it short.

A speed multiplier m (`mapping.command_scaling`, adaptive command speed) scales the
continuous speed and turn rate (the ramps are kept, so a release is never slowed); a jog
keeps its step and plays out at m times its rate, m as at its engagement: its profile's
clock runs at m and its velocity is m times the profile's, so it takes jog_duration_s / m.
m = 1 is the fixed mapping exactly.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal, NamedTuple

import numpy as np
import numpy.typing as npt

from mapping.coarse import DEFAULT_MAPPING_PATH
from sim.command import HOLD, TipTwist
from sim.errors import ConfigError
from sim.yamlio import YamlDoc, YamlValue

FineMode = Literal["continuous", "jog"]
AxisKind = Literal["translate", "rotate"]


class FineAxis(NamedTuple):
    """What one fine command does.

    Attributes:
        kind: "translate" (tip moves along `axis_tool`) or "rotate" (needle turns about
            `axis_tool` through the tip).
        axis_tool: (3,) unit vector in the tool frame.
    """

    kind: AxisKind
    axis_tool: tuple[float, float, float]


FINE_COMMANDS: tuple[str, ...] = (
    "x+", "x-", "y+", "y-", "z+", "z-",
    "pitch+", "pitch-", "roll+", "roll-", "yaw+", "yaw-",
)  # fmt: skip

DEFAULT_AXES: dict[str, FineAxis] = {
    "x+": FineAxis("translate", (1.0, 0.0, 0.0)),
    "x-": FineAxis("translate", (-1.0, 0.0, 0.0)),
    "y+": FineAxis("translate", (0.0, 1.0, 0.0)),
    "y-": FineAxis("translate", (0.0, -1.0, 0.0)),
    "z+": FineAxis("translate", (0.0, 0.0, 1.0)),
    "z-": FineAxis("translate", (0.0, 0.0, -1.0)),
    "pitch+": FineAxis("rotate", (1.0, 0.0, 0.0)),
    "pitch-": FineAxis("rotate", (-1.0, 0.0, 0.0)),
    "yaw+": FineAxis("rotate", (0.0, 1.0, 0.0)),
    "yaw-": FineAxis("rotate", (0.0, -1.0, 0.0)),
    "roll+": FineAxis("rotate", (0.0, 0.0, 1.0)),
    "roll-": FineAxis("rotate", (0.0, 0.0, -1.0)),
}

_KEYS = (
    "mode",
    "speed_m_s",
    "rotation_rate_deg_s",
    "accel_m_s2",
    "angular_accel_deg_s2",
    "jog_step_mm",
    "jog_step_deg",
    "jog_duration_s",
    "jog_ramp_fraction",
    "axes",
)

# Upper bounds: the Franka's Cartesian limits (1.7 m/s, 13 m/s², 2.5 rad/s, 25 rad/s²).
_MAX_SPEED_M_S = 1.7
_MAX_ACCEL_M_S2 = 13.0
_MAX_RATE_DEG_S = math.degrees(2.5)
_MAX_ANG_ACCEL_DEG_S2 = math.degrees(25.0)


@dataclass(frozen=True)
class FineConfig:
    """Fine mapping parameters (YAML section `fine`); the shipped values are chosen in
    mapping.yaml by measured tip error.

    Attributes:
        mode: "continuous" (move while engaged) or "jog" (one step per engagement).
        speed_m_s: tip speed of an engaged translation [m/s] (paper: 0.1).
        rotation_rate_deg_s: needle turn rate of an engaged rotation [deg/s].
        accel_m_s2: ramp acceleration of the tip speed, up and down [m/s²].
        angular_accel_deg_s2: ramp acceleration of the turn rate, up and down [deg/s²].
        jog_step_mm: tip displacement of one translation jog [mm].
        jog_step_deg: needle rotation of one rotation jog [deg].
        jog_duration_s: time one jog takes [s].
        jog_ramp_fraction: share of `jog_duration_s` spent in each ramp of the
            trapezoid, in (0, 0.5]; 0.5 is a triangle.
        axes: command name -> what it does (tool frame).

    Raises:
        ConfigError: a number out of range, or a jog whose profile would exceed the
            speed, rate or accelerations above (the message names the field).
    """

    mode: FineMode = "jog"
    speed_m_s: float = 0.1
    rotation_rate_deg_s: float = 5.0
    accel_m_s2: float = 1.5
    angular_accel_deg_s2: float = 200.0
    jog_step_mm: float = 0.5
    jog_step_deg: float = 0.5
    jog_duration_s: float = 0.2
    jog_ramp_fraction: float = 0.5
    axes: Mapping[str, FineAxis] = field(default_factory=lambda: dict(DEFAULT_AXES))

    def __post_init__(self) -> None:
        if self.mode not in ("continuous", "jog"):
            raise ConfigError(
                f"expected one of 'continuous', 'jog', got {self.mode!r}", field="fine.mode"
            )
        for name, cap in (
            ("speed_m_s", _MAX_SPEED_M_S),
            ("rotation_rate_deg_s", _MAX_RATE_DEG_S),
            ("accel_m_s2", _MAX_ACCEL_M_S2),
            ("angular_accel_deg_s2", _MAX_ANG_ACCEL_DEG_S2),
            ("jog_step_mm", 50.0),
            ("jog_step_deg", 30.0),
            ("jog_duration_s", 5.0),
            ("jog_ramp_fraction", 0.5),
        ):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ConfigError(f"expected a finite number, got {v!r}", field=f"fine.{name}")
            low = 0.05 if name == "jog_duration_s" else 0.0  # a jog spans 3 frames at least
            if not low < v <= cap:
                raise ConfigError(
                    f"expected a number in ({low:g}, {cap:g}], got {v}", field=f"fine.{name}"
                )
        lin_peak, lin_acc = self.jog_peak_and_accel(self.jog_step_mm * 1e-3)
        ang_peak, ang_acc = self.jog_peak_and_accel(self.jog_step_deg)
        for what, peak, limit, acc, acc_limit in (
            ("translation", lin_peak, self.speed_m_s, lin_acc, self.accel_m_s2),
            ("rotation", ang_peak, self.rotation_rate_deg_s, ang_acc, self.angular_accel_deg_s2),
        ):
            if peak > limit * (1 + 1e-9) or acc > acc_limit * (1 + 1e-9):
                raise ConfigError(
                    f"a {what} jog over {self.jog_duration_s:g} s peaks at {peak:.4g} per s "
                    f"with {acc:.4g} per s² (limits {limit:g}, {acc_limit:g}): make it longer",
                    field="fine.jog_duration_s",
                )
        for name, ax in self.axes.items():
            if ax.kind not in ("translate", "rotate"):
                raise ConfigError(
                    f"expected 'translate' or 'rotate', got {ax.kind!r}", field=f"fine.axes.{name}"
                )
            n = math.sqrt(sum(x * x for x in ax.axis_tool))
            if len(ax.axis_tool) != 3 or not abs(n - 1.0) < 1e-9:
                raise ConfigError(
                    f"expected a unit 3-vector, got {ax.axis_tool!r}", field=f"fine.axes.{name}"
                )

    def jog_peak_and_accel(self, step: float) -> tuple[float, float]:
        """Peak speed [step/s] and ramp acceleration [step/s²] of a jog of size `step`."""
        t_s, f = self.jog_duration_s, self.jog_ramp_fraction
        peak = step / (t_s * (1.0 - f))
        return peak, peak / (f * t_s)


def _axis(v: YamlValue) -> FineAxis:
    v.mapping(allowed=("translate", "rotate"))
    kinds = [k for k in ("translate", "rotate") if v.has(k)]
    if len(kinds) != 1:
        raise v.error("expected exactly one of 'translate: [x, y, z]' or 'rotate: [x, y, z]'")
    kv = v.key(kinds[0])
    a = kv.vector(3)
    n = float(np.linalg.norm(a))
    if not n > 0:
        raise kv.error("must not be the zero vector")
    a = a / n
    return FineAxis(kinds[0], (float(a[0]), float(a[1]), float(a[2])))  # type: ignore[arg-type]


def load_fine_config(
    path: str | Path | None = None, commands: Iterable[str] | None = None
) -> FineConfig:
    """The `fine` section of a mapping YAML (the shipped default when `path` is None).

    Args:
        path: the YAML file.
        commands: the fine command names the marker table can engage; when given, every
            one needs an axis and no other name may have one.

    Raises:
        ConfigError: naming the file, line and key of the first problem.
    """
    doc = YamlDoc.from_file(path or DEFAULT_MAPPING_PATH)
    sec = doc.root().mapping().key("fine").mapping(allowed=_KEYS)
    d = FineConfig()
    mode = sec.key("mode", default=d.mode).choice(("continuous", "jog"))
    nums: dict[str, float] = {}
    for name in _KEYS[1:-1]:
        kv = sec.key(name, default=getattr(d, name))
        nums[name] = kv.number(positive=True)
    axes = dict(DEFAULT_AXES)
    axes_v = sec.key("axes", default=None)
    if axes_v.value is not None:
        axes_v.mapping()
        axes = {str(name): _axis(axes_v.key(str(name))) for name in axes_v.value}
    if commands is not None:
        wanted = list(commands)
        for name in axes if axes_v.value is not None else ():
            if name not in wanted:
                raise axes_v.key(name).error(
                    f"'{name}' is not a fine command of the marker table; valid: {', '.join(wanted)}"
                )
        missing = [c for c in wanted if c not in axes]
        if missing:
            where = axes_v if axes_v.value is not None else sec
            raise where.error(f"no axis for {', '.join(missing)}")
    try:
        return FineConfig(mode, axes=axes, **nums)  # type: ignore[arg-type]
    except ConfigError as exc:
        key = (exc.field or "").removeprefix("fine.").split(".")[0]
        where = sec.key(key) if key in _KEYS and sec.has(key) else sec
        raise where.error(exc.reason) from exc


class _Jog(NamedTuple):
    kind: AxisKind
    axis_tool: npt.NDArray[np.float64]  # (3,)
    step: float  # [m] or [rad]
    rate: float  # the speed multiplier at its engagement: its profile plays at this rate


class FineMapper:
    """Engaged fine command -> tool-frame tip twist, one update per input frame.

    Moving twists are in the tool frame; at rest the mapper returns `HOLD`.
    """

    def __init__(self, config: FineConfig | None = None) -> None:
        self.config = config or FineConfig()
        c = self.config
        self._axes: dict[str, tuple[AxisKind, npt.NDArray[np.float64]]] = {
            k: (a.kind, np.asarray(a.axis_tool, dtype=np.float64)) for k, a in c.axes.items()
        }
        self._rate_rad_s = math.radians(c.rotation_rate_deg_s)
        self._ang_accel_rad_s2 = math.radians(c.angular_accel_deg_s2)
        self.linear_m_s: npt.NDArray[np.float64] = np.zeros(3)
        self.angular_rad_s: npt.NDArray[np.float64] = np.zeros(3)
        self._jogs: deque[_Jog] = deque()
        self._jog_t_s = 0.0  # time into the jog at the head of the queue
        self._at_rest = True

    @property
    def at_rest(self) -> bool:
        """No motion is being asked for and no jog is pending."""
        return self._at_rest

    def reset(self) -> None:
        """Stop at once (emergency stop): forget the ramp and any jog in progress."""
        self.linear_m_s = np.zeros(3)
        self.angular_rad_s = np.zeros(3)
        self._jogs.clear()
        self._jog_t_s = 0.0
        self._at_rest = True

    def update(
        self,
        command: str | None,
        dt_s: float,
        engaged_now: bool = False,
        speed_factor: float = 1.0,
    ) -> TipTwist:
        """The twist to send now, `dt_s` after the previous update; it holds until the next.

        Args:
            command: the engaged fine command's name, or None when none is engaged.
            dt_s: time since the last update [s]; 0 keeps the velocity as it is.
            engaged_now: `command` engaged at this update (its engagement edge); in jog
                mode each edge starts one step, queued behind a step still playing.
            speed_factor: m (> 0): continuous speed and rate times m; a jog engaged
                now plays at m times its rate, its step unchanged.

        Raises:
            KeyError: `command` has no axis in the configuration.
        """
        dt_s = max(dt_s, 0.0) if math.isfinite(dt_s) else 0.0
        m = speed_factor if math.isfinite(speed_factor) and speed_factor > 0 else 1.0
        if self.config.mode == "jog":
            return self._update_jog(command, dt_s, engaged_now, m)
        return self._update_continuous(command, dt_s, m)

    # -- continuous -----------------------------------------------------------------

    def _update_continuous(self, command: str | None, dt_s: float, m: float) -> TipTwist:
        c = self.config
        if command is None and self._at_rest:
            return HOLD  # per-frame fast path: most frames ask for nothing
        lin_target = np.zeros(3)
        ang_target = np.zeros(3)
        if command is not None:
            kind, axis = self._axes[command]
            if kind == "translate":
                lin_target = axis * (c.speed_m_s * m)
            else:
                ang_target = axis * (self._rate_rad_s * m)
        self.linear_m_s = _ramp(self.linear_m_s, lin_target, c.accel_m_s2 * dt_s)
        self.angular_rad_s = _ramp(self.angular_rad_s, ang_target, self._ang_accel_rad_s2 * dt_s)
        return self._twist()

    # -- jog ------------------------------------------------------------------------

    def _update_jog(
        self, command: str | None, dt_s: float, engaged_now: bool, m: float
    ) -> TipTwist:
        c = self.config
        # A jog's own clock (`_jog_t_s`, profile time) runs at the multiplier of its
        # engagement, r: a frame of dt_s plays dt_s·r of the profile at r times its
        # speed, the same area, so the step does not depend on r (and r changing only
        # from one jog to the next keeps each jog's profile whole).
        if self._jogs:
            self._jog_t_s += dt_s * self._jogs[0].rate
        if engaged_now and command is not None:
            kind, axis = self._axes[command]
            step = c.jog_step_mm * 1e-3 if kind == "translate" else math.radians(c.jog_step_deg)
            if not self._jogs:
                self._jog_t_s = 0.0
            self._jogs.append(_Jog(kind, axis, step, m))
        if not self._jogs and self._at_rest:
            return HOLD
        # A jog with nothing left in the coming frame ends; the next queued one starts on
        # this frame, from its own beginning, so it lands exactly as a jog on its own does.
        while self._jogs and (
            self._jog_t_s + 0.5 * dt_s >= c.jog_duration_s
            if self._jogs[0].rate == 1.0
            else self._jog_t_s >= c.jog_duration_s
        ):
            self._jogs.popleft()
            self._jog_t_s = 0.0
        lin_target = np.zeros(3)
        ang_target = np.zeros(3)
        if self._jogs:
            # The speed at the middle of the coming frame (taken as long as the last one):
            # the frames' sum then matches the profile's area to second order.
            jog = self._jogs[0]
            r = jog.rate
            if r == 1.0:
                v = jog.axis_tool * (self._profile(self._jog_t_s + 0.5 * dt_s) * jog.step)
            else:
                # Scaled, a jog's end seldom falls on a frame: the coming frame's average
                # speed (the profile's area over it), so that the frames' sum is the step
                # exactly, its last frame short of a full one included.
                t0 = self._jog_t_s
                if dt_s > 0:
                    area = self._area(t0 + dt_s * r) - self._area(t0)
                    v = jog.axis_tool * (area * jog.step / dt_s)
                else:
                    v = jog.axis_tool * (self._profile(t0) * jog.step * r)
            if jog.kind == "translate":
                lin_target = v
            else:
                ang_target = v
        else:
            self._jog_t_s = 0.0
        # At a steady frame rate the profile never reaches these limits (its ramps are
        # checked against them, and m <= 1 only lowers them); they only bind when the
        # frame period jumps.
        self.linear_m_s = _ramp(self.linear_m_s, lin_target, c.accel_m_s2 * dt_s)
        self.angular_rad_s = _ramp(self.angular_rad_s, ang_target, self._ang_accel_rad_s2 * dt_s)
        return self._twist()

    def _area(self, t_s: float) -> float:
        """The unit jog's profile integrated from 0 to `t_s` (0 before, 1 after it)."""
        c = self.config
        big_t, ramp = c.jog_duration_s, c.jog_ramp_fraction * c.jog_duration_s
        if t_s <= 0.0:
            return 0.0
        if t_s >= big_t:
            return 1.0
        peak = 1.0 / (big_t - ramp)
        if t_s < ramp:
            return 0.5 * peak * t_s * t_s / ramp
        if t_s <= big_t - ramp:
            return peak * (0.5 * ramp + (t_s - ramp))
        return 1.0 - 0.5 * peak * (big_t - t_s) ** 2 / ramp

    def _profile(self, t_s: float) -> float:
        """Trapezoid velocity of a unit jog at `t_s` into it [1/s] (area 1)."""
        c = self.config
        big_t, ramp = c.jog_duration_s, c.jog_ramp_fraction * c.jog_duration_s
        if not 0.0 < t_s < big_t:
            return 0.0
        peak = 1.0 / (big_t - ramp)
        return peak * min(1.0, t_s / ramp, (big_t - t_s) / ramp)

    # -- shared ---------------------------------------------------------------------

    def _twist(self) -> TipTwist:
        v, w = self.linear_m_s, self.angular_rad_s
        if not (math.isfinite(float(v.sum())) and math.isfinite(float(w.sum()))):
            self.reset()
            return HOLD
        if not v.any() and not w.any() and not self._jogs:
            self._at_rest = True
            return HOLD
        self._at_rest = False
        return TipTwist(
            (float(v[0]), float(v[1]), float(v[2])), (float(w[0]), float(w[1]), float(w[2])), "tool"
        )


def _ramp(
    v: npt.NDArray[np.float64], target: npt.NDArray[np.float64], max_change: float
) -> npt.NDArray[np.float64]:
    """`v` moved toward `target` by at most `max_change` (vector norm)."""
    dv = target - v
    n = float(np.linalg.norm(dv))
    if n > max_change:
        dv = dv * (max_change / n)
    return v + dv
