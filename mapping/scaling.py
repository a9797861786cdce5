"""Self-adaptive motion scaling: every term of the ratio R(t) of Zhang et al. 2019.

D. Zhang et al., "A Self-Adaptive Motion Scaling Framework for Surgical Robot Remote
Control", IEEE RA-L 4(2), 2019 (``shared/papers/self-adaptive-motion-scaling.txt``);
equation numbers below are the paper's.

The slave moves by R(t) times the master's motion, with

    R(t) = β_b + β_r·γ_d − γ_m·P(α)                                      (eqs. 11-12)

* situation awareness P(α) (II.B): a fuzzy Bayesian network (Fig. 2). The root
  "precise operation" has three children, tool-tissue interaction (evidence: object
  distance OD), dexterous operation (linear and rotational velocity LV, RV) and bimanual
  operation (tool distance TD). Each evidence is fuzzified into small / big; eq. 1 turns
  a node's fuzzy grades into the probability of its parent's state, level by level:
  α_s, α_m, α_i for the children, then P(α) for the root. See `SituationNetwork`.
* skill awareness (II.C): the baseline β_b from the operator's previous trials (eq. 3,
  `baseline_skill`, history in an `OperatorHistory` JSON file), and the real-time β_r
  from the gracefulness G (eqs. 4-5) and smoothness S (eqs. 6-7) of the last σ of
  tool-tip motion (eq. 8, `real_time_skill`), updated at the end of each segment.
* task awareness (II.D): γ_d from the distance θ to the critical areas (eq. 9,
  `distance_factor`) and γ_m from the precise degree ξ of the current surgeme (eq. 10,
  `model_factor`, Table I in scaling.yaml).

`AdaptiveScaler.update` combines them at each frame; the ratio is clipped to the range
the paper observed (0.1-0.6, IV.A) and smoothed (low-pass plus a rate limit, so it never
steps). `FixedScaler` is the dVRK's fixed ratio behind the same interface. Every
parameter comes from ``mapping/scaling.yaml`` (`load_scaling_config`), which says where
each value comes from.

Where the paper leaves a choice open this module takes one and says so: the joint
fuzzy evidence of a node with two evidences (`SituationNetwork`), S as the log of the
segment's single dimensionless jerk (`real_time_skill`), and σ³ rather than the printed
σ⁵ in eq. 7 (`dimensionless_jerk`; the same number at the paper's σ = 1 s).
"""

from __future__ import annotations

import itertools
import json
import math
import os
import re
from collections import deque
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple, Protocol

import numpy as np
import numpy.typing as npt

from sim.errors import ConfigError
from sim.yamlio import KeyPath, YamlDoc, YamlValue, field_name, parse_yaml

__all__ = [
    "DEFAULT_SCALING_PATH",
    "TABLE_I",
    "AdaptiveScaler",
    "BaselineConfig",
    "BaselineMaxima",
    "ChildNode",
    "FixedScaler",
    "FuzzyEvidence",
    "OperatorHistory",
    "RatioConfig",
    "RatioSmoother",
    "RealTimeSkillConfig",
    "Scaler",
    "ScalingConfig",
    "ScalingEvidence",
    "ScalingState",
    "SituationConfig",
    "SituationNetwork",
    "SkillSegment",
    "Surgeme",
    "TaskConfig",
    "TrialRecord",
    "baseline_skill",
    "baseline_skill_level",
    "butterworth_sos",
    "curvature_per_m",
    "database_maxima",
    "dimensionless_jerk",
    "distance_factor",
    "fuzzy_posterior",
    "gracefulness",
    "linear_speed_mm_s",
    "load_operator_history",
    "load_scaling_config",
    "model_factor",
    "nearest_distance_mm",
    "object_distance",
    "real_time_skill",
    "real_time_skill_level",
    "rotational_speed_deg_s",
    "scaling_ratio",
    "smoothness",
    "tool_distance_mm",
]

DEFAULT_SCALING_PATH = Path(__file__).resolve().parent / "scaling.yaml"

FloatArray = npt.NDArray[np.float64]


def _logistic(z: float) -> float:
    """1 / (1 + e^-z) for any z, ±inf included, without overflow."""
    if z >= 0.0:
        return 1.0 / (1.0 + math.exp(-z))
    e = math.exp(z)
    return e / (1.0 + e)


def _is_number(v: object) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _check_probability(value: float, name: str, *, open_interval: bool = True) -> None:
    if not _is_number(value) or not math.isfinite(value):
        raise ConfigError(f"expected a probability, got {value!r}", field=name)
    if open_interval and not 0.0 < value < 1.0:
        raise ConfigError(f"expected a probability in (0, 1), got {value}", field=name)
    if not open_interval and not 0.0 <= value <= 1.0:
        raise ConfigError(f"expected a probability in [0, 1], got {value}", field=name)


def _check_finite(
    value: float, name: str, *, positive: bool = False, low: float | None = None
) -> None:
    if not _is_number(value) or not math.isfinite(value):
        raise ConfigError(f"expected a finite number, got {value!r}", field=name)
    if positive and not value > 0:
        raise ConfigError(f"expected a positive number, got {value}", field=name)
    if low is not None and value < low:
        raise ConfigError(f"expected >= {low:g}, got {value}", field=name)


# ======================================================================================
# Eq. 2: the situation evidence from the robot's kinematics
# ======================================================================================


def object_distance(
    left_image_distances: Sequence[float], right_image_distances: Sequence[float]
) -> float:
    """Eq. 2, OD = max(min_i P_li, min_i P_ri): the tool's distance to the nearest critical
    area as seen in the left and the right endoscope image (the larger, conservative one).

    Args:
        left_image_distances: (s,) distances to the s feature centres in the left image.
        right_image_distances: (s,) the same in the right image.

    Raises:
        ValueError: either list is empty.
    """
    if len(left_image_distances) == 0 or len(right_image_distances) == 0:
        raise ValueError("object_distance needs at least one distance per image")
    return max(min(left_image_distances), min(right_image_distances))


def linear_speed_mm_s(
    tip_pos_m: npt.ArrayLike, prev_tip_pos_m: npt.ArrayLike, dt_s: float
) -> float:
    """Eq. 2, LV = ‖λ(t) − λ(t − Δt)‖ / Δt, in mm/s.

    Args:
        tip_pos_m: (3,) tool-tip position now [m].
        prev_tip_pos_m: (3,) the position `dt_s` earlier [m].
        dt_s: Δt [s], positive.
    """
    if not dt_s > 0:
        raise ValueError(f"dt_s must be positive, got {dt_s}")
    d = np.asarray(tip_pos_m, dtype=np.float64) - np.asarray(prev_tip_pos_m, dtype=np.float64)
    return float(np.linalg.norm(d)) * 1e3 / dt_s


def rotational_speed_deg_s(
    R_base_tool: npt.ArrayLike, prev_R_base_tool: npt.ArrayLike, dt_s: float
) -> float:
    """Eq. 2, RV = ‖Ω(t) − Ω(t − Δt)‖ / Δt, in deg/s.

    The orientation difference is taken as the angle of the relative rotation between the
    two orientations (geodesic), which has no wrap-around at ±180° the way a difference of
    angle triples has.

    Args:
        R_base_tool: (3, 3) tool orientation now.
        prev_R_base_tool: (3, 3) the orientation `dt_s` earlier.
        dt_s: Δt [s], positive.
    """
    if not dt_s > 0:
        raise ValueError(f"dt_s must be positive, got {dt_s}")
    r = np.asarray(prev_R_base_tool, dtype=np.float64).T @ np.asarray(R_base_tool, np.float64)
    c = min(1.0, max(-1.0, (float(np.trace(r)) - 1.0) / 2.0))
    return math.degrees(math.acos(c)) / dt_s


def tool_distance_mm(left_tip_pos_m: npt.ArrayLike, right_tip_pos_m: npt.ArrayLike) -> float:
    """Eq. 2, TD = ‖λ_l(t) − λ_r(t)‖, in mm (pass `math.inf` as TD with one tool)."""
    d = np.asarray(left_tip_pos_m, dtype=np.float64) - np.asarray(right_tip_pos_m, np.float64)
    return float(np.linalg.norm(d)) * 1e3


def nearest_distance_mm(tip_pos_m: npt.ArrayLike, centres_m: npt.ArrayLike) -> float:
    """θ = min_j D_j (eq. 9): the tool tip's distance to the nearest critical-area centre.

    Args:
        tip_pos_m: (3,) tool-tip position [m].
        centres_m: (q, 3) critical-area centres [m], in the same frame.

    Returns:
        The distance [mm]; `math.inf` when there is no critical area (q = 0).
    """
    c = np.asarray(centres_m, dtype=np.float64).reshape(-1, 3)
    if c.shape[0] == 0:
        return math.inf
    p = np.asarray(tip_pos_m, dtype=np.float64).reshape(3)
    return float(np.min(np.linalg.norm(c - p, axis=1))) * 1e3


