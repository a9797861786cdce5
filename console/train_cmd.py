"""`contactless train surgemes`: the surgeme recognizer of the adaptive ratio's task awareness.

Simulated operators of mixed skill do the ring-transfer task at fixed scaling
(`console.synth_master.run_trial`); the model (`mapping.surgemes`) is trained on the
labelled windows of the training trials and measured on whole held-out trials, with other
seeds and other skill levels. The same arguments give the same model file, byte for byte.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from console.errors import ConsoleError
from console.session import SessionConfig
from console.synth_master import Trial, run_trial
from mapping.surgemes import (
    DEFAULT_SURGEME_MODEL_PATH,
    Evaluation,
    SurgemeModel,
    SurgemeTrial,
    evaluate,
    train_surgeme_model,
)
from sim.task import load_task

__all__ = ["format_table", "run", "skill_levels", "surgeme_trial", "train"]

# Held-out trials' seeds start here past the training seeds, so no seed is in both.
_TEST_SEED_OFFSET = 10_000


def skill_levels(n: int, held_out: bool) -> list[float]:
    """Skill levels spread over 0..1: the ends and between for training, the midpoints of
    n equal bins for held-out trials (so they fall between the training levels)."""
    if held_out:
        return [(i + 0.5) / n for i in range(n)]
    return [0.5] if n == 1 else [i / (n - 1) for i in range(n)]


def surgeme_trial(trial: Trial, centres_m: Any, name: str = "trial") -> SurgemeTrial:
    """The labelled kinematics of a simulated trial."""
    frames = trial.frames
    right, left = [], []
    for i, f in enumerate(frames):
        if f.right is None or f.left is None:
            raise ConsoleError(f"{name}: sample {i} lacks a master tool")
        right.append(f.right.gripper_rad)
        left.append(f.left.gripper_rad)
    return SurgemeTrial(
        t_s=np.array([f.timestamp_us * 1e-6 for f in frames], dtype=np.float64),
        right_tip_m=np.asarray(trial.right_tips_m, dtype=np.float64),
        left_tip_m=np.asarray(trial.left_tips_m, dtype=np.float64),
        right_gripper_rad=np.array(right, dtype=np.float64),
        left_gripper_rad=np.array(left, dtype=np.float64),
        clutch=np.array([f.clutch for f in frames], dtype=np.bool_),
        surgemes=tuple(f.surgeme for f in frames),
        centres_m=np.asarray(centres_m, dtype=np.float64),
        name=name,
    )


def _make_trials(
    specs: Sequence[tuple[float, int]],
    what: str,
    trial_fn: Callable[..., Trial],
    centres_m: Any,
    log: Callable[[str], None],
) -> list[SurgemeTrial]:
    out = []
    for k, (skill, seed) in enumerate(specs):
        t0 = time.perf_counter()
        trial = trial_fn(skill, seed, SessionConfig(scaling="fixed"))
        name = f"{what}-{k + 1} (skill {skill:.2f}, seed {seed})"
        out.append(surgeme_trial(trial, centres_m, name))
        log(
            f"{what} trial {k + 1}/{len(specs)}: skill {skill:.2f}, seed {seed}, "
            f"{len(trial.frames)} samples ({time.perf_counter() - t0:.1f} s)"
        )
    return out


def train(
    trials: int,
    test_trials: int,
    seed: int,
    log: Callable[[str], None] = lambda s: None,
    trial_fn: Callable[..., Trial] | None = None,
) -> tuple[SurgemeModel, Evaluation]:
    """Simulate the trials, train on `trials` of them, evaluate on `test_trials` others.

    Training trial i has seed `seed + i`; held-out trial j has seed `seed + 10000 + j`.
    `trial_fn(skill, seed, config)` makes one trial (default `run_trial`).

    Raises:
        ConsoleError: fewer than one trial of either kind.
    """
    if trials < 1:
        raise ConsoleError(f"--trials must be at least 1, not {trials}")
    if test_trials < 1:
        raise ConsoleError(f"--test-trials must be at least 1, not {test_trials}")
    trial_fn = trial_fn or run_trial
    centres = load_task().centres_m
    train_specs = [(s, seed + i) for i, s in enumerate(skill_levels(trials, held_out=False))]
    test_specs = [
        (s, seed + _TEST_SEED_OFFSET + j)
        for j, s in enumerate(skill_levels(test_trials, held_out=True))
    ]
    train_set = _make_trials(train_specs, "training", trial_fn, centres, log)
    test_set = _make_trials(test_specs, "held-out", trial_fn, centres, log)
    model = train_surgeme_model(
        train_set,
        seed,
        training={
            "generator": "contactless train surgemes",
            "task": "ring-transfer",
            "scaling": "fixed",
            "train_trials": [{"skill": round(s, 4), "seed": k} for s, k in train_specs],
            "test_trials": [{"skill": round(s, 4), "seed": k} for s, k in test_specs],
        },
    )
    ev = evaluate(model, test_set)
    info = dict(model.training)
    info["held_out"] = {
        "accuracy": round(ev.accuracy, 4),
        "xi_accuracy_n2": round(ev.xi_accuracy, 4),
        "recall": {c: (None if r is None else round(r, 4)) for c, r in ev.recall.items()},
    }
    model = SurgemeModel(model.classes, model.window, model.trees, info)
    return model, ev


def format_table(ev: Evaluation) -> str:
    """The held-out evaluation as a text table, one line per surgeme."""

    def pct(v: float | None) -> str:
        return "    -" if v is None else f"{100 * v:5.1f}"

    lines = [f"{'surgeme':8s} {'windows':>8s} {'recall %':>9s} {'precision %':>12s}"]
    for c in ev.classes:
        lines.append(
            f"{c:8s} {ev.support[c]:8d} {pct(ev.recall[c]):>9s} {pct(ev.precision[c]):>12s}"
        )
    lines.append(f"overall accuracy      {100 * ev.accuracy:5.1f} % of {ev.windows} windows")
    lines.append(f"xi (N = {ev.xi_levels}) accuracy     {100 * ev.xi_accuracy:5.1f} %")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    """The `train surgemes` command."""
    t0 = time.perf_counter()

    def log(msg: str) -> None:
        print(f"contactless: {msg}", file=sys.stderr, flush=True)

    model, ev = train(args.trials, args.test_trials, args.seed, log)
    out = Path(args.out) if args.out is not None else DEFAULT_SURGEME_MODEL_PATH
    model.save(out)
    size = out.stat().st_size
    if args.json:
        print(
            json.dumps(
                {
                    "out": str(out),
                    "bytes": size,
                    "trees": len(model.trees),
                    "nodes": model.n_nodes,
                    "classes": list(model.classes),
                    "held_out": ev.to_json(),
                }
            )
        )
    else:
        print(
            f"wrote {out} ({size / 1024:.0f} KiB, {len(model.trees)} trees, {model.n_nodes} nodes)"
        )
        print(f"held-out: {args.test_trials} trials of other seeds and skill levels")
        print(format_table(ev))
    log(f"done in {time.perf_counter() - t0:.1f} s")
    return 0
