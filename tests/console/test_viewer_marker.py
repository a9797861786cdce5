"""The viewer's marker panel: camera image with the marker drawn, status byte, neutral, recapture.

No browser: a paused viewer over a small rendered marker video; the test steps the
session itself (under the player's lock) and reads the GUI handles on the server.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from console.session import Session, SessionConfig
from console.viewer import (
    MARKER_IMAGE_MAX_WIDTH_PX,
    Viewer,
    format_marker_status,
    format_neutral,
    marker_overlay,
)
from inputs.marker.driver import MarkerDriver, MarkerSourceConfig
from tests.fakes.marker_takes import write_x_plus_take

TIMEOUT_S = 10.0


def wait_until(predicate: Callable[[], bool], what: str) -> None:
    deadline = time.monotonic() + TIMEOUT_S
    while not predicate():
        if time.monotonic() > deadline:
            pytest.fail(f"timed out waiting for {what}")
        time.sleep(0.02)


@pytest.fixture(scope="module")
def x_plus_take(tmp_path_factory):
    """Held still (neutral), then 30 mm along camera x, at 192x144."""
    out = tmp_path_factory.mktemp("viewer_marker") / "take.mkv"
    return write_x_plus_take(out, [(1.0, "neutral"), (0.4, "x"), (0.6, "x")])


@pytest.fixture
def viewer(x_plus_take):
    def make() -> Session:
        driver = MarkerDriver(
            MarkerSourceConfig(str(x_plus_take.images), camera_path=x_plus_take.camera)
        )
        return Session(SessionConfig(), driver=driver, name="x+")

    v = Viewer(make, host="127.0.0.1", port=0, paused=True).start()
    try:
        yield v
    finally:
        v.stop()


def _step_until(v: Viewer, done: Callable[[Session], bool], what: str) -> Session:
    assert v.player is not None
    with v.player.lock:
        session = v.player.session
        while not done(session):
            assert session.step(), f"the take ended before {what}"
        v._update(session)
    return session


def _press(handle: Any) -> None:
    """Run the callbacks the button registered, as a click from a browser would."""
    for cb in handle._impl.update_cb:
        cb(None)


def test_marker_panel_shows_image_status_and_neutral_and_recaptures(viewer):
    v = viewer
    assert v._marker_gui
    session = _step_until(
        v,
        lambda s: s.front.decoder.status is not None and s.front.decoder.status[0] == 1,
        "an x+ status byte",
    )
    decoder = session.front.decoder
    assert decoder.has_neutral

    status = v._marker_status.value
    assert status == format_marker_status(decoder.status)
    assert status.startswith("x + · y 0 · z 0")
    assert status.split(" · ")[3:] == ["pitch 0", "roll 0", "yaw 0"]
    assert v._marker_neutral.value == f"neutral captured at frame {decoder.neutral.frame_id}"

    # The image: sent (this update or the viewer's own thread's, at most 10 Hz).
    wait_until(lambda: v._image_frame is not None, "the camera image")
    img = v._marker_image.image
    assert img.dtype == np.uint8 and img.ndim == 3 and img.shape[2] == 3
    assert img.shape[1] <= MARKER_IMAGE_MAX_WIDTH_PX
    assert img.shape[:2] == (144, 192)
    assert img.any()
    # the outline is drawn in green (RGB) on the (grey) rendering
    green = (img[:, :, 1] > 200) & (img[:, :, 0] < 80) & (img[:, :, 2] < 80)
    assert green.sum() > 20

    _press(v._recapture)
    assert not session.front.decoder.has_neutral
    with v.player.lock:
        v._update(session)
    assert v._marker_neutral.value.startswith("neutral: held still ")


def test_neutral_text_counts_still_frames_before_capture(viewer):
    session = _step_until(viewer, lambda s: s.front.decoder.still_count >= 3, "still frames")
    d = session.front.decoder
    assert not d.has_neutral
    assert format_neutral(d) == f"neutral: held still {d.still_count}/{d.config.still_frames}"
    assert viewer._marker_neutral.value == format_neutral(d)
    assert viewer._marker_status.value == "—"


def test_overlay_downscales_and_outlines_ambiguous_in_red():
    from types import SimpleNamespace

    img = np.full((480, 640, 3), 128, np.uint8)
    corners = np.array([[200.0, 150.0], [400.0, 150.0], [400.0, 350.0], [200.0, 350.0]])
    m = SimpleNamespace(corners_px=corners, ambiguous=True, rvec=np.zeros(3), tvec_m=np.zeros(3))
    out = marker_overlay(img, SimpleNamespace(markers=(m,)), None, 0.025)
    assert out.shape == (240, 320, 3)
    red = (out[:, :, 0] > 200) & (out[:, :, 1] < 80) & (out[:, :, 2] < 80)
    assert red.sum() > 50


def test_a_hand_session_has_no_marker_panel(all_commands_session: Path):
    import inputs

    def make() -> Session:
        return Session(SessionConfig(), driver=inputs.for_file(all_commands_session), name="h")

    v = Viewer(make, host="127.0.0.1", port=0, paused=True).start()
    try:
        assert not v._marker_gui
        assert not hasattr(v, "_marker_image")
    finally:
        v.stop()