# ======================================================================================
# Situation awareness α: the fuzzy Bayesian network of Fig. 2 (eq. 1)
# ======================================================================================


def fuzzy_posterior(
    prior: npt.ArrayLike, likelihood: npt.ArrayLike, membership: npt.ArrayLike
) -> FloatArray:
    """Eq. 1: the probability of each parent state given a child's fuzzy (soft) evidence.

        P̂(F_l | C̃) = Σ_j  P(C̃_j | F_l)·P(F_l) / Σ_k P(C̃_j | F_k)·P(F_k)  ×  C̃_j

    i.e. the hard-evidence posterior of each fuzzy state j, weighted by that state's
    membership grade C̃_j = μ_j(x). With grades that sum to 1 the result sums to 1.

    Args:
        prior: (m,) P(F_k), the parent's m states; sums to 1.
        likelihood: (m, r) P(C̃_j | F_k); row k, the child's r fuzzy states given parent
            state k, sums to 1.
        membership: (r,) the grades C̃_j in [0, 1].

    Returns:
        (m,) P̂(F_l | C̃) for l = 1..m.

    Raises:
        ValueError: shapes that do not match, or probabilities that are not ones.
    """
    p = np.asarray(prior, dtype=np.float64)
    lik = np.asarray(likelihood, dtype=np.float64)
    mu = np.asarray(membership, dtype=np.float64)
    if p.ndim != 1 or lik.shape != (p.shape[0], mu.shape[0]) or mu.ndim != 1:
        raise ValueError(
            f"expected prior (m,), likelihood (m, r), membership (r,); got {p.shape}, "
            f"{lik.shape}, {mu.shape}"
        )
    if not (np.all((p >= 0) & (p <= 1)) and abs(float(p.sum()) - 1.0) < 1e-9):
        raise ValueError(f"prior must be probabilities summing to 1, got {p}")
    if not (np.all((lik >= 0) & (lik <= 1)) and np.allclose(lik.sum(axis=1), 1.0, atol=1e-9)):
        raise ValueError(f"each likelihood row must be probabilities summing to 1, got {lik}")
    if not np.all((mu >= 0) & (mu <= 1)):
        raise ValueError(f"membership grades must lie in [0, 1], got {mu}")
    joint = lik * p[:, None]  # (m, r): P(C̃_j | F_k)·P(F_k)
    evidence = joint.sum(axis=0)  # (r,): the denominators
    if np.any((evidence <= 0) & (mu > 0)):
        raise ValueError("a fuzzy state with a positive grade has zero probability")
    post = np.divide(joint, evidence, out=np.zeros_like(joint), where=evidence > 0)
    return post @ mu


@dataclass(frozen=True)
class FuzzyEvidence:
    """One evidence variable of the network: its membership and its likelihood.

    small(x) = 1 / (1 + exp((x − midpoint) / width)) and big(x) = 1 − small(x), so the
    two grades sum to 1 (eq. 1 then gives a proper probability). The likelihood is
    P(small | child = true) and P(small | child = false); P(big | ·) is the rest.

    Attributes:
        midpoint: where small = big = 0.5, in the variable's unit (mm, mm/s, deg/s).
        width: the logistic's scale, same unit; small is 0.73 at midpoint − width and
            0.95 at midpoint − 3·width.
        p_small_if_true: P(evidence small | child node true).
        p_small_if_false: P(evidence small | child node false).
    """

    midpoint: float
    width: float
    p_small_if_true: float
    p_small_if_false: float

    def __post_init__(self) -> None:
        _check_finite(self.midpoint, "midpoint")
        _check_finite(self.width, "width", positive=True)
        _check_probability(self.p_small_if_true, "p_small_if_true")
        _check_probability(self.p_small_if_false, "p_small_if_false")

    def small(self, x: float) -> float:
        """The grade of "small" at `x` (±inf allowed)."""
        return _logistic((self.midpoint - x) / self.width)


@dataclass(frozen=True)
class ChildNode:
    """A child of "precise operation": P(child = true | precise = true / false).

    Attributes:
        p_true_if_precise: P(child true | precise operation).
        p_true_if_not_precise: P(child true | no precise operation).
    """

    p_true_if_precise: float
    p_true_if_not_precise: float

    def __post_init__(self) -> None:
        _check_probability(self.p_true_if_precise, "p_true_if_precise")
        _check_probability(self.p_true_if_not_precise, "p_true_if_not_precise")


@dataclass(frozen=True)
class SituationConfig:
    """The fuzzy Bayesian network's parameters (YAML section `situation`).

    The paper's semantics are checked, since P(α) is monotone in its evidence only with
    them: each child makes precise operation more likely (p_true_if_precise ≥
    p_true_if_not_precise); a small object distance and a small tool distance point to
    tool-tissue interaction and bimanual operation (p_small_if_true ≥ p_small_if_false);
    big linear and rotational velocities point to dexterous operation (p_small_if_true ≤
    p_small_if_false).

    Attributes:
        prior_precise: P(precise operation) before any evidence.
        tool_tissue: child node of α_s.
        dexterous: child node of α_m.
        bimanual: child node of α_i.
        object_distance_mm: OD [mm], evidence of tool-tissue interaction.
        linear_speed_mm_s: LV [mm/s], evidence of dexterous operation.
        rotational_speed_deg_s: RV [deg/s], evidence of dexterous operation.
        tool_distance_mm: TD [mm], evidence of bimanual operation.

    Raises:
        ConfigError: a probability outside (0, 1) or an ordering against the semantics
            above (the message names the field).
    """

    prior_precise: float = 0.5
    tool_tissue: ChildNode = field(default_factory=lambda: ChildNode(0.85, 0.03))
    dexterous: ChildNode = field(default_factory=lambda: ChildNode(0.6, 0.4))
    bimanual: ChildNode = field(default_factory=lambda: ChildNode(0.25, 0.01))
    object_distance_mm: FuzzyEvidence = field(
        default_factory=lambda: FuzzyEvidence(8.0, 3.0, 0.9, 0.05)
    )
    linear_speed_mm_s: FuzzyEvidence = field(
        default_factory=lambda: FuzzyEvidence(60.0, 15.0, 0.3, 0.8)
    )
    rotational_speed_deg_s: FuzzyEvidence = field(
        default_factory=lambda: FuzzyEvidence(30.0, 10.0, 0.3, 0.8)
    )
    tool_distance_mm: FuzzyEvidence = field(
        default_factory=lambda: FuzzyEvidence(30.0, 8.0, 0.95, 0.02)
    )

    def __post_init__(self) -> None:
        _check_probability(self.prior_precise, "situation.prior_precise")
        for name in ("tool_tissue", "dexterous", "bimanual"):
            c: ChildNode = getattr(self, name)
            if c.p_true_if_precise < c.p_true_if_not_precise:
                raise ConfigError(
                    f"{name.replace('_', '-')} must make precise operation more likely: "
                    f"expected p_true_if_precise >= p_true_if_not_precise "
                    f"({c.p_true_if_not_precise}), got {c.p_true_if_precise}",
                    field=f"situation.{name}.p_true_if_precise",
                )
        for name, small_points_true in (
            ("object_distance_mm", True),
            ("linear_speed_mm_s", False),
            ("rotational_speed_deg_s", False),
            ("tool_distance_mm", True),
        ):
            e: FuzzyEvidence = getattr(self, name)
            ok = (e.p_small_if_true >= e.p_small_if_false) == small_points_true or (
                e.p_small_if_true == e.p_small_if_false
            )
            if not ok:
                rel = ">=" if small_points_true else "<="
                raise ConfigError(
                    f"expected p_small_if_true {rel} p_small_if_false "
                    f"({e.p_small_if_false}), got {e.p_small_if_true}: a "
                    f"{'small' if small_points_true else 'big'} value is the evidence "
                    "for its node (paper II.A, II.B)",
                    field=f"situation.{name}.p_small_if_true",
                )


_SMALL, _BIG = 0, 1


def _binary_node_table(
    prior_true: float, likelihood_true: Sequence[float], likelihood_false: Sequence[float]
) -> tuple[float, ...]:
    """P(node = true | fuzzy state j) for each state j: eq. 1 with one-hot grades.

    Eq. 1 is linear in the grades, so its terms are computed once here and an update only
    weights them with the grades of the frame.
    """
    r = len(likelihood_true)
    prior = [prior_true, 1.0 - prior_true]
    lik = [list(likelihood_true), list(likelihood_false)]
    eye = np.eye(r)
    return tuple(float(fuzzy_posterior(prior, lik, eye[j])[0]) for j in range(r))


