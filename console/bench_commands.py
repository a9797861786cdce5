"""`contactless bench commands`: the contactless commands with their speed scaling off and on.

The same simulated operators drive the needle to each target of the plan twice, once
with the configured command speeds (`--command-scaling off`) and once with the adaptive
command speed (`mapping.command_scaling`), each pair with the same seed (hand noise,
timing noise, tremor): with the gestures alone (`synth hands`: the gesture operator of
`console.operator`) and with both stages (`synth two-stage`: gestures, then the marker
operator of `console.marker_operator`).

The gesture operator is the one that perceives the speed in both modes
(`OperatorConfig.perceive_speed`: it learns the needle's speed from what it sees, as it
must once the speed adapts), so that the two modes differ by the scaling alone; it is
never told the multiplier. The marker operator needs no speed model (a jog keeps its
step; it waits to see the needle at rest).

Per mode, mean ± sd of: time to target (until the tip last moved: its final rest), tip
and axis error at the end,
the tip's path length, the commands engaged, the peak tip speed within `NEAR_MM` of the
target and the joints' peak speed (share of their limits); the pairs are compared with the
Wilcoxon signed-rank test. Nothing is timed: the figures are the runs' own.
"""

from __future__ import annotations

import argparse
import json
import math
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from console.errors import ConsoleError
from console.marker_operator import MarkerOperatorConfig
from console.operator import OperatorConfig
from console.paired import change_pct, mean_sd, wilcoxon_p
from console.session import Session, SessionConfig
from console.synth import closed_loop
from console.synth_two_stage import CameraSynthConfig, two_stage
from inputs.hands.synth import SynthConfig
from sim.plan import default_plan, load_plan

MODES = ("off", "adaptive")
KINDS = ("hands", "two-stage")
DEFAULT_TRIALS = 5
# "Near the target" for the peak speed [mm]: the marker's hand-over range is 5-10 mm.
NEAR_MM = 10.0
# A tip that moves more than this between two frames is moving [m] (a resting tip's
# servo noise is far below; one jog moves 0.5 mm over 6-12 frames).
MOVING_M = 1e-6

# Metric -> (label, unit); lower is better for all but none (a faster peak near the target
# is worse, a shorter time better).
METRICS: dict[str, tuple[str, str]] = {
    "time_to_target_s": ("time to target", "s"),
    "tip_error_mm": ("tip error", "mm"),
    "axis_error_deg": ("axis error", "deg"),
    "path_mm": ("tip path", "mm"),
    "commands": ("commands engaged", ""),
    "peak_speed_near_mm_s": (f"peak speed < {NEAR_MM:g} mm", "mm/s"),
    "max_joint_speed_ratio": ("max joint speed", "of limit"),
}


class TipWatch:
    """An observer: the tip's path length and its peak speed near the target, per frame."""

    def __init__(self) -> None:
        self.path_m = 0.0
        self.peak_near_m_s = 0.0
        self.last_motion_s = 0.0  # when the tip last moved: it has reached its end
        self._prev: tuple[float, np.ndarray] | None = None

    def on_frame(self, session: Session) -> None:
        p = session.robot.tip_pos_base_m
        t = session.t_s
        if self._prev is not None:
            t0, p0 = self._prev
            step = float(np.linalg.norm(p - p0))
            self.path_m += step
            if step > MOVING_M:
                self.last_motion_s = t
            if t > t0 and session.distance_mm() < NEAR_MM:
                self.peak_near_m_s = max(self.peak_near_m_s, step / (t - t0))
        self._prev = (t, p)

    def on_event(self, session: Session, event: Any) -> None:
        pass

    def on_end(self, session: Session, summary: dict[str, Any]) -> None:
        pass


def run_one(kind: str, mode: str, target: str, seed: int, folder: Path, plan: Path | None = None):
    """One closed-loop run; returns its metrics (and the summary's figures)."""
    config = SessionConfig(plan_path=plan, target=target, command_scaling=mode)
    watch = TipWatch()
    out = folder / f"{kind}_{mode}_{target}_{seed}.jsonl"
    gestures = OperatorConfig(seed=seed, perceive_speed=True)
    if kind == "hands":
        s = closed_loop(out, SynthConfig(seed=seed), gestures, config, observers=[watch])
    else:
        s = two_stage(
            out,
            SynthConfig(seed=seed),
            gestures,
            MarkerOperatorConfig(seed=seed),
            CameraSynthConfig(seed=seed),
            config,
            observers=[watch],
        )
    return {
        "kind": kind,
        "mode": mode,
        "target": target,
        "seed": seed,
        "time_to_target_s": round(watch.last_motion_s, 4),
        "tip_error_mm": s["tip_error_mm"],
        "axis_error_deg": s["axis_error_deg"],
        "path_mm": round(1e3 * watch.path_m, 3),
        "commands": sum(1 for e in s["events"] if e["event"] == "engage"),
        "peak_speed_near_mm_s": round(1e3 * watch.peak_near_m_s, 3),
        "max_joint_speed_ratio": s["max_joint_speed_ratio"],
        "robot_status": s["robot_status"],
        "speed_factor": s.get("speed_factor"),
    }


