"""The viewer over a two-stage session: the marker panel as one of two inputs, the switch.

No browser: a paused viewer over a test-local driver that merges a recorded hand session
and a small rendered marker take in time order (as `inputs.streams.MergedDriver` does);
the test steps the session itself (under the player's lock) and reads the GUI handles on
the server. The browser's side of the switch is in test_viewer_browser.py.
"""

from __future__ import annotations

import heapq
import time
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest

from console.commands import Source
from console.handover import HandoverMode
from console.session import Session, SessionConfig
from console.viewer import (
    HANDOVER_CHOICES,
    MARKER_CANVAS_GREY,
    Viewer,
    format_marker_status,
    format_owner,
    marker_canvas,
    marker_view,
)
from inputs.driver import Driver
from inputs.frames import Frame, HandFrame, MarkerFrame
from inputs.marker.driver import DEFAULT_MARKER_LENGTH_M, MarkerDriver, MarkerSourceConfig
from tests.fakes.marker_takes import write_x_plus_take

TAKE_W_PX, TAKE_H_PX = 192, 144
TAKE_LENGTH_M = 0.04


class TwoStageDriver(Driver):
    """Hands and marker in time order, from sub-drivers (`drivers`), as a merged driver."""

    kind = "test-two-stage"

    def __init__(self, drivers: Sequence[Driver]) -> None:
        self.drivers = list(drivers)

    @property
    def streams(self) -> tuple[str, ...]:
        return ("hands", "marker")

    def open(self) -> None:
        for d in self.drivers:
            d.open()

    def close(self) -> None:
        for d in self.drivers:
            d.close()

    def frames(self) -> Iterator[Frame]:
        def ts(f: Frame) -> int:
            return f.timestamp_us if f.timestamp_us is not None else -1

        return heapq.merge(*(d.frames() for d in self.drivers), key=ts)


class CornersDriver(Driver):
    """A recorded marker stream: its frames (the corners and poses), no images."""

    kind = "test-marker-corners"

    def __init__(self, frames: Sequence[MarkerFrame], camera: Any, marker_length_m: float) -> None:
        self._frames = list(frames)
        self.camera = camera
        self.marker_length_m = marker_length_m

    @property
    def streams(self) -> tuple[str, ...]:
        return ("marker",)

    def frames(self) -> Iterator[Frame]:
        yield from self._frames


@pytest.fixture(scope="module")
def take(tmp_path_factory):
    """Held still (neutral), then 30 mm along camera x, at 192x144."""
    out = tmp_path_factory.mktemp("viewer_two_stage") / "take.mkv"
    return write_x_plus_take(out, [(1.0, "neutral"), (0.4, "x"), (0.6, "x")])


def _marker_driver(take: Any) -> MarkerDriver:
    return MarkerDriver(
        MarkerSourceConfig(str(take.images), camera_path=take.camera, marker_length_m=TAKE_LENGTH_M)
    )


@pytest.fixture(scope="module")
def recorded(take) -> tuple[list[MarkerFrame], Any]:
    """The take's frames and camera, as a recording of the corners would replay them."""
    with _marker_driver(take) as d:
        frames = [f for f in d.frames() if isinstance(f, MarkerFrame)]
        return frames, d.camera


def _hands(path: Path) -> Driver:
    import inputs

    return inputs.for_file(path)


@pytest.fixture
def start_viewer() -> Iterator[Callable[[Callable[[], Session]], Viewer]]:
    started: list[Viewer] = []

    def start(make: Callable[[], Session]) -> Viewer:
        v = Viewer(make, host="127.0.0.1", port=0, paused=True).start()
        started.append(v)
        return v

    try:
        yield start
    finally:
        for v in started:
            v.stop()


@pytest.fixture
def live(take, all_commands_session, start_viewer) -> Viewer:
    """Hands + a marker camera (images on the marker sub-driver)."""
    return start_viewer(
        lambda: Session(
            SessionConfig(),
            driver=TwoStageDriver([_hands(all_commands_session), _marker_driver(take)]),
            name="two-stage",
        )
    )


@pytest.fixture
def replayed(recorded, all_commands_session, start_viewer) -> Viewer:
    """Hands + a recorded marker stream without images."""
    frames, camera = recorded
    return start_viewer(
        lambda: Session(
            SessionConfig(),
            driver=TwoStageDriver(
                [_hands(all_commands_session), CornersDriver(frames, camera, TAKE_LENGTH_M)]
            ),
            name="two-stage-recorded",
        )
    )


def _step_until(v: Viewer, done: Callable[[Session], bool], what: str) -> Session:
    assert v.player is not None
    with v.player.lock:
        session = v.player.session
        while not done(session):
            assert session.step(), f"the session ended before {what}"
        v._update(session)
    return session


