"""`contactless decode`: driver -> decoder -> debounced machine -> events, no robot.

Hand frames go through the gesture decoder (source "gesture"), marker frames through the
marker decoder (source "marker"); a two-stage session's streams are decoded side by side
on their shared clock (which input would move the robot depends on the robot, so decode
reports both).

The events are those of the input side alone; a replay adds the releases the robot causes
(a command it cannot follow) and, at the end of a recording, the release of what is
still engaged (reason "end").
"""

from __future__ import annotations

from collections.abc import Iterator

from console.decode.gestures import load_gesture_table
from console.decode.marker import MarkerConfig
from console.frontend import FrameClock, FrontEnd, MarkerFrontEnd
from console.machines import Event
from console.session import SessionConfig, driver_streams
from inputs.driver import Driver
from inputs.frames import Frame, HandFrame, MarkerFrame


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
    clock = FrameClock()
    fronts: dict[str, FrontEnd | MarkerFrontEnd] = {}
    for stream in driver_streams(driver):
        if stream == "marker":
            fronts[stream] = MarkerFrontEnd(
                marker_config or config.marker_config(),
                config.required_frames,
                config.timeout_s,
                clock,
            )
        else:
            fronts[stream] = FrontEnd(
                load_gesture_table(config.gestures_path),
                config.required_frames,
                config.timeout_s,
                clock,
            )
    only = next(iter(fronts.values())) if len(fronts) == 1 else None
    with driver:
        for frame in driver.frames():
            t_s = clock.time_of(frame)
            for front in fronts.values():
                if front.timeout_before(t_s) is not None:
                    yield from front.release_on_timeout(t_s)
            front = only or fronts.get(_stream_of(frame), None)
            if front is not None:
                yield from front.feed(frame)[1]


def _stream_of(frame: Frame) -> str:
    if isinstance(frame, HandFrame):
        return "hands"
    if isinstance(frame, MarkerFrame):
        return "marker"
    return getattr(frame, "stream", "") or "hands"
