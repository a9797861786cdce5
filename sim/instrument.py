"""A second, kinematic instrument: the left slave arm of a master-slave task.

No dynamics and no joints: its tip servoes toward the position the master mapping asks
for, as a well-tuned slave controller would (first-order, with a speed and an
acceleration limit, inside a workspace box). It exists so that the tool-to-tool distance
of the adaptive ratio (the bimanual evidence) is measured between two real tips.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from sim.errors import SimError


@dataclass(frozen=True)
class InstrumentConfig:
    """Attributes:
    gain_1_s: servo gain [1/s] (time constant 1/gain).
    max_speed_m_s: tip speed limit [m/s].
    max_accel_m_s2: tip acceleration limit [m/s²].
    workspace_min_m: (3,) lower corner of the box the tip stays in [m].
    workspace_max_m: (3,) upper corner [m].
    """

    gain_1_s: float = 30.0
    max_speed_m_s: float = 0.5
    max_accel_m_s2: float = 5.0
    workspace_min_m: tuple[float, float, float] = (0.2, -0.35, 0.05)
    workspace_max_m: tuple[float, float, float] = (0.8, 0.45, 0.6)

    def __post_init__(self) -> None:
        for name in ("gain_1_s", "max_speed_m_s", "max_accel_m_s2"):
            v = getattr(self, name)
            if not 0.0 < v < math.inf:
                raise SimError(f"instrument {name} must be a number > 0, not {v!r}")
        if not all(a < b for a, b in zip(self.workspace_min_m, self.workspace_max_m, strict=True)):
            raise SimError("instrument workspace_min_m must be below workspace_max_m on every axis")


class KinematicInstrument:
    """A tip that follows a target position.

    Args:
        start_m: (3,) where the tip starts [m].
        config: its limits.
    """

    def __init__(self, start_m: npt.ArrayLike, config: InstrumentConfig | None = None) -> None:
        self.config = c = config or InstrumentConfig()
        self._lo = np.asarray(c.workspace_min_m, dtype=np.float64)
        self._hi = np.asarray(c.workspace_max_m, dtype=np.float64)
        p = np.asarray(start_m, dtype=np.float64).reshape(3)
        if not np.isfinite(p).all():
            raise SimError(f"instrument start must be 3 finite numbers, not {start_m!r}")
        self.tip_pos_m = np.clip(p, self._lo, self._hi)
        self.tip_vel_m_s = np.zeros(3)
        self.target_m = self.tip_pos_m.copy()
        self.t_s = 0.0
        self.path_m = 0.0

    def command(self, target_m: npt.ArrayLike) -> None:
        """Servo toward `target_m` from now on (clipped into the workspace)."""
        p = np.asarray(target_m, dtype=np.float64).reshape(3)
        if not np.isfinite(p).all():
            raise SimError(f"instrument target must be 3 finite numbers, not {target_m!r}")
        self.target_m = np.clip(p, self._lo, self._hi)

    def hold(self) -> None:
        """Stop where it is (the target becomes the present position)."""
        self.target_m = self.tip_pos_m.copy()

    def step_to(self, t_s: float, dt_s: float = 0.002) -> None:
        """Advance to `t_s` in steps of at most `dt_s`."""
        c = self.config
        while self.t_s < t_s - 1e-12:
            h = min(dt_s, t_s - self.t_s)
            err = self.target_m - self.tip_pos_m
            want = err * c.gain_1_s
            n = float(np.linalg.norm(want))
            # No faster than it can still stop from before the target (no overshoot).
            cap = min(
                c.max_speed_m_s, math.sqrt(2.0 * c.max_accel_m_s2 * float(np.linalg.norm(err)))
            )
            if n > cap:
                want *= cap / n
            dv = want - self.tip_vel_m_s
            m = float(np.linalg.norm(dv))
            if m > c.max_accel_m_s2 * h:
                dv *= c.max_accel_m_s2 * h / m
            self.tip_vel_m_s = self.tip_vel_m_s + dv
            step = self.tip_vel_m_s * h
            self.tip_pos_m = np.clip(self.tip_pos_m + step, self._lo, self._hi)
            self.path_m += float(np.linalg.norm(step))
            self.t_s += h