def _update(v: Viewer) -> Session:
    assert v.player is not None
    with v.player.lock:
        v._update(v.player.session)
        return v.player.session


def _press(handle: Any) -> None:
    """Run the callbacks the control registered, as a click from a browser would."""
    for cb in handle._impl.update_cb:
        cb(None)


def _marker_seen(s: Session) -> bool:
    decoder = s.channels[Source.MARKER].front.decoder
    return decoder.status is not None and decoder.status[0] == 1


def _green(img: np.ndarray) -> int:
    return int(((img[:, :, 1] > 200) & (img[:, :, 0] < 80) & (img[:, :, 2] < 80)).sum())


# -- finding the marker's images, camera and length -----------------------------------------


def test_marker_view_reads_a_plain_marker_driver() -> None:
    cam = object()
    d = SimpleNamespace(last_image=None, camera=cam, config=SimpleNamespace(marker_length_m=0.03))
    assert marker_view(d) == (d, cam, 0.03)


def test_marker_view_finds_the_sub_driver_with_images() -> None:
    cam = object()
    hands = SimpleNamespace(config=SimpleNamespace(path="h.jsonl"))
    marker = SimpleNamespace(
        last_image=None, camera=cam, config=SimpleNamespace(marker_length_m=0.04)
    )
    merged = SimpleNamespace(drivers=[hands, marker])
    view = marker_view(merged)
    assert view.images is marker and view.camera is cam and view.marker_length_m == 0.04
    # nested merges too
    assert marker_view(SimpleNamespace(drivers=[hands, merged])).images is marker


def test_marker_view_of_a_recording_without_images() -> None:
    cam = object()
    # on the merged driver itself ...
    view = marker_view(
        SimpleNamespace(drivers=[SimpleNamespace()], camera=cam, marker_length_m=0.02)
    )
    assert view == (None, cam, 0.02)
    # ... or on a sub-driver; a length not yet known (None before open) is skipped
    sub = SimpleNamespace(camera=cam, marker_length_m=0.03)
    unopened = SimpleNamespace(camera=None, marker_length_m=None)
    assert marker_view(SimpleNamespace(drivers=[unopened, sub])) == (None, cam, 0.03)
    assert marker_view(None) == (None, None, DEFAULT_MARKER_LENGTH_M)


def test_marker_canvas_has_the_cameras_size_else_the_frames() -> None:
    cam = SimpleNamespace(image_width=640, image_height=480)
    frame = SimpleNamespace(image_width_px=192, image_height_px=144)
    img = marker_canvas(cam, frame)
    assert img is not None and img.shape == (480, 640, 3) and img.dtype == np.uint8
    assert (img == MARKER_CANVAS_GREY).all()
    img = marker_canvas(None, frame)
    assert img is not None and img.shape == (144, 192, 3)
    assert marker_canvas(None, SimpleNamespace(image_width_px=0, image_height_px=0)) is None
    assert marker_canvas(None, None) is None


def test_owner_text() -> None:
    assert format_owner(Source.MARKER, 3.24, "T1") == "marker · 3.2 mm from T1"
    assert (
        format_owner("gesture", 120.0, "T2", pending=True)
        == "gesture · 120.0 mm from T2 (switch pending)"
    )


# -- the marker panel as one of two inputs -------------------------------------------------------


def test_marker_panel_reads_the_marker_channel_and_the_sub_drivers_image(live: Viewer) -> None:
    v = live
    assert v.player is not None
    assert v._marker_gui and v._handover_gui
    session = _step_until(v, _marker_seen, "an x+ status byte")
    assert session.two_stage and session.owner is Source.GESTURE  # far from the target
    marker = session.channels[Source.MARKER]
    assert v._marker_status.value == format_marker_status(marker.front.decoder.status)
    assert v._marker_status.value.startswith("x + · y 0 · z 0")

    # The image of the marker's own latest frame, from the marker sub-driver (paused: the
    # viewer's thread may send it too, at most 10 Hz; ask again past that).
    with v.player.lock:
        v._image_sent_s = -np.inf
        v._update(session)
        assert v._image_frame is marker.last_frame
        img = v._marker_image.image
    assert img.shape[:2] == (TAKE_H_PX, TAKE_W_PX)
    assert _green(img) > 20
    assert v._marker_image.label == "Camera"

    # The hands are drawn from the hands' own frame, though the latest frame is the marker's.
    assert session.last_frame is marker.last_frame
    gesture = session.channels[Source.GESTURE].last_frame
    assert isinstance(gesture, HandFrame)
    sides = {h.type for h in gesture.hands}
    assert sides, "the scripted session shows a hand"
    for side in sides:
        assert v._hands[side].visible

    # After a hand frame the merging driver has read the marker's next image already: the
    # marker's frame is not drawn on it.
    with v.player.lock:
        while session.last_frame is marker.last_frame:
            assert session.step()
        v._image_frame, v._image_sent_s = None, -np.inf
        v._update(session)
        assert v._image_frame is None

    _press(v._recapture)
    assert not marker.front.decoder.has_neutral
    _update(v)
    assert v._marker_neutral.value.startswith("neutral: held still ")


