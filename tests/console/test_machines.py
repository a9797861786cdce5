"""Exact debounce semantics of the command state machine (paper 2.5.2)."""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from console.commands import Command, EventKind, Reason, Source
from console.machines import DebouncedMachine

F, B = Command.FORWARD, Command.BACKWARD
DT = 1 / 60


def machine(n: int = 30, timeout_s: float = 0.25) -> DebouncedMachine:
    return DebouncedMachine(list(Command), Source.GESTURE, n, timeout_s)


def feed(m: DebouncedMachine, commands, start: int = 0):
    events = []
    for i, c in enumerate(commands, start):
        reason = Reason.MATCH if c is not None else Reason.NO_MATCH
        events += m.update(c, reason, i, i * DT)
    return events


def test_29_frames_do_not_engage_and_the_30th_does():
    m = machine()
    assert feed(m, [F] * 29) == []
    assert m.engaged is None
    assert m.progress.command == F and m.progress.count == 29
    ev = feed(m, [F], start=29)
    assert [(e.kind, e.command, e.frame_id) for e in ev] == [(EventKind.ENGAGE, F, 29)]
    assert m.engaged == F


def test_one_mismatched_frame_resets_the_count():
    m = machine()
    feed(m, [F] * 29 + [None] + [F] * 29)
    assert m.engaged is None
    assert m.progress.count == 29
    ev = feed(m, [F], start=59)
    assert len(ev) == 1 and ev[0].kind == EventKind.ENGAGE


def test_another_command_resets_the_count():
    m = machine()
    feed(m, [F] * 20 + [B] * 29)
    assert m.engaged is None
    assert m.counters[F] == 0 and m.counters[B] == 29


def test_release_on_the_first_mismatch():
    m = machine()
    feed(m, [F] * 40)
    ev = m.update(None, Reason.NO_MATCH, 40, 40 * DT)
    assert [(e.kind, e.command, e.reason) for e in ev] == [(EventKind.RELEASE, F, Reason.NO_MATCH)]
    assert m.engaged is None


def test_a_different_command_releases_at_once_then_builds_up():
    m = machine()
    feed(m, [F] * 30)
    ev = m.update(B, Reason.MATCH, 30, 30 * DT)
    assert [(e.kind, e.command) for e in ev] == [(EventKind.RELEASE, F)]
    ev = feed(m, [B] * 29, start=31)
    assert [(e.kind, e.command, e.frame_id) for e in ev] == [(EventKind.ENGAGE, B, 59)]


def test_hand_loss_releases_with_its_reason():
    m = machine()
    feed(m, [F] * 30)
    ev = m.update(None, Reason.HAND_LOST, 30, 0.5)
    assert ev[0].reason == Reason.HAND_LOST and m.engaged is None


def test_timeout_releases_at_the_deadline():
    m = machine(timeout_s=0.25)
    feed(m, [F] * 30)
    last_t = 29 * DT
    assert m.check_timeout(last_t + 0.25) == []
    ev = m.check_timeout(last_t + 0.3)
    assert len(ev) == 1 and ev[0].reason == Reason.TIMEOUT
    assert ev[0].t_s == pytest.approx(last_t + 0.25)
    assert m.engaged is None and m.counters[F] == 0


def test_emergency_stop_releases_and_clears_counters():
    m = machine()
    feed(m, [F] * 35)
    ev = m.emergency_stop(1.0)
    assert ev[0].reason == Reason.ESTOP and m.engaged is None
    assert all(v == 0 for v in m.counters.values())


def test_force_release_inhibits_until_the_gesture_changes():
    m = machine()
    feed(m, [F] * 30)
    ev = m.force_release(Reason.NOT_REACHABLE, 0.5)
    assert ev[0].reason == Reason.NOT_REACHABLE
    # Holding the same gesture does not re-engage it...
    assert feed(m, [F] * 60, start=30) == []
    # ...letting go once, then 30 frames, does.
    ev = feed(m, [None] + [F] * 30, start=90)
    assert [e.kind for e in ev] == [EventKind.ENGAGE]


def test_progress_reports_the_building_command():
    m = machine(n=10)
    feed(m, [B] * 4)
    p = m.progress
    assert (p.command, p.count, p.required) == (B, 4, 10)
    assert p.fraction == pytest.approx(0.4)


@given(st.lists(st.sampled_from([F, B, None]), max_size=300), st.integers(1, 40))
def test_engage_exactly_when_n_consecutive_matches(seq, n):
    """Law: a command is engaged iff the last n frames (at least) all matched it."""
    m = machine(n=n)
    run_cmd, run_len = None, 0
    for i, c in enumerate(seq):
        events = m.update(c, Reason.MATCH if c else Reason.NO_MATCH, i, i * DT)
        run_len = run_len + 1 if (c is not None and c == run_cmd) else (1 if c else 0)
        run_cmd = c
        expected = c if (c is not None and run_len >= n) else None
        assert m.engaged == expected
        engages = [e for e in events if e.kind == EventKind.ENGAGE]
        assert len(engages) == (1 if (c is not None and run_len == n) else 0)
