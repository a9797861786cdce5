"""Master-tool sessions: incremental mapping, clutch, bad samples, the trial's figures."""

from __future__ import annotations

import json

import numpy as np
import pytest

import inputs
from console.bench_scaling import compare
from console.cli import main
from console.session import Session, SessionConfig
from console.synth_master import run_trial
from inputs.frames import MasterArm, MasterFrame

IDENTITY = np.array([1.0, 0.0, 0.0, 0.0])
TELEOP_KEYS = (
    "completion_time_s",
    "master_path_m",
    "slave_path_m",
    "control_efficiency",
    "clutch_count",
    "mean_speed_mm_s",
    "ratio_min",
    "ratio_max",
    "ratio_mean",
)


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    """An expert's adaptive trial, recorded (and what the run itself summarised)."""
    out = tmp_path_factory.mktemp("master") / "expert.jsonl"
    trial = run_trial(1.0, 3, SessionConfig(scaling="adaptive"), out=out, name="expert")
    return out, trial


def _replay(path, **config):
    return Session(SessionConfig(**config), driver=inputs.for_file(path), name=path.stem).run()


class _Feeder:
    """Master samples at 100 Hz into a fixed-ratio session (or an adaptive one); the
    left hand rests."""

    def __init__(self, ratio: float = 0.2, scaling: str = "fixed") -> None:
        self.session = Session(
            SessionConfig(scaling=scaling, fixed_ratio=ratio), streams=("master",)
        )
        self.i = 0
        self.right = np.array([0.0, -0.15, 0.0])

    def run(self, seconds: float, velocity_m_s=(0.0, 0.0, 0.0), clutch=False) -> list[np.ndarray]:
        tips = []
        for _ in range(round(seconds * 100)):
            self.right = self.right + np.asarray(velocity_m_s) * 0.01
            f = MasterFrame(
                self.i,
                self.i * 10_000,
                MasterArm(np.array([0.0, 0.15, 0.0]), IDENTITY, 0.8),
                MasterArm(self.right.copy(), IDENTITY, 0.8),
                clutch,
                True,
            )
            self.session.process(f)
            tips.append(self.session.robot.tip_pos_base_m)
            self.i += 1
        return tips


def test_the_slave_moves_by_the_ratio_times_the_master_motion():
    f = _Feeder(ratio=0.2)
    start = f.run(0.5)[-1]
    f.run(1.0, velocity_m_s=(0.05, 0.0, 0.0))  # the master moves 50 mm along x
    end = f.run(1.5)[-1]  # and rests while the slave catches up
    moved = end - start
    assert moved[0] == pytest.approx(0.010, abs=3e-4)  # 0.2 x 50 mm
    assert abs(moved[1]) < 3e-4 and abs(moved[2]) < 3e-4


def test_while_clutched_the_master_moves_and_the_robot_does_not_and_nothing_jumps_on_release():
    f = _Feeder(ratio=0.2)
    f.run(0.5)
    f.run(0.6, velocity_m_s=(0.0, 0.05, 0.0))
    rest = f.run(1.0)[-1]
    clutched = f.run(1.0, velocity_m_s=(0.2, -0.1, 0.1), clutch=True)  # a 24 cm reposition
    assert max(float(np.linalg.norm(t - rest)) for t in clutched) < 2e-4
    released = f.run(0.5)  # clutch released, master still: the anchors re-take, no jump
    assert max(float(np.linalg.norm(t - rest)) for t in released) < 2e-4
    assert f.session.teleop is not None and f.session.teleop.stats.clutch_count == 1
    # ... and motion after the release maps from the new anchor.
    f.run(0.5, velocity_m_s=(0.0, 0.0, -0.04))
    after = f.run(1.5)[-1]
    assert (after - rest)[2] == pytest.approx(-0.004, abs=3e-4)


def test_the_adaptive_ratio_holds_while_clutched_and_goes_on_from_there():
    f = _Feeder(scaling="adaptive")
    teleop = f.session.teleop
    assert teleop is not None
    ratios = []
    for _ in range(150):  # a brisk move, then a clutched reposition, then the release
        f.run(0.01, velocity_m_s=(0.1, 0.0, 0.0))
        ratios.append(teleop.ratio)
    moving = ratios[-1]
    held = []
    for _ in range(100):
        f.run(0.01, velocity_m_s=(-0.2, 0.0, 0.0), clutch=True)
        held.append(teleop.ratio)
    assert held == [moving] * 100
    f.run(0.01)
    assert abs(teleop.ratio - moving) <= 1.5 * 0.01 + 1e-9  # no step on the release
    assert len(set(ratios)) > 10  # (it did adapt while moving)


def test_a_recorded_trial_replays_to_the_same_figures_and_twice_the_same(recorded):
    path, trial = recorded
    a, b = _replay(path), _replay(path)
    for k in (*TELEOP_KEYS, "target_error_mm", "tip_pos_base_m", "steps"):
        assert a[k] == trial.summary[k] == b[k], k
    assert a["scaling"] == "adaptive" and a["task_completed"]
    assert 0.1 <= a["ratio_min"] <= a["ratio_mean"] <= a["ratio_max"] <= 0.6


