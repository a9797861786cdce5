"""Adaptive speed of the contactless commands: the factors of R(t) applied to gestures and
the marker.

The master-tool sessions scale the operator's hand motion by R(t) = β_b + β_r·γ_d −
γ_m·P(α) (`mapping.scaling`, paper eqs. 11-12). Gestures and marker commands have no hand
motion to scale: they ask for a speed. Here the same factors, computed from the needle
tip's own state, scale that speed:

    m(t) = smooth(clip(R(t) / R_ref, m_min, m_max))

* R(t) is `mapping.scaling.AdaptiveScaler`'s (bounded to 0.1-0.6 and smoothed as
  mapping/scaling.yaml says) on this evidence: OD = θ = the tip's distance to the nearest
  critical area (the plan's target points, the active one among them) divided by the
  input's distance scale (gestures move 20 times as fast as a master tool's tip, for
  which scaling.yaml's fuzzy sets are drawn, so they count as near from farther) [mm]; LV, RV =
  the tip's linear and rotational speed between two updates; TD = inf (one tool); the
  tip's path for the real-time skill β_r (1 s segments, eq. 8); β_b from the operator's
  history, else R_d; γ_m from a precise degree ξ per input (there is no surgeme model
  for gestures): the gestures' coarse approach is a transport (ξ = 0, like Table I's
  "move to next target"), the marker's fine-tuning a precise operation (ξ = 1).
* R_ref is the ratio at which the commands keep their configured speed (m = 1).
* m is bounded per input (gestures, marker) and rate-limited, so it never steps, even
  where the owning input and with it the bounds change (two-stage hand-over).

How the mappers apply m (`mapping.coarse`, `mapping.fine`): the coarse cruise speed is
m·speed and its ramp-up min(1, m)·accel, the release's ramp-down is never slowed; a
marker jog keeps its step and plays out at m times its rate, m as at its engagement (so
it takes jog_duration/m); continuous fine commands move at m·speed. An emergency stop
does not pass through here at all (the robot brakes by itself, the mappers reset). Every parameter is in
mapping/command_scaling.yaml (`load_command_scaling_config`).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import numpy as np
import numpy.typing as npt

from mapping.scaling import (
    AdaptiveScaler,
    ScalingConfig,
    ScalingEvidence,
    ScalingState,
    load_scaling_config,
)
from sim.errors import ConfigError
from sim.yamlio import YamlDoc, YamlValue

__all__ = [
    "COMMAND_SCALING_MODES",
    "DEFAULT_COMMAND_SCALING_PATH",
    "CommandInput",
    "CommandScaler",
    "CommandScalingConfig",
    "CommandScalingState",
    "MultiplierBounds",
    "load_command_scaling_config",
    "load_command_scaling_mode",
]

DEFAULT_COMMAND_SCALING_PATH = Path(__file__).resolve().parent / "command_scaling.yaml"

COMMAND_SCALING_MODES: tuple[str, ...] = ("off", "adaptive")
CommandInput = Literal["gesture", "marker"]
_INPUTS: tuple[CommandInput, ...] = ("gesture", "marker")


@dataclass(frozen=True)
class MultiplierBounds:
    """The range of the speed multiplier for one input, and its distance scale.

    Attributes:
        minimum: the slowest, as a share of the configured speed (> 0).
        maximum: the fastest (minimum .. 1): the multiplier only ever slows a command
            down. Faster than configured would lengthen the stop after a release with
            m² (its braking is never scaled) and push the marker's jogs past the fine
            mapping's own limits.
        distance_scale: the distance to the critical areas is divided by this before it
            goes into OD and θ, whose fuzzy sets (scaling.yaml) are drawn for a master
            tool's tip at 20-30 mm/s; a faster input reaches a target sooner, so it
            should count as near from farther away (> 0; 1: as the master tools).
    """

    minimum: float
    maximum: float
    distance_scale: float = 1.0

    def __post_init__(self) -> None:
        for name in ("minimum", "maximum", "distance_scale"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ConfigError(f"expected a finite number, got {v!r}", field=name)
            if not v > 0:
                raise ConfigError(f"expected a positive number, got {v}", field=name)
        if not self.minimum <= self.maximum:
            raise ConfigError(
                f"expected maximum >= minimum ({self.minimum}), got {self.maximum}",
                field="maximum",
            )
        if self.maximum > 1.0:
            raise ConfigError(
                f"expected at most 1 (the multiplier only slows the commands down), "
                f"got {self.maximum}",
                field="maximum",
            )

    def clip(self, x: float) -> float:
        return min(self.maximum, max(self.minimum, x))


@dataclass(frozen=True)
class CommandScalingConfig:
    """Parameters of the command speed multiplier (mapping/command_scaling.yaml).

    Attributes:
        mode: "off" (the configured speeds, today's behaviour) or "adaptive".
        reference_ratio: R_ref, the R(t) at which m = 1.
        gesture: bounds of m for the gestures (coarse mapping).
        marker: bounds of m for the marker (fine mapping).
        precise_degree: input -> ξ (eq. 10), 0..levels − 1 of mapping/scaling.yaml.
        rate_limit_per_s: the most m may change per second [1/s].
        scaling: the factors' own parameters (mapping/scaling.yaml).
    """

    mode: str = "off"
    reference_ratio: float = 0.3
    gesture: MultiplierBounds = field(default_factory=lambda: MultiplierBounds(0.3, 1.0, 5.0))
    marker: MultiplierBounds = field(default_factory=lambda: MultiplierBounds(0.5, 1.0))
    precise_degree: Mapping[str, int] = field(default_factory=lambda: {"gesture": 0, "marker": 1})
    rate_limit_per_s: float = 2.0
    scaling: ScalingConfig = field(default_factory=ScalingConfig)

    def __post_init__(self) -> None:
        if self.mode not in COMMAND_SCALING_MODES:
            raise ConfigError(
                f"expected one of {', '.join(COMMAND_SCALING_MODES)}, got {self.mode!r}",
                field="mode",
            )
        for name in ("reference_ratio", "rate_limit_per_s"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ConfigError(f"expected a finite number, got {v!r}", field=name)
            if not v > 0:
                raise ConfigError(f"expected a positive number, got {v}", field=name)
        levels = self.scaling.task.levels
        for name in _INPUTS:
            xi = self.precise_degree.get(name)
            if isinstance(xi, bool) or not isinstance(xi, int) or not 0 <= xi < levels:
                raise ConfigError(
                    f"expected a precise degree in 0..{levels - 1} (task.levels of the "
                    f"scaling YAML), got {xi!r}",
                    field=f"precise_degree.{name}",
                )

    def bounds(self, source: CommandInput) -> MultiplierBounds:
        return self.gesture if source == "gesture" else self.marker


def _section(root: YamlValue, name: str, allowed: tuple[str, ...]) -> YamlValue:
    return root.key(name).mapping(allowed=allowed)


def _stamp(path: str | Path) -> tuple[str, int]:
    """A file's identity for the caches: its path and modification time (0: missing, so
    that the loader itself reports it)."""
    p = Path(path)
    try:
        return str(p.resolve()), p.stat().st_mtime_ns
    except OSError:
        return str(p), 0


def load_command_scaling_mode(path: str | Path | None = None) -> str:
    """The YAML's `mode` alone (a session that leaves the scaling off needs no more).

    Raises:
        ConfigError: naming the file, line and key of the first problem.
    """
    return _load_mode(*_stamp(path or DEFAULT_COMMAND_SCALING_PATH))


@functools.lru_cache(maxsize=16)
def _load_mode(path: str, _mtime_ns: int) -> str:
    root = YamlDoc.from_file(path).root().mapping()
    return root.key("mode", default=CommandScalingConfig.mode).choice(COMMAND_SCALING_MODES)


def load_command_scaling_config(
    path: str | Path | None = None, scaling_path: str | Path | None = None
) -> CommandScalingConfig:
    """The command scaling's parameters (the shipped YAML when `path` is None), with the
    factors' own from `scaling_path` (the shipped mapping/scaling.yaml when None).

    Read once per file version and process (the result is immutable): the factors' YAML
    takes ~10 ms to read, and the commands bench makes hundreds of sessions.

    Raises:
        ConfigError: naming the file, line and key of the first problem.
    """
    return _load_config(
        *_stamp(path or DEFAULT_COMMAND_SCALING_PATH),
        *(_stamp(scaling_path) if scaling_path is not None else (None, 0)),
    )


@functools.lru_cache(maxsize=16)
def _load_config(
    path: str, _mtime_ns: int, scaling_path: str | None, _scaling_mtime_ns: int
) -> CommandScalingConfig:
    doc = YamlDoc.from_file(path)
    root = doc.root().mapping(
        allowed=(
            "mode",
            "reference_ratio",
            "gesture",
            "marker",
            "precise_degree",
            "rate_limit_per_s",
        )
    )
    d = CommandScalingConfig()
    mode = root.key("mode", default=d.mode).choice(COMMAND_SCALING_MODES)
    ref = root.key("reference_ratio", default=d.reference_ratio).number(positive=True)
    rate = root.key("rate_limit_per_s", default=d.rate_limit_per_s).number(positive=True)
    bounds: dict[str, MultiplierBounds] = {}
    for name in _INPUTS:
        sec = _section(root, name, ("minimum", "maximum", "distance_scale"))
        lo = sec.key("minimum").number(positive=True)
        hi = sec.key("maximum").number(positive=True)
        scale = sec.key("distance_scale", default=1.0).number(positive=True)
        try:
            bounds[name] = MultiplierBounds(lo, hi, scale)
        except ConfigError as exc:
            raise sec.key(exc.field or "maximum").error(exc.reason) from exc
    scaling = load_scaling_config(scaling_path)
    xi_sec = _section(root, "precise_degree", _INPUTS)
    xi = {
        name: xi_sec.key(name).integer(min_value=0, max_value=scaling.task.levels - 1)
        for name in _INPUTS
    }
    return CommandScalingConfig(mode, ref, bounds["gesture"], bounds["marker"], xi, rate, scaling)


@dataclass(frozen=True)
class CommandScalingState:
    """The multiplier and its factors at one update (viewer, summary, rerun).

    Attributes:
        t_s: the update's time [s].
        multiplier: m(t), the speed multiplier the mappers apply.
        goal: clip(R / R_ref) before the rate limit.
        source: the input the bounds were taken for.
        distance_mm: θ = OD as the factors saw it: the tip's distance to the nearest
            critical area divided by the input's distance scale [mm].
        ratio: the factors' R(t) and each factor (`mapping.scaling.ScalingState`).
    """

    t_s: float
    multiplier: float
    goal: float
    source: CommandInput
    distance_mm: float
    ratio: ScalingState


class CommandScaler:
    """m(t) from the needle tip's state, one update per input frame.

    A pure function of the updates it is given (their times and tip poses): a replay
    gives the same multipliers.

    Args:
        config: the parameters.
        critical_m: (q, 3) the critical areas' centres in the base frame [m].
        beta_b: the operator's baseline skill (eq. 3); None: R_d.
        initial: m before the first update (1: the configured speeds, so that switching
            on mid-session does not step).
    """

    def __init__(
        self,
        config: CommandScalingConfig,
        critical_m: npt.ArrayLike,
        *,
        beta_b: float | None = None,
        initial: float = 1.0,
    ) -> None:
        self.config = config
        self.critical_m = np.asarray(critical_m, dtype=np.float64).reshape(-1, 3)
        self.scaler = AdaptiveScaler(config.scaling, beta_b=beta_b)
        self.multiplier = float(initial)
        self.state: CommandScalingState | None = None
        self._prev: tuple[float, npt.NDArray[np.float64], npt.NDArray[np.float64]] | None = None

    def distance_mm(self, tip_pos_base_m: npt.ArrayLike) -> float:
        """θ: the tip's distance to the nearest critical area [mm] (inf without any)."""
        if self.critical_m.shape[0] == 0:
            return math.inf
        d = self.critical_m - np.asarray(tip_pos_base_m, dtype=np.float64).reshape(3)
        return float(np.sqrt((d * d).sum(axis=1)).min()) * 1e3

    def update(
        self,
        t_s: float,
        tip_pos_base_m: npt.ArrayLike,
        tip_rot_base: npt.ArrayLike,
        source: CommandInput,
        goal_override: float | None = None,
    ) -> float:
        """The multiplier at `t_s` for the input `source`.

        Args:
            t_s: the frame's time [s]; one not after the previous update keeps m.
            tip_pos_base_m: (3,) the needle tip now [m].
            tip_rot_base: (3, 3) the tool frame now.
            source: the input that owns the motion (its bounds and ξ apply).
            goal_override: steer m toward this instead of the factors' goal (1.0 while
                the switch turns the scaling off: m ramps back before it is dropped).
        """
        c = self.config
        p = np.asarray(tip_pos_base_m, dtype=np.float64).reshape(3)
        rot = np.asarray(tip_rot_base, dtype=np.float64).reshape(3, 3)
        lv = rv = 0.0
        dt_s = 0.0
        if self._prev is not None:
            t0, p0, r0 = self._prev
            dt_s = t_s - t0
            if dt_s > 0:
                lv = float(np.linalg.norm(p - p0)) * 1e3 / dt_s
                cos = (float(np.trace(r0.T @ rot)) - 1.0) * 0.5
                rv = math.degrees(math.acos(max(-1.0, min(1.0, cos)))) / dt_s
        if self._prev is None or dt_s > 0:
            self._prev = (t_s, p.copy(), rot.copy())
        bounds = c.bounds(source)
        theta = self.distance_mm(p) / bounds.distance_scale
        ratio = self.scaler.update(
            t_s,
            ScalingEvidence(
                object_distance_mm=theta,
                linear_speed_mm_s=lv,
                rotational_speed_deg_s=rv,
                tool_distance_mm=math.inf,
                critical_distance_mm=theta,
                precise_degree=c.precise_degree[source],
                tip_pos_m=(float(p[0]), float(p[1]), float(p[2])),
            ),
        )
        goal = bounds.clip(ratio.ratio / c.reference_ratio)
        if goal_override is not None:
            goal = goal_override
        if dt_s > 0 and math.isfinite(dt_s):
            limit = c.rate_limit_per_s * dt_s
            self.multiplier += max(-limit, min(limit, goal - self.multiplier))
        self.state = CommandScalingState(t_s, self.multiplier, goal, source, theta, ratio)
        return self.multiplier
