"""The adaptive motion-scaling ratio: each equation against values worked by hand."""

from __future__ import annotations

import dataclasses
import itertools
import json
import math
import time

import numpy as np
import pytest

from mapping.scaling import (
    AdaptiveScaler,
    BaselineConfig,
    BaselineMaxima,
    ChildNode,
    FixedScaler,
    FuzzyEvidence,
    OperatorHistory,
    RatioConfig,
    RatioSmoother,
    RealTimeSkillConfig,
    ScalingConfig,
    ScalingEvidence,
    SituationConfig,
    SituationNetwork,
    TaskConfig,
    TrialRecord,
    baseline_skill,
    baseline_skill_level,
    curvature_per_m,
    database_maxima,
    dimensionless_jerk,
    distance_factor,
    fuzzy_posterior,
    gracefulness,
    linear_speed_mm_s,
    load_operator_history,
    load_scaling_config,
    model_factor,
    nearest_distance_mm,
    object_distance,
    real_time_skill,
    real_time_skill_level,
    rotational_speed_deg_s,
    scaling_ratio,
    smoothness,
    tool_distance_mm,
)
from sim.errors import ConfigError

RT = RealTimeSkillConfig()

# The network the hand-worked values below were worked with: scaling.yaml's values before
# they were measured on the simulated operators (tool-tissue 0.8 / 0.2, OD midpoint 10,
# P(small | ¬tool-tissue) 0.2, LV midpoint 20, width 6), given in full so that a re-tuned
# default does not move them.
WORKED_SITUATION = SituationConfig(
    prior_precise=0.5,
    tool_tissue=ChildNode(0.8, 0.2),
    dexterous=ChildNode(0.6, 0.4),
    bimanual=ChildNode(0.7, 0.2),
    object_distance_mm=FuzzyEvidence(10.0, 3.0, 0.9, 0.2),
    linear_speed_mm_s=FuzzyEvidence(20.0, 6.0, 0.3, 0.8),
    rotational_speed_deg_s=FuzzyEvidence(30.0, 10.0, 0.3, 0.8),
    tool_distance_mm=FuzzyEvidence(30.0, 8.0, 0.9, 0.1),
)


def window_times(config: RealTimeSkillConfig = RT) -> np.ndarray:
    """Sample times of a `real_time_skill` window, the segment spanning [0, σ]."""
    m = config.filter_margin_s
    return np.linspace(-m, config.segment_s + m, config.window_samples)


def min_jerk(t: np.ndarray, amplitude_m: np.ndarray, duration_s: float = 1.0) -> np.ndarray:
    tau = np.clip(t / duration_s, 0.0, 1.0)
    return np.outer(10 * tau**3 - 15 * tau**4 + 6 * tau**5, amplitude_m)


def shaky_arc(t: np.ndarray, seed: int = 1) -> np.ndarray:
    """An arc of 30 mm radius with a 1 mm wobble at 3-5 Hz and 0.1 mm of sensor noise."""
    arc = np.stack([0.03 * np.cos(1.5 * t), 0.03 * np.sin(1.5 * t), 0 * t], axis=1)
    wobble = 0.001 * np.stack(
        [np.sin(2 * np.pi * 4 * t + 1), np.sin(2 * np.pi * 3.3 * t), np.sin(2 * np.pi * 5 * t + 2)],
        axis=1,
    )
    return arc + wobble + np.random.default_rng(seed).normal(0, 1e-4, arc.shape)


# -- eq. 1 --------------------------------------------------------------------------


def test_eq1_weights_each_fuzzy_states_posterior_by_its_grade():
    # P(small | T) = 0.9, P(small | F) = 0.2, prior 0.5 / 0.5, grades small 0.7, big 0.3:
    # P(T | small) = 0.45 / 0.55 = 0.818182, P(T | big) = 0.05 / 0.45 = 0.111111,
    # P̂(T) = 0.7 * 0.818182 + 0.3 * 0.111111 = 0.606061, P̂(F) = 0.393939.
    p = fuzzy_posterior([0.5, 0.5], [[0.9, 0.1], [0.2, 0.8]], [0.7, 0.3])
    np.testing.assert_allclose(p, [0.606061, 0.393939], atol=1e-6)


def test_eq1_with_one_hot_grades_is_bayes_rule_for_a_three_state_parent():
    # Joint of "small": 0.2*0.6 = 0.12, 0.3*0.5 = 0.15, 0.5*0.1 = 0.05; total 0.32.
    lik = [[0.6, 0.4], [0.5, 0.5], [0.1, 0.9]]
    p = fuzzy_posterior([0.2, 0.3, 0.5], lik, [1.0, 0.0])
    np.testing.assert_allclose(p, [0.375, 0.46875, 0.15625], atol=1e-12)


