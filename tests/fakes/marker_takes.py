"""Small rendered marker takes for tests (192x144, a 30 mm move along camera x)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from inputs.marker.synth import (
    NEUTRAL_DISTANCE_M,
    MarkerScript,
    MarkerSession,
    MarkerSynthConfig,
    Segment,
    neutral_rvec,
    write_marker_session,
)


def write_x_plus_take(out: Path, steps: list[tuple[float, str]]) -> MarkerSession:
    """Render `steps` of (seconds, "neutral" | "x") from the neutral pose, where "x" is
    30 mm along camera x; the marker is held still at the start so the neutral is captured."""
    rv = np.asarray(neutral_rvec())
    t_n = np.array([0.0, 0.0, NEUTRAL_DISTANCE_M])
    poses = {"neutral": t_n, "x": t_n + np.array([0.03, 0.0, 0.0])}
    script = MarkerScript.from_segments(
        rv, t_n, [Segment(sec, rv, poses[where]) for sec, where in steps], name="x+"
    )
    config = MarkerSynthConfig(width=192, height=144, hfov_deg=30.0, seed=4)
    return write_marker_session(out, script, config)
