"""The viewer's "Command speed" panel: the live switch, the multiplier and its factors.

No browser: a paused viewer over the shipped default session; the test steps the session
itself (under the player's lock) and reads the GUI handles on the server.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator

import pytest

import inputs
import recordings
from console.session import Session, SessionConfig
from console.viewer import COMMAND_SCALING_CHOICES, Viewer, format_multiplier


@pytest.fixture
def viewer() -> Iterator[Viewer]:
    def make() -> Session:
        return Session(
            SessionConfig(), driver=inputs.for_file(recordings.DEFAULT_SESSION), name="d"
        )

    v = Viewer(make, host="127.0.0.1", port=0, paused=True).start()
    yield v
    v.stop()


def _step(v: Viewer, until: Callable[[Session], bool]) -> Session:
    assert v.player is not None
    with v.player.lock:
        s = v.player.session
        while not until(s):
            assert s.step()
        v._update(s)
        return s


def test_the_switch_turns_the_adaptive_speed_on_live_and_shows_the_multiplier(viewer):
    v = viewer
    assert v._command_scaling.options == COMMAND_SCALING_CHOICES
    assert v._command_scaling.value == "off"
    s = _step(v, lambda s: s.t_s > 0.2)
    assert v._multiplier.value == "1 (off)"
    v._command_scaling.value = "adaptive"  # runs the callback, as a browser's choice does
    assert s.command_scaling_mode == "adaptive" and s.command_scaler is not None
    s = _step(v, lambda s: s.t_s > 1.5)
    state = s.command_scaling_state
    assert state is not None
    assert v._multiplier.value == format_multiplier(state)
    assert v._command_ratio.value.startswith(f"{state.ratio.ratio:.3f}")
    assert v._command_factors["gamma_d"].value == f"{state.ratio.gamma_d:.3f}"
    # a browser can send anything: ignored
    v._command_scaling._impl.value = "warp"
    for cb in v._command_scaling._impl.update_cb:
        cb(None)
    assert s.command_scaling_mode == "adaptive"


def test_the_choice_survives_a_restart(viewer):
    v = viewer
    assert v.player is not None
    v._command_scaling.value = "adaptive"
    old = v.player.session
    v.player.restart()
    s = _step(v, lambda s: True)
    assert s is not old and s.command_scaling_mode == "adaptive"
    assert v._command_scaling.value == "adaptive"