def test_eq1_is_literal_grades_that_do_not_sum_to_one_scale_the_result():
    full = fuzzy_posterior([0.5, 0.5], [[0.9, 0.1], [0.2, 0.8]], [1.0, 0.0])
    half = fuzzy_posterior([0.5, 0.5], [[0.9, 0.1], [0.2, 0.8]], [0.5, 0.0])
    np.testing.assert_allclose(half, full / 2)


@pytest.mark.parametrize(
    "prior, lik, mu, match",
    [
        ([0.5, 0.5], [[0.9, 0.1]], [1, 0], "expected prior"),
        ([0.6, 0.6], [[0.9, 0.1], [0.2, 0.8]], [1, 0], "prior"),
        ([0.5, 0.5], [[0.9, 0.2], [0.2, 0.8]], [1, 0], "likelihood"),
        ([0.5, 0.5], [[0.9, 0.1], [0.2, 0.8]], [1.5, 0], "grades"),
        ([0.5, 0.5], [[1.0, 0.0], [1.0, 0.0]], [0, 1], "zero probability"),
    ],
)
def test_eq1_refuses_what_is_not_a_probability(prior, lik, mu, match):
    with pytest.raises(ValueError, match=match):
        fuzzy_posterior(prior, lik, mu)


def test_membership_is_a_complementary_logistic():
    e = FuzzyEvidence(midpoint=10.0, width=3.0, p_small_if_true=0.9, p_small_if_false=0.2)
    assert e.small(10.0) == 0.5
    assert e.small(7.0) == pytest.approx(1 / (1 + math.exp(-1)))
    assert e.small(math.inf) == 0.0 and e.small(-math.inf) == 1.0
    assert e.small(1e6) == 0.0 and e.small(-1e6) == 1.0  # no overflow


# -- the network of Fig. 2 ----------------------------------------------------------


def test_alpha_s_at_the_od_midpoint_is_the_mean_of_its_two_posteriors():
    # P(tool-tissue) = 0.5*0.8 + 0.5*0.2 = 0.5; P(T | small) = 0.818182, P(T | big) = 0.111111.
    a_s, _, _, _ = SituationNetwork(WORKED_SITUATION).infer(10.0, 0.0, 0.0, math.inf)
    assert a_s == pytest.approx((0.45 / 0.55 + 0.05 / 0.45) / 2)


def test_alpha_i_with_one_tool_is_the_posterior_of_a_big_tool_distance():
    # P(bimanual) = 0.5*0.7 + 0.5*0.2 = 0.45; P(B | big) = 0.1*0.45 / (0.045 + 0.9*0.55).
    _, _, a_i, _ = SituationNetwork(WORKED_SITUATION).infer(10.0, 0.0, 0.0, math.inf)
    assert a_i == pytest.approx(0.045 / 0.54)


def test_alpha_m_runs_eq1_over_the_joint_fuzzy_states_of_lv_and_rv():
    net = SituationNetwork(WORKED_SITUATION)
    # Both big (infinite speeds): (0.7*0.7*0.5) / (0.245 + 0.2*0.2*0.5) = 0.924528.
    assert net.infer(10, math.inf, math.inf, math.inf)[1] == pytest.approx(0.245 / 0.265)
    # Both at their midpoints: the mean of the four joint posteriors
    # (s,s) 0.09/0.73, (s,b) = (b,s) 0.21/0.37, (b,b) 0.245/0.265.
    expected = (0.09 / 0.73 + 2 * 0.21 / 0.37 + 0.245 / 0.265) / 4
    assert net.infer(10, 20.0, 30.0, math.inf)[1] == pytest.approx(expected)


def test_the_root_combines_the_three_children_naive_bayes():
    net = SituationNetwork(WORKED_SITUATION)
    # All true: 0.8*0.6*0.7 = 0.336 against 0.2*0.4*0.2 = 0.016 -> 0.954545.
    assert net.precise_given(1, 1, 1) == pytest.approx(0.336 / 0.352)
    # All false: 0.2*0.4*0.3 = 0.024 against 0.8*0.6*0.8 = 0.384 -> 0.058824.
    assert net.precise_given(0, 0, 0) == pytest.approx(0.024 / 0.408)