class SituationNetwork:
    """The fuzzy Bayesian network of Fig. 2: evidence OD, LV, RV, TD → α_s, α_m, α_i, P(α).

    Level 1 (evidence → children), eq. 1 with the child's prior P(child = true) =
    P(precise)·P(child | precise) + (1 − P(precise))·P(child | ¬precise):

    * α_s = P(tool-tissue = true | fuzzy OD), grades (small, big) of OD;
    * α_m = P(dexterous = true | fuzzy LV, RV): the two evidences are conditionally
      independent given the node (Fig. 2), so eq. 1 runs over their four joint fuzzy states
      (a, b) with grade μ_a(LV)·μ_b(RV) and likelihood P(LV = a | ·)·P(RV = b | ·);
    * α_i = P(bimanual = true | fuzzy TD).

    Level 2 (children → root): the three children are soft evidence on "precise
    operation" with grades (α_c, 1 − α_c); they are conditionally independent given the
    root, so eq. 1 runs over their 2³ joint states s with grade Π_c α_c^[s_c] (1 − α_c)^[¬s_c]
    and likelihood Π_c P(c = s_c | ·) (the naive-Bayes form of eq. 1):

        P(α) = Σ_s P(precise | s) · Π_c grade_c(s_c).

    With the orderings `SituationConfig` checks, P(α) is non-increasing in OD and TD and
    non-decreasing in LV and RV.
    """

    def __init__(self, config: SituationConfig | None = None) -> None:
        self.config = c = config or SituationConfig()
        pp = c.prior_precise

        def child_prior(n: ChildNode) -> float:
            return pp * n.p_true_if_precise + (1.0 - pp) * n.p_true_if_not_precise

        def lik(e: FuzzyEvidence) -> tuple[list[float], list[float]]:
            return ([e.p_small_if_true, 1.0 - e.p_small_if_true],
                    [e.p_small_if_false, 1.0 - e.p_small_if_false])  # fmt: skip

        od_t, od_f = lik(c.object_distance_mm)
        td_t, td_f = lik(c.tool_distance_mm)
        lv_t, lv_f = lik(c.linear_speed_mm_s)
        rv_t, rv_f = lik(c.rotational_speed_deg_s)
        self._post_s = _binary_node_table(child_prior(c.tool_tissue), od_t, od_f)
        self._post_i = _binary_node_table(child_prior(c.bimanual), td_t, td_f)
        # Joint states of (LV, RV) in the order (s, s), (s, b), (b, s), (b, b).
        pairs = list(itertools.product((_SMALL, _BIG), repeat=2))
        self._post_m = _binary_node_table(
            child_prior(c.dexterous),
            [lv_t[a] * rv_t[b] for a, b in pairs],
            [lv_f[a] * rv_f[b] for a, b in pairs],
        )
        # Joint states of (tool-tissue, dexterous, bimanual), True first.
        self._root_states = list(itertools.product((True, False), repeat=3))
        children = (c.tool_tissue, c.dexterous, c.bimanual)

        def p_state(n: ChildNode, s: bool, precise: bool) -> float:
            p = n.p_true_if_precise if precise else n.p_true_if_not_precise
            return p if s else 1.0 - p

        self._post_root = _binary_node_table(
            pp,
            [math.prod(p_state(n, s, True) for n, s in zip(children, st, strict=True))
             for st in self._root_states],
            [math.prod(p_state(n, s, False) for n, s in zip(children, st, strict=True))
             for st in self._root_states],
        )  # fmt: skip

    def infer(
        self,
        object_distance_mm: float,
        linear_speed_mm_s: float,
        rotational_speed_deg_s: float,
        tool_distance_mm: float,
    ) -> tuple[float, float, float, float]:
        """α_s, α_m, α_i and P(α) for one frame's evidence (distances may be inf).

        Returns:
            (alpha_s, alpha_m, alpha_i, p_alpha), each in [0, 1].
        """
        c = self.config
        mu = c.object_distance_mm.small(object_distance_mm)
        alpha_s = self._post_s[_SMALL] * mu + self._post_s[_BIG] * (1.0 - mu)
        mu = c.tool_distance_mm.small(tool_distance_mm)
        alpha_i = self._post_i[_SMALL] * mu + self._post_i[_BIG] * (1.0 - mu)
        lv = c.linear_speed_mm_s.small(linear_speed_mm_s)
        rv = c.rotational_speed_deg_s.small(rotational_speed_deg_s)
        pm = self._post_m
        alpha_m = (
            pm[0] * lv * rv
            + pm[1] * lv * (1.0 - rv)
            + pm[2] * (1.0 - lv) * rv
            + pm[3] * (1.0 - lv) * (1.0 - rv)
        )
        return alpha_s, alpha_m, alpha_i, self.precise_given(alpha_s, alpha_m, alpha_i)

    def precise_given(self, alpha_s: float, alpha_m: float, alpha_i: float) -> float:
        """The root level alone: P(α) = P(precise | α_s, α_m, α_i), each in [0, 1]."""
        p_alpha = 0.0
        for (ss, sm, si), post in zip(self._root_states, self._post_root, strict=True):
            p_alpha += (
                post
                * (alpha_s if ss else 1.0 - alpha_s)
                * (alpha_m if sm else 1.0 - alpha_m)
                * (alpha_i if si else 1.0 - alpha_i)
            )
        return min(1.0, max(0.0, p_alpha))


# ======================================================================================
# Baseline skill β_b (eq. 3) and the operator's trial history
# ======================================================================================


