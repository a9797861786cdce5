"""Replay pacing against a simulated clock: no sleeps, no wall time."""

from __future__ import annotations

import re
from dataclasses import dataclass, field

import pytest

from console.clock import SimClock
from console.errors import ConsoleError
from console.player import MAX_CATCHUP_S, SPEED_MAX, SPEED_MIN, Player

FRAME_DT_S = 1.0 / 60.0


@dataclass
class _Stats:
    frames: int = 0


@dataclass
class _Target:
    name: str


class PacedSession:
    """The part of `console.session.Session` the player uses: frames at 60 Hz."""

    def __init__(self, n_frames: int = 600) -> None:
        self.n_frames = n_frames
        self.t_s = 0.0
        self.ended = False
        self.estopped = False
        self.stats = _Stats()
        self.target = _Target("T1")
        self.driver = None
        self.finished = 0

    def step(self) -> bool:
        if self.stats.frames >= self.n_frames:
            self.ended = True
            return False
        self.t_s = self.stats.frames * FRAME_DT_S
        self.stats.frames += 1
        return True

    def finish(self) -> dict:
        self.finished += 1
        return {}

    def emergency_stop(self) -> None:
        self.estopped = True

    def clear_emergency_stop(self) -> None:
        self.estopped = False

    def set_target(self, name: str) -> None:
        self.target = _Target(name)


@dataclass
class Factory:
    n_frames: int = 600
    made: list[PacedSession] = field(default_factory=list)

    def __call__(self) -> PacedSession:
        s = PacedSession(self.n_frames)
        self.made.append(s)
        return s


def _player(**kw) -> tuple[Player, SimClock, Factory]:
    clock = SimClock(100.0)
    factory = Factory(kw.pop("n_frames", 600))
    return Player(factory, clock=clock, **kw), clock, factory  # type: ignore[arg-type]


def test_due_frames_are_processed_and_no_more_than_one_ahead() -> None:
    player, clock, _ = _player()
    assert player.tick() == 1  # the frame at t = 0 is due at once
    clock.advance(0.11)
    player.tick()
    s = player.session
    assert 0.11 <= s.t_s < 0.11 + FRAME_DT_S
    assert s.stats.frames == 8  # frames at 0, 1/60, ..., 7/60 (the first one past 0.11 s)


def test_pause_stops_progress_and_play_resumes_where_it_was() -> None:
    player, clock, _ = _player()
    clock.advance(0.2)
    player.tick()
    player.pause()
    assert not player.is_playing
    frames = player.session.stats.frames
    clock.advance(5.0)
    assert player.tick() == 0
    assert player.session.stats.frames == frames
    player.play()
    clock.advance(0.1)
    player.tick()
    assert player.session.t_s == pytest.approx(0.3, abs=FRAME_DT_S + 1e-9)


def test_starting_paused_processes_nothing() -> None:
    player, clock, _ = _player(paused=True)
    clock.advance(1.0)
    assert player.tick() == 0
    assert player.session.stats.frames == 0


def test_speed_two_doubles_progress() -> None:
    slow, c1, _ = _player()
    fast, c2, _ = _player(speed=2.0)
    for _ in range(10):
        c1.advance(0.05)
        c2.advance(0.05)
        slow.tick()
        fast.tick()
    assert slow.session.t_s == pytest.approx(0.5, abs=FRAME_DT_S + 1e-9)
    assert fast.session.t_s == pytest.approx(1.0, abs=FRAME_DT_S + 1e-9)


def test_set_speed_keeps_what_was_played() -> None:
    player, clock, _ = _player()
    for _ in range(10):
        clock.advance(0.05)
        player.tick()
    player.set_speed(4.0)
    for _ in range(2):
        clock.advance(0.05)
        player.tick()
    assert player.speed == 4.0
    assert player.session.t_s == pytest.approx(0.9, abs=FRAME_DT_S + 1e-9)


@pytest.mark.parametrize("bad", [0.0, -1.0, 0.05, 20.0, float("nan"), float("inf")])
def test_speed_outside_the_range_is_refused_naming_the_range(bad: float) -> None:
    expected = f"speed must be between {SPEED_MIN:g} and {SPEED_MAX:g}, not {bad:g}"
    with pytest.raises(ConsoleError, match=re.escape(expected)):
        _player(speed=bad)
    player, _, _ = _player()
    with pytest.raises(ConsoleError, match=re.escape(expected)):
        player.set_speed(bad)
    assert player.speed == 1.0  # a refused speed changes nothing


def test_speed_message_reads_as_documented() -> None:
    with pytest.raises(ConsoleError, match=r"^speed must be between 0\.1 and 10, not 20$"):
        _player(speed=20)


@pytest.mark.parametrize("edge", [SPEED_MIN, SPEED_MAX])
def test_the_ends_of_the_speed_range_are_accepted(edge: float) -> None:
    player, _, _ = _player(speed=edge)
    assert player.speed == edge
    player.set_speed(1.0)
    player.set_speed(edge)
    assert player.speed == edge


def test_restart_starts_a_fresh_session_from_zero() -> None:
    player, clock, factory = _player()
    clock.advance(1.0)
    player.tick()
    first = player.session
    player.set_target("T3")
    player.restart()
    assert player.session is not first
    assert len(factory.made) == 2
    assert player.session.t_s == 0.0 and player.session.stats.frames == 0
    assert player.session.target.name == "T3"  # the operator's choice survives
    assert player.generation == 1
    clock.advance(0.1)
    player.tick()
    assert player.session.t_s == pytest.approx(0.1, abs=FRAME_DT_S + 1e-9)


def test_restart_keeps_a_latched_emergency_stop() -> None:
    player, _, _ = _player()
    player.emergency_stop()
    player.restart()
    assert player.session.estopped
    player.clear_emergency_stop()
    assert not player.session.estopped
    player.restart()
    assert not player.session.estopped


def test_a_slow_machine_lags_instead_of_freezing() -> None:
    player, clock, _ = _player(n_frames=10_000)
    clock.advance(10.0)  # the viewer thread stalled for 10 s
    player.tick()
    t_after_stall = player.session.t_s
    assert t_after_stall <= MAX_CATCHUP_S + FRAME_DT_S + 1e-9
    clock.advance(0.1)
    player.tick()
    # Playback goes on from where the session got to, not from the wall.
    assert player.session.t_s == pytest.approx(t_after_stall + 0.1, abs=FRAME_DT_S + 1e-9)


def test_the_end_pauses_and_play_then_restarts() -> None:
    player, clock, factory = _player(n_frames=30)
    for _ in range(10):
        clock.advance(0.1)
        player.tick()
    assert player.session.ended and not player.is_playing
    assert player.session.finished == 1  # the end released and settled, once
    player.play()
    assert player.is_playing and len(factory.made) == 2 and player.session.t_s == 0.0


def test_toggle() -> None:
    player, _, _ = _player(paused=True)
    assert player.toggle() is True
    assert player.toggle() is False
