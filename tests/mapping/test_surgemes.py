"""The surgeme recognizer: features, the numpy forest against scikit-learn, the model file,
the shipped model on fresh trials, and online recognition."""

from __future__ import annotations

import json
from collections import Counter

import numpy as np
import pytest

from console.session import SessionConfig
from console.synth_master import run_trial
from console.train_cmd import surgeme_trial
from mapping.scaling import TABLE_I, Surgeme
from mapping.surgemes import (
    DEFAULT_SURGEME_MODEL_PATH,
    ForestParams,
    OnlineSurgemeRecognizer,
    SurgemeModel,
    SurgemeTrial,
    WindowConfig,
    evaluate,
    feature_names,
    fit_forest,
    load_surgeme_model,
    trial_windows,
)
from sim.errors import ConfigError
from sim.task import load_task

CENTRES = load_task().centres_m

# Fresh trials: seeds and skill levels that `contactless train surgemes` (seeds 0-15 and
# 10000-10005, the shipped model's) never simulated.
FRESH = ((0.15, 501), (0.55, 502), (0.9, 503))


@pytest.fixture(scope="module")
def trials() -> list[SurgemeTrial]:
    return [
        surgeme_trial(run_trial(s, seed, SessionConfig(scaling="fixed")), CENTRES, f"t{seed}")
        for s, seed in FRESH
    ]


@pytest.fixture(scope="module")
def small(trials):
    """A small forest trained on the first two trials: (the sklearn forest, its model)."""
    Xs, ys = zip(*(trial_windows(t, stride=10)[:2] for t in trials[:2]), strict=True)
    forest = fit_forest(np.concatenate(Xs), np.concatenate(ys), 7, ForestParams(n_estimators=8))
    return forest, SurgemeModel.from_forest(forest, WindowConfig(), {"note": "test"})


# -- features -----------------------------------------------------------------------------


def _straight_move() -> SurgemeTrial:
    """1.5 s at 100 Hz: the right tip moves along +x at 50 mm/s, the left stands still
    while its gripper closes at 0.5 rad/s; the clutch is held from t = 1 s."""
    t = np.arange(151) / 100.0
    right = np.stack([0.40 + 0.05 * t, np.full_like(t, -0.10), np.full_like(t, 0.24)], axis=1)
    left = np.tile([0.45, 0.15, 0.25], (len(t), 1))
    return SurgemeTrial(
        t_s=t,
        right_tip_m=right,
        left_tip_m=left,
        right_gripper_rad=np.full_like(t, 0.8),
        left_gripper_rad=0.8 - 0.5 * t,
        clutch=t >= 1.0,
        surgemes=("S3",) * len(t),
        centres_m=np.array([[0.50, -0.10, 0.24], [0.45, 0.15, 0.29]]),
        name="straight",
    )