def test_the_network_is_eq1_level_by_level():
    c = SituationConfig()
    net = SituationNetwork(c)
    od, lv, rv, td = 4.0, 35.0, 12.0, 22.0
    a_s, a_m, a_i, p = net.infer(od, lv, rv, td)

    def lik(e):
        return [[e.p_small_if_true, 1 - e.p_small_if_true],
                [e.p_small_if_false, 1 - e.p_small_if_false]]  # fmt: skip

    def prior(n):
        q = 0.5 * n.p_true_if_precise + 0.5 * n.p_true_if_not_precise
        return [q, 1 - q]

    def grades(e, x):
        return [e.small(x), 1 - e.small(x)]

    e = c.object_distance_mm
    assert a_s == pytest.approx(fuzzy_posterior(prior(c.tool_tissue), lik(e), grades(e, od))[0])
    e = c.tool_distance_mm
    assert a_i == pytest.approx(fuzzy_posterior(prior(c.bimanual), lik(e), grades(e, td))[0])
    lv_l, rv_l = lik(c.linear_speed_mm_s), lik(c.rotational_speed_deg_s)
    joint = [[lv_l[k][a] * rv_l[k][b] for a, b in itertools.product((0, 1), repeat=2)]
             for k in (0, 1)]  # fmt: skip
    g = [x * y for x, y in itertools.product(grades(c.linear_speed_mm_s, lv),
                                             grades(c.rotational_speed_deg_s, rv))]  # fmt: skip
    assert a_m == pytest.approx(fuzzy_posterior(prior(c.dexterous), joint, g)[0])
    kids = (c.tool_tissue, c.dexterous, c.bimanual)
    states = list(itertools.product((True, False), repeat=3))

    def p_state(n, s, k):
        q = n.p_true_if_precise if k == 0 else n.p_true_if_not_precise
        return q if s else 1 - q

    root_lik = [[math.prod(p_state(n, s, k) for n, s in zip(kids, st, strict=True))
                 for st in states] for k in (0, 1)]  # fmt: skip
    root_g = [math.prod(a if s else 1 - a for a, s in zip((a_s, a_m, a_i), st, strict=True))
              for st in states]  # fmt: skip
    assert p == pytest.approx(fuzzy_posterior([0.5, 0.5], root_lik, root_g)[0])


def test_close_grasping_is_more_precise_than_a_far_transport():
    net = SituationNetwork()
    grasp = net.infer(2.0, 5.0, 20.0, math.inf)[3]
    transport = net.infer(60.0, 40.0, 10.0, math.inf)[3]
    handover = net.infer(30.0, 10.0, 10.0, 10.0)[3]
    assert grasp > handover > transport


# -- eq. 2 --------------------------------------------------------------------------


def test_eq2_evidence_from_kinematics():
    assert object_distance([5.0, 3.0, 9.0], [4.0, 6.0]) == 4.0
    assert linear_speed_mm_s([0.101, 0.2, 0.3], [0.1, 0.2, 0.3], 0.01) == pytest.approx(100.0)
    c, s = math.cos(math.radians(1)), math.sin(math.radians(1))
    rz = [[c, -s, 0], [s, c, 0], [0, 0, 1]]
    assert rotational_speed_deg_s(rz, np.eye(3), 0.01) == pytest.approx(100.0)
    assert tool_distance_mm([0, 0, 0], [0.03, 0.04, 0]) == pytest.approx(50.0)
    centres = [[0.1, 0, 0], [0, 0.02, 0]]
    assert nearest_distance_mm([0, 0, 0], centres) == pytest.approx(20.0)
    assert nearest_distance_mm([0, 0, 0], np.zeros((0, 3))) == math.inf
    with pytest.raises(ValueError):
        linear_speed_mm_s([0, 0, 0], [0, 0, 0], 0.0)


# -- eq. 3 --------------------------------------------------------------------------


def test_eq3_takes_the_min_of_the_two_normalised_terms():
    # v 0.015 / 0.03 = 0.5, (n_c + n_f) 2 / 8 = 0.25 -> -0.2 + 0.4 * 0.25 = -0.1.
    kw = {"max_mean_speed_m_s": 0.03, "max_clutches_plus_failures": 8,
          "r_lower": -0.2, "r_upper": 0.2}  # fmt: skip
    assert baseline_skill(0.015, 2, **kw) == pytest.approx(-0.1)
    assert baseline_skill(0.006, 6, **kw) == pytest.approx(-0.2 + 0.4 * 0.2)
    assert baseline_skill(0.06, 16, **kw) == pytest.approx(0.2)  # clipped at the maxima
    assert baseline_skill(0.0, 0, **kw) == pytest.approx(-0.2)
    assert baseline_skill(0.01, 3, **{**kw, "max_clutches_plus_failures": 0}) == -0.2


def test_the_baseline_of_a_history_uses_the_means_of_its_trials():
    h = OperatorHistory("alice", (TrialRecord(0.01, 1, 1), TrialRecord(0.02, 3, 1)))
    c = BaselineConfig(r_lower=-0.2, r_upper=0.2, max_mean_speed_m_s=0.03,
                       max_clutches_plus_failures=8)  # fmt: skip
    # mean v 0.015 -> 0.5, mean n_c + n_f 3 -> 0.375; -0.2 + 0.4 * 0.375 = -0.05.
    assert baseline_skill_level(h, c) == pytest.approx(-0.05)
    # With the database's maxima instead: 0.015 / 0.02 = 0.75, 3 / 4 = 0.75 -> 0.1.
    m = database_maxima([h])
    assert m == BaselineMaxima(0.02, 4)
    assert baseline_skill_level(h, c, maxima=m) == pytest.approx(0.1)
    # No config: the shipped R_u = 0.35 (same R_d and maxima), -0.2 + 0.55 * 0.375.
    assert baseline_skill_level(h) == pytest.approx(0.00625)
    assert baseline_skill_level(None) == -0.2
    assert baseline_skill_level(OperatorHistory("bob"), BaselineConfig(r_lower=0.05)) == 0.05
    assert database_maxima([OperatorHistory("bob")]) is None