@dataclass(frozen=True)
class TrialRecord:
    """One previous trial of an operator (the three metrics of eq. 3).

    Attributes:
        mean_speed_m_s: v̄, the slave tool tips' path length over the trial divided by its
            duration [m/s] (paper IV.B.6, "average velocity").
        clutch_count: n_c, clutch uses on the master side.
        failure_count: n_f, failures (e.g. a dropped ring).
    """

    mean_speed_m_s: float
    clutch_count: int
    failure_count: int

    def __post_init__(self) -> None:
        _check_finite(self.mean_speed_m_s, "mean_speed_m_s", low=0.0)
        for name in ("clutch_count", "failure_count"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 0:
                raise ConfigError(f"expected a count (integer >= 0), got {v!r}", field=name)


_TRIAL_KEYS = ("mean_speed_m_s", "clutch_count", "failure_count")


@dataclass(frozen=True)
class OperatorHistory:
    """An operator's previous trials, kept in one JSON file per operator.

    The file: ``{"operator": "alice", "trials": [{"mean_speed_m_s": 0.021,
    "clutch_count": 2, "failure_count": 0}, ...]}``.

    Attributes:
        operator: the operator's name.
        trials: the trials, oldest first.
    """

    operator: str
    trials: tuple[TrialRecord, ...] = ()

    def with_trial(self, trial: TrialRecord) -> OperatorHistory:
        """This history with one more trial at the end."""
        return OperatorHistory(self.operator, (*self.trials, trial))

    def to_json(self) -> str:
        """The file's text."""
        data = {
            "operator": self.operator,
            "trials": [
                {"mean_speed_m_s": t.mean_speed_m_s, "clutch_count": t.clutch_count,
                 "failure_count": t.failure_count}
                for t in self.trials
            ],
        }  # fmt: skip
        return json.dumps(data, indent=2) + "\n"

    def save(self, path: str | Path) -> None:
        """Write the file (atomically: a crash leaves the old file or the new one)."""
        p = Path(path)
        tmp = p.with_name(p.name + ".tmp")
        tmp.write_text(self.to_json(), encoding="utf-8")
        os.replace(tmp, p)


def _json_error(source: str, lines: Mapping[KeyPath, int], keys: KeyPath, msg: str) -> ConfigError:
    line = None
    k = keys
    while line is None:
        line = lines.get(k)
        if not k:
            break
        k = k[:-1]
    return ConfigError(msg, path=source, line=line, field=field_name(keys) or None)


def load_operator_history(path: str | Path) -> OperatorHistory:
    """Read an operator's history file (see `OperatorHistory`).

    Raises:
        ConfigError: the file cannot be read, is not JSON, or a field is missing or wrong
            (the message names the file, line and field).
    """
    source = str(path)
    try:
        text = Path(path).read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError(f"cannot read file: {exc.strerror or exc}", path=source) from exc
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ConfigError(f"malformed JSON: {exc.msg}", path=source, line=exc.lineno) from exc
    try:  # JSON is YAML: its parser gives the line of every key for the messages below
        lines: Mapping[KeyPath, int] = parse_yaml(text, source)[1]
    except ConfigError:
        lines = {}

    def err(keys: KeyPath, msg: str) -> ConfigError:
        return _json_error(source, lines, keys, msg)

    if not isinstance(data, dict):
        raise err((), "expected an object with 'operator' and 'trials'")
    for k in data:
        if k not in ("operator", "trials"):
            raise err((k,), f"unknown key '{k}'; valid keys: 'operator', 'trials'")
    operator = data.get("operator")
    if not isinstance(operator, str) or not operator.strip():
        raise err(("operator",), f"expected the operator's name, got {operator!r}")
    trials_v = data.get("trials", [])
    if not isinstance(trials_v, list):
        raise err(("trials",), "expected a list of trials")
    trials = []
    for i, t in enumerate(trials_v):
        if not isinstance(t, dict):
            raise err(("trials", i), "expected an object with " + ", ".join(_TRIAL_KEYS))
        for k in t:
            if k not in _TRIAL_KEYS:
                raise err(("trials", i, k), f"unknown key '{k}'; valid keys: "
                          + ", ".join(f"'{n}'" for n in _TRIAL_KEYS))  # fmt: skip
        for k in _TRIAL_KEYS:
            if k not in t:
                raise err(("trials", i, k), f"missing key '{k}'")
        try:
            trials.append(TrialRecord(t["mean_speed_m_s"], t["clutch_count"], t["failure_count"]))
        except ConfigError as exc:
            raise err(("trials", i, exc.field or ""), exc.reason) from exc
    return OperatorHistory(operator, tuple(trials))


class BaselineMaxima(NamedTuple):
    """The database maxima of eq. 3.

    Attributes:
        max_mean_speed_m_s: max(v̄) over all trials in the database [m/s].
        max_clutches_plus_failures: max(n_c + n_f) over all trials.
    """

    max_mean_speed_m_s: float
    max_clutches_plus_failures: int


def database_maxima(histories: Iterable[OperatorHistory]) -> BaselineMaxima | None:
    """The maxima of eq. 3 over every trial of every history; None with no trial."""
    trials = [t for h in histories for t in h.trials]
    if not trials:
        return None
    return BaselineMaxima(
        max(t.mean_speed_m_s for t in trials),
        max(t.clutch_count + t.failure_count for t in trials),
    )


@dataclass(frozen=True)
class BaselineConfig:
    """The baseline skill's parameters (YAML section `baseline`).

    Attributes:
        r_lower: R_d, lower limit of β_b (also β_b without any history: conservative).
        r_upper: R_u, upper limit of β_b.
        max_mean_speed_m_s: max(v̄) of the database, used when none is given [m/s].
        max_clutches_plus_failures: max(n_c + n_f) of the database, used when none is given.
    """

    r_lower: float = -0.2
    r_upper: float = 0.35
    max_mean_speed_m_s: float = 0.03
    max_clutches_plus_failures: int = 8

    def __post_init__(self) -> None:
        _check_finite(self.r_lower, "baseline.r_lower")
        _check_finite(self.r_upper, "baseline.r_upper")
        if self.r_upper < self.r_lower:
            raise ConfigError(
                f"expected r_upper >= r_lower ({self.r_lower}), got {self.r_upper}",
                field="baseline.r_upper",
            )
        _check_finite(self.max_mean_speed_m_s, "baseline.max_mean_speed_m_s", positive=True)
        n = self.max_clutches_plus_failures
        if isinstance(n, bool) or not isinstance(n, int) or n < 1:
            raise ConfigError(
                f"expected an integer >= 1, got {n!r}", field="baseline.max_clutches_plus_failures"
            )


def baseline_skill(
    mean_speed_m_s: float,
    clutches_plus_failures: float,
    *,
    max_mean_speed_m_s: float,
    max_clutches_plus_failures: float,
    r_lower: float,
    r_upper: float,
) -> float:
    """Eq. 3: β_b = R_d + (R_u − R_d)·min(v̄ / max v̄, (n_c + n_f) / max(n_c + n_f)).

    As written in the paper: the min of the two normalised terms, so β_b is high only
    for an operator high on both. Note that, as printed, more clutches and failures
    raise β_b (read: an operator who clutched a lot was held back by too small a ratio). Each term is clipped to [0, 1] (an operator beyond
    the database's maxima counts as at them), and a zero maximum makes its term 0.

    Args:
        mean_speed_m_s: the operator's v̄ [m/s].
        clutches_plus_failures: the operator's n_c + n_f.
        max_mean_speed_m_s: max(v̄) of the database [m/s].
        max_clutches_plus_failures: max(n_c + n_f) of the database.
        r_lower: R_d.
        r_upper: R_u.
    """

    def term(x: float, top: float) -> float:
        return min(1.0, max(0.0, x / top)) if top > 0 else 0.0

    m = min(
        term(mean_speed_m_s, max_mean_speed_m_s),
        term(clutches_plus_failures, max_clutches_plus_failures),
    )
    # (clipped: R_d + (R_u - R_d) * 1 can round past R_u)
    return min(max(r_lower + (r_upper - r_lower) * m, min(r_lower, r_upper)), max(r_lower, r_upper))


def baseline_skill_level(
    history: OperatorHistory | None,
    config: BaselineConfig | None = None,
    maxima: BaselineMaxima | None = None,
) -> float:
    """β_b of an operator: eq. 3 on the means of v̄ and n_c + n_f over their trials.

    Args:
        history: the operator's trials; None or none at all gives R_d (the lowest, most
            careful level, until the operator has a record).
        config: R_u, R_d and the fallback maxima.
        maxima: the database's maxima (`database_maxima`); None uses the config's.
    """
    c = config or BaselineConfig()
    if history is None or not history.trials:
        return c.r_lower
    m = maxima or BaselineMaxima(c.max_mean_speed_m_s, c.max_clutches_plus_failures)
    n = len(history.trials)
    return baseline_skill(
        sum(t.mean_speed_m_s for t in history.trials) / n,
        sum(t.clutch_count + t.failure_count for t in history.trials) / n,
        max_mean_speed_m_s=m.max_mean_speed_m_s,
        max_clutches_plus_failures=m.max_clutches_plus_failures,
        r_lower=c.r_lower,
        r_upper=c.r_upper,
    )


# ======================================================================================
# Real-time skill β_r (eqs. 4-8)
# ======================================================================================

# Floor of the dimensionless jerk before its log: a path at constant velocity has no
# jerk at all (log10 0 = −inf); 1e-3 is 5 decades below a minimum-jerk reach (204.8).
_MIN_DIMENSIONLESS_JERK = 1e-3


@dataclass(frozen=True)
class RealTimeSkillConfig:
    """The real-time skill's parameters (YAML section `real_time`).

    Attributes:
        segment_s: σ, the segment over which G and S are taken, and β_r's update period [s].
        sample_rate_hz: the rate the tool-tip positions are resampled to [Hz].
        filter_cutoff_hz: cut-off of the zero-phase Butterworth low-pass [Hz].
        filter_order: its order (the zero-phase pass doubles it).
        filter_margin_s: extra filtered motion on each side of the segment, dropped after
            filtering so the filter's edges do not reach G and S; β_r lags by this [s].
        still_speed_m_s: samples slower than this are left out of the curvature median,
            and a segment whose peak speed is below it has no G, S [m/s].
        curvature_floor_per_m: κ is floored here before its log (a straight path has
            κ = 0) [1/m].
        epsilon_smoothness: ε1 of eq. 8 (in log10 dimensionless jerk).
        epsilon_gracefulness: ε2 of eq. 8 (in log10 curvature [1/m]).
        initial: β_r before the first segment.
    """

    segment_s: float = 1.0
    sample_rate_hz: float = 100.0
    filter_cutoff_hz: float = 6.0
    filter_order: int = 2
    filter_margin_s: float = 0.1
    still_speed_m_s: float = 0.002
    curvature_floor_per_m: float = 0.01
    epsilon_smoothness: float = 4.5
    epsilon_gracefulness: float = 2.5
    initial: float = 0.5

    def __post_init__(self) -> None:
        f = "real_time."
        for name in ("segment_s", "sample_rate_hz", "filter_cutoff_hz", "still_speed_m_s",
                     "curvature_floor_per_m"):  # fmt: skip
            _check_finite(getattr(self, name), f + name, positive=True)
        for name in ("epsilon_smoothness", "epsilon_gracefulness"):
            _check_finite(getattr(self, name), f + name)
        _check_finite(self.filter_margin_s, f + "filter_margin_s", low=0.0)
        _check_probability(self.initial, f + "initial", open_interval=False)
        o = self.filter_order
        if isinstance(o, bool) or not isinstance(o, int) or not 1 <= o <= 8:
            raise ConfigError(f"expected an integer in 1..8, got {o!r}", field=f + "filter_order")
        if not self.filter_cutoff_hz < self.sample_rate_hz / 2:
            raise ConfigError(
                f"expected a cut-off below the Nyquist frequency "
                f"({self.sample_rate_hz / 2:g} Hz), got {self.filter_cutoff_hz}",
                field=f + "filter_cutoff_hz",
            )
        if self.segment_samples < 10:
            raise ConfigError(
                f"a segment of {self.segment_s:g} s at {self.sample_rate_hz:g} Hz has "
                f"{self.segment_samples} samples; it needs 10 at least",
                field=f + "segment_s",
            )
        if self.window_samples <= 6 * ((o + 1) // 2) + 3:
            raise ConfigError(
                f"{self.window_samples} samples are too few for a zero-phase filter of order {o}",
                field=f + "segment_s",
            )

    @property
    def segment_samples(self) -> int:
        """Samples in one segment, both ends included."""
        return round(self.segment_s * self.sample_rate_hz) + 1

    @property
    def margin_samples(self) -> int:
        """Samples of margin on each side of the segment."""
        return round(self.filter_margin_s * self.sample_rate_hz)

    @property
    def window_samples(self) -> int:
        """Samples `real_time_skill` takes: the segment and its two margins."""
        return self.segment_samples + 2 * self.margin_samples


def curvature_per_m(velocity_m_s: npt.ArrayLike, acceleration_m_s2: npt.ArrayLike) -> FloatArray:
    """Eq. 5: κ = ‖λ̇ × λ̈‖ / ‖λ̇‖³ at each sample [1/m] (inf where the speed is 0).

    Args:
        velocity_m_s: (n, 3) λ̇.
        acceleration_m_s2: (n, 3) λ̈.

    Returns:
        (n,) κ; a circle of radius r has κ = 1/r, a straight line 0.
    """
    v = np.asarray(velocity_m_s, dtype=np.float64).reshape(-1, 3)
    a = np.asarray(acceleration_m_s2, dtype=np.float64).reshape(-1, 3)
    cross = np.linalg.norm(np.cross(v, a), axis=1)
    speed3 = np.linalg.norm(v, axis=1) ** 3
    return np.divide(cross, speed3, out=np.full_like(cross, np.inf), where=speed3 > 0)


def gracefulness(
    velocity_m_s: npt.ArrayLike,
    acceleration_m_s2: npt.ArrayLike,
    *,
    still_speed_m_s: float,
    curvature_floor_per_m: float,
) -> float | None:
    """Eq. 4: G = median log10 κ over the segment's samples.

    Samples slower than `still_speed_m_s` are left out (their curvature is undefined, or
    noise); κ is floored at `curvature_floor_per_m` (a straight path has κ = 0).

    Returns:
        G [log10(1/m)], or None when no sample moves.
    """
    v = np.asarray(velocity_m_s, dtype=np.float64).reshape(-1, 3)
    moving = np.linalg.norm(v, axis=1) > still_speed_m_s
    if not np.any(moving):
        return None
    k = curvature_per_m(v[moving], np.asarray(acceleration_m_s2, np.float64).reshape(-1, 3)[moving])
    return float(np.median(np.log10(np.maximum(k, curvature_floor_per_m))))


def dimensionless_jerk(jerk_m_s3: npt.ArrayLike, peak_speed_m_s: float, dt_s: float) -> float:
    """Eq. 7: φ = σ³ / v_p² · ∫ ‖d³λ/dt³‖² dt over the segment (trapezoidal rule).

    The paper prints σ⁵ / v_p², which is not dimensionless (s²); σ³ / v_p² is the
    dimensionless jerk of its reference (Hogan & Sternad 2009, ref. [15]) and gives the
    same number at the paper's σ = 1 s. A minimum-jerk reach filling the segment gives
    φ = 720 / 1.875² = 204.8 whatever its length and duration.

    Args:
        jerk_m_s3: (n, 3) d³λ/dt³ at n samples spaced `dt_s`; σ = (n − 1)·dt_s.
        peak_speed_m_s: v_p, the peak speed in the segment [m/s], positive.
        dt_s: sample spacing [s].

    Raises:
        ValueError: a peak speed that is not positive.
    """
    if not peak_speed_m_s > 0:
        raise ValueError(f"the peak speed must be positive, got {peak_speed_m_s}")
    j = np.asarray(jerk_m_s3, dtype=np.float64).reshape(-1, 3)
    sigma_s = (j.shape[0] - 1) * dt_s
    integral = float(np.trapezoid(np.sum(j * j, axis=1), dx=dt_s))
    return sigma_s**3 / peak_speed_m_s**2 * integral


def smoothness(phi: float) -> float:
    """Eq. 6: S = log10 φ (floored at φ = 1e-3; see `real_time_skill` for the median)."""
    return math.log10(max(phi, _MIN_DIMENSIONLESS_JERK))


def real_time_skill_level(
    smoothness_log: float, gracefulness_log: float, epsilon_1: float, epsilon_2: float
) -> float:
    """Eq. 8: β_r = max(1 / (1 + e^(S − ε1)), 1 / (1 + e^(G − ε2)))."""
    return max(_logistic(epsilon_1 - smoothness_log), _logistic(epsilon_2 - gracefulness_log))


class SkillSegment(NamedTuple):
    """One segment's real-time skill.

    Attributes:
        gracefulness: G (eq. 4) [log10(1/m)].
        smoothness: S (eq. 6) [log10 of a dimensionless number].
        beta_r: β_r (eq. 8) in (0, 1).
    """

    gracefulness: float
    smoothness: float
    beta_r: float


def butterworth_sos(config: RealTimeSkillConfig) -> FloatArray:
    """Second-order sections of the low-pass `real_time_skill` uses."""
    # scipy.signal takes 0.8 s to import; only this function and the filter need it.
    from scipy import signal

    sos = signal.butter(
        config.filter_order, config.filter_cutoff_hz, fs=config.sample_rate_hz, output="sos"
    )
    return np.asarray(sos, dtype=np.float64)


def real_time_skill(
    positions_m: npt.ArrayLike, config: RealTimeSkillConfig, sos: FloatArray | None = None
) -> SkillSegment | None:
    """G, S and β_r (eqs. 4-8) of one segment of tool-tip positions.

    The positions are low-pass filtered first (the paper: the log dimensionless jerk is
    sensitive to noise): the straight line from the first to the last sample is taken
    out, the rest filtered by a zero-phase Butterworth (`sosfiltfilt`), the line put back
    (a constant velocity then passes exactly, with no edge transient). Velocity,
    acceleration and jerk are central differences. The margins are dropped and G, S
    taken over the segment between them.

    S is the log of the segment's one dimensionless jerk: eq. 7 integrates over the whole
    segment, so the "median" of eq. 6 is over a single value (unlike eq. 4, whose κ is a
    value per sample).

    Args:
        positions_m: (config.window_samples, 3) tool-tip positions at
            config.sample_rate_hz [m]: the margin, the segment, the margin.
        config: the parameters.
        sos: the filter (`butterworth_sos(config)`), to skip designing it per call.

    Returns:
        The segment's skill, or None when the tool stood still (peak speed below
        config.still_speed_m_s: curvature and dimensionless jerk are undefined); the
        caller then keeps its previous β_r.

    Raises:
        ValueError: positions of the wrong shape or not finite.
    """
    from scipy import signal

    p = np.asarray(positions_m, dtype=np.float64)
    n = config.window_samples
    if p.shape != (n, 3):
        raise ValueError(f"expected ({n}, 3) positions, got {p.shape}")
    if not np.all(np.isfinite(p)):
        raise ValueError("positions must be finite")
    if sos is None:
        sos = butterworth_sos(config)
    line = p[0] + np.outer(np.linspace(0.0, 1.0, n), p[-1] - p[0])
    filtered = np.asarray(signal.sosfiltfilt(sos, p - line, axis=0)) + line
    dt_s = 1.0 / config.sample_rate_hz
    v = np.gradient(filtered, dt_s, axis=0)
    a = np.gradient(v, dt_s, axis=0)
    j = np.gradient(a, dt_s, axis=0)
    m = config.margin_samples
    seg = slice(m, n - m)
    v, a, j = v[seg], a[seg], j[seg]
    peak = float(np.max(np.linalg.norm(v, axis=1)))
    if not peak > config.still_speed_m_s:
        return None
    g = gracefulness(
        v,
        a,
        still_speed_m_s=config.still_speed_m_s,
        curvature_floor_per_m=config.curvature_floor_per_m,
    )
    if g is None:  # not reached: the peak sample moves
        return None
    s = smoothness(dimensionless_jerk(j, peak, dt_s))
    beta = real_time_skill_level(s, g, config.epsilon_smoothness, config.epsilon_gracefulness)
    return SkillSegment(g, s, beta)


# ======================================================================================
# Task awareness γ_d, γ_m (eqs. 9-10)
# ======================================================================================


def distance_factor(theta_mm: float, gamma_do: float, delta_d_mm: float) -> float:
    """Eq. 9: γ_d = (1 − γ_do) + γ_do · 2 / (1 + e^(δ_d − θ)), in (1 − γ_do, 1 + γ_do).

    Args:
        theta_mm: θ, the distance to the nearest critical area [mm] (inf: none).
        gamma_do: γ_do, the half-range.
        delta_d_mm: δ_d, the distance where γ_d = 1 [mm].
    """
    if math.isnan(theta_mm):
        raise ValueError("theta_mm must not be NaN")
    return (1.0 - gamma_do) + gamma_do * 2.0 * _logistic(theta_mm - delta_d_mm)


def model_factor(xi: int, levels: int, gamma_mo: float) -> float:
    """Eq. 10: γ_m(ξ) = (1 − γ_mo) + γ_mo · 2ξ / (N − 1), in [1 − γ_mo, 1 + γ_mo].

    Args:
        xi: ξ, the precise degree of the current surgeme, 0..N − 1.
        levels: N ≥ 2, the number of precise degrees.
        gamma_mo: γ_mo, the half-range.

    Raises:
        ValueError: ξ outside 0..N − 1 or N < 2.
    """
    if levels < 2:
        raise ValueError(f"levels (N) must be >= 2, got {levels}")
    if isinstance(xi, bool) or not isinstance(xi, (int, np.integer)) or not 0 <= xi < levels:
        raise ValueError(f"the precise degree must be an integer in 0..{levels - 1}, got {xi!r}")
    return (1.0 - gamma_mo) + gamma_mo * 2.0 * int(xi) / (levels - 1)


@dataclass(frozen=True)
class Surgeme:
    """One surgeme of Table I.

    Attributes:
        description: what it is.
        precise_degree: N → ξ, its precise degree with N levels.
    """

    description: str
    precise_degree: Mapping[int, int]


TABLE_I: dict[str, Surgeme] = {
    "S1": Surgeme("Transfer Object Operation", {2: 1, 3: 1, 4: 2}),
    "S2": Surgeme("Grasp Object with Right Hand", {2: 1, 3: 2, 4: 3}),
    "S3": Surgeme("Move to Next Target with Right Hand", {2: 0, 3: 0, 4: 0}),
    "S4": Surgeme("Locate Object with Right Hand", {2: 1, 3: 1, 4: 1}),
    "S5": Surgeme("Grasp Object with Left Hand", {2: 1, 3: 2, 4: 3}),
    "S6": Surgeme("Move to Next Target with Left Hand", {2: 0, 3: 0, 4: 0}),
    "S7": Surgeme("Locate Object with Left Hand", {2: 1, 3: 1, 4: 1}),
}


@dataclass(frozen=True)
class TaskConfig:
    """The task awareness's parameters (YAML section `task`; paper III.B).

    Attributes:
        gamma_do: γ_do of eq. 9 (paper: 0.1).
        delta_d_mm: δ_d of eq. 9 [mm] (paper: 10).
        gamma_mo: γ_mo of eq. 10 (paper: 0.1).
        levels: N of eq. 10 (paper: 2).
        surgemes: name → surgeme (Table I).
    """

    gamma_do: float = 0.1
    delta_d_mm: float = 10.0
    gamma_mo: float = 0.1
    levels: int = 2
    surgemes: Mapping[str, Surgeme] = field(default_factory=lambda: dict(TABLE_I))

    def __post_init__(self) -> None:
        for name in ("gamma_do", "gamma_mo"):
            v = getattr(self, name)
            _check_finite(v, f"task.{name}", low=0.0)
            if not v < 1.0:
                raise ConfigError(f"expected a number in [0, 1), got {v}", field=f"task.{name}")
        _check_finite(self.delta_d_mm, "task.delta_d_mm")
        n = self.levels
        if isinstance(n, bool) or not isinstance(n, int) or n < 2:
            raise ConfigError(f"expected an integer >= 2, got {n!r}", field="task.levels")
        for name, s in self.surgemes.items():
            if n not in s.precise_degree:
                raise ConfigError(
                    f"no precise degree for N = {n} levels (key 'n{n}')",
                    field=f"task.surgemes.{name}",
                )
            for levels, xi in s.precise_degree.items():
                if isinstance(xi, bool) or not isinstance(xi, int) or not 0 <= xi < levels:
                    raise ConfigError(
                        f"expected a precise degree in 0..{levels - 1}, got {xi!r}",
                        field=f"task.surgemes.{name}.n{levels}",
                    )

    def precise_degree(self, surgeme: str) -> int:
        """ξ of a surgeme at the configured N.

        Raises:
            KeyError: an unknown surgeme (the message lists the known ones).
        """
        if surgeme not in self.surgemes:
            raise KeyError(f"unknown surgeme {surgeme!r}; known: {', '.join(self.surgemes)}")
        return self.surgemes[surgeme].precise_degree[self.levels]


# ======================================================================================
# The ratio R(t) (eqs. 11-12), bounded and smoothed
# ======================================================================================


def scaling_ratio(
    beta_b: float, beta_r: float, gamma_d: float, gamma_m: float, p_alpha: float
) -> float:
    """Eqs. 11-12: R = f1 − f2 with f1 = β_b + β_r·γ_d and f2 = γ_m·P(α) (unbounded)."""
    return beta_b + beta_r * gamma_d - gamma_m * p_alpha


@dataclass(frozen=True)
class RatioConfig:
    """Bounds and smoothing of R(t) (YAML section `ratio`).

    Attributes:
        minimum: lower bound of R (paper IV.A: 0.1).
        maximum: upper bound of R (paper IV.A: 0.6).
        initial: R before the first update, and after `reset` (the dVRK's fixed 0.2), so
            switching from the fixed ratio to the adaptive one does not step.
        time_constant_s: τ of the first-order low-pass toward the bounded eq. 11 [s]
            (0: none, the rate limit alone).
        rate_limit_per_s: the most R may change per second [1/s].
        idle_tool: the ratio of the tool not being operated is at most this (R(t) is the
            situation of the tool the operator moves; the other one, held still, keeps
            the most precise scale so its resting hand's tremor moves it least).
            `maximum`: one ratio for both tools, as the paper.
    """

    minimum: float = 0.1
    maximum: float = 0.6
    initial: float = 0.2
    time_constant_s: float = 0.15
    rate_limit_per_s: float = 1.5
    idle_tool: float = 0.1

    def __post_init__(self) -> None:
        _check_finite(self.minimum, "ratio.minimum", positive=True)
        _check_finite(self.maximum, "ratio.maximum", positive=True)
        if not self.minimum <= self.maximum:
            raise ConfigError(
                f"expected maximum >= minimum ({self.minimum}), got {self.maximum}",
                field="ratio.maximum",
            )
        _check_finite(self.initial, "ratio.initial")
        if not self.minimum <= self.initial <= self.maximum:
            raise ConfigError(
                f"expected a number in [{self.minimum:g}, {self.maximum:g}], got {self.initial}",
                field="ratio.initial",
            )
        _check_finite(self.time_constant_s, "ratio.time_constant_s", low=0.0)
        _check_finite(self.rate_limit_per_s, "ratio.rate_limit_per_s", positive=True)
        _check_finite(self.idle_tool, "ratio.idle_tool")
        if not self.minimum <= self.idle_tool <= self.maximum:
            raise ConfigError(
                f"expected a number in [{self.minimum:g}, {self.maximum:g}], got {self.idle_tool}",
                field="ratio.idle_tool",
            )


class RatioSmoother:
    """The bounded eq. 11 → R(t): a first-order low-pass, then a rate limit.

    Each update moves R toward the target clipped to [minimum, maximum] by
    (1 − e^(−dt/τ)) of the gap, and by at most rate_limit·dt; R therefore stays within
    the bounds and never steps.
    """

    def __init__(self, config: RatioConfig | None = None) -> None:
        self.config = config or RatioConfig()
        self.value = self.config.initial

    def reset(self, value: float | None = None) -> None:
        """Start again from `value` (default: the configured initial ratio), clipped."""
        c = self.config
        v = c.initial if value is None or not math.isfinite(value) else value
        self.value = min(c.maximum, max(c.minimum, v))

    def update(self, target: float, dt_s: float) -> float:
        """R after `dt_s` more seconds toward `target` (dt ≤ 0 or a NaN keeps R)."""
        c = self.config
        if not dt_s > 0 or math.isnan(target) or not math.isfinite(dt_s):
            return self.value
        goal = min(c.maximum, max(c.minimum, target))
        gap = goal - self.value
        step = gap if c.time_constant_s == 0 else gap * -math.expm1(-dt_s / c.time_constant_s)
        limit = c.rate_limit_per_s * dt_s
        step = max(-limit, min(limit, step))
        self.value = min(c.maximum, max(c.minimum, self.value + step))
        return self.value


# ======================================================================================
# Configuration
# ======================================================================================


@dataclass(frozen=True)
class ScalingConfig:
    """Every parameter of the adaptive ratio (mapping/scaling.yaml).

    Attributes:
        situation: the fuzzy Bayesian network (α).
        baseline: the baseline skill (β_b).
        real_time: the real-time skill (β_r).
        task: the task awareness (γ_d, γ_m).
        ratio: bounds and smoothing of R(t).
    """

    situation: SituationConfig = field(default_factory=SituationConfig)
    baseline: BaselineConfig = field(default_factory=BaselineConfig)
    real_time: RealTimeSkillConfig = field(default_factory=RealTimeSkillConfig)
    task: TaskConfig = field(default_factory=TaskConfig)
    ratio: RatioConfig = field(default_factory=RatioConfig)


_CHILD_KEYS = ("p_true_if_precise", "p_true_if_not_precise")
_EVIDENCE_KEYS = ("midpoint", "width", "p_small_if_true", "p_small_if_false")
_SITUATION_CHILDREN = ("tool_tissue", "dexterous", "bimanual")
_SITUATION_EVIDENCE = (
    "object_distance_mm",
    "linear_speed_mm_s",
    "rotational_speed_deg_s",
    "tool_distance_mm",
)
_BASELINE_INTS = ("max_clutches_plus_failures",)
_REAL_TIME_INTS = ("filter_order",)
_LEVEL_KEY = re.compile(r"n(\d+)")


def _numbers(sec: YamlValue, default: Any, names: Iterable[str], ints: Iterable[str] = ()):
    ints = tuple(ints)
    out: dict[str, Any] = {}
    for name in names:
        kv = sec.key(name, default=getattr(default, name))
        out[name] = kv.integer() if name in ints else kv.number()
    return out


def _section(root: YamlValue, name: str, allowed: Sequence[str]) -> YamlValue:
    v = root.key(name, default={})
    if v.value is None:
        v = YamlValue(v.doc, v.keys, {})
    return v.mapping(allowed=allowed)


def _field_names(cls: Any) -> tuple[str, ...]:
    return tuple(cls.__dataclass_fields__)


def _surgemes(v: YamlValue) -> dict[str, Surgeme]:
    v.mapping()
    if not v.value:
        raise v.error("expected at least one surgeme")
    out: dict[str, Surgeme] = {}
    for name in v.value:
        sv = v.key(str(name)).mapping()
        description = ""
        degrees: dict[int, int] = {}
        for key in sv.value:
            kv = sv.key(str(key))
            m = _LEVEL_KEY.fullmatch(str(key))
            if key == "description":
                description = kv.string()
            elif m is not None and int(m.group(1)) >= 2:
                levels = int(m.group(1))
                degrees[levels] = kv.integer(min_value=0, max_value=levels - 1)
            else:
                raise kv.error(
                    f"unknown key '{key}'; valid keys: 'description' and 'n<N>' (the precise "
                    "degree with N >= 2 levels, e.g. 'n2')"
                )
        out[str(name)] = Surgeme(description, degrees)
    return out


def _relocate(doc: YamlDoc, exc: ConfigError) -> ConfigError:
    """A dataclass's `ConfigError` (field only) at the YAML key it names."""
    v = doc.root()
    for k in (exc.field or "").split("."):
        if not k or not v.has(k):
            break
        v = v.key(k)
    return v.error(exc.reason)


def load_scaling_config(path: str | Path | None = None) -> ScalingConfig:
    """The adaptive scaling's parameters (the shipped mapping/scaling.yaml when `path` is
    None). A key left out takes the dataclass default (the shipped value).

    Raises:
        ConfigError: naming the file, line and key of the first problem.
    """
    doc = YamlDoc.from_file(path or DEFAULT_SCALING_PATH)
    root = doc.root()
    if root.value is None:
        root = YamlValue(doc, (), {})
    root.mapping(allowed=_field_names(ScalingConfig))
    try:
        d = SituationConfig()
        sec = _section(
            root, "situation", ("prior_precise", *_SITUATION_CHILDREN, *_SITUATION_EVIDENCE)
        )
        kw: dict[str, Any] = _numbers(sec, d, ("prior_precise",))
        for name in _SITUATION_CHILDREN:
            sub = _section(sec, name, _CHILD_KEYS)
            try:
                kw[name] = ChildNode(**_numbers(sub, getattr(d, name), _CHILD_KEYS))
            except ConfigError as exc:
                raise sub.key(exc.field or "", default=None).error(exc.reason) from exc
        for name in _SITUATION_EVIDENCE:
            sub = _section(sec, name, _EVIDENCE_KEYS)
            try:
                kw[name] = FuzzyEvidence(**_numbers(sub, getattr(d, name), _EVIDENCE_KEYS))
            except ConfigError as exc:
                raise sub.key(exc.field or "", default=None).error(exc.reason) from exc
        situation = SituationConfig(**kw)

        names = _field_names(BaselineConfig)
        sec = _section(root, "baseline", names)
        baseline = BaselineConfig(**_numbers(sec, BaselineConfig(), names, _BASELINE_INTS))

        names = _field_names(RealTimeSkillConfig)
        sec = _section(root, "real_time", names)
        real_time = RealTimeSkillConfig(
            **_numbers(sec, RealTimeSkillConfig(), names, _REAL_TIME_INTS)
        )

        dt = TaskConfig()
        sec = _section(root, "task", _field_names(TaskConfig))
        kw = _numbers(sec, dt, ("gamma_do", "delta_d_mm", "gamma_mo", "levels"), ("levels",))
        sv = sec.key("surgemes", default=None)
        surgemes = dict(TABLE_I) if sv.value is None else _surgemes(sv)
        task = TaskConfig(surgemes=surgemes, **kw)

        names = _field_names(RatioConfig)
        sec = _section(root, "ratio", names)
        ratio = RatioConfig(**_numbers(sec, RatioConfig(), names))
    except ConfigError as exc:
        if exc.path is not None:
            raise
        raise _relocate(doc, exc) from exc
    return ScalingConfig(situation, baseline, real_time, task, ratio)


# ======================================================================================
# The scalers
# ======================================================================================


@dataclass(frozen=True)
class ScalingEvidence:
    """What the ratio is computed from, one frame.

    Attributes:
        object_distance_mm: OD (eq. 2), tool to the nearest critical area [mm].
        linear_speed_mm_s: LV (eq. 2), tool-tip speed [mm/s].
        rotational_speed_deg_s: RV (eq. 2), tool rotation rate [deg/s].
        tool_distance_mm: TD (eq. 2), between the two tool tips [mm]; inf with one tool.
        critical_distance_mm: θ (eq. 9), tool tip to the nearest critical-area centre [mm];
            inf without critical areas.
        precise_degree: ξ (eq. 10) of the current surgeme, 0..N − 1; None when no
            surgeme is known (then γ_m = 1, the middle of its range).
        tip_pos_m: (3,) the (right) tool tip's position [m] for the real-time skill
            window, in any fixed frame; None adds no sample.

    Raises:
        ValueError: a NaN, a negative speed or a tip position that is not 3 finite numbers.
    """

    object_distance_mm: float = math.inf
    linear_speed_mm_s: float = 0.0
    rotational_speed_deg_s: float = 0.0
    tool_distance_mm: float = math.inf
    critical_distance_mm: float = math.inf
    precise_degree: int | None = None
    tip_pos_m: tuple[float, float, float] | None = None

    def __post_init__(self) -> None:
        for name in ("object_distance_mm", "tool_distance_mm", "critical_distance_mm"):
            if math.isnan(getattr(self, name)):
                raise ValueError(f"{name} must not be NaN")
        for name in ("linear_speed_mm_s", "rotational_speed_deg_s"):
            v = getattr(self, name)
            if not v >= 0:  # NaN fails too
                raise ValueError(f"{name} must be a speed >= 0, got {v}")
        p = self.tip_pos_m
        if p is not None and (len(p) != 3 or not all(math.isfinite(x) for x in p)):
            raise ValueError(f"tip_pos_m must be 3 finite numbers, got {p!r}")


@dataclass(frozen=True)
class ScalingState:
    """Every factor of R(t) at one update, for the viewer and the recording.

    Attributes:
        t_s: the update's time [s].
        ratio: R(t), bounded and smoothed: the scale to apply.
        ratio_raw: eq. 11 as computed, before bounds and smoothing.
        alpha_s: P(tool-tissue interaction).
        alpha_m: P(dexterous operation).
        alpha_i: P(bimanual operation).
        p_alpha: P(precise operation | α_s, α_m, α_i).
        beta_b: baseline skill (eq. 3).
        beta_r: real-time skill (eq. 8) of the last segment, held between segments.
        gamma_d: pre-operative data factor (eq. 9).
        gamma_m: pre-trained model factor (eq. 10).
        gracefulness: G of the last segment; None before the first, or if the tool
            stood still in it.
        smoothness: S of the last segment; None likewise.
        adaptive: False for `FixedScaler`, whose factors are neutral (α = P(α) = 0,
            β_r = 0, γ = 1, β_b = R) so eq. 11 still reads R.
        idle_ratio: the ratio of the tool not being operated is at most this (None:
            `ratio` for both, as the fixed scaler).
    """

    t_s: float
    ratio: float
    ratio_raw: float
    alpha_s: float
    alpha_m: float
    alpha_i: float
    p_alpha: float
    beta_b: float
    beta_r: float
    gamma_d: float
    gamma_m: float
    gracefulness: float | None = None
    smoothness: float | None = None
    adaptive: bool = True
    idle_ratio: float | None = None


class Scaler(Protocol):
    """The motion-scaling interface: one `update` per frame."""

    def update(self, t_s: float, evidence: ScalingEvidence, hold: bool = False) -> ScalingState:
        """The ratio and its factors at time `t_s` [s]; `hold`: the master is clutched
        (or the operator away), the ratio stays as it is."""
        ...

    def reset(self) -> None:
        """Start again (a new session or after an emergency stop)."""
        ...


class FixedScaler:
    """A fixed ratio, the dVRK's default 0.2, behind the `Scaler` interface."""

    def __init__(self, ratio: float = 0.2) -> None:
        if not (_is_number(ratio) and math.isfinite(ratio) and ratio > 0):
            raise ValueError(f"the ratio must be a positive number, got {ratio!r}")
        self.ratio = float(ratio)

    def update(self, t_s: float, evidence: ScalingEvidence, hold: bool = False) -> ScalingState:
        """The fixed ratio, whatever the evidence."""
        r = self.ratio
        return ScalingState(t_s, r, r, 0.0, 0.0, 0.0, 0.0, r, 0.0, 1.0, 1.0, adaptive=False)

    def reset(self) -> None:
        """Nothing to forget."""


class AdaptiveScaler:
    """R(t) from the frame's evidence (eqs. 1-12), one update per frame.

    α and γ are computed at every update; β_r at the end of each σ segment (paper
    II.C.2), from the tool-tip positions the updates brought, resampled to the
    configured rate; between segments it holds. The first segment ends once a whole
    window (σ and two filter margins) of positions is in. The per-update cost is a few
    microseconds of float arithmetic; the filter runs once per segment.

    Args:
        config: the parameters (default: the dataclass defaults = the shipped YAML).
        beta_b: the operator's baseline skill (`baseline_skill_level`); None: no
            history, R_d.
    """

    def __init__(self, config: ScalingConfig | None = None, *, beta_b: float | None = None) -> None:
        self.config = c = config or ScalingConfig()
        b = c.baseline.r_lower if beta_b is None else beta_b
        if not (_is_number(b) and math.isfinite(b)):
            raise ValueError(f"beta_b must be a finite number, got {beta_b!r}")
        self.beta_b = float(b)
        self._network = SituationNetwork(c.situation)
        rt = c.real_time
        self._sos = butterworth_sos(rt)
        self._dt_s = 1.0 / rt.sample_rate_hz
        self._window_span_s = (rt.window_samples - 1) * self._dt_s
        self._smoother = RatioSmoother(c.ratio)
        self._times: deque[float] = deque()
        self._positions: deque[tuple[float, float, float]] = deque()
        self.reset()

    def reset(self) -> None:
        """Forget the motion window, β_r and the smoothed ratio."""
        self._times.clear()
        self._positions.clear()
        self._smoother.reset()
        self._beta_r = self.config.real_time.initial
        self._gracefulness: float | None = None
        self._smoothness: float | None = None
        self._t_prev: float | None = None
        self._next_segment_s: float | None = None

    @property
    def ratio(self) -> float:
        """The current R(t)."""
        return self._smoother.value

    def update(self, t_s: float, evidence: ScalingEvidence, hold: bool = False) -> ScalingState:
        """R(t) and its factors at time `t_s`.

        Args:
            t_s: the frame's time [s]; one not after the previous update keeps R, the
                motion window and β_r as they are (the factors are still reported).
            evidence: the frame's evidence.
            hold: the master is clutched (or the operator is away): R, the motion window
                and β_r stay as they are while time goes on (the factors are still
                reported). The slaves stand still meanwhile, so the situation has not
                changed; a ratio that moved while the operator repositions the hand would
                greet the release with a gain the operator has not seen.

        Raises:
            ValueError: `t_s` not finite, or ξ outside 0..N − 1.
        """
        if not math.isfinite(t_s):
            raise ValueError(f"t_s must be finite, got {t_s}")
        c = self.config
        e = evidence
        dt_s = 0.0 if self._t_prev is None else t_s - self._t_prev
        if hold:
            if self._t_prev is None or dt_s > 0:
                self._t_prev = t_s
                if self._next_segment_s is not None:
                    self._next_segment_s += dt_s  # the segment clock counts motion time
            dt_s = 0.0
        elif self._t_prev is None or dt_s > 0:
            self._t_prev = t_s
            if e.tip_pos_m is not None:
                self._add_sample(t_s, e.tip_pos_m)
            if self._next_segment_s is None:
                self._next_segment_s = t_s + self._window_span_s
            elif t_s >= self._next_segment_s - 1e-9:
                self._end_segment(t_s)
                seg = c.real_time.segment_s
                while self._next_segment_s <= t_s + 1e-9:
                    self._next_segment_s += seg
        a_s, a_m, a_i, p_alpha = self._network.infer(
            e.object_distance_mm, e.linear_speed_mm_s, e.rotational_speed_deg_s, e.tool_distance_mm
        )
        t = c.task
        gamma_d = distance_factor(e.critical_distance_mm, t.gamma_do, t.delta_d_mm)
        xi = e.precise_degree
        gamma_m = 1.0 if xi is None else model_factor(xi, t.levels, t.gamma_mo)
        raw = scaling_ratio(self.beta_b, self._beta_r, gamma_d, gamma_m, p_alpha)
        ratio = self._smoother.update(raw, dt_s)
        return ScalingState(
            t_s=t_s,
            ratio=ratio,
            ratio_raw=raw,
            alpha_s=a_s,
            alpha_m=a_m,
            alpha_i=a_i,
            p_alpha=p_alpha,
            beta_b=self.beta_b,
            beta_r=self._beta_r,
            gamma_d=gamma_d,
            gamma_m=gamma_m,
            gracefulness=self._gracefulness,
            smoothness=self._smoothness,
            idle_ratio=c.ratio.idle_tool,
        )

    def _add_sample(self, t_s: float, p: tuple[float, float, float]) -> None:
        self._times.append(t_s)
        self._positions.append((float(p[0]), float(p[1]), float(p[2])))
        start = t_s - self._window_span_s
        while len(self._times) > 2 and self._times[1] <= start:
            self._times.popleft()
            self._positions.popleft()

    def _end_segment(self, t_s: float) -> None:
        rt = self.config.real_time
        start = t_s - self._window_span_s
        if len(self._times) < 2 or self._times[0] > start + 1e-9:
            return  # the positions do not cover the window: keep β_r
        times = np.fromiter(self._times, dtype=np.float64, count=len(self._times))
        pos = np.array(self._positions, dtype=np.float64)
        grid = start + np.arange(rt.window_samples) * self._dt_s
        window = np.column_stack([np.interp(grid, times, pos[:, k]) for k in range(3)])
        seg = real_time_skill(window, rt, self._sos)
        if seg is None:  # the tool stood still: no skill to judge, keep β_r
            self._gracefulness = self._smoothness = None
            return
        self._gracefulness, self._smoothness, self._beta_r = seg