def run_trials(
    trials: int,
    seed: int,
    kinds: Sequence[str] = KINDS,
    targets: Sequence[str] | None = None,
    plan: Path | None = None,
) -> dict[str, dict[str, list[dict[str, Any]]]]:
    """kind -> mode -> runs, in pair order (target, then seed)."""
    if trials < 1:
        raise ConsoleError(f"--trials must be at least 1, not {trials}")
    p = load_plan(plan) if plan else default_plan()
    names = list(targets) if targets else list(p.target_names)
    for n in names:
        if n not in p.target_names:
            raise ConsoleError(
                f"--targets: plan '{p.name}' has no target {n!r} "
                f"(targets: {', '.join(p.target_names)})"
            )
    out: dict[str, dict[str, list[dict[str, Any]]]] = {}
    with tempfile.TemporaryDirectory(prefix="contactless-bench-commands-") as tmp:
        folder = Path(tmp)
        for kind in kinds:
            out[kind] = {m: [] for m in MODES}
            for i, name in enumerate(names):
                for k in range(trials):
                    s = seed * 1000 + 100 * i + k
                    for mode in MODES:
                        out[kind][mode].append(run_one(kind, mode, name, s, folder, plan))
    return out


def compare(runs: dict[str, list[dict[str, Any]]]) -> dict[str, Any]:
    """Per metric: mean and sd per mode, the relative change and the paired test."""
    table: dict[str, Any] = {m: {} for m in MODES}
    table["change_pct"] = {}
    table["p_value"] = {}
    for metric in METRICS:
        values = {m: [float(r[metric]) for r in runs[m]] for m in MODES}
        for m in MODES:
            table[m][metric] = mean_sd(values[m])
        a, b = table["off"][metric]["mean"], table["adaptive"][metric]["mean"]
        table["change_pct"][metric] = change_pct(a, b)
        table["p_value"][metric] = wilcoxon_p(values["off"], values["adaptive"])
    table["runs"] = len(runs["off"])
    table["robot_ok"] = {m: sum(r["robot_status"] == "ok" for r in runs[m]) for m in MODES}
    factors = [r["speed_factor"] for r in runs["adaptive"] if r.get("speed_factor")]
    if factors:
        table["speed_factor"] = {
            "min": round(min(f["min"] for f in factors), 4),
            "max": round(max(f["max"] for f in factors), 4),
            "mean": round(float(np.mean([f["mean"] for f in factors])), 4),
        }
    return table


def _cell(x: dict[str, Any]) -> str:
    return "—" if x["mean"] is None else f"{x['mean']:.3f} ± {x['sd']:.3f}"


def print_table(kind: str, table: dict[str, Any]) -> None:
    title = "gestures alone (synth hands)" if kind == "hands" else "two stages (synth two-stage)"
    print(f"{title}: {table['runs']} paired runs")
    print(f"{'metric':<26} {'off':>20} {'adaptive':>20} {'change':>9} {'p (Wilcoxon)':>13}")
    for metric, (label, unit) in METRICS.items():
        ch, p = table["change_pct"][metric], table["p_value"][metric]
        name = f"{label} [{unit}]" if unit else label
        print(
            f"{name:<26} {_cell(table['off'][metric]):>20} "
            f"{_cell(table['adaptive'][metric]):>20} "
            f"{'—' if ch is None else f'{ch:+.1f} %':>9} "
            f"{'—' if p is None or math.isnan(p) else f'{p:.2g}':>13}"
        )
    sf = table.get("speed_factor")
    if sf:
        print(
            f"speed multiplier (adaptive): {sf['min']:.2f} .. {sf['max']:.2f}, mean {sf['mean']:.2f}"
        )
    ok = table["robot_ok"]
    print(
        f"robot ok: {ok['off']} / {table['runs']} off, {ok['adaptive']} / {table['runs']} adaptive"
    )


def run(args: argparse.Namespace) -> int:
    trials = DEFAULT_TRIALS if args.trials is None else args.trials
    kind = getattr(args, "kind", "both")
    kinds = KINDS if kind == "both" else (kind,)
    targets_arg = getattr(args, "targets", None)
    targets = [t.strip() for t in targets_arg.split(",") if t.strip()] if targets_arg else None
    results = run_trials(trials, args.seed, kinds, targets, getattr(args, "plan", None))
    tables = {k: compare(results[k]) for k in results}
    if args.json:
        print(json.dumps({"trials": trials, "seed": args.seed, **tables}))
        return 0
    print(
        f"command scaling off vs adaptive, {trials} seed(s) per target, seed {args.seed} "
        f"(the gesture operator perceives the speed in both modes)"
    )
    for k, table in tables.items():
        print()
        print_table(k, table)
    return 0


__all__ = ["METRICS", "MODES", "TipWatch", "compare", "run", "run_one", "run_trials"]