def test_an_operator_history_round_trips_through_its_file(tmp_path):
    h = OperatorHistory("alice").with_trial(TrialRecord(0.0213, 2, 0))
    h = h.with_trial(TrialRecord(0.0187, 5, 1))
    p = tmp_path / "alice.json"
    h.save(p)
    assert load_operator_history(p) == h
    assert json.loads(p.read_text())["trials"][1]["clutch_count"] == 5
    assert not (tmp_path / "alice.json.tmp").exists()


@pytest.mark.parametrize(
    "text, where",
    [
        ('{"operator": "a", "trials": [\n', ":2"),
        ("[]", "expected an object"),
        ('{"operator": "", "trials": []}', "field 'operator'"),
        ('{"operator": "a", "trials": {}}', "field 'trials'"),
        ('{"operator": "a",\n "trials": [\n  {"mean_speed_m_s": 0.01, "clutch_count": 1}\n]}',
         ":3: field 'trials[0].failure_count'"),
        ('{"operator": "a",\n "trials": [\n  {"mean_speed_m_s": 0.01,\n   "clutch_count": -1,'
         ' "failure_count": 0}\n]}', ":4: field 'trials[0].clutch_count'"),
        ('{"operator": "a", "trials": [{"mean_speed_m_s": "fast", "clutch_count": 1,'
         ' "failure_count": 0}]}', "field 'trials[0].mean_speed_m_s'"),
        ('{"operator": "a", "trials": [], "coach": "b"}', "valid keys: 'operator', 'trials'"),
    ],
)  # fmt: skip
def test_a_bad_history_file_names_file_line_and_field(tmp_path, text, where):
    p = tmp_path / "h.json"
    p.write_text(text)
    with pytest.raises(ConfigError) as e:
        load_operator_history(p)
    assert str(p) in str(e.value) and where in str(e.value)


def test_a_missing_history_file_is_a_config_error(tmp_path):
    with pytest.raises(ConfigError, match="cannot read"):
        load_operator_history(tmp_path / "nobody.json")


# -- eqs. 4-8 -----------------------------------------------------------------------


def test_eq5_a_circle_of_radius_r_has_curvature_one_over_r_and_a_line_none():
    r, w = 0.02, 2.5
    t = np.linspace(0, 1, 11)
    v = np.stack([-r * w * np.sin(w * t), r * w * np.cos(w * t), 0 * t], axis=1)
    a = np.stack([-r * w * w * np.cos(w * t), -r * w * w * np.sin(w * t), 0 * t], axis=1)
    np.testing.assert_allclose(curvature_per_m(v, a), 1 / r)
    np.testing.assert_allclose(curvature_per_m([[1, 2, 3]], [[2, 4, 6]]), [0.0])
    assert curvature_per_m([[0, 0, 0]], [[1, 0, 0]])[0] == math.inf


def test_eq5_a_helix_has_curvature_r_over_r2_plus_c2():
    # (r cos t, r sin t, c t) with r = 2, c = 1: kappa = 2 / 5 at every t.
    t = np.linspace(0, 3, 7)
    v = np.stack([-2 * np.sin(t), 2 * np.cos(t), np.ones_like(t)], axis=1)
    a = np.stack([-2 * np.cos(t), -2 * np.sin(t), np.zeros_like(t)], axis=1)
    np.testing.assert_allclose(curvature_per_m(v, a), 0.4)


def test_eq4_is_the_median_log_curvature_of_the_moving_samples():
    v = [[1, 0, 0], [1, 0, 0], [1, 0, 0], [0, 0, 0]]
    a = [[0, 10, 0], [0, 100, 0], [0, 1000, 0], [0, 5, 0]]  # kappa 10, 100, 1000, -
    assert gracefulness(v, a, still_speed_m_s=0.5, curvature_floor_per_m=0.01) == pytest.approx(2)
    assert gracefulness([[0, 0, 0]], [[1, 0, 0]], still_speed_m_s=0.5,
                        curvature_floor_per_m=0.01) is None  # fmt: skip
    straight = gracefulness([[1, 0, 0]], [[3, 0, 0]], still_speed_m_s=0.5,
                            curvature_floor_per_m=0.01)  # fmt: skip
    assert straight == pytest.approx(-2.0)