def test_the_same_masters_through_the_fixed_ratio_move_the_slave_a_fifth(recorded):
    path, _ = recorded
    s = _replay(path, scaling="fixed")
    assert s["scaling"] == "fixed" and s["ratio_min"] == s["ratio_max"] == 0.2
    assert s["control_efficiency"] == pytest.approx(0.2, abs=0.02)


def test_a_bad_sample_is_rejected_naming_it_and_the_stream_goes_on(recorded, tmp_path):
    path, trial = recorded
    lines = path.read_text().splitlines()
    n = len(lines) // 2
    obj = json.loads(lines[n])
    obj["right"]["orientation_wxyz"] = [0.9, 0.0, 0.0, 0.0]  # not a unit quaternion
    lines[n] = json.dumps(obj)
    bad = tmp_path / "bad.jsonl"
    bad.write_text("\n".join(lines) + "\n")
    s = _replay(bad)
    assert s["rejected_frames"] == 1
    (msg,) = [m["text"] for m in s["messages"] if m["level"] == "error"]
    assert f"{bad}:{n + 1}" in msg and "orientation_wxyz" in msg
    # One lost sample: the slaves hold for it and re-anchor; the trial still completes.
    assert s["task_completed"]
    assert s["completion_time_s"] == pytest.approx(trial.summary["completion_time_s"], abs=1.0)


def test_the_replay_command_prints_the_papers_metrics(recorded, capsys):
    path, _ = recorded
    assert main(["replay", str(path), "--headless", "--json", "--scaling", "fixed"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert all(k in s for k in TELEOP_KEYS) and s["scaling"] == "fixed"


def test_bad_synth_master_options_exit_2(tmp_path, capsys):
    assert main(["synth", "master", "--out", str(tmp_path / "m.jsonl"), "--skill", "guru"]) == 2
    assert "--skill" in capsys.readouterr().err


def test_compare_reports_means_changes_and_the_paired_test():
    def s(t, c):
        return {
            "completion_time_s": t,
            "clutch_count": c,
            "master_path_m": 1.0,
            "slave_path_m": 1.0,
            "control_efficiency": 0.2,
            "mean_speed_mm_s": 20.0,
            "target_error_mm": 0.2,
            "handover_error_mm": None,
            "task_completed": True,
        }

    fixed = [s(60.0 + i, 5) for i in range(6)]
    adaptive = [s(40.0 + i, 2) for i in range(6)]
    t = compare({"fixed": fixed, "adaptive": adaptive})
    assert t["fixed"]["completion_time_s"]["mean"] == pytest.approx(62.5)
    assert t["change_pct"]["clutch_count"] == pytest.approx(-60.0)
    # Six pairs all in the same direction: the exact two-sided p of the signed-rank test.
    assert t["p_value"]["completion_time_s"] == pytest.approx(2 / 2**6)
    assert t["p_value"]["master_path_m"] is None  # no difference at all
    assert t["fixed"]["handover_error_mm"]["mean"] is None


def test_bench_scaling_runs_end_to_end_with_its_plot(tmp_path, capsys):
    png = tmp_path / "box.png"
    code = main(["bench", "scaling", "--trials", "1", "--seed", "5", "--json", "--plot", str(png)])
    assert code == 0
    t = json.loads(capsys.readouterr().out)
    assert t["trials"] == 1 and t["completed"] == {"fixed": 1, "adaptive": 1}
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert main(["bench", "scaling", "--trials", "0"]) == 2


def test_the_tool_not_being_operated_keeps_the_idle_ratio():
    # The right master reaches briskly while the left one trembles in place: the right
    # slave follows at R(t), the left one at most at the idle ratio.
    session = Session(SessionConfig(scaling="adaptive"), streams=("master",))
    teleop = session.teleop
    assert teleop is not None
    right = np.array([0.0, -0.15, 0.0])
    left0 = np.array([0.0, 0.15, 0.0])
    ratios, left_targets, left_masters = [], [], []
    for i in range(150):
        right = right + np.array([0.1, 0.0, 0.0]) * 0.01
        left = left0 + 2e-4 * np.sin(2 * np.pi * 10 * i * 0.01) * np.array([1.0, 1.0, 0.0])
        f = MasterFrame(
            i,
            i * 10_000,
            MasterArm(left, IDENTITY, 0.8),
            MasterArm(right, IDENTITY, 0.8),
            False,
            True,
        )
        session.process(f)
        ratios.append(teleop.ratio)
        left_targets.append(teleop.arms["left"].target_m.copy())
        left_masters.append(left)
    idle = teleop.state.idle_ratio
    assert idle == pytest.approx(0.1)
    assert max(ratios[50:]) > 2 * idle  # the operated tool's ratio rose well above it
    steps = np.diff(np.array(left_targets), axis=0)[1:]
    master_steps = np.diff(np.array(left_masters), axis=0)[1:]
    assert np.all(
        np.linalg.norm(steps, axis=1) <= idle * np.linalg.norm(master_steps, axis=1) + 1e-12
    )
