"""`contactless bench scaling`: fixed against adaptive motion scaling on simulated operators.

The same simulated operators (a mix of skill levels, `console.master_operator`) do the
transfer task (`sim.task`) once with the fixed ratio (0.2, the dVRK default) and once with
the adaptive ratio (`mapping.scaling`), each pair with the same operator and the same
noise seed; the paper's user-study metrics (its Fig. 7) are compared pairwise with the
Wilcoxon signed-rank test. Nothing is timed: the figures are the trials' own.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from console.errors import ConsoleError
from console.paired import change_pct, mean_sd, wilcoxon_p
from console.session import SessionConfig
from console.synth_master import run_trial
from mapping.scaling import (
    OperatorHistory,
    TrialRecord,
    baseline_skill_level,
    database_maxima,
    load_scaling_config,
)

# The paper's six metrics (its Fig. 7), with the names of the replay summary, and whether
# a larger value is better.
METRICS: dict[str, bool] = {
    "completion_time_s": False,
    "clutch_count": False,
    "master_path_m": False,
    "slave_path_m": False,
    "control_efficiency": True,
    "mean_speed_mm_s": True,
}
# Also compared: the tip's error where the ring is put on or taken off a peg (the precise
# targets: the critical areas), and where it changes hands.
ACCURACY = "target_error_mm"
EXTRA = ("target_error_mm", "handover_error_mm")
MODES = ("fixed", "adaptive")


def skill_levels(trials: int, seed: int) -> list[float]:
    """A mix of operators from novice to expert: evenly spread, in a seeded order."""
    levels = np.linspace(0.0, 1.0, trials) if trials > 1 else np.array([0.5])
    rng = np.random.default_rng(seed)
    return [float(x) for x in rng.permutation(levels)]


def history_of(name: str, fixed_summary: dict[str, Any]) -> OperatorHistory:
    """An operator whose previous trial is `fixed_summary` (the three metrics of eq. 3)."""
    t = fixed_summary["completion_time_s"]
    record = TrialRecord(
        mean_speed_m_s=fixed_summary["slave_path_m"] / t if t > 0 else 0.0,
        clutch_count=int(fixed_summary["clutch_count"]),
        failure_count=int(fixed_summary["failures"]),
    )
    return OperatorHistory(name, (record,))


def run_trials(trials: int, seed: int, fixed_ratio: float = 0.2) -> dict[str, list[dict[str, Any]]]:
    """Every operator once per mode; returns mode -> the trials' summaries, in pair order.

    First every operator does the task with the fixed ratio: those trials are the
    database and each operator's history, from which eq. 3 gives the operator's
    baseline skill β_b (the maxima of v̄ and n_c + n_f taken over the database, as the
    paper does). Then each does it again with the adaptive ratio, with the same noise.
    """
    if trials < 1:
        raise ConsoleError(f"--trials must be at least 1, not {trials}")
    levels = skill_levels(trials, seed)
    fixed = [
        run_trial(
            level,
            seed * 1000 + i,
            SessionConfig(scaling="fixed", fixed_ratio=fixed_ratio),
            name=f"fixed-{i}",
        ).summary
        for i, level in enumerate(levels)
    ]
    histories = [history_of(f"operator-{i}", s) for i, s in enumerate(fixed)]
    maxima = database_maxima(histories)
    baseline = load_scaling_config().baseline
    adaptive = []
    for i, level in enumerate(levels):
        beta_b = baseline_skill_level(histories[i], baseline, maxima)
        s = run_trial(
            level,
            seed * 1000 + i,
            SessionConfig(scaling="adaptive", beta_b=beta_b),
            name=f"adaptive-{i}",
        ).summary
        s["beta_b"] = round(beta_b, 4)
        adaptive.append(s)
    return {"fixed": fixed, "adaptive": adaptive}


def compare(results: dict[str, list[dict[str, Any]]]) -> dict[str, Any]:
    """Mean and sd per mode and metric, the relative change, the paired test."""
    out: dict[str, Any] = {m: {} for m in MODES}
    out["change_pct"] = {}
    out["p_value"] = {}
    for metric in [*METRICS, *EXTRA]:
        values = {}
        for m in MODES:
            v = [float(s[metric]) for s in results[m] if s.get(metric) is not None]
            values[m] = v
            out[m][metric] = mean_sd(v)
        f, a = out["fixed"][metric]["mean"], out["adaptive"][metric]["mean"]
        out["change_pct"][metric] = change_pct(f, a)
        paired = len(values["fixed"]) == len(values["adaptive"])
        out["p_value"][metric] = wilcoxon_p(values["fixed"], values["adaptive"]) if paired else None
    out["completed"] = {m: sum(bool(s["task_completed"]) for s in results[m]) for m in MODES}
    out["trials"] = len(results["fixed"])
    return out


def plot(results: dict[str, list[dict[str, Any]]], path: Path) -> None:
    """Box plots of the six metrics, fixed against adaptive (as the paper's Fig. 7)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = {
        "completion_time_s": "completion time [s]",
        "clutch_count": "clutching [count]",
        "master_path_m": "master path [m]",
        "slave_path_m": "slave path [m]",
        "control_efficiency": "control efficiency",
        "mean_speed_mm_s": "mean speed [mm/s]",
    }
    fig, axes = plt.subplots(1, len(METRICS), figsize=(3.0 * len(METRICS), 3.6))
    for ax, metric in zip(axes, METRICS, strict=True):
        data = [[float(s[metric]) for s in results[m] if s.get(metric) is not None] for m in MODES]
        ax.boxplot(data, tick_labels=list(MODES), widths=0.6)
        ax.set_title(names[metric], fontsize=10)
        ax.grid(axis="y", alpha=0.3)
    fig.suptitle(f"fixed (0.2) vs adaptive motion scaling, {len(results['fixed'])} operators")
    fig.tight_layout()
    try:
        fig.savefig(path, dpi=110)
    except OSError as e:
        raise ConsoleError(f"{path}: cannot write the plot: {e.strerror or e}") from None
    finally:
        plt.close(fig)