def test_eq7_a_minimum_jerk_reach_has_dimensionless_jerk_204_8_at_any_size():
    # jerk = A/T³ (60 − 360τ + 360τ²), ∫ jerk² = 720 A²/T⁵, v_p = 1.875 A/T:
    # φ = T³/v_p² · 720 A²/T⁵ = 720 / 1.875² = 204.8 for any A and T.
    for amplitude_m, duration_s in ((0.05, 1.0), (0.01, 1.0), (0.2, 2.0), (0.03, 0.5)):
        t = np.linspace(0, duration_s, 4001)
        tau = t / duration_s
        jerk = amplitude_m / duration_s**3 * (60 - 360 * tau + 360 * tau**2)
        j = np.stack([jerk, 0 * t, 0 * t], axis=1)
        phi = dimensionless_jerk(j, 1.875 * amplitude_m / duration_s, t[1] - t[0])
        assert phi == pytest.approx(204.8, rel=1e-5)
    assert smoothness(204.8) == pytest.approx(2.311330, abs=1e-6)
    assert smoothness(0.0) == -3.0  # floored: a path at constant velocity has no jerk
    with pytest.raises(ValueError):
        dimensionless_jerk(j, 0.0, 0.01)


def test_eq8_by_hand():
    # max(1/(1+e^(4−3)), 1/(1+e^(2−1))) = 1/(1+e) = 0.268941.
    assert real_time_skill_level(4.0, 2.0, 3.0, 1.0) == pytest.approx(1 / (1 + math.e))
    # max(1/(1+e^(2−3)), 1/(1+e^(3−1))) = 0.731059.
    assert real_time_skill_level(2.0, 3.0, 3.0, 1.0) == pytest.approx(1 / (1 + math.exp(-1)))
    assert real_time_skill_level(3.0, 1e9, 3.0, 1.0) == 0.5


def test_a_smooth_straight_minimum_jerk_reach_scores_high():
    seg = real_time_skill(min_jerk(window_times(), np.array([0.05, 0.01, 0.0])), RT)
    assert seg is not None
    assert seg.gracefulness == pytest.approx(-2.0)  # straight: the curvature floor
    assert seg.smoothness == pytest.approx(math.log10(204.8), abs=0.1)
    assert seg.beta_r > 0.7


def test_a_shaky_curved_path_scores_low():
    harsh = RealTimeSkillConfig(epsilon_smoothness=3.0, epsilon_gracefulness=1.0)
    seg = real_time_skill(shaky_arc(window_times(harsh)), harsh)
    assert seg is not None and seg.gracefulness > 2.2 and seg.smoothness > 4.5
    # With ε1 = 3, ε2 = 1: beta_r < max(1/(1+e^(4.5−3)), 1/(1+e^(2.2−1))) = 0.231.
    assert seg.beta_r < 0.3
    # The shipped ε1 = 4, ε2 = 2.5 (eq. 8's alone: the same G and S) are milder, set for
    # the simulated operators' 0.8 to 0.4: beta_r < max(1/(1+e^(4.5−4)),
    # 1/(1+e^(2.2−2.5))) = 0.574, still far below a smooth reach's 0.99 (G −2, S 2.22).
    shipped = real_time_skill(shaky_arc(window_times()), RT)
    smooth = real_time_skill(min_jerk(window_times(), np.array([0.05, 0.01, 0.0])), RT)
    assert shipped is not None and smooth is not None
    assert shipped[:2] == seg[:2]
    assert shipped.beta_r < 0.6 and smooth.beta_r - shipped.beta_r > 0.3


def test_the_filtered_pipeline_keeps_a_circles_curvature():
    t = window_times()
    r, w = 0.02, 2.5
    seg = real_time_skill(np.stack([r * np.cos(w * t), r * np.sin(w * t), 0 * t], axis=1), RT)
    assert seg is not None
    assert seg.gracefulness == pytest.approx(math.log10(1 / r), abs=1e-3)
    # Uniform circular motion: ‖jerk‖ = r ω³ and v_p = r ω, so φ = 1 s³ · r² ω⁶ / (r ω)² = ω⁴.
    assert seg.smoothness == pytest.approx(math.log10(w**4), abs=0.05)


def test_a_still_tool_has_no_skill_segment_and_a_line_no_nan():
    n = RT.window_samples
    assert real_time_skill(np.zeros((n, 3)), RT) is None
    assert real_time_skill(np.full((n, 3), 0.3) + 1e-7 * np.arange(n)[:, None], RT) is None
    seg = real_time_skill(np.outer(window_times(), [0.05, 0.0, 0.0]), RT)
    assert seg is not None and seg.smoothness == -3.0 and seg.gracefulness == -2.0
    with pytest.raises(ValueError, match="positions"):
        real_time_skill(np.zeros((n - 1, 3)), RT)


# -- eqs. 9-10 ----------------------------------------------------------------------