def test_without_images_the_marker_is_drawn_on_a_grey_canvas_throttled(replayed: Viewer) -> None:
    v = replayed
    assert v.player is not None
    assert v._marker_image.label == "Marker (no camera image)"
    session = _step_until(v, _marker_seen, "an x+ status byte")
    marker = session.channels[Source.MARKER]
    with v.player.lock:
        v._image_sent_s = -np.inf
        v._update(session)
        sent = v._image_frame
        assert sent is marker.last_frame
        img = v._marker_image.image
        # the canvas is the camera's size; the outline is green and the rest plain grey
        assert img.shape[:2] == (TAKE_H_PX, TAKE_W_PX)
        assert _green(img) > 20
        assert np.median(img) == MARKER_CANVAS_GREY

        # throttled like images: a new marker frame right after a send is not drawn ...
        v._image_sent_s = time.monotonic()
        first = marker.last_frame
        while marker.last_frame is first:
            assert session.step()
        v._update(session)
        assert v._image_frame is sent
        # ... but once the interval has passed
        v._image_sent_s = -np.inf
        v._update(session)
        assert v._image_frame is marker.last_frame


# -- the switch: who moves the needle ------------------------------------------------------------


def test_the_switch_hands_the_motion_to_the_marker(live: Viewer) -> None:
    v = live
    assert v._handover.options == HANDOVER_CHOICES
    session = _update(v)
    assert v._handover.value == "auto"
    far = f"gesture · {session.distance_mm():.1f} mm from {session.target.name}"
    assert v._owner.value == far
    assert v._engaged.label == "Engaged command (gesture)"
    assert v._building.label == "Building up (gesture)"

    v._handover.value = "marker"  # runs the callback, as a choice in a browser does
    assert session.handover_mode is HandoverMode.MARKER
    # nothing was engaged and nothing moving: at once
    assert session.owner is Source.MARKER
    assert session.stats.handovers[-1].why == "switch"
    _update(v)
    assert v._owner.value.startswith("marker · ")
    assert not v._owner.value.endswith("(switch pending)")
    assert v._engaged.label == "Engaged command (marker)"

    # a browser can send anything: ignored
    v._handover._impl.value = "sideways"
    _press(v._handover)
    assert session.handover_mode is HandoverMode.MARKER


def test_a_switch_waits_while_the_gestures_ramp_runs_down(live: Viewer) -> None:
    v = live
    session = _step_until(v, lambda s: s.engaged is not None, "a gesture to engage")
    assert session.owner is Source.GESTURE
    v._handover.value = "marker"
    assert session.handover_mode is HandoverMode.MARKER
    assert session.owner is Source.GESTURE  # released, its ramp still running down
    _update(v)
    assert v._owner.value.startswith("gesture · ")
    assert v._owner.value.endswith(" (switch pending)")
    _step_until(v, lambda s: s.owner is Source.MARKER, "the hand-over")
    assert v._owner.value.startswith("marker · ")
    assert "pending" not in v._owner.value


def test_the_switch_survives_a_restart(live: Viewer) -> None:
    v = live
    assert v.player is not None
    v._handover.value = "gesture"
    assert v.player.session.handover_mode is HandoverMode.GESTURE
    old = v.player.session
    v.player.restart()
    session = _update(v)
    assert session is not old
    # Restarting is not a change of mind: the operator's choice stays, and the GUI shows it.
    assert session.handover_mode is HandoverMode.GESTURE
    assert v._handover.value == "gesture"


def test_single_input_sessions_have_no_switch(take, all_commands_session, start_viewer) -> None:
    hands = start_viewer(
        lambda: Session(SessionConfig(), driver=_hands(all_commands_session), name="h")
    )
    assert not hands._handover_gui and not hasattr(hands, "_handover")
    assert not hands._marker_gui
    _update(hands)
    assert hands._engaged.label == "Engaged command"

    marker = start_viewer(lambda: Session(SessionConfig(), driver=_marker_driver(take), name="m"))
    assert marker._marker_gui and not marker._handover_gui
    _update(marker)
    assert marker._engaged.label == "Engaged command"
