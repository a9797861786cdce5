"""The one registry: kinds, specs, overrides, lifecycle; with a fake driver registered like a real one."""

from __future__ import annotations

import pytest

import inputs
from console.session import Session, SessionConfig
from inputs.hands.synth import SynthConfig, synthesize
from tests.fakes import fake_hands


def test_a_registered_fake_is_listed_and_built_from_its_spec():
    assert "fake-hands" in inputs.kinds() and "hands" in inputs.kinds()
    d = inputs.create("fake-hands:abc")
    assert isinstance(d, fake_hands.FakeHandDriver) and d.config.name == "abc"


def test_overrides_set_config_fields():
    d = inputs.create("fake-hands:abc", repeat=3)
    assert d.config.repeat == 3


def test_unknown_kind_lists_the_available_ones():
    with pytest.raises(inputs.UnknownInputKind, match="fake-hands.*hands|hands.*fake-hands"):
        inputs.create("webcam:0")


def test_missing_argument_says_how_to_give_it():
    with pytest.raises(inputs.InputError, match="fake-hands:NAME"):
        inputs.create("fake-hands")


def test_a_session_runs_over_any_registered_driver_and_closes_it():
    from console.decode.gestures import load_gesture_table
    from console.operator import LEFT_PALM_MM, RIGHT_PALM_MM, pose_for_rule

    table = load_gesture_table()
    left = pose_for_rule(table.enabling, LEFT_PALM_MM)
    right = pose_for_rule(next(iter(table.commands.values())), RIGHT_PALM_MM)
    fake_hands.FRAMES["forward"] = list(synthesize([(1.0, left, right)], SynthConfig(seed=1)))
    driver = inputs.create("fake-hands:forward")
    s = Session(SessionConfig(), driver=driver).run()
    assert [e["event"] for e in s["events"]] == ["engage", "release"]
    assert s["events"][0]["frame_id"] == 29
    assert driver.opened >= 1 and driver.closed >= 1