def test_eq9_by_hand():
    assert distance_factor(10.0, 0.1, 10.0) == pytest.approx(1.0)
    # θ = δ_d + ln 3: 2 / (1 + 1/3) = 1.5 -> 0.9 + 0.15.
    assert distance_factor(10.0 + math.log(3), 0.1, 10.0) == pytest.approx(1.05)
    assert distance_factor(0.0, 0.1, 10.0) == pytest.approx(0.9 + 0.2 / (1 + math.exp(10)))
    assert distance_factor(math.inf, 0.1, 10.0) == pytest.approx(1.1)
    assert distance_factor(-math.inf, 0.1, 10.0) == pytest.approx(0.9)
    with pytest.raises(ValueError):
        distance_factor(math.nan, 0.1, 10.0)


def test_eq10_by_hand_and_table_i():
    assert model_factor(0, 2, 0.1) == pytest.approx(0.9)
    assert model_factor(1, 2, 0.1) == pytest.approx(1.1)
    assert model_factor(1, 3, 0.1) == pytest.approx(1.0)
    assert model_factor(2, 4, 0.1) == pytest.approx(0.9 + 0.1 * 4 / 3)
    for xi, levels in ((2, 2), (-1, 2), (1.0, 2)):
        with pytest.raises(ValueError, match="precise degree"):
            model_factor(xi, levels, 0.1)  # type: ignore[arg-type]
    t = TaskConfig()
    assert [t.precise_degree(f"S{i}") for i in range(1, 8)] == [1, 1, 0, 1, 1, 0, 1]
    t4 = TaskConfig(levels=4)
    assert [t4.precise_degree(f"S{i}") for i in range(1, 8)] == [2, 3, 0, 1, 3, 0, 1]
    with pytest.raises(KeyError, match="S1, S2"):
        t.precise_degree("S9")


# -- eqs. 11-12 and the bounds ------------------------------------------------------


def test_eq11_12_by_hand():
    # 0.1 + 0.8 * 1.05 − 0.9 * 0.4 = 0.58.
    assert scaling_ratio(0.1, 0.8, 1.05, 0.9, 0.4) == pytest.approx(0.58)


def test_the_smoother_is_a_low_pass_then_a_rate_limit():
    s = RatioSmoother(RatioConfig(initial=0.2, time_constant_s=0.25, rate_limit_per_s=0.5))
    # The low-pass asks 0.4 (1 − e^−0.04) = 0.0157 in 10 ms; the limit allows 0.005.
    assert s.update(0.9, 0.01) == pytest.approx(0.205)
    slow = RatioSmoother(RatioConfig(initial=0.2, time_constant_s=10.0, rate_limit_per_s=0.5))
    assert slow.update(0.3, 0.01) == pytest.approx(0.2 + 0.1 * (1 - math.exp(-0.001)))
    assert s.update(0.9, 0.0) == s.update(0.9, -1.0) == s.update(math.nan, 0.01) == s.value
    s.reset()
    assert s.value == 0.2
    for _ in range(1000):
        s.update(-5.0, 0.01)
    assert s.value == pytest.approx(0.1)


# -- the scalers --------------------------------------------------------------------


def reach_evidence(t: float, **kw) -> ScalingEvidence:
    """A min-jerk reach of 50 mm starting at t = 0.1 s, lasting 1 s."""
    p = min_jerk(np.array([t - 0.1]), np.array([0.05, 0.0, 0.0]))[0]
    return ScalingEvidence(tip_pos_m=(float(p[0]), float(p[1]), float(p[2])), **kw)


def test_beta_r_is_updated_at_the_end_of_each_segment_and_held_between():
    sc = AdaptiveScaler()
    span = (RT.window_samples - 1) / RT.sample_rate_hz  # 1.2 s: the segment and its margins
    states = [sc.update(k * 0.01, reach_evidence(k * 0.01)) for k in range(340)]
    first = round(span / 0.01)
    assert all(s.beta_r == RT.initial and s.smoothness is None for s in states[:first])
    expected = real_time_skill(
        min_jerk(np.arange(RT.window_samples) * 0.01 - 0.1, np.array([0.05, 0, 0])), RT
    )
    assert expected is not None
    after = states[first]
    assert after.beta_r == pytest.approx(expected.beta_r)
    assert after.smoothness == pytest.approx(expected.smoothness)
    assert after.beta_r > 0.7
    # Held for one segment (σ = 1 s); the next segment ends with the tool at rest.
    assert all(s.beta_r == after.beta_r for s in states[first : first + 100])
    assert states[first + 100].gracefulness is None  # still: undefined, beta_r kept
    assert states[first + 100].beta_r == after.beta_r


