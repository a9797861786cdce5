"""Master-tool trials of the simulated operator: in memory (for the bench and the surgeme
model's training data) or recorded (`contactless synth master`).

One trial: a simulated person of a given skill (`console.master_operator`) does the
transfer task (`sim.task`) at the master console, closing the loop through the whole
pipeline (the ratio, the mapping, the Franka and the left instrument in simulation);
each sample it makes is round-tripped through the master-tool file format before the
session sees it, so replaying a recorded trial reproduces it.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from console.errors import ConsoleError
from console.master_operator import MasterOperator, MasterOperatorConfig, Skill
from console.session import Session, SessionConfig
from inputs.frames import MasterFrame
from inputs.master.driver import MasterSessionWriter, frame_from_json, frame_to_json

GENERATOR = "contactless synth master"


@dataclass
class Trial:
    """What one trial produced.

    Attributes:
        summary: the session's summary (the task's figures under "teleop").
        frames: every master sample, as the file keeps it.
        right_tips_m: (N, 3) the Franka's tip at each sample [m].
        left_tips_m: (N, 3) the left instrument's tip at each sample [m].
    """

    summary: dict[str, Any]
    frames: list[MasterFrame]
    right_tips_m: npt.NDArray[np.float64]
    left_tips_m: npt.NDArray[np.float64]


def run_trial(
    skill_level: float,
    seed: int,
    config: SessionConfig | None = None,
    out: Path | None = None,
    operator: MasterOperatorConfig | None = None,
    name: str | None = None,
) -> Trial:
    """One trial of the transfer task by a simulated operator of `skill_level` (0..1).

    Args:
        skill_level: 0 novice .. 1 expert.
        seed: the operator's noise.
        config: the session's configuration (its `scaling` chooses fixed or adaptive).
        out: also record the samples to this master-tool file.
        operator: the console and habits (default `MasterOperatorConfig(seed=seed)`).
        name: the session's name.
    """
    config = config or SessionConfig()
    session = Session(config, name=name or f"trial-{seed}", streams=("master",))
    teleop = session.teleop
    assert teleop is not None
    op_config = operator or MasterOperatorConfig(seed=seed)
    op = MasterOperator(teleop.task, Skill.at(skill_level), op_config, teleop.R_bm)
    dt_us = round(1e6 / op_config.rate_hz)
    frames: list[MasterFrame] = []
    right, left = [], []
    writer = (
        MasterSessionWriter(
            out,
            rate_hz=op_config.rate_hz,
            source="synthetic operator",
            header_extra={
                "generator": GENERATOR,
                "task": teleop.task.name,
                "skill": round(skill_level, 4),
                "seed": seed,
                "scaling": session.scaling_mode,
            },
        )
        if out is not None
        else None
    )
    try:
        if writer is not None:
            writer.open()
        i = 0
        while True:
            t_s = i * dt_us * 1e-6
            tips = teleop.tips()
            op.observe(t_s, tips["right"], tips["left"])
            frame = op.sample(t_s)
            frame = frame_from_json(json.loads(json.dumps(frame_to_json(frame))))
            if writer is not None:
                writer.write(frame)
            session.process(frame)
            frames.append(frame)
            right.append(tips["right"])
            left.append(tips["left"])
            i += 1
            if op.finished or teleop.monitor.done:
                break
    finally:
        if writer is not None:
            writer.close()
    summary = session.finish()
    summary["skill"] = round(skill_level, 4)
    summary["operator_clutches"] = op.clutches
    return Trial(summary, frames, np.array(right), np.array(left))


def _skill(text: str) -> float:
    from console.master_operator import SKILL_LEVELS

    if text in SKILL_LEVELS:
        return SKILL_LEVELS[text]
    try:
        level = float(text)
    except ValueError:
        level = math.nan
    if not 0.0 <= level <= 1.0:
        raise ConsoleError(
            f"--skill must be {', '.join(SKILL_LEVELS)} or a number from 0 to 1, not {text!r}"
        )
    return level


def run(args: Any) -> int:
    """`contactless synth master`: record one trial and print its figures."""
    if args.out.parent and not args.out.parent.exists():
        raise ConsoleError(f"{args.out}: folder {args.out.parent} does not exist")
    level = _skill(args.skill)
    config = SessionConfig(scaling=args.scaling, task_path=args.task)
    trial = run_trial(level, args.seed, config, out=args.out, name=args.out.stem)
    s = trial.summary
    keys = (
        "scaling",
        "completion_time_s",
        "task_completed",
        "clutch_count",
        "master_path_m",
        "slave_path_m",
        "control_efficiency",
        "mean_speed_mm_s",
        "ratio_mean",
        "target_error_mm",
    )
    info = {"out": str(args.out), "frames": len(trial.frames), "skill": level}
    info.update({k: s[k] for k in keys})
    if args.json:
        print(json.dumps(info))
    else:
        print(", ".join(f"{k}={v}" for k, v in info.items()))
    return 0


__all__ = ["GENERATOR", "Trial", "run", "run_trial"]
