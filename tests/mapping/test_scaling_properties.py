"""Laws of the adaptive ratio that hold for all inputs: bounds, rate limit, monotone FBN."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from mapping.scaling import (
    AdaptiveScaler,
    BaselineConfig,
    ChildNode,
    FuzzyEvidence,
    OperatorHistory,
    RatioConfig,
    RatioSmoother,
    ScalingConfig,
    ScalingEvidence,
    SituationConfig,
    SituationNetwork,
    TrialRecord,
    baseline_skill_level,
    distance_factor,
    fuzzy_posterior,
    load_operator_history,
    model_factor,
    real_time_skill,
)

TOL = 1e-12

probability = st.floats(0.01, 0.99)
distance_mm = st.one_of(st.floats(-10.0, 500.0), st.just(math.inf))
speed = st.one_of(st.floats(0.0, 1000.0), st.just(math.inf))


@st.composite
def child_nodes(draw):
    a, b = sorted((draw(probability), draw(probability)))
    return ChildNode(p_true_if_precise=b, p_true_if_not_precise=a)


@st.composite
def evidences(draw, small_points_true: bool):
    a, b = sorted((draw(probability), draw(probability)))
    if not small_points_true:
        a, b = b, a
    return FuzzyEvidence(
        midpoint=draw(st.floats(0.0, 100.0)),
        width=draw(st.floats(0.5, 50.0)),
        p_small_if_true=b,
        p_small_if_false=a,
    )


@st.composite
def situation_configs(draw):
    return SituationConfig(
        prior_precise=draw(probability),
        tool_tissue=draw(child_nodes()),
        dexterous=draw(child_nodes()),
        bimanual=draw(child_nodes()),
        object_distance_mm=draw(evidences(True)),
        linear_speed_mm_s=draw(evidences(False)),
        rotational_speed_deg_s=draw(evidences(False)),
        tool_distance_mm=draw(evidences(True)),
    )


# -- the network's monotonicity (paper II.A: close / fast / bimanual -> precise) ----------


@given(situation_configs(), distance_mm, distance_mm, speed, speed, distance_mm)
def test_p_alpha_is_non_increasing_in_the_object_distance(c, od1, od2, lv, rv, td):
    net = SituationNetwork(c)
    lo, hi = sorted((od1, od2))
    near, far = net.infer(lo, lv, rv, td), net.infer(hi, lv, rv, td)
    assert near[0] >= far[0] - TOL and near[3] >= far[3] - TOL


@given(situation_configs(), distance_mm, distance_mm, speed, speed, distance_mm)
def test_p_alpha_is_non_increasing_in_the_tool_distance(c, td1, td2, lv, rv, od):
    net = SituationNetwork(c)
    lo, hi = sorted((td1, td2))
    near, far = net.infer(od, lv, rv, lo), net.infer(od, lv, rv, hi)
    assert near[2] >= far[2] - TOL and near[3] >= far[3] - TOL


@given(situation_configs(), speed, speed, speed, distance_mm, distance_mm)
def test_p_alpha_is_non_decreasing_in_the_linear_speed(c, lv1, lv2, rv, od, td):
    net = SituationNetwork(c)
    lo, hi = sorted((lv1, lv2))
    slow, fast = net.infer(od, lo, rv, td), net.infer(od, hi, rv, td)
    assert fast[1] >= slow[1] - TOL and fast[3] >= slow[3] - TOL


@given(situation_configs(), speed, speed, speed, distance_mm, distance_mm)
def test_p_alpha_is_non_decreasing_in_the_rotational_speed(c, rv1, rv2, lv, od, td):
    net = SituationNetwork(c)
    lo, hi = sorted((rv1, rv2))
    slow, fast = net.infer(od, lv, lo, td), net.infer(od, lv, hi, td)
    assert fast[1] >= slow[1] - TOL and fast[3] >= slow[3] - TOL


@given(situation_configs(), st.tuples(*[st.floats(0, 1)] * 3), st.integers(0, 2), st.floats(0, 1))
def test_p_alpha_is_non_decreasing_in_each_child(c, alphas, which, more):
    net = SituationNetwork(c)
    raised = list(alphas)
    raised[which] = max(raised[which], more)
    assert net.precise_given(*raised) >= net.precise_given(*alphas) - TOL


@given(situation_configs(), distance_mm, speed, speed, distance_mm)
def test_every_probability_of_the_network_lies_in_0_1(c, od, lv, rv, td):
    assert all(0.0 <= p <= 1.0 for p in SituationNetwork(c).infer(od, lv, rv, td))


@given(
    st.lists(st.floats(0.01, 1.0), min_size=2, max_size=4),
    st.lists(st.floats(0.0, 1.0), min_size=2, max_size=4),
    st.data(),
)
def test_eq1_with_grades_summing_to_one_is_a_distribution(prior_w, grade_w, data):
    m, r = len(prior_w), len(grade_w)
    prior = np.array(prior_w) / sum(prior_w)
    lik = np.array([data.draw(st.lists(st.floats(0.01, 1.0), min_size=r, max_size=r))
                    for _ in range(m)])  # fmt: skip
    lik /= lik.sum(axis=1, keepdims=True)
    g = np.array(grade_w) + 1e-3
    post = fuzzy_posterior(prior, lik, g / g.sum())
    assert abs(post.sum() - 1.0) < 1e-9 and np.all(post >= 0)


# -- bounds and the rate limit ------------------------------------------------------


frames = st.lists(
    st.tuples(
        st.floats(-0.05, 0.6),  # dt [s], some not advancing
        distance_mm,
        speed,
        speed,
        distance_mm,
        distance_mm,
        st.one_of(st.none(), st.integers(0, 1)),
        st.one_of(st.none(), st.tuples(*[st.floats(-0.5, 0.5)] * 3)),
    ),
    max_size=60,
)


@settings(deadline=None)
@given(frames, st.floats(-1.0, 1.0))
def test_the_ratio_stays_in_bounds_and_never_steps(seq, beta_b):
    sc = AdaptiveScaler(ScalingConfig(), beta_b=beta_b)
    rc = sc.config.ratio
    t, t_prev, prev = 0.0, None, rc.initial
    for dt, od, lv, rv, td, theta, xi, pos in seq:
        t += dt
        s = sc.update(t, ScalingEvidence(od, lv, rv, td, theta, xi, pos))
        assert rc.minimum <= s.ratio <= rc.maximum
        assert all(math.isfinite(x) for x in (s.ratio_raw, s.p_alpha, s.beta_r, s.gamma_d))
        advanced = 0.0 if t_prev is None else max(0.0, t - t_prev)
        assert abs(s.ratio - prev) <= rc.rate_limit_per_s * advanced + TOL
        if t_prev is None or t > t_prev:
            t_prev = t
        prev = s.ratio


@given(
    st.lists(
        st.tuples(
            st.one_of(st.floats(-1e3, 1e3), st.just(math.inf), st.just(-math.inf)),
            st.floats(0.0, 2.0),
        ),
        max_size=100,
    ),
    st.floats(0.0, 2.0),
    st.floats(0.01, 5.0),
)
def test_the_smoother_stays_in_bounds_within_the_rate_limit(seq, tau, rate):
    c = RatioConfig(time_constant_s=tau, rate_limit_per_s=rate)
    s = RatioSmoother(c)
    prev = s.value
    for target, dt in seq:
        v = s.update(target, dt)
        assert c.minimum <= v <= c.maximum
        assert abs(v - prev) <= rate * dt + TOL
        prev = v


@given(distance_mm, st.floats(0.0, 0.99), st.floats(-50, 50))
def test_gamma_d_stays_in_its_range_and_rises_with_distance(theta, gamma_do, delta):
    g = distance_factor(theta, gamma_do, delta)
    assert 1 - gamma_do - TOL <= g <= 1 + gamma_do + TOL
    assert distance_factor(theta + 1.0, gamma_do, delta) >= g - TOL


@given(st.integers(2, 10), st.floats(0.0, 0.99), st.data())
def test_gamma_m_stays_in_its_range(levels, gamma_mo, data):
    xi = data.draw(st.integers(0, levels - 1))
    g = model_factor(xi, levels, gamma_mo)
    assert 1 - gamma_mo - TOL <= g <= 1 + gamma_mo + TOL


@settings(deadline=None, max_examples=30)
@given(st.lists(st.tuples(*[st.floats(-0.2, 0.2)] * 3), min_size=1, max_size=10))
def test_the_real_time_skill_is_never_nan(knots):
    rt = ScalingConfig().real_time
    n = rt.window_samples
    k = np.array(knots + [knots[-1]])
    t = np.linspace(0, len(k) - 1, n)
    pos = np.column_stack([np.interp(t, np.arange(len(k)), k[:, i]) for i in range(3)])
    seg = real_time_skill(pos, rt)
    assert seg is None or all(math.isfinite(x) for x in seg)
    assert seg is None or 0.0 < seg.beta_r < 1.0


# -- the history file -----------------------------------------------------------------


trials = st.builds(
    TrialRecord,
    st.floats(0.0, 1.0),
    st.integers(0, 50),
    st.integers(0, 50),
)


@given(st.text(min_size=1).filter(str.strip), st.lists(trials, max_size=8))
def test_a_history_round_trips_and_its_baseline_stays_within_r_d_r_u(tmp_path_factory, name, ts):
    h = OperatorHistory(name, tuple(ts))
    p = tmp_path_factory.mktemp("h") / "op.json"
    h.save(p)
    assert load_operator_history(p) == h
    c = BaselineConfig()
    b = baseline_skill_level(h)
    assert c.r_lower <= b <= c.r_upper
