"""YAML with line numbers, and the plan's schema and meaning checks."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from sim.errors import ConfigError
from sim.metrics import axis_error_deg, tip_error_mm
from sim.plan import default_plan, load_plan
from sim.yamlio import YamlDoc, load_yaml

GOOD = """\
name: test
phantom:
  shape: box
  size_m: [0.1, 0.1, 0.05]
  T_base_phantom:
    translation_m: [0.5, 0.0, 0.1]
    rpy_deg: [0, 0, 90]
targets:
  - name: A
    entry_m: [0.0, 0.0, 0.05]
    target_m: [0.0, 0.0, 0.0]
  - name: B
    entry_m: [0.02, 0.0, 0.05]
    target_m: [0.03, 0.0, 0.0]
"""


def write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "plan.yaml"
    p.write_text(text)
    return p


def test_load_yaml_records_lines(tmp_path) -> None:
    data, lines = load_yaml(write(tmp_path, GOOD))
    assert data["targets"][1]["name"] == "B"
    assert lines[("targets", 1, "target_m")] == 14
    assert lines[("phantom", "T_base_phantom", "rpy_deg")] == 7


def test_good_plan_and_transforms(tmp_path) -> None:
    plan = load_plan(write(tmp_path, GOOD))
    b = plan.target("B")
    # yaw 90: phantom x -> base y
    np.testing.assert_allclose(b.target_base_m, [0.5, 0.03, 0.1], atol=1e-12)
    np.testing.assert_allclose(b.entry_base_m, [0.5, 0.02, 0.15], atol=1e-12)
    d = b.direction_base
    assert math.isclose(float(np.linalg.norm(d)), 1.0)
    assert tip_error_mm(b.target_base_m + [0.001, 0, 0], b) == pytest.approx(1.0)
    assert axis_error_deg(d, b) == pytest.approx(0.0, abs=1e-6)
    assert axis_error_deg(-d, b) == pytest.approx(180.0)
    with pytest.raises(ConfigError, match="available targets: A, B"):
        plan.target("C")


@pytest.mark.parametrize(
    ("old", "new", "line", "field", "words"),
    [
        ("    entry_m: [0.02, 0.0, 0.05]\n", "", 12, "targets[1].entry_m", "missing key 'entry_m'"),
        ("  - name: B\n", "  - nome: B\n", 12, "targets[1].nome", "valid keys: 'name', 'entry_m'"),
        (
            "target_m: [0.03, 0.0, 0.0]",
            "target_m: [.nan, 0.0, 0.0]",
            14,
            "targets[1].target_m[0]",
            "finite",
        ),
        (
            "target_m: [0.03, 0.0, 0.0]",
            "target_m: [0.03, 0.0]",
            14,
            "targets[1].target_m",
            "expected 3 numbers",
        ),
        ("  - name: B\n", "  - name: A\n", 12, "targets[1].name", "duplicate target name 'A'"),
        (
            "target_m: [0.03, 0.0, 0.0]",
            "target_m: [0.02, 0.0, 0.05]",
            14,
            "targets[1].target_m",
            "coincides",
        ),
        ("shape: box", "shape: sphere", 3, "phantom.shape", "'ellipsoid', 'box'"),
        (
            "rpy_deg: [0, 0, 90]",
            "rotation: [[1, 0, 0], [0, 1, 0], [0, 0, -1]]",
            7,
            "phantom.T_base_phantom.rotation",
            "proper rotation",
        ),
        (
            "name: test\n",
            "name: test\ncolour: red\n",
            2,
            "colour",
            "valid keys: 'name', 'phantom', 'targets'",
        ),
    ],
)
def test_plan_errors_name_file_line_field(tmp_path, old, new, line, field, words) -> None:
    assert old in GOOD
    path = write(tmp_path, GOOD.replace(old, new, 1))
    with pytest.raises(ConfigError) as info:
        load_plan(path)
    err = info.value
    assert err.path == str(path)
    assert err.line == line, str(err)
    assert err.field == field, str(err)
    assert words in str(err)
    assert f"{path}:{line}: field '{field}'" in str(err)


def test_bad_yaml_syntax_gives_the_line(tmp_path) -> None:
    path = write(
        tmp_path, GOOD.replace("    entry_m: [0.02, 0.0, 0.05]", "    entry_m: [0.02, 0.0, 0.05")
    )
    with pytest.raises(ConfigError, match="malformed YAML") as info:
        load_plan(path)
    assert info.value.path == str(path)
    assert info.value.line is not None and 13 <= info.value.line <= 15


def test_duplicate_yaml_key_is_an_error() -> None:
    with pytest.raises(ConfigError, match="duplicate key 'a'") as info:
        YamlDoc.from_text("a: 1\nb: 2\na: 3\n", "x.yaml")
    assert info.value.line == 3


def test_missing_file(tmp_path) -> None:
    with pytest.raises(ConfigError, match="cannot read"):
        load_plan(tmp_path / "nope.yaml")


def test_default_plan_is_reachable_and_well_spread() -> None:
    plan = default_plan()
    assert 3 <= len(plan.targets) <= 4
    pts = [t.target_base_m for t in plan.targets]
    for i in range(len(pts)):
        for j in range(i + 1, len(pts)):
            assert 0.03 <= np.linalg.norm(pts[i] - pts[j]) <= 0.10
    for t in plan.targets:
        tilt = math.degrees(math.acos(-t.direction_base[2]))
        assert 0.0 <= tilt <= 15.0
        # below the home tip, in front of the robot, flange well inside its reach
        assert 0.40 <= t.target_base_m[0] <= 0.60 and t.entry_base_m[2] < 0.39