def test_irregular_frames_are_resampled_into_segments():
    sc = AdaptiveScaler()
    times = np.cumsum(np.random.default_rng(3).uniform(0.008, 0.03, 200))
    states = [sc.update(float(t), reach_evidence(float(t) - times[0])) for t in times]
    assert any(s.smoothness is not None for s in states)


@pytest.mark.parametrize(
    "ratio, max_step",
    [
        (RatioConfig(time_constant_s=0.25, rate_limit_per_s=0.5), 0.5 * 0.01),
        (RatioConfig(), 1.5 * 0.01),  # the shipped 1.5 per second: 0.015 a 100 Hz frame
    ],
    ids=["tau-0.25-rate-0.5", "shipped"],
)
def test_the_ratio_settles_at_the_bounded_eq11_without_a_step(ratio, max_step):
    far = ScalingEvidence(60.0, 40.0, 10.0, math.inf, 60.0, 0)
    grasp = ScalingEvidence(2.0, 5.0, 20.0, math.inf, 2.0, 1)
    # beta_r stays at its initial 0.5: no positions
    sc = AdaptiveScaler(ScalingConfig(ratio=ratio), beta_b=0.3)
    states = [sc.update(k * 0.01, far) for k in range(300)]
    assert states[0].ratio == pytest.approx(0.2)  # starts at the dVRK's fixed ratio
    assert states[-1].ratio_raw > 0.6 and states[-1].ratio == pytest.approx(0.6, abs=1e-4)
    states += [sc.update(3 + k * 0.01, grasp) for k in range(300)]
    assert states[-1].ratio == pytest.approx(max(0.1, states[-1].ratio_raw), abs=1e-4)
    steps = np.abs(np.diff([s.ratio for s in states]))
    assert steps.max() <= max_step + 1e-12


def test_the_state_holds_every_factor_and_eq11():
    sc = AdaptiveScaler(beta_b=0.05)
    s = sc.update(0.0, ScalingEvidence(8.0, 10.0, 10.0, 25.0, 12.0, 1))
    assert s.beta_b == 0.05 and s.beta_r == RT.initial
    assert s.gamma_d == pytest.approx(distance_factor(12.0, 0.1, 10.0))
    assert s.gamma_m == pytest.approx(1.1)
    assert s.ratio_raw == pytest.approx(
        scaling_ratio(s.beta_b, s.beta_r, s.gamma_d, s.gamma_m, s.p_alpha)
    )
    assert (s.alpha_s, s.alpha_m, s.alpha_i, s.p_alpha) == SituationNetwork().infer(8, 10, 10, 25)
    assert s.adaptive and set(dataclasses.asdict(s)) >= {"alpha_s", "beta_r", "ratio"}
    assert sc.update(1.0, ScalingEvidence()).gamma_m == 1.0  # no surgeme known
    with pytest.raises(ValueError, match="precise degree"):
        sc.update(2.0, ScalingEvidence(precise_degree=2))


def test_time_that_does_not_advance_keeps_the_ratio_and_reset_starts_again():
    sc = AdaptiveScaler(beta_b=0.2)
    far = ScalingEvidence(60.0, 0.0, 0.0, math.inf, 60.0, 0)
    for k in range(50):
        r = sc.update(k * 0.01, far).ratio
    assert sc.update(0.49, far).ratio == r == sc.update(0.2, far).ratio
    sc.reset()
    assert sc.ratio == 0.2 and sc.update(0.0, far).ratio == 0.2


def test_the_evidence_refuses_nan_and_negative_speeds():
    with pytest.raises(ValueError, match="object_distance_mm"):
        ScalingEvidence(object_distance_mm=math.nan)
    with pytest.raises(ValueError, match="linear_speed_mm_s"):
        ScalingEvidence(linear_speed_mm_s=-1.0)
    with pytest.raises(ValueError, match="tip_pos_m"):
        ScalingEvidence(tip_pos_m=(0.0, math.inf, 0.0))
    with pytest.raises(ValueError, match="t_s"):
        AdaptiveScaler().update(math.nan, ScalingEvidence())


def test_the_fixed_scaler_is_the_dvrk_default_with_neutral_factors():
    f = FixedScaler()
    s = f.update(3.0, ScalingEvidence(0.0, 99.0, 99.0, 0.0, 0.0, 1))
    assert s.ratio == s.ratio_raw == 0.2 and not s.adaptive
    assert scaling_ratio(s.beta_b, s.beta_r, s.gamma_d, s.gamma_m, s.p_alpha) == 0.2
    assert FixedScaler(0.4).update(0.0, ScalingEvidence()).ratio == 0.4
    with pytest.raises(ValueError):
        FixedScaler(0.0)


def test_an_update_is_cheap():
    sc = AdaptiveScaler()
    t0 = time.perf_counter()
    for k in range(1000):  # 10 s at 100 Hz: 1000 updates and 9 segments
        sc.update(k * 0.01, reach_evidence(k * 0.01, object_distance_mm=20.0))
    assert time.perf_counter() - t0 < 1.0  # measured: about 10 us per update