def test_features_of_a_straight_move_at_a_known_speed():
    X, y, ends = trial_windows(_straight_move(), WindowConfig(1.0, 10), stride=10)
    # The first full window ends 1 s after the first sample.
    assert ends.tolist() == [100, 110, 120, 130, 140, 150]
    assert list(y) == ["S3"] * 6
    f = dict(zip(feature_names(), X[-1], strict=True))  # the window 0.5 .. 1.5 s
    assert len(f) == X.shape[1] == 14 * 10 + 11
    u = np.arange(10) / 9.0  # the resampling instants, 0.5 + u s
    get = lambda name: np.array([f[f"{name}@{i}"] for i in range(10)])  # noqa: E731
    np.testing.assert_allclose(get("right_dx_m"), -0.05 * (1.0 - u), atol=1e-12)
    for name in ("right_dy_m", "right_dz_m", "left_dx_m", "left_dy_m", "left_dz_m"):
        np.testing.assert_allclose(get(name), 0.0, atol=1e-12)
    np.testing.assert_allclose(get("right_speed_m_s"), 0.05, rtol=1e-9)
    np.testing.assert_allclose(get("left_speed_m_s"), 0.0, atol=1e-12)
    np.testing.assert_allclose(get("right_gripper_rad"), 0.8)
    np.testing.assert_allclose(get("left_gripper_rad"), 0.8 - 0.5 * (0.5 + u), rtol=1e-12)
    assert get("clutch").tolist() == [0.0] * 5 + [1.0] * 5
    right_x = 0.40 + 0.05 * (0.5 + u)
    tool = np.sqrt((right_x - 0.45) ** 2 + 0.25**2 + 0.01**2)
    # The samples' distances are interpolated, not the distance of interpolated points.
    np.testing.assert_allclose(get("tool_distance_m"), tool, rtol=1e-6)
    np.testing.assert_allclose(get("right_critical_m"), 0.50 - right_x, rtol=1e-9)
    np.testing.assert_allclose(get("left_critical_m"), 0.04, rtol=1e-12)
    # Summary statistics over the window's 100 sample steps.
    expected = {
        "right_mean_speed_m_s": 0.05, "right_max_speed_m_s": 0.05, "right_path_m": 0.05,
        "right_net_m": 0.05, "right_gripper_change_rad": 0.0,
        "left_mean_speed_m_s": 0.0, "left_max_speed_m_s": 0.0, "left_path_m": 0.0,
        "left_net_m": 0.0, "left_gripper_change_rad": -0.5,
        "clutch_fraction": 0.51,  # samples at 1.00 .. 1.50 s of 0.51 .. 1.50 s
    }  # fmt: skip
    for name, v in expected.items():
        assert f[name] == pytest.approx(v, abs=1e-9), name


def test_windows_need_a_label_and_a_full_window():
    tr = _straight_move()
    labels = tuple(None if i % 20 == 0 else "S3" for i in range(len(tr.t_s)))
    unlabelled = SurgemeTrial(
        tr.t_s, tr.right_tip_m, tr.left_tip_m, tr.right_gripper_rad, tr.left_gripper_rad,
        tr.clutch, labels, tr.centres_m,
    )  # fmt: skip
    _, _, ends = trial_windows(unlabelled, stride=10)
    assert ends.tolist() == [110, 130, 150]
    with pytest.raises(ValueError, match="strictly increasing"):
        SurgemeTrial(
            tr.t_s[::-1].copy(), tr.right_tip_m, tr.left_tip_m, tr.right_gripper_rad,
            tr.left_gripper_rad, tr.clutch, tr.surgemes, tr.centres_m,
        ).channels()  # fmt: skip
    with pytest.raises(ValueError, match="labels"):
        SurgemeTrial(
            tr.t_s, tr.right_tip_m, tr.left_tip_m, tr.right_gripper_rad,
            tr.left_gripper_rad, tr.clutch, tr.surgemes[:-1], tr.centres_m,
        )  # fmt: skip


# -- the numpy forest ----------------------------------------------------------------------


def test_numpy_predictor_matches_sklearn(trials, small):
    forest, model = small
    X, _, _ = trial_windows(trials[2], stride=7)
    rng = np.random.default_rng(0)
    # Off the data too, and exactly at split thresholds (where float32 rounding decides).
    noisy = X * rng.normal(1.0, 0.3, size=X.shape)
    t0 = forest.estimators_[0].tree_
    inner = np.nonzero(t0.children_left >= 0)[0][: len(X)]
    at_thr = X[: len(inner)].copy()
    at_thr[np.arange(len(inner)), t0.feature[inner]] = t0.threshold[inner]
    for data in (X, noisy, at_thr):
        ours = model.predict_proba(data)
        np.testing.assert_allclose(ours, forest.predict_proba(data), rtol=0, atol=1e-9)
        assert list(model.predict(data)) == list(forest.predict(data))
    assert model.classes == tuple(forest.classes_)
    # One window at a time (the online path, plain Python) gives the same numbers.
    whole = model.predict_proba(at_thr)
    for k in range(0, len(at_thr), 7):
        np.testing.assert_array_equal(model.predict_proba(at_thr[k]), whole[k : k + 1])
    with pytest.raises(ValueError, match="features"):
        model.predict_proba(X[:, :-1])


