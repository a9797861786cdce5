"""The fixed coarse mapping (paper 2.5.3, Fig. 6): an engaged command moves the needle tip.

An engaged command asks for a tip velocity of `speed_m_s` along its direction in the
robot base frame (forward +x, left +y, up +z by default). The asked velocity ramps
toward it at `accel_m_s2` and back to rest at `decel_m_s2` once the command releases, so
the motion never steps; the release itself is never delayed.

A speed multiplier (`mapping.command_scaling`, adaptive command speed) scales the
cruise speed and the ramp-up (by min(1, m): never faster than `accel_m_s2`); the
ramp-down after a release is never slowed. m = 1 is the fixed mapping exactly.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import numpy.typing as npt

from sim.command import HOLD, TipTwist, TwistFrame
from sim.yamlio import YamlDoc

DEFAULT_DIRECTIONS: dict[str, tuple[float, float, float]] = {
    "forward": (1.0, 0.0, 0.0),
    "backward": (-1.0, 0.0, 0.0),
    "left": (0.0, 1.0, 0.0),
    "right": (0.0, -1.0, 0.0),
    "up": (0.0, 0.0, 1.0),
    "down": (0.0, 0.0, -1.0),
}


@dataclass(frozen=True)
class CoarseConfig:
    """Coarse mapping parameters (YAML section `coarse`).

    Attributes:
        speed_m_s: tip speed of an engaged command [m/s] (paper: 0.5).
        accel_m_s2: ramp-up acceleration [m/s²].
        decel_m_s2: ramp-down deceleration after a release [m/s²].
        frame: axes the directions are given in.
        directions: command name -> unit direction.
    """

    speed_m_s: float = 0.5
    accel_m_s2: float = 1.5
    decel_m_s2: float = 1.5
    frame: TwistFrame = "base"
    directions: dict[str, tuple[float, float, float]] = field(
        default_factory=lambda: dict(DEFAULT_DIRECTIONS)
    )


DEFAULT_MAPPING_PATH = Path(__file__).resolve().parent / "mapping.yaml"


def load_coarse_config(
    path: str | Path | None = None, commands: Iterable[str] | None = None
) -> CoarseConfig:
    """The `coarse` section of a mapping YAML (the shipped default when `path` is None).

    Args:
        path: the YAML file.
        commands: the command names the gesture table can engage; when given, every one
            needs a direction and no other name may have one.

    Raises:
        ConfigError: naming the file, line and key of the first problem.
    """
    doc = YamlDoc.from_file(path or DEFAULT_MAPPING_PATH)
    sec = (
        doc.root()
        .mapping()
        .key("coarse")
        .mapping(allowed=("speed_m_s", "accel_m_s2", "decel_m_s2", "frame", "directions"))
    )
    # Upper bounds are the Franka's Cartesian limits (1.7 m/s, 13 m/s²).
    speed = sec.key("speed_m_s").number(positive=True, max_value=1.7)
    accel = sec.key("accel_m_s2").number(positive=True, max_value=13.0)
    decel = sec.key("decel_m_s2").number(positive=True, max_value=13.0)
    frame = sec.key("frame", default="base").choice(("base", "tool"))
    directions = dict(DEFAULT_DIRECTIONS)
    dirs_v = sec.key("directions", default=None)
    if dirs_v.value is not None:
        dirs_v.mapping()
        directions = {}
        for name in dirs_v.value:
            dv = dirs_v.key(str(name))
            v = dv.vector(3)
            n = float(np.linalg.norm(v))
            if not n > 0:
                raise dv.error("must not be the zero vector")
            directions[str(name)] = (float(v[0] / n), float(v[1] / n), float(v[2] / n))
    if commands is not None:
        wanted = list(commands)
        for name in directions if dirs_v.value is not None else ():
            if name not in wanted:
                raise dirs_v.key(name).error(
                    f"'{name}' is not a command of the gesture table; valid: {', '.join(wanted)}"
                )
        missing = [c for c in wanted if c not in directions]
        if missing:
            where = dirs_v if dirs_v.value is not None else sec
            raise where.error(f"no direction for {', '.join(missing)}")
    return CoarseConfig(speed, accel, decel, frame, directions)  # type: ignore[arg-type]


class CoarseMapper:
    """Engaged command -> ramped tip twist, one update per input frame."""

    def __init__(self, config: CoarseConfig | None = None) -> None:
        self.config = config or CoarseConfig()
        self._dirs = {k: np.asarray(v, dtype=float) for k, v in self.config.directions.items()}
        self.velocity_m_s: npt.NDArray[np.float64] = np.zeros(3)
        self._at_rest = True

    @property
    def at_rest(self) -> bool:
        """No velocity is being asked for."""
        return self._at_rest

    def reset(self) -> None:
        """Forget the ramp: the next twist starts from rest (after an emergency stop)."""
        self.velocity_m_s = np.zeros(3)
        self._at_rest = True

    def update(self, command: str | None, dt_s: float, speed_factor: float = 1.0) -> TipTwist:
        """The twist to send now, `dt_s` after the previous update.

        Args:
            command: the engaged command's name, or None when none is engaged.
            dt_s: time since the last update [s]; 0 keeps the velocity as it is.
            speed_factor: m, the multiplier of the cruise speed (> 0; the ramp-up is
                scaled by min(1, m), the ramp-down never).
        """
        c = self.config
        if command is None and self._at_rest:
            return HOLD  # per-frame fast path: most frames ask for nothing
        m = speed_factor if math.isfinite(speed_factor) and speed_factor > 0 else 1.0
        target = self._dirs[command] * (c.speed_m_s * m) if command is not None else np.zeros(3)
        dv = target - self.velocity_m_s
        dv_norm = float(np.linalg.norm(dv))
        if dv_norm > 0.0:
            speeding_up = command is not None and float(target @ self.velocity_m_s) >= 0.0
            accel = c.accel_m_s2 * min(1.0, m) if speeding_up else c.decel_m_s2
            limit = accel * max(dt_s, 0.0)
            if dv_norm > limit:
                dv *= limit / dv_norm
            self.velocity_m_s = self.velocity_m_s + dv
        v = self.velocity_m_s
        if not math.isfinite(float(v.sum())):
            self.velocity_m_s = np.zeros(3)
            return HOLD
        if not v.any():
            self._at_rest = True
            return HOLD
        self._at_rest = False
        return TipTwist((float(v[0]), float(v[1]), float(v[2])), (0.0, 0.0, 0.0), c.frame)
