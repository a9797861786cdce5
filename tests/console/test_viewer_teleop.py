"""The viewer over a master-tool session: the left instrument, the task, the scaling panel.

No browser: a paused viewer over a short recorded trial of the simulated operator (its
first seconds: the first task step, a few clutches, the surgeme recognized); the test
steps the session itself (under the player's lock) and reads the scene and GUI handles
on the server.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

import inputs
from console.session import Session, SessionConfig
from console.viewer import (
    RATIO_PLOT_SAMPLE_HZ,
    RATIO_PLOT_WINDOW_S,
    SCALING_FACTORS,
    Viewer,
    format_clutch,
    format_factor,
    format_ratio,
    format_surgeme,
    format_task_step,
    ratio_axis_max,
)
from sim.task import default_task


@pytest.fixture(scope="module")
def master_file(short_master_file: Path) -> Path:
    return short_master_file


@pytest.fixture
def start_viewer() -> Iterator[Callable[[Callable[[], Session]], Viewer]]:
    started: list[Viewer] = []

    def start(make: Callable[[], Session]) -> Viewer:
        v = Viewer(make, host="127.0.0.1", port=0, paused=True).start()
        started.append(v)
        return v

    yield start
    for v in started:
        v.stop()


def _master(path: Path, scaling: str | None = None) -> Callable[[], Session]:
    def make() -> Session:
        return Session(SessionConfig(scaling=scaling), driver=inputs.for_file(path), name="m")

    return make


def _step(v: Viewer, frames: int | None = None, every: int = 4) -> Session:
    """Step `frames` frames (None: to the end), updating the page every `every` frames as
    the viewer's own loop would between them."""
    assert v.player is not None
    with v.player.lock:
        session = v.player.session
        n = 0
        while (frames is None or n < frames) and session.step():
            n += 1
            if n % every == 0:
                v._update(session)
        v._update(session)
    return session


def test_the_panel_shows_every_factor_the_clutch_the_surgeme_and_the_step(
    start_viewer, master_file
):
    v = start_viewer(_master(master_file))
    assert v._teleop_gui
    assert v._hands == {}  # no tracked-hands view in a master-tool session
    assert v._scaling_mode.value == "adaptive"
    assert v._ratio_text.value == "—"
    assert v._task_step.value == "1/12 right → A grasp"
    assert v._next_place.visible

    steps_seen = set()
    assert v.player is not None
    with v.player.lock:
        session = v.player.session
        teleop = session.teleop
        assert teleop is not None
        while session.step():
            v._update(session)
            steps_seen.add(teleop.monitor.index)
            # The step in progress is the one highlighted, as it changes.
            place = teleop.task.place_m(teleop.task.steps[teleop.monitor.index].to)
            np.testing.assert_allclose(v._next_place.position, place)
    assert len(steps_seen) >= 2, "the trial should complete its first step"

    state = teleop.state
    assert state is not None and state.adaptive
    assert v._ratio_text.value == format_ratio(state)
    assert v._ratio_text.value.startswith(f"{state.ratio:.3f} (eq. 11: ")
    for attr, _, _ in SCALING_FACTORS:
        assert v._factors[attr].value == format_factor(getattr(state, attr)), attr
        assert v._factors[attr].value != "—", attr
    assert teleop.stats.clutch_count >= 1
    assert teleop.last_frame is not None
    held = teleop.last_frame.clutch
    assert v._clutch.value == format_clutch(held, teleop.stats.clutch_count)
    recognizer = teleop.evidence.recognizer
    assert recognizer.surgeme is not None
    assert v._surgeme.value.startswith(f"{recognizer.surgeme} (ξ {recognizer.xi}, p ")
    assert v._surgeme.value.endswith(f" · label {teleop.last_frame.surgeme}")
    assert v._task_step.value == format_task_step(teleop.task, teleop.monitor.index)
    assert v._task_step.value.startswith(f"{teleop.monitor.index + 1}/12 ")

    # The left instrument is drawn where it is (viser skips moves under ~1e-5 relative).
    np.testing.assert_allclose(v._left_tool.position, teleop.left.tip_pos_m, rtol=2e-5)