# -- configuration ------------------------------------------------------------------


def test_the_shipped_yaml_holds_the_dataclass_defaults_and_the_papers_values():
    c = load_scaling_config()
    assert c == ScalingConfig()
    assert (c.task.gamma_mo, c.task.gamma_do, c.task.delta_d_mm, c.task.levels) == (
        0.1, 0.1, 10.0, 2,
    )  # fmt: skip
    assert c.real_time.segment_s == 1.0
    assert (c.ratio.minimum, c.ratio.maximum) == (0.1, 0.6)


def test_an_empty_file_or_section_takes_the_defaults(tmp_path):
    p = tmp_path / "s.yaml"
    p.write_text("")
    assert load_scaling_config(p) == ScalingConfig()
    p.write_text("ratio:\n  maximum: 0.5\n")
    assert load_scaling_config(p).ratio == RatioConfig(maximum=0.5)


@pytest.mark.parametrize(
    "text, where",
    [
        ("ratio:\n  minimum: 0.1\n  maximum: big\n", ":3: field 'ratio.maximum'"),
        ("ratio:\n  maximum: 0.05\n", ":2: field 'ratio.maximum'"),
        ("ratio:\n  speed: 1\n", "valid keys: 'minimum', 'maximum'"),
        ("scale: {}\n", "valid keys: 'situation', 'baseline'"),
        ("situation:\n  dexterous:\n    p_true_if_precise: 0.3\n",
         ":3: field 'situation.dexterous.p_true_if_precise'"),
        ("situation:\n  tool_tissue: {p_true_if_precise: 1.0}\n",
         ":2: field 'situation.tool_tissue.p_true_if_precise'"),
        ("situation:\n  linear_speed_mm_s:\n    p_small_if_true: 0.9\n",
         ":3: field 'situation.linear_speed_mm_s.p_small_if_true'"),
        ("situation:\n  object_distance_mm:\n    width: 0\n",
         ":3: field 'situation.object_distance_mm.width'"),
        ("baseline:\n  r_lower: 0.3\n  r_upper: 0.2\n", ":3: field 'baseline.r_upper'"),
        ("baseline:\n  max_clutches_plus_failures: 2.5\n",
         ":2: field 'baseline.max_clutches_plus_failures'"),
        ("real_time:\n  filter_cutoff_hz: 60\n", ":2: field 'real_time.filter_cutoff_hz'"),
        ("task:\n  levels: 3\n  surgemes:\n    S1: {n2: 1}\n", ":4: field 'task.surgemes.S1'"),
        ("task:\n  surgemes:\n    S1: {n2: 2}\n", ":3: field 'task.surgemes.S1.n2'"),
        ("task:\n  surgemes:\n    S1: {n1: 0}\n", "valid keys: 'description' and 'n<N>'"),
        ("task:\n  gamma_do: 1.5\n", ":2: field 'task.gamma_do'"),
    ],
)  # fmt: skip
def test_a_bad_config_names_file_line_and_key(tmp_path, text, where):
    p = tmp_path / "scaling.yaml"
    p.write_text(text)
    with pytest.raises(ConfigError) as e:
        load_scaling_config(p)
    assert str(p) in str(e.value) and where in str(e.value)


def test_a_config_with_four_levels_reads_table_i_columns(tmp_path):
    p = tmp_path / "scaling.yaml"
    p.write_text("task:\n  levels: 4\n")
    c = load_scaling_config(p)
    assert c.task.precise_degree("S2") == 3
    sc = AdaptiveScaler(c)
    s = sc.update(0.0, ScalingEvidence(precise_degree=c.task.precise_degree("S2")))
    assert s.gamma_m == pytest.approx(1.1)


def test_a_held_ratio_stays_while_time_goes_on_and_the_release_does_not_step():
    sc = AdaptiveScaler(beta_b=0.2)
    far = ScalingEvidence(60.0, 0.0, 0.0, math.inf, 60.0, 0)
    near = ScalingEvidence(1.0, 0.0, 0.0, math.inf, 1.0, 1)
    for k in range(100):
        r = sc.update(k * 0.01, far).ratio
    # Clutched for 2 s while the evidence says "precise": R does not move.
    held = [sc.update(1.0 + k * 0.01, near, hold=True).ratio for k in range(200)]
    assert held == [r] * 200
    # Released: R goes on from where it was, one rate-limited step a sample.
    after = sc.update(3.0, near).ratio
    rate = sc.config.ratio.rate_limit_per_s
    assert after < r and r - after <= rate * 0.01 + 1e-12


def test_the_idle_tools_ratio_must_lie_within_the_bounds():
    assert RatioConfig().idle_tool == 0.1
    with pytest.raises(ConfigError, match="idle_tool"):
        RatioConfig(idle_tool=0.7)
