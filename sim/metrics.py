"""Accuracy metrics of the needle against a planned target."""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from sim.errors import SimError
from sim.plan import Target


def tip_error_mm(tip_pos_base_m: npt.ArrayLike, target: Target) -> float:
    """Distance from the needle tip to the target point.

    Args:
        tip_pos_base_m: (3,) tip position in the base frame [m].
        target: the planned target.

    Returns:
        Distance [mm].
    """
    p = np.asarray(tip_pos_base_m, dtype=np.float64)
    if p.shape != (3,):
        raise SimError(f"tip_pos_base_m must have shape (3,), got {p.shape}")
    return float(np.linalg.norm(p - target.target_base_m) * 1e3)


def axis_error_deg(tip_axis_base: npt.ArrayLike, target: Target) -> float:
    """Angle between the needle axis (toward the tip) and the entry->target direction.

    Args:
        tip_axis_base: (3,) needle direction in the base frame (need not be unit).
        target: the planned target.

    Returns:
        Angle in [0, 180] [deg].

    Raises:
        SimError: if the axis is not a non-zero 3-vector.
    """
    a = np.asarray(tip_axis_base, dtype=np.float64)
    n = float(np.linalg.norm(a)) if a.shape == (3,) else 0.0
    if n == 0.0 or not math.isfinite(n):
        raise SimError(f"tip_axis_base must be a non-zero finite 3-vector, got {a!r}")
    c = float(np.clip(a @ target.direction_base / n, -1.0, 1.0))
    return math.degrees(math.acos(c))