def test_the_ratio_plot_runs_over_the_last_seconds_and_restarts_empty(start_viewer, master_file):
    v = start_viewer(_master(master_file))
    session = _step(v)
    teleop = session.teleop
    assert teleop is not None
    t_s, ratio = v._ratio_plot.data
    assert len(t_s) == len(ratio) > 20
    assert np.all(np.diff(t_s) >= 1.0 / RATIO_PLOT_SAMPLE_HZ - 1e-9)
    assert teleop.state.t_s - 1.0 / RATIO_PLOT_SAMPLE_HZ < t_s[-1] <= teleop.state.t_s
    assert t_s[-1] - t_s[0] <= RATIO_PLOT_WINDOW_S
    # R(t) within the adaptive ratio's bounds, and it moved.
    assert np.all((ratio >= 0.1 - 1e-9) & (ratio <= 0.6 + 1e-9))
    assert np.ptp(ratio) > 0.05
    assert v._ratio_plot.scales["y"]["range"] == pytest.approx((0.0, 1.15 * 0.6))

    assert v.player is not None
    v.player.restart()
    session = _step(v, frames=0)
    assert v._ratio_text.value == "—"
    assert len(v._ratio_plot.data[0]) == 0
    assert v._task_step.value == "1/12 right → A grasp"


def test_a_window_longer_than_the_plot_keeps_its_last_seconds(start_viewer, master_file):
    v = start_viewer(_master(master_file))
    # As if 40 s had been plotted before this replay's first samples.
    for t in np.arange(-40.0, 0.0, 0.05):
        v._ratio_t_s.append(float(t))
        v._ratio.append(0.2)
    session = _step(v, frames=5)
    assert session.teleop is not None
    t_s, _ = v._ratio_plot.data
    assert t_s[-1] > 0.0  # this replay's own
    assert session.teleop.state.t_s - RATIO_PLOT_WINDOW_S <= t_s[0] < -29.0


def test_fixed_scaling_shows_the_ratio_without_factors(start_viewer, master_file):
    v = start_viewer(_master(master_file, scaling="fixed"))
    _step(v, frames=150)
    assert v._scaling_mode.value == "fixed"
    assert v._ratio_text.value == "0.200"
    assert all(h.value == "—" for h in v._factors.values())
    # No recognizer in fixed mode: the recording's label alone.
    assert v._surgeme.value.startswith("label S")
    assert v._ratio_plot.scales["y"]["range"] == pytest.approx((0.0, 1.15 * 0.2))


def test_a_hand_session_has_no_teleop_panel_and_keeps_its_hands(start_viewer, all_commands_session):
    def make() -> Session:
        return Session(SessionConfig(), driver=inputs.for_file(all_commands_session), name="h")

    v = start_viewer(make)
    assert not v._teleop_gui
    assert not hasattr(v, "_ratio_plot") and not hasattr(v, "_left_tool")
    assert set(v._hands) == {"left", "right"}
    _step(v, frames=60)
    assert v._left_trail._serial == 0


def test_texts():
    task = default_task()
    assert format_task_step(task, 0) == "1/12 right → A grasp"
    assert format_task_step(task, 6) == "7/12 left → handover transfer"
    assert format_task_step(task, 12) == "done (12/12)"
    assert format_clutch(True, 1) == "held · 1 press"
    assert format_clutch(False, 3) == "released · 3 presses"
    assert format_factor(None) == "—" and format_factor(float("nan")) == "—"
    assert format_factor(-0.2) == "-0.200"
    assert format_ratio(None) == "—"
    filling = SimpleNamespace(surgeme=None, xi=None, probability=None)
    assert format_surgeme(filling, "S3") == "none yet (window filling) · label S3"
    seen = SimpleNamespace(surgeme="S4", xi=1, probability=0.823)
    assert format_surgeme(seen, None) == "S4 (ξ 1, p 0.82)"
    assert format_surgeme(None, None) == "—"
    assert ratio_axis_max(SimpleNamespace(ratio=0.2)) == pytest.approx(0.23)
    assert ratio_axis_max(object()) is None
