"""The transfer task file and the kinematic left instrument."""

from __future__ import annotations

import numpy as np
import pytest

from sim.errors import ConfigError, SimError
from sim.instrument import InstrumentConfig, KinematicInstrument
from sim.task import HANDOVER, default_task, load_task


def test_the_shipped_ring_transfer_has_six_critical_areas_and_ends_at_f():
    t = default_task()
    assert list(t.critical_areas_m) == ["A", "B", "C", "D", "E", "F"]
    assert [s.arm for s in t.steps[:6]] == ["right"] * 6 and t.steps[-1].to == "F"
    assert any(s.to == HANDOVER and s.action == "transfer" for s in t.steps)
    # Pegs 10-14 cm apart: about 1.2 m of straight slave path in one trial.
    assert t.nearest_area_mm(t.critical_areas_m["B"]) == 0.0
    assert 50.0 < t.nearest_area_mm(t.handover_m) < 100.0


@pytest.mark.parametrize(
    ("edit", "key"),
    [
        (("tolerance_m: 0.002", "tolerance_m: -1"), "tolerance_m"),
        (("{arm: right, to: A, action: grasp}", "{arm: right, to: Z, action: grasp}"), "to"),
        (("{arm: right, to: A, action: grasp}", "{arm: middle, to: A, action: grasp}"), "arm"),
        (("  A: [0.42, -0.14, 0.24]", "  A: [0.42, -0.14]"), "A"),
    ],
)
def test_a_bad_task_file_names_file_line_and_key(tmp_path, edit, key):
    from sim.task import DEFAULT_TASK_PATH

    text = DEFAULT_TASK_PATH.read_text()
    assert edit[0] in text
    line = text[: text.index(edit[0])].count("\n") + 1
    p = tmp_path / "task.yaml"
    p.write_text(text.replace(edit[0], edit[1], 1))
    with pytest.raises(ConfigError) as e:
        load_task(p)
    assert str(p) in str(e.value) and key in str(e.value)
    assert f":{line}" in str(e.value)


def test_the_instrument_follows_within_its_speed_and_accel_limits_and_its_box():
    c = InstrumentConfig(max_speed_m_s=0.2, max_accel_m_s2=2.0)
    tool = KinematicInstrument((0.4, 0.0, 0.3), c)
    tool.command((0.6, 0.0, 0.3))
    speeds = []
    for k in range(1, 301):
        prev = tool.tip_pos_m.copy()
        tool.step_to(k * 0.01)
        speeds.append(float(np.linalg.norm(tool.tip_pos_m - prev)) / 0.01)
    assert max(speeds) <= 0.2 + 1e-9
    assert max(np.diff([0.0, *speeds])) <= 2.0 * 0.01 + 1e-9
    assert np.allclose(tool.tip_pos_m, (0.6, 0.0, 0.3), atol=1e-4)
    assert tool.path_m == pytest.approx(0.2, abs=1e-3)
    tool.command((5.0, 0.0, 0.3))  # outside the box: held at its wall
    tool.step_to(10.0)
    assert tool.tip_pos_m[0] == pytest.approx(c.workspace_max_m[0])
    with pytest.raises(SimError):
        tool.command((float("nan"), 0.0, 0.0))
