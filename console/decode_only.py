"""`contactless decode`: driver -> gesture decoder -> debounced machine -> events, no robot.

The events are those of the input side alone; a replay adds the releases the robot causes
(a command it cannot follow) and, at the end of a recording, the release of what is
still engaged (reason "end").
"""

from __future__ import annotations

from collections.abc import Iterator

from console.decode.gestures import load_gesture_table
from console.frontend import FrontEnd
from console.machines import Event
from console.session import SessionConfig
from inputs.driver import Driver


def decode_events(driver: Driver, config: SessionConfig) -> Iterator[Event]:
    """Events in frame order; a timeout fires at its deadline, before the late frame."""
    front = FrontEnd(
        load_gesture_table(config.gestures_path), config.required_frames, config.timeout_s
    )
    with driver:
        for frame in driver.frames():
            t_s = front.clock(frame)
            if front.timeout_before(t_s) is not None:
                yield from front.release_on_timeout(t_s)
            yield from front.feed(frame)[1]