def test_model_file_round_trips(small, trials, tmp_path):
    _, model = small
    path = tmp_path / "m.json"
    model.save(path)
    back = load_surgeme_model(path)
    assert back.to_json() == path.read_text(encoding="utf-8")
    assert back.classes == model.classes and back.window == model.window
    assert back.training == {"note": "test"}
    X, _, _ = trial_windows(trials[2], stride=9)
    np.testing.assert_array_equal(back.predict_proba(X), model.predict_proba(X))
    assert SurgemeModel.from_json(path).n_nodes == model.n_nodes


def _mutations():
    def set_(key, v):
        return lambda d: d.__setitem__(key, v)

    def tree(key, f):
        return lambda d: f(d["trees"][0][key])

    return [
        (lambda d: d.pop("trees"), "field 'trees'"),
        (set_("format", "pickle"), "field 'format'"),
        (set_("version", 99), "field 'version'"),
        (set_("classes", ["S1", "S1"]), "field 'classes'"),
        (set_("window", {"window_s": -1, "points": 10}), "field 'window'"),
        (set_("n_features", 3), "field 'n_features'"),
        (lambda d: d["feature_names"].__setitem__(5, "x"), "field 'feature_names[5]'"),
        (set_("extra", 1), "field 'extra'"),
        (lambda d: d["trees"][0].pop("threshold"), "field 'trees[0].threshold'"),
        (tree("threshold", lambda v: v.__setitem__(0, "x")), "field 'trees[0].threshold'"),
        (tree("threshold", lambda v: v.pop()), "field 'trees[0].threshold'"),
        (tree("children_left", lambda v: v.__setitem__(0, 0)), "'trees[0].children_left[0]'"),
        (tree("children_right", lambda v: v.__setitem__(0, -1)), "'trees[0].children_right[0]'"),
        (tree("feature", lambda v: v.__setitem__(0, 10_000)), "'trees[0].feature[0]'"),
        (tree("children_left", lambda v: v.__setitem__(0, 1.5)), "'trees[0].children_left'"),
    ]


@pytest.mark.parametrize(("mutate", "where"), _mutations())
def test_malformed_model_file_names_the_file_and_field(small, tmp_path, mutate, where):
    _, model = small
    data = json.loads(model.to_json())
    mutate(data)
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(data), encoding="utf-8")
    with pytest.raises(ConfigError) as e:
        load_surgeme_model(path)
    assert str(path) in str(e.value)
    assert where in str(e.value)


def test_malformed_leaf_probabilities_and_json(small, tmp_path):
    _, model = small
    data = json.loads(model.to_json())
    t = data["trees"][0]
    leaf = t["children_left"].index(-1)
    t["value"][leaf] = [0.5] * len(model.classes)
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(data), encoding="utf-8")
    with pytest.raises(ConfigError, match=rf"trees\[0\]\.value\[{leaf}\]'.*summing to 1"):
        load_surgeme_model(path)
    path.write_text('{"format": ', encoding="utf-8")
    with pytest.raises(ConfigError, match=r"bad\.json:1: malformed JSON"):
        load_surgeme_model(path)
    with pytest.raises(ConfigError, match="cannot read"):
        load_surgeme_model(tmp_path / "missing.json")


# -- the shipped model ---------------------------------------------------------------------


def test_shipped_model_is_small_and_recognizes_fresh_trials(trials):
    # The bounds: on the 6 held-out trials of its training command the shipped model gets
    # ~98 % of the windows' ξ right (97-99 % trial by trial; 96 % on these three, with the
    # simulated operator as it was then), S3 and S6 ~98 %; always answering the majority ξ
    # gets 55-60 %. 85 % (and 15 points over the majority) leave room for other trials and
    # small changes of the simulated operator without hiding a model that no longer fits
    # it (retrain it: `contactless train surgemes`).
    assert DEFAULT_SURGEME_MODEL_PATH.stat().st_size < 1_000_000
    model = load_surgeme_model()
    assert model.classes == tuple(f"S{i}" for i in range(1, 8))
    ev = evaluate(model, trials)
    xi = [TABLE_I[c].precise_degree[2] for c in ev.classes for _ in range(ev.support[c])]
    majority = max(Counter(xi).values()) / len(xi)
    assert ev.xi_accuracy > max(0.85, majority + 0.15)
    assert ev.accuracy > 0.8
    assert ev.recall["S3"] > 0.9 and ev.recall["S6"] > 0.9  # the coarse surgemes (ξ = 0)
    assert ev.confusion.sum() == ev.windows
    assert np.trace(ev.confusion) == pytest.approx(ev.accuracy * ev.windows)


