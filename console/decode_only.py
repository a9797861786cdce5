"""`contactless decode`: driver -> decoder -> debounced machine -> events, no robot.

A marker driver's frames go through the marker decoder (source "marker"), every other
driver's through the gesture decoder (source "gesture").

The events are those of the input side alone; a replay adds the releases the robot causes
(a command it cannot follow) and, at the end of a recording, the release of what is
still engaged (reason "end").
"""

from __future__ import annotations

from collections.abc import Iterator

from console.decode.gestures import load_gesture_table
from console.decode.marker import MarkerConfig
from console.frontend import FrontEnd, MarkerFrontEnd
from console.machines import Event
from console.session import SessionConfig
from inputs.driver import Driver


def decode_events(
    driver: Driver, config: SessionConfig, marker_config: MarkerConfig | None = None
) -> Iterator[Event]:
    """Events in frame order; a timeout fires at its deadline, before the late frame.

    Args:
        driver: the input.
        config: debounce frames, timeout and the gesture table.
        marker_config: the marker decoder's configuration (default: the one `config`
            names), used when `driver` is a marker driver.
    """
    front: FrontEnd | MarkerFrontEnd
    if driver.kind == "marker":
        front = MarkerFrontEnd(
            marker_config or config.marker_config(), config.required_frames, config.timeout_s
        )
    else:
        front = FrontEnd(
            load_gesture_table(config.gestures_path), config.required_frames, config.timeout_s
        )
    with driver:
        for frame in driver.frames():
            t_s = front.clock(frame)
            if front.timeout_before(t_s) is not None:
                yield from front.release_on_timeout(t_s)
            yield from front.feed(frame)[1]
