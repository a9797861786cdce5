"""Replay pacing: run a recorded session at its own timing times a speed factor.

The session itself runs as fast as it is stepped (its time is the frames' own); the
player decides when to step it, against an injected clock, so the viewer can show a
replay in real time, slower or faster, paused, or restarted from the beginning.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import TYPE_CHECKING

from console.clock import Clock, WallClock
from console.errors import ConsoleError

if TYPE_CHECKING:
    from console.session import Session

SessionFactory = Callable[[], "Session"]

# A slow machine lags rather than freezes: one tick never catches up more than this much
# simulated time, and the playback clock is moved back to where the session got to.
MAX_CATCHUP_S = 0.25
# Frames without timestamps do not advance time; bound the work of one tick anyway.
MAX_FRAMES_PER_TICK = 600

# The replay speed factors accepted (also the viewer's slider range).
SPEED_MIN = 0.1
SPEED_MAX = 10.0


def _check_speed(speed: float) -> float:
    speed = float(speed)
    # Written so that NaN fails too.
    if not (SPEED_MIN <= speed <= SPEED_MAX):
        raise ConsoleError(f"speed must be between {SPEED_MIN:g} and {SPEED_MAX:g}, not {speed:g}")
    return speed


class Player:
    """Paces a session at recorded timing x speed against a clock.

    All methods may be called from any thread (viser runs GUI callbacks on a pool);
    one lock guards the session. `tick` takes the lock once per frame, so an emergency
    stop waits for at most one frame's processing, never for a whole tick.

    Args:
        session_factory: makes a fresh session (called now and on every restart).
        speed: playback speed factor (1 = recorded timing), `SPEED_MIN` to `SPEED_MAX`.
        paused: start paused.
        clock: time source (default: the wall); a `SimClock` in tests.

    Raises:
        ConsoleError: if `speed` is outside `SPEED_MIN` to `SPEED_MAX`.
    """

    def __init__(
        self,
        session_factory: SessionFactory,
        speed: float = 1.0,
        paused: bool = False,
        clock: Clock | None = None,
    ) -> None:
        self._factory = session_factory
        self._speed = _check_speed(speed)
        self._clock: Clock = clock or WallClock()
        self.lock = threading.RLock()
        self._session = session_factory()
        self._generation = 0
        self._playing = False
        # Playback time [s, session time] = anchor_t_s + (now - anchor_now_s) * speed.
        self._anchor_t_s = 0.0
        self._anchor_now_s = self._clock.now_s()
        if not paused:
            self.play()

    # -- what the viewer reads ------------------------------------------------------------

    @property
    def session(self) -> Session:
        """The current session (a new object after each `restart`)."""
        return self._session

    @property
    def generation(self) -> int:
        """Counts restarts, so observers know when to drop what they drew."""
        return self._generation

    @property
    def is_playing(self) -> bool:
        """True while frames are being replayed (False when paused or at the end)."""
        return self._playing

    @property
    def speed(self) -> float:
        return self._speed

    @property
    def clock(self) -> Clock:
        return self._clock

    def playback_t_s(self, now_s: float | None = None) -> float:
        """The session time [s] the replay should have reached at `now_s`."""
        now = self._clock.now_s() if now_s is None else now_s
        with self.lock:
            if not self._playing:
                return self._anchor_t_s
            return self._anchor_t_s + max(0.0, now - self._anchor_now_s) * self._speed

    # -- controls ---------------------------------------------------------------------------

    def _reanchor(self, t_s: float, now_s: float) -> None:
        self._anchor_t_s = t_s
        self._anchor_now_s = now_s

    def play(self) -> None:
        """Resume from where the session is; at the end of the recording, restart first."""
        with self.lock:
            if self._playing:
                return
            if self._session.ended:
                self._restart_locked()
            self._reanchor(self._session.t_s, self._clock.now_s())
            self._playing = True

    def pause(self) -> None:
        with self.lock:
            if not self._playing:
                return
            self._reanchor(self._session.t_s, self._clock.now_s())
            self._playing = False

    def toggle(self) -> bool:
        """Play if paused, pause if playing; returns `is_playing` afterwards."""
        with self.lock:
            if self._playing:
                self.pause()
            else:
                self.play()
            return self._playing

    def set_speed(self, speed: float) -> None:
        """Change the speed factor from now on (what has been played stays).

        Raises:
            ConsoleError: if `speed` is outside `SPEED_MIN` to `SPEED_MAX`.
        """
        speed = _check_speed(speed)
        with self.lock:
            now = self._clock.now_s()
            self._reanchor(self.playback_t_s(now), now)
            self._speed = speed

    def _restart_locked(self) -> None:
        old = self._session
        new = self._factory()
        # Restarting is not clearing: a latched emergency stop stays latched until the
        # operator clears it explicitly.
        if old.estopped:
            new.emergency_stop()
        if new.target.name != old.target.name:
            new.set_target(old.target.name)
        # Nor is it a change of mind: the operator's switch (auto, gesture, marker) stays.
        mode = getattr(old, "handover_mode", None)
        if mode is not None and getattr(new, "handover_mode", mode) != mode:
            new.set_handover_mode(mode)
        self._close_driver(old)
        self._session = new
        self._generation += 1
        self._reanchor(0.0, self._clock.now_s())

    def restart(self) -> None:
        """Replace the session by a fresh one from the factory, at t = 0.

        Keeps playing if it was playing; keeps the chosen target and a latched e-stop.
        """
        with self.lock:
            self._restart_locked()

    def set_target(self, name: str) -> None:
        """Measure against another plan target (raises the plan's error for a bad name)."""
        with self.lock:
            self._session.set_target(name)

    def emergency_stop(self) -> None:
        """Halt the robot now (latched until `clear_emergency_stop`)."""
        with self.lock:
            self._session.emergency_stop()

    def clear_emergency_stop(self) -> None:
        with self.lock:
            self._session.clear_emergency_stop()

    def close(self) -> None:
        """Release the session's input."""
        with self.lock:
            self._playing = False
            self._close_driver(self._session)

    @staticmethod
    def _close_driver(session: Session) -> None:
        driver = getattr(session, "driver", None)
        if driver is not None:
            driver.close()

    # -- pacing -----------------------------------------------------------------------------

    def tick(self, now_s: float | None = None) -> int:
        """Process the frames due by `now_s` (default: the clock's time).

        Steps the session until its time reaches the playback time, at most
        `MAX_CATCHUP_S` of simulated time (and `MAX_FRAMES_PER_TICK` frames) per call;
        when that bound cuts a tick short, the playback clock is moved back to the
        session's time, so the replay lags on a slow machine instead of freezing.
        The last frame processed may be the first one just past the playback time.

        Returns:
            The number of frames processed.
        """
        now = self._clock.now_s() if now_s is None else now_s
        with self.lock:
            if not self._playing:
                return 0
            session = self._session
            goal_t_s = self.playback_t_s(now)
            limit_t_s = session.t_s + MAX_CATCHUP_S
        n = 0
        while True:
            with self.lock:
                # A restart, pause or end from another thread ends this tick.
                if not self._playing or self._session is not session:
                    return n
                if session.t_s >= goal_t_s and session.stats.frames > 0:
                    return n
                if session.t_s >= limit_t_s or n >= MAX_FRAMES_PER_TICK:
                    self._reanchor(session.t_s, now)
                    return n
                if not session.step():
                    # the end of the recording: release, let the robot come to rest
                    session.finish()
                    self._reanchor(session.t_s, now)
                    self._playing = False
                    return n
                n += 1
