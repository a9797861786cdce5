"""Decoding without the robot: driver -> gesture decoder -> debounced machine -> events."""

from __future__ import annotations

from collections.abc import Iterator

from console.commands import Source
from console.decode.gestures import GestureDecoder, load_gesture_table
from console.machines import DebouncedMachine, Event
from console.session import SessionConfig
from inputs.driver import Driver


def decode_events(driver: Driver, config: SessionConfig) -> Iterator[Event]:
    """Events in frame order; timeouts fire at their deadline, before the late frame."""
    table = load_gesture_table(config.gestures_path)
    decoder = GestureDecoder(table)
    machine = DebouncedMachine(
        table.commands, Source.GESTURE, config.required_frames, config.timeout_s
    )
    t0_us: int | None = None
    t_s = 0.0
    with driver:
        for frame in driver.frames():
            if frame.timestamp_us is not None:
                if t0_us is None:
                    t0_us = frame.timestamp_us
                t_s = max(t_s, (frame.timestamp_us - t0_us) * 1e-6)
            yield from machine.check_timeout(t_s)
            cand = decoder.decode(frame)
            frame_id = frame.frame_id if frame.frame_id is not None else -1
            yield from machine.update(cand.command, cand.reason, frame_id, t_s)