def run(args: argparse.Namespace) -> int:
    if args.plot is not None and args.plot.suffix.lower() != ".png":
        raise ConsoleError(f"--plot must name a .png file, not {args.plot}")
    if args.plot is not None and not args.plot.parent.exists():
        raise ConsoleError(f"{args.plot}: folder {args.plot.parent} does not exist")
    results = run_trials(args.trials, args.seed)
    table = compare(results)
    if args.plot is not None:
        plot(results, args.plot)
    if args.json:
        print(json.dumps(table))
        return 0
    print(f"{table['trials']} simulated operators (skill 0..1), ring transfer, seed {args.seed}")
    print(f"{'metric':<22} {'fixed (0.2)':>18} {'adaptive':>18} {'change':>9} {'p (Wilcoxon)':>13}")
    for metric in [*METRICS, *EXTRA]:
        f, a = table["fixed"][metric], table["adaptive"][metric]
        ch, p = table["change_pct"][metric], table["p_value"][metric]

        def cell(x: dict[str, Any]) -> str:
            return "—" if x["mean"] is None else f"{x['mean']:.3f} ± {x['sd']:.3f}"

        print(
            f"{metric:<22} {cell(f):>18} {cell(a):>18} "
            f"{'—' if ch is None else f'{ch:+.1f} %':>9} "
            f"{'—' if p is None or math.isnan(p) else f'{p:.2g}':>13}"
        )
    print(
        f"completed              {table['completed']['fixed']} / {table['trials']} fixed, "
        f"{table['completed']['adaptive']} / {table['trials']} adaptive"
    )
    if args.plot is not None:
        print(f"wrote {args.plot}")
    return 0