# -- online recognition --------------------------------------------------------------------


def _feed(rec: OnlineSurgemeRecognizer, tr: SurgemeTrial, i: int) -> int | None:
    return rec.update(
        float(tr.t_s[i]), tr.right_tip_m[i], tr.left_tip_m[i], float(tr.right_gripper_rad[i]),
        float(tr.left_gripper_rad[i]), bool(tr.clutch[i]),
    )  # fmt: skip


def test_online_recognizer_is_none_before_a_full_window(small):
    _, model = small
    tr = _straight_move()
    rec = OnlineSurgemeRecognizer(model, tr.centres_m)
    out = [_feed(rec, tr, i) for i in range(len(tr.t_s))]
    assert out[:100] == [None] * 100
    assert all(isinstance(x, int) for x in out[100:])
    assert rec.surgeme in model.classes and 0.0 < (rec.probability or 0.0) <= 1.0
    with pytest.raises(ValueError, match="increase"):
        _feed(rec, tr, 10)
    rec.reset()
    assert rec.xi is None and _feed(rec, tr, 0) is None


def test_online_recognizer_matches_the_batch_windows_and_gives_xi(trials):
    model = load_surgeme_model()
    tr = trials[2]
    rec = OnlineSurgemeRecognizer(model, CENTRES, predict_hz=10.0)
    X, y, ends = trial_windows(tr, stride=10)  # 10 Hz at 100 Hz samples
    expected = dict(zip(ends.tolist(), model.predict_proba(X), strict=True))
    features = dict(zip(ends.tolist(), X, strict=True))
    right = total = 0
    n_pred = 0
    for i in range(len(tr.t_s)):
        before = rec.probabilities
        xi = _feed(rec, tr, i)
        if rec.probabilities is not before:
            # A prediction at this sample: exactly the batch window's features.
            np.testing.assert_array_equal(rec.features, features[i])
            np.testing.assert_array_equal(rec.probabilities, expected[i])
            n_pred += 1
        if xi is not None and tr.surgemes[i] is not None:
            total += 1
            right += xi == TABLE_I[tr.surgemes[i]].precise_degree[2]
    assert n_pred == len(ends)
    assert right / total > 0.85


def test_online_recognizer_reads_other_columns_of_the_table(small):
    _, model = small
    tr = _straight_move()
    four = OnlineSurgemeRecognizer(model, tr.centres_m, levels=4)
    two = OnlineSurgemeRecognizer(model, tr.centres_m)
    for i in range(len(tr.t_s)):
        _feed(four, tr, i)
        _feed(two, tr, i)
    assert four.surgeme == two.surgeme is not None
    assert four.xi == TABLE_I[four.surgeme].precise_degree[4]
    assert two.xi == TABLE_I[two.surgeme].precise_degree[2]
    partial = {c: s for c, s in TABLE_I.items() if c != model.classes[0]}
    with pytest.raises(ValueError, match="not in the table"):
        OnlineSurgemeRecognizer(model, tr.centres_m, table=partial)
    no_n5 = {c: Surgeme(s.description, s.precise_degree) for c, s in TABLE_I.items()}
    with pytest.raises(ValueError, match="N = 5"):
        OnlineSurgemeRecognizer(model, tr.centres_m, table=no_n5, levels=5)
    with pytest.raises(ValueError, match="centres"):
        OnlineSurgemeRecognizer(model, np.zeros((0, 3)))
