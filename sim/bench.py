"""Measurements that chose the control rate (``python -m sim.bench``).

Not used at run time; figures are recorded next to `sim.robot.DEFAULT_CONTROL_RATE_HZ`.
"""

from __future__ import annotations

import time

import mujoco
import numpy as np

from sim.command import TipTwist
from sim.robot import NeedleHolder, RobotConfig


def bare_mj_step_us(n: int = 20000) -> float:
    """Cost of one bare `mj_step` on the robot model, called in a Python loop [us]."""
    r = NeedleHolder()
    m, d = r.model, r.data
    t0 = time.perf_counter()
    for _ in range(n):
        mujoco.mj_step(m, d)
    return (time.perf_counter() - t0) / n * 1e6


def control_rate_row(rate_hz: float, speed_m_s: float = 0.5) -> dict[str, float]:
    """Cost and straight-line accuracy of the pipeline at one control rate.

    Cost: 2 s of simulated time driven by a 60 Hz stream of slowly varying twists.
    Accuracy: from home, a straight move along (1, 1, -1)/sqrt(3) at `speed_m_s`
    for 0.3 s, the tip sampled every physics step.

    Returns:
        dict with ``ms_per_sim_s``, ``line_dev_mm`` (max distance from the line),
        ``axis_dev_deg`` (max needle-axis deviation).
    """
    r = NeedleHolder(RobotConfig(control_rate_hz=rate_hz))
    t0 = time.perf_counter()
    for i in range(1, 121):
        t = i / 60
        r.command(TipTwist((0.05 * np.cos(3 * t), 0.05 * np.sin(3 * t), 0.0)))
        r.step_to(t)
    cost_ms = (time.perf_counter() - t0) / 2.0 * 1e3
    r.reset()
    s0 = r.state()
    u = np.array([1.0, 1.0, -1.0]) / np.sqrt(3.0)
    r.command(TipTwist(tuple(speed_m_s * u)))
    dev = ax = 0.0
    for i in range(1, 301):
        r.step_to(i * 0.001)
        s = r.state()
        dp = s.tip_pos_base_m - s0.tip_pos_base_m
        dev = max(dev, float(np.linalg.norm(dp - (dp @ u) * u)))
        c = float(np.clip(s.tip_axis_base @ s0.tip_axis_base, -1.0, 1.0))
        ax = max(ax, float(np.degrees(np.arccos(c))))
    return {"ms_per_sim_s": cost_ms, "line_dev_mm": dev * 1e3, "axis_dev_deg": ax}


def main() -> None:
    from sim.ik import compare_ik_backends  # noqa: PLC0415

    for key, value in compare_ik_backends().items():
        print(f"{key:28s} {value:10.2f}")
    bare = bare_mj_step_us()
    print(f"bare mj_step: {bare:.2f} us/step -> {bare:.2f} ms per simulated second")
    for rate in (1000, 500, 250, 200, 125, 100, 50):
        row = control_rate_row(rate)
        print(
            f"{rate:5d} Hz: {row['ms_per_sim_s']:6.1f} ms/sim s ({row['ms_per_sim_s'] / bare:5.2f}x bare)"
            f"  line dev {row['line_dev_mm']:.3f} mm  axis dev {row['axis_dev_deg']:.3f} deg"
        )


if __name__ == "__main__":
    main()
