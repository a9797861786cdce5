"""Paired comparisons of two modes over the same runs (the benches' statistics)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np


def wilcoxon_p(a: Sequence[float], b: Sequence[float]) -> float | None:
    """The two-sided Wilcoxon signed-rank p-value of the pairs (a_i, b_i); None when
    there are fewer than two pairs or no pair differs."""
    from scipy.stats import wilcoxon

    d = np.asarray(b, dtype=float) - np.asarray(a, dtype=float)
    if len(d) < 2 or not np.any(d != 0):
        return None
    try:
        return float(wilcoxon(a, b, zero_method="wilcox").pvalue)
    except ValueError:
        return None


def mean_sd(v: Sequence[float]) -> dict[str, Any]:
    """{"mean", "sd"} rounded to 4 places (sd with ddof 1; 0 for one value, None mean
    for none)."""
    return {
        "mean": round(float(np.mean(v)), 4) if len(v) else None,
        "sd": round(float(np.std(v, ddof=1)), 4) if len(v) > 1 else 0.0,
    }


def change_pct(base: float | None, other: float | None) -> float | None:
    """The relative change from `base` to `other` [%], rounded to 2 places."""
    if base in (None, 0.0) or other is None:
        return None
    return round(100.0 * (other - base) / base, 2)


__all__ = ["change_pct", "mean_sd", "wilcoxon_p"]
