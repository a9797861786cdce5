"""Surgeme recognition from the slaves' kinematics: the task awareness's ξ (paper II.D.2).

The self-adaptive motion scaling paper (Zhang et al. 2019, II.D.2 and III.B,
``shared/papers/self-adaptive-motion-scaling.txt``) classifies the surgeme being performed
online and turns it into its precise degree ξ (Table I, `mapping.scaling.TABLE_I`), which
sets γ_m of eq. 10. The paper uses an LSTM; this module follows the SARTRES recognition
module instead (Madapana et al., section 3.1,
``shared/papers/semi-autonomous-teleoperation-surgemes-degree-of-autonomy.txt``): a kinematic
window resampled to a fixed number of points by linear interpolation, classified by a
random forest. A forest of a few dozen small trees trains in seconds from simulated trials,
is exported to a JSON file of its trees (no pickle) and is evaluated by a numpy predictor
with no scikit-learn at run time.

The window (`window_features`, `WindowConfig`): the samples of the last `window_s` seconds
(from the latest sample at or before `t_end − window_s` up to `t_end`). Per sample
(`sample_channels`, in the frame of the tips and the centres, the robot base):

* the right and left slave tips' positions [m] and speeds [m/s] (the step from the
  previous sample over its interval; 0 for a stream's first sample),
* both grippers' opening [rad], the clutch (1 held, 0 not),
* the tool-to-tool distance [m], and each tip's distance to the nearest critical-area
  centre [m] (the caller passes the centres: the task's pegs).

The features (`feature_names` lists them, in order): 14 channels, each resampled by linear
interpolation in time at `points` instants evenly spaced over the window (the first at its
start, the last at `t_end`), channel-major (all points of a channel, then the next):

====================  ===============================================================
``right_dx_m@i`` ..   right tip position minus its position at `t_end` (x, y, z) [m];
``right_dz_m@i``      the last point is 0 by construction
``left_dx_m@i`` ..    the same for the left tip [m]
``right_speed_m_s@i`` right tip speed [m/s]; ``left_speed_m_s@i`` the left's
``right_gripper_rad@i``, ``left_gripper_rad@i``: gripper openings [rad]
``clutch@i``          the clutch pedal (interpolated between 0 and 1)
``tool_distance_m@i`` distance between the two tips [m]
``right_critical_m@i``, ``left_critical_m@i``: each tip to its nearest critical area [m]
====================  ===============================================================

then 11 summary statistics over the window's samples: per arm (``right_``, ``left_``) the
mean and max speed [m/s] (``mean_speed_m_s``, ``max_speed_m_s``), the path length [m]
(``path_m``: the sum of the steps), the net displacement [m] (``net_m``: first to last
sample) and the gripper change [rad] (``gripper_change_rad``: last minus first), and the
fraction of the window's samples with the clutch held (``clutch_fraction``).

Training (`train_surgeme_model`): windows ending at every `stride`-th sample of labelled
trials (`SurgemeTrial`), labelled with the surgeme at their last sample; scikit-learn's
`RandomForestClassifier` with a fixed `random_state` (imported only here: run time needs
numpy alone). `evaluate` measures a model on whole held-out trials, never on windows of a
training trial. `OnlineSurgemeRecognizer` runs the same features sample by sample and
predicts at `predict_hz`, holding its answer between predictions.
"""

from __future__ import annotations

import json
import math
import os
from collections import deque
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from mapping.scaling import TABLE_I, Surgeme
from sim.errors import ConfigError

__all__ = [
    "DEFAULT_SURGEME_MODEL_PATH",
    "MODEL_FORMAT",
    "MODEL_VERSION",
    "Evaluation",
    "ForestParams",
    "OnlineSurgemeRecognizer",
    "SurgemeModel",
    "SurgemeTrial",
    "WindowConfig",
    "evaluate",
    "feature_names",
    "fit_forest",
    "full_window_start",
    "load_surgeme_model",
    "sample_channels",
    "train_surgeme_model",
    "trial_windows",
    "window_features",
]

DEFAULT_SURGEME_MODEL_PATH = Path(__file__).resolve().parent / "assets" / "surgemes.json"
MODEL_FORMAT = "contactless-surgeme-forest"
MODEL_VERSION = 1

# Per-sample channels (`sample_channels`), in column order. The first 14 (all but the two
# step lengths) are resampled into the features.
_CHANNELS = (
    "right_x_m", "right_y_m", "right_z_m", "left_x_m", "left_y_m", "left_z_m",
    "right_speed_m_s", "left_speed_m_s", "right_gripper_rad", "left_gripper_rad",
    "clutch", "tool_distance_m", "right_critical_m", "left_critical_m",
    "right_step_m", "left_step_m",
)  # fmt: skip
_N_CHANNELS = len(_CHANNELS)
_RIGHT_POS, _LEFT_POS = slice(0, 3), slice(3, 6)
_R_SPEED, _L_SPEED, _R_GRIP, _L_GRIP, _CLUTCH = 6, 7, 8, 9, 10
_R_STEP, _L_STEP = 14, 15
_RESAMPLED = (
    "right_dx_m", "right_dy_m", "right_dz_m", "left_dx_m", "left_dy_m", "left_dz_m",
    "right_speed_m_s", "left_speed_m_s", "right_gripper_rad", "left_gripper_rad",
    "clutch", "tool_distance_m", "right_critical_m", "left_critical_m",
)  # fmt: skip
_SUMMARY = tuple(
    f"{arm}_{name}"
    for arm in ("right", "left")
    for name in ("mean_speed_m_s", "max_speed_m_s", "path_m", "net_m", "gripper_change_rad")
) + ("clutch_fraction",)

# Up to this many windows are sent down the trees one by one, in plain Python.
_FEW_ROWS = 4
# Model files' tree fields, in the order they are written.
_TREE_KEYS = ("children_left", "children_right", "feature", "threshold", "value")
_MODEL_KEYS = (
    "format", "version", "classes", "n_features", "feature_names", "window", "training",
    "trees",
)  # fmt: skip


# ======================================================================================
# Features
# ======================================================================================


@dataclass(frozen=True)
class WindowConfig:
    """The kinematic window a prediction looks at.

    Attributes:
        window_s: its length [s] (as the paper's σ = 1 s skill segment).
        points: the instants each channel is resampled at (SARTRES resamples to a fixed
            length; 10 points over 1 s is one every 0.11 s).

    Raises:
        ValueError: a non-positive length or fewer than 2 points.
    """

    window_s: float = 1.0
    points: int = 10

    def __post_init__(self) -> None:
        if not (isinstance(self.window_s, (int, float)) and 0.0 < self.window_s < math.inf):
            raise ValueError(
                f"window_s must be a positive number of seconds, not {self.window_s!r}"
            )
        if isinstance(self.points, bool) or not isinstance(self.points, int) or self.points < 2:
            raise ValueError(f"points must be an integer >= 2, not {self.points!r}")


def feature_names(window: WindowConfig | None = None) -> tuple[str, ...]:
    """The name of every feature of `window_features`, in order (see the module's doc)."""
    n = (window or WindowConfig()).points
    return tuple(f"{c}@{i}" for c in _RESAMPLED for i in range(n)) + _SUMMARY


def _norm3(d: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    # Written out so that one row and a whole trial give bit-identical results (numpy's
    # norm takes different paths for 1-D and 2-D input): the online recognizer must
    # compute exactly the features the model was trained on.
    return np.sqrt(d[..., 0] * d[..., 0] + d[..., 1] * d[..., 1] + d[..., 2] * d[..., 2])


def _hypot3(x: float, y: float, z: float) -> float:
    """`_norm3` of one vector in plain Python: the same operations, the same result."""
    return math.sqrt(x * x + y * y + z * z)


def _nearest(
    p: npt.NDArray[np.float64], centres: npt.NDArray[np.float64]
) -> npt.NDArray[np.float64]:
    """(N,) distance of each (N, 3) point to its nearest (q, 3) centre."""
    return _norm3(p[:, None, :] - centres[None, :, :]).min(axis=1)


def _as_centres(centres_m: npt.ArrayLike) -> npt.NDArray[np.float64]:
    c = np.asarray(centres_m, dtype=np.float64)
    if c.ndim != 2 or c.shape[1] != 3 or c.shape[0] < 1 or not np.all(np.isfinite(c)):
        raise ValueError(
            f"centres_m must be (q, 3) finite critical-area centres with q >= 1, got shape {c.shape}"
        )
    return c


def sample_channels(
    t_s: npt.ArrayLike,
    right_tip_m: npt.ArrayLike,
    left_tip_m: npt.ArrayLike,
    right_gripper_rad: npt.ArrayLike,
    left_gripper_rad: npt.ArrayLike,
    clutch: npt.ArrayLike,
    centres_m: npt.ArrayLike,
) -> npt.NDArray[np.float64]:
    """The per-sample kinematics of a stream of samples, (N, 16).

    Columns: right tip (3) and left tip (3) [m], right and left speed [m/s], right and
    left gripper [rad], clutch (0/1), tool-to-tool distance [m], right and left distance
    to the nearest critical area [m], right and left step from the previous sample [m].

    Args:
        t_s: (N,) sample times [s], strictly increasing.
        right_tip_m: (N, 3) the right slave tip [m]; `left_tip_m` the left.
        right_gripper_rad: (N,) the right gripper's opening [rad]; `left_gripper_rad` the left.
        clutch: (N,) whether the clutch is held.
        centres_m: (q, 3) the critical areas' centres [m].

    Raises:
        ValueError: mismatched shapes, non-finite values or times that do not increase.
    """
    t = np.atleast_1d(np.asarray(t_s, dtype=np.float64))
    n = t.shape[0]
    r = np.asarray(right_tip_m, dtype=np.float64).reshape(-1, 3)
    lt = np.asarray(left_tip_m, dtype=np.float64).reshape(-1, 3)
    rg = np.atleast_1d(np.asarray(right_gripper_rad, dtype=np.float64))
    lg = np.atleast_1d(np.asarray(left_gripper_rad, dtype=np.float64))
    cl = np.atleast_1d(np.asarray(clutch, dtype=np.float64))
    centres = _as_centres(centres_m)
    for name, a in (
        ("right_tip_m", r), ("left_tip_m", lt), ("right_gripper_rad", rg),
        ("left_gripper_rad", lg), ("clutch", cl),
    ):  # fmt: skip
        if a.shape[0] != n or t.ndim != 1:
            raise ValueError(f"{name} has {a.shape[0]} samples, t_s has {n}")
        if not np.all(np.isfinite(a)):
            raise ValueError(f"{name} must be finite")
    if not np.all(np.isfinite(t)):
        raise ValueError("t_s must be finite")
    out = np.empty((n, _N_CHANNELS), dtype=np.float64)
    if n == 0:
        return out
    out[:, _RIGHT_POS] = r
    out[:, _LEFT_POS] = lt
    dt = np.diff(t)
    if np.any(dt <= 0.0):
        raise ValueError("t_s must be strictly increasing")
    # A stream's first sample has no step: speed 0 / 1 s.
    r_step = np.concatenate(([0.0], _norm3(np.diff(r, axis=0))))
    l_step = np.concatenate(([0.0], _norm3(np.diff(lt, axis=0))))
    dt = np.concatenate(([1.0], dt))
    out[:, _R_SPEED] = r_step / dt
    out[:, _L_SPEED] = l_step / dt
    out[:, _R_GRIP] = rg
    out[:, _L_GRIP] = lg
    out[:, _CLUTCH] = (cl != 0.0).astype(np.float64)
    out[:, 11] = _norm3(r - lt)
    out[:, 12] = _nearest(r, centres)
    out[:, 13] = _nearest(lt, centres)
    out[:, _R_STEP] = r_step
    out[:, _L_STEP] = l_step
    return out


def window_features(
    t_s: npt.NDArray[np.float64], rows: npt.NDArray[np.float64], window: WindowConfig
) -> npt.NDArray[np.float64]:
    """The features of one window (see the module's doc), (F,).

    Args:
        t_s: (n,) the window's sample times [s], strictly increasing, with `t_s[0]` at or
            before `t_s[-1] − window.window_s` (a full window: `full_window_start`).
        rows: (n, 16) their `sample_channels`.
        window: the window's length and points.
    """
    t_end = float(t_s[-1])
    w = window.window_s
    k = window.points
    # The resampling instants, the first at the window's start, the last at t_end.
    tq = t_end - w * (1.0 - np.arange(k, dtype=np.float64) / (k - 1))
    tq[-1] = t_end
    i = np.clip(np.searchsorted(t_s, tq, side="right") - 1, 0, len(t_s) - 2)
    u = ((tq - t_s[i]) / (t_s[i + 1] - t_s[i]))[:, None]
    res = rows[i, :14] * (1.0 - u) + rows[i + 1, :14] * u  # (k, 14)
    res[:, 0:3] -= rows[-1, 0:3]
    res[:, 3:6] -= rows[-1, 3:6]
    inner = rows[1:]  # the samples whose step lies in the window
    r_path = float(inner[:, _R_STEP].sum())
    l_path = float(inner[:, _L_STEP].sum())
    r_net = float(_norm3(rows[-1, _RIGHT_POS] - rows[0, _RIGHT_POS]))
    l_net = float(_norm3(rows[-1, _LEFT_POS] - rows[0, _LEFT_POS]))
    summary = np.array(
        [
            inner[:, _R_SPEED].mean(), inner[:, _R_SPEED].max(), r_path, r_net,
            rows[-1, _R_GRIP] - rows[0, _R_GRIP],
            inner[:, _L_SPEED].mean(), inner[:, _L_SPEED].max(), l_path, l_net,
            rows[-1, _L_GRIP] - rows[0, _L_GRIP],
            inner[:, _CLUTCH].mean(),
        ],
        dtype=np.float64,
    )  # fmt: skip
    return np.concatenate((res.T.reshape(-1), summary))


def full_window_start(t_s: npt.NDArray[np.float64], end: int, window_s: float) -> int | None:
    """The first sample of the window ending at sample `end`: the latest at or before
    `t_s[end] − window_s`; None when the samples do not reach back that far."""
    start = int(np.searchsorted(t_s, t_s[end] - window_s, side="right")) - 1
    return start if 0 <= start < end else None


@dataclass(frozen=True, eq=False)
class SurgemeTrial:
    """One labelled trial's kinematics, the recognizer's training and test data.

    Attributes:
        t_s: (N,) sample times [s], strictly increasing.
        right_tip_m: (N, 3) the right slave tip [m]; `left_tip_m` the left.
        right_gripper_rad: (N,) the right gripper's opening [rad]; `left_gripper_rad` the left.
        clutch: (N,) whether the clutch is held.
        surgemes: (N,) the surgeme being performed at each sample ("S1".."S7"), or None.
        centres_m: (q, 3) the task's critical-area centres [m].
        name: what to call the trial in messages.

    Raises:
        ValueError: mismatched lengths or shapes.
    """

    t_s: npt.NDArray[np.float64]
    right_tip_m: npt.NDArray[np.float64]
    left_tip_m: npt.NDArray[np.float64]
    right_gripper_rad: npt.NDArray[np.float64]
    left_gripper_rad: npt.NDArray[np.float64]
    clutch: npt.NDArray[np.bool_]
    surgemes: tuple[str | None, ...]
    centres_m: npt.NDArray[np.float64]
    name: str = "trial"

    def __post_init__(self) -> None:
        n = len(self.t_s)
        if len(self.surgemes) != n:
            raise ValueError(f"{self.name}: {len(self.surgemes)} labels for {n} samples")
        for f in ("right_tip_m", "left_tip_m"):
            if np.shape(getattr(self, f)) != (n, 3):
                raise ValueError(
                    f"{self.name}: {f} must be ({n}, 3), not {np.shape(getattr(self, f))}"
                )
        for f in ("right_gripper_rad", "left_gripper_rad", "clutch"):
            if np.shape(getattr(self, f)) != (n,):
                raise ValueError(
                    f"{self.name}: {f} must be ({n},), not {np.shape(getattr(self, f))}"
                )

    def channels(self) -> npt.NDArray[np.float64]:
        """(N, 16) its `sample_channels`."""
        return sample_channels(
            self.t_s, self.right_tip_m, self.left_tip_m, self.right_gripper_rad,
            self.left_gripper_rad, self.clutch, self.centres_m,
        )  # fmt: skip


def trial_windows(
    trial: SurgemeTrial, window: WindowConfig | None = None, stride: int = 5
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.str_], npt.NDArray[np.intp]]:
    """The labelled windows of a trial: one ending at every `stride`-th sample.

    A window ends at each sample whose index is a multiple of `stride`, has a full window
    behind it and a label.

    Returns:
        X: (n, F) the windows' features; y: (n,) the surgeme at each window's last
        sample; ends: (n,) the index of that sample.
    """
    window = window or WindowConfig()
    if isinstance(stride, bool) or not isinstance(stride, int) or stride < 1:
        raise ValueError(f"stride must be an integer >= 1, not {stride!r}")
    t = np.asarray(trial.t_s, dtype=np.float64)
    rows = trial.channels()
    X, y, ends = [], [], []
    for end in range(0, len(t), stride):
        label = trial.surgemes[end]
        if label is None:
            continue
        start = full_window_start(t, end, window.window_s)
        if start is None:
            continue
        X.append(window_features(t[start : end + 1], rows[start : end + 1], window))
        y.append(label)
        ends.append(end)
    n_f = len(feature_names(window))
    return (
        np.array(X, dtype=np.float64).reshape(-1, n_f),
        np.array(y, dtype=np.str_),
        np.array(ends, dtype=np.intp),
    )


# ======================================================================================
# The model: a random forest as JSON, with a numpy predictor
# ======================================================================================


@dataclass(frozen=True, eq=False)
class _Tree:
    children_left: npt.NDArray[np.intp]
    children_right: npt.NDArray[np.intp]
    feature: npt.NDArray[np.intp]
    threshold: npt.NDArray[np.float64]
    value: npt.NDArray[np.float64]  # (n_nodes, n_classes) class probabilities

    @cached_property
    def _lists(self) -> tuple[list[int], list[int], list[int], list[float]]:
        return (
            self.children_left.tolist(),
            self.children_right.tolist(),
            self.feature.tolist(),
            self.threshold.tolist(),
        )

    def leaf(self, x: list[float]) -> int:
        """The leaf one window reaches (plain Python: ~30x faster than `leaves` for one)."""
        left, right, feature, threshold = self._lists
        node = 0
        while left[node] >= 0:
            node = left[node] if x[feature[node]] <= threshold[node] else right[node]
        return node

    def leaves(self, X: npt.NDArray[np.float64]) -> npt.NDArray[np.intp]:
        node = np.zeros(X.shape[0], dtype=np.intp)
        rows = np.arange(X.shape[0])
        while True:
            left = self.children_left[node]
            inner = left >= 0
            if not inner.any():
                return node
            r, nd = rows[inner], node[inner]
            go_left = X[r, self.feature[nd]] <= self.threshold[nd]
            node[r] = np.where(go_left, self.children_left[nd], self.children_right[nd])


@dataclass(frozen=True, eq=False)
class SurgemeModel:
    """A random forest over window features, evaluated with numpy.

    Attributes:
        classes: the surgemes it tells apart, in the order of `predict_proba`'s columns.
        window: the window its features were computed over.
        trees: its trees.
        training: how it was made (free-form, written to and read from the file).
    """

    classes: tuple[str, ...]
    window: WindowConfig
    trees: tuple[_Tree, ...]
    training: Mapping[str, Any] = field(default_factory=dict)

    @property
    def n_features(self) -> int:
        return len(feature_names(self.window))

    @property
    def n_nodes(self) -> int:
        return sum(len(t.threshold) for t in self.trees)

    def predict_proba(self, X: npt.ArrayLike) -> npt.NDArray[np.float64]:
        """(n, K) class probabilities of (n, F) windows (or one (F,) window), the trees'
        mean, as scikit-learn's `RandomForestClassifier.predict_proba`.

        Raises:
            ValueError: X does not have `n_features` columns.
        """
        Xa = np.asarray(X, dtype=np.float64)
        if Xa.ndim == 1:
            Xa = Xa[None, :]
        if Xa.ndim != 2 or Xa.shape[1] != self.n_features:
            raise ValueError(f"expected (n, {self.n_features}) features, got {Xa.shape}")
        # scikit-learn's trees compare float32 features with float64 thresholds; the same
        # rounding here sends every sample down the same branches.
        Xa = Xa.astype(np.float32).astype(np.float64)
        proba = np.zeros((Xa.shape[0], len(self.classes)), dtype=np.float64)
        if Xa.shape[0] <= _FEW_ROWS:  # the online case: one window at a time
            rows = Xa.tolist()
            for tree in self.trees:
                for i, x in enumerate(rows):
                    proba[i] += tree.value[tree.leaf(x)]
        else:
            for tree in self.trees:
                proba += tree.value[tree.leaves(Xa)]
        proba /= len(self.trees)
        return proba

    def predict(self, X: npt.ArrayLike) -> npt.NDArray[np.str_]:
        """(n,) the most probable surgeme of each window (the first on a tie)."""
        return np.array(self.classes, dtype=np.str_)[np.argmax(self.predict_proba(X), axis=1)]

    @classmethod
    def from_forest(
        cls, forest: Any, window: WindowConfig, training: Mapping[str, Any] | None = None
    ) -> SurgemeModel:
        """The numpy model of a fitted scikit-learn `RandomForestClassifier`."""
        n_f = len(feature_names(window))
        if int(forest.n_features_in_) != n_f:
            raise ValueError(f"the forest has {forest.n_features_in_} features, the window {n_f}")
        trees = []
        for est in forest.estimators_:
            t = est.tree_
            value = np.asarray(t.value, dtype=np.float64)[:, 0, :]
            # As scikit-learn's DecisionTreeClassifier.predict_proba normalises them.
            norm = value.sum(axis=1, keepdims=True)
            norm[norm == 0.0] = 1.0
            trees.append(
                _Tree(
                    np.asarray(t.children_left, dtype=np.intp),
                    np.asarray(t.children_right, dtype=np.intp),
                    np.asarray(t.feature, dtype=np.intp),
                    np.asarray(t.threshold, dtype=np.float64),
                    value / norm,
                )
            )
        return cls(
            tuple(str(c) for c in forest.classes_), window, tuple(trees), dict(training or {})
        )

    def to_json(self) -> str:
        """The model file's text: a header, then one line per tree (leaves' values only;
        an inner node's value is [])."""
        head = {
            "format": MODEL_FORMAT,
            "version": MODEL_VERSION,
            "classes": list(self.classes),
            "n_features": self.n_features,
            "feature_names": list(feature_names(self.window)),
            "window": {"window_s": self.window.window_s, "points": self.window.points},
            "training": dict(self.training),
        }
        lines = ["{"]
        for k, v in head.items():
            lines.append(f"{json.dumps(k)}: {json.dumps(v, separators=(',', ':'))},")
        lines.append('"trees": [')
        for i, t in enumerate(self.trees):
            leaf = t.children_left < 0
            d = {
                "children_left": t.children_left.tolist(),
                "children_right": t.children_right.tolist(),
                "feature": np.where(leaf, -2, t.feature).tolist(),
                "threshold": np.where(leaf, -2.0, t.threshold).tolist(),
                "value": [
                    row.tolist() if is_leaf else []
                    for row, is_leaf in zip(t.value, leaf, strict=True)
                ],
            }
            comma = "," if i + 1 < len(self.trees) else ""
            lines.append(json.dumps(d, separators=(",", ":")) + comma)
        lines.append("]")
        lines.append("}")
        return "\n".join(lines) + "\n"

    def save(self, path: str | Path) -> None:
        """Write the model file (atomically: a crash leaves the old file or the new one)."""
        p = Path(path)
        p.parent.mkdir(parents=True, exist_ok=True)
        tmp = p.with_name(p.name + ".tmp")
        tmp.write_text(self.to_json(), encoding="utf-8")
        os.replace(tmp, p)

    @classmethod
    def from_json(cls, path: str | Path) -> SurgemeModel:
        """Read a model file written by `save`.

        Raises:
            ConfigError: the file cannot be read, is not JSON, or a field is missing or
                wrong (the message names the file and the field).
        """
        return load_surgeme_model(path)


def _bad(path: str, field: str, msg: str) -> ConfigError:
    return ConfigError(msg, path=path, field=field)


def _int_list(path: str, field: str, v: Any) -> npt.NDArray[np.intp]:
    if not isinstance(v, list) or not all(type(x) is int for x in v):
        raise _bad(path, field, "expected a list of integers")
    return np.array(v, dtype=np.intp)


def _tree_from_json(path: str, where: str, d: Any, n_features: int, n_classes: int) -> _Tree:
    if not isinstance(d, dict):
        raise _bad(path, where, "expected an object with " + ", ".join(_TREE_KEYS))
    for k in d:
        if k not in _TREE_KEYS:
            raise _bad(path, f"{where}.{k}", f"unknown key; valid keys: {', '.join(_TREE_KEYS)}")
    for k in _TREE_KEYS:
        if k not in d:
            raise _bad(path, f"{where}.{k}", "missing")
    left = _int_list(path, f"{where}.children_left", d["children_left"])
    right = _int_list(path, f"{where}.children_right", d["children_right"])
    feature = _int_list(path, f"{where}.feature", d["feature"])
    thr_v, val_v = d["threshold"], d["value"]
    n = len(left)
    if n < 1:
        raise _bad(path, f"{where}.children_left", "a tree needs at least one node")
    for k, v in (
        ("children_right", d["children_right"]),
        ("feature", d["feature"]),
        ("threshold", thr_v),
        ("value", val_v),
    ):
        if not isinstance(v, list) or len(v) != n:
            raise _bad(path, f"{where}.{k}", f"expected a list of {n} entries (one per node)")
    if not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in thr_v):
        raise _bad(path, f"{where}.threshold", "expected a list of numbers")
    threshold = np.array(thr_v, dtype=np.float64)
    value = np.zeros((n, n_classes), dtype=np.float64)
    idx = np.arange(n)
    leaf = left < 0
    # Children come after their parent (scikit-learn's depth-first order), so every path
    # from the root ends at a leaf.
    if np.any(leaf != (right < 0)):
        i = int(np.nonzero(leaf != (right < 0))[0][0])
        raise _bad(
            path, f"{where}.children_right[{i}]", "a node needs both children or none (-1, -1)"
        )
    for name, ch in (("children_left", left), ("children_right", right)):
        badc = ~leaf & ((ch <= idx) | (ch >= n))
        if badc.any():
            i = int(np.nonzero(badc)[0][0])
            raise _bad(
                path,
                f"{where}.{name}[{i}]",
                f"expected a node index in {i + 1}..{n - 1}, got {int(ch[i])}",
            )
        if np.any(leaf & (ch != -1)):
            i = int(np.nonzero(leaf & (ch != -1))[0][0])
            raise _bad(path, f"{where}.{name}[{i}]", "a leaf's children must be -1")
    badf = ~leaf & ((feature < 0) | (feature >= n_features))
    if badf.any():
        i = int(np.nonzero(badf)[0][0])
        raise _bad(
            path,
            f"{where}.feature[{i}]",
            f"expected a feature index in 0..{n_features - 1}, got {int(feature[i])}",
        )
    if not np.all(np.isfinite(threshold[~leaf])):
        i = int(np.nonzero(~leaf & ~np.isfinite(threshold))[0][0])
        raise _bad(path, f"{where}.threshold[{i}]", "expected a finite number")
    for i in np.nonzero(leaf)[0]:
        row = val_v[i]
        f = f"{where}.value[{i}]"
        if not isinstance(row, list) or len(row) != n_classes:
            raise _bad(path, f, f"expected {n_classes} class probabilities (one per class)")
        if not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in row):
            raise _bad(path, f, "expected numbers")
        p = np.array(row, dtype=np.float64)
        if not (np.all(np.isfinite(p)) and np.all(p >= 0.0) and abs(p.sum() - 1.0) <= 1e-6):
            raise _bad(path, f, f"expected class probabilities (>= 0, summing to 1), got {row}")
        value[i] = p
    return _Tree(left, right, np.where(leaf, 0, feature), threshold, value)


def load_surgeme_model(path: str | Path | None = None) -> SurgemeModel:
    """Read a surgeme model file (the shipped one when `path` is None).

    Raises:
        ConfigError: the file cannot be read, is not JSON, or a field is missing or wrong
            (the message names the file and the field).
    """
    p = Path(path) if path is not None else DEFAULT_SURGEME_MODEL_PATH
    src = str(p)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError(f"cannot read file: {exc.strerror or exc}", path=src) from exc
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ConfigError(f"malformed JSON: {exc.msg}", path=src, line=exc.lineno) from exc
    if not isinstance(data, dict):
        raise _bad(src, "", "expected a JSON object (a surgeme model)")
    for k in data:
        if k not in _MODEL_KEYS:
            raise _bad(src, str(k), f"unknown key; valid keys: {', '.join(_MODEL_KEYS)}")
    for k in _MODEL_KEYS:
        if k not in data:
            raise _bad(src, k, "missing")
    if data["format"] != MODEL_FORMAT:
        raise _bad(src, "format", f"expected {MODEL_FORMAT!r}, got {data['format']!r}")
    if data["version"] != MODEL_VERSION:
        raise _bad(
            src, "version", f"unsupported version {data['version']!r}; supported: {MODEL_VERSION}"
        )
    classes = data["classes"]
    if (
        not isinstance(classes, list)
        or not classes
        or not all(isinstance(c, str) and c for c in classes)
        or len(set(classes)) != len(classes)
    ):
        raise _bad(src, "classes", "expected a list of distinct surgeme names")
    w = data["window"]
    if not isinstance(w, dict) or set(w) != {"window_s", "points"}:
        raise _bad(src, "window", "expected an object with 'window_s' and 'points'")
    try:
        window = WindowConfig(w["window_s"], w["points"])
    except ValueError as exc:
        raise _bad(src, "window", str(exc)) from exc
    names = feature_names(window)
    n_f = data["n_features"]
    if type(n_f) is not int or n_f != len(names):
        raise _bad(
            src, "n_features", f"expected {len(names)} (the features of its window), got {n_f!r}"
        )
    if data["feature_names"] != list(names):
        got = data["feature_names"]
        got = got if isinstance(got, list) else []
        same = (i for i, (a, b) in enumerate(zip(got, names, strict=False)) if a != b)
        i = next(same, min(len(got), len(names)))
        expected = repr(names[i]) if i < len(names) else "no more features"
        raise _bad(
            src,
            f"feature_names[{i}]",
            f"the model was trained on other features than this code computes (expected "
            f"{expected}); retrain it with `contactless train surgemes`",
        )
    if not isinstance(data["training"], dict):
        raise _bad(src, "training", "expected an object")
    trees_v = data["trees"]
    if not isinstance(trees_v, list) or not trees_v:
        raise _bad(src, "trees", "expected a non-empty list of trees")
    trees = tuple(
        _tree_from_json(src, f"trees[{i}]", t, len(names), len(classes))
        for i, t in enumerate(trees_v)
    )
    return SurgemeModel(tuple(classes), window, trees, data["training"])


# ======================================================================================
# Training and evaluation (scikit-learn is needed here only)
# ======================================================================================


@dataclass(frozen=True)
class ForestParams:
    """The random forest's size (small: the shipped model stays well under 1 MB).

    Attributes:
        n_estimators: trees.
        max_depth: the deepest a tree grows.
        min_samples_leaf: no leaf holds fewer training windows (weighted by the bootstrap).
        max_features: features tried at each split ("sqrt": √F).
        class_weight: None, or "balanced_subsample" (rare surgemes weigh more).
    """

    n_estimators: int = 32
    max_depth: int = 10
    min_samples_leaf: int = 8
    max_features: str | int | float = "sqrt"
    class_weight: str | None = None


def _require_sklearn() -> Any:
    try:
        from sklearn.ensemble import RandomForestClassifier
    except ImportError as exc:  # pragma: no cover - scikit-learn is a dependency
        raise ImportError(
            "training the surgeme model needs scikit-learn: pip install scikit-learn"
        ) from exc
    return RandomForestClassifier


def fit_forest(
    X: npt.ArrayLike, y: npt.ArrayLike, seed: int, params: ForestParams | None = None
) -> Any:
    """A scikit-learn `RandomForestClassifier` fitted on windows, deterministic in `seed`
    (one job: the same data and seed give the same trees)."""
    p = params or ForestParams()
    forest = _require_sklearn()(
        n_estimators=p.n_estimators,
        max_depth=p.max_depth,
        min_samples_leaf=p.min_samples_leaf,
        max_features=p.max_features,
        class_weight=p.class_weight,
        random_state=seed,
        n_jobs=1,
    )
    forest.fit(np.asarray(X, dtype=np.float64), np.asarray(y))
    return forest


def _windows(
    trials: Sequence[SurgemeTrial], window: WindowConfig, stride: int
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.str_]]:
    Xs, ys = [], []
    for trial in trials:
        X, y, _ = trial_windows(trial, window, stride)
        Xs.append(X)
        ys.append(y)
    if not Xs or sum(len(y) for y in ys) == 0:
        raise ValueError("no labelled full window in the trials")
    return np.concatenate(Xs), np.concatenate(ys)


def train_surgeme_model(
    trials: Sequence[SurgemeTrial],
    seed: int,
    *,
    window: WindowConfig | None = None,
    stride: int = 5,
    params: ForestParams | None = None,
    training: Mapping[str, Any] | None = None,
) -> SurgemeModel:
    """Train the recognizer on every labelled window of `trials`.

    Args:
        trials: labelled trials (mix skill levels: the model should not learn one speed).
        seed: the forest's random_state.
        window: the window (default 1 s, 10 points).
        stride: a window ends at every `stride`-th sample (5: every 50 ms at 100 Hz).
        params: the forest's size.
        training: what to record in the model file about how it was made (the window,
            stride, forest and seed are added).

    Raises:
        ValueError: no labelled window.
    """
    window = window or WindowConfig()
    params = params or ForestParams()
    X, y = _windows(trials, window, stride)
    forest = fit_forest(X, y, seed, params)
    info: dict[str, Any] = dict(training or {})
    info.update(
        seed=seed,
        stride=stride,
        windows=len(y),
        forest={
            "n_estimators": params.n_estimators,
            "max_depth": params.max_depth,
            "min_samples_leaf": params.min_samples_leaf,
            "max_features": params.max_features,
            "class_weight": params.class_weight,
        },
    )
    return SurgemeModel.from_forest(forest, window, info)


@dataclass(frozen=True)
class Evaluation:
    """How well a model recognizes the surgemes of held-out trials.

    Attributes:
        classes: the rows and columns of `confusion` (the model's classes, then any
            other label of the trials).
        confusion: (K, K) window counts, true surgeme (rows) × predicted (columns).
        accuracy: the fraction of windows recognized right.
        recall: per surgeme, the fraction of its windows recognized (the per-class
            accuracy); None without windows.
        precision: per surgeme, the fraction of the windows predicted as it that are it;
            None when never predicted.
        support: per surgeme, its windows.
        xi_levels: N of the precise degree.
        xi_accuracy: the fraction of windows whose ξ (Table I at N levels) is right.
        windows: the windows evaluated.
    """

    classes: tuple[str, ...]
    confusion: npt.NDArray[np.int64]
    accuracy: float
    recall: dict[str, float | None]
    precision: dict[str, float | None]
    support: dict[str, int]
    xi_levels: int
    xi_accuracy: float
    windows: int

    def to_json(self) -> dict[str, Any]:
        return {
            "classes": list(self.classes),
            "confusion": self.confusion.tolist(),
            "accuracy": self.accuracy,
            "recall": self.recall,
            "precision": self.precision,
            "support": self.support,
            "xi_levels": self.xi_levels,
            "xi_accuracy": self.xi_accuracy,
            "windows": self.windows,
        }


def _xi(table: Mapping[str, Surgeme], levels: int, surgeme: str) -> int:
    s = table.get(surgeme)
    if s is None:
        raise ValueError(f"surgeme {surgeme!r} is not in the table; known: {', '.join(table)}")
    if levels not in s.precise_degree:
        raise ValueError(f"surgeme {surgeme!r} has no precise degree for N = {levels}")
    return int(s.precise_degree[levels])


def evaluate(
    model: SurgemeModel,
    trials: Sequence[SurgemeTrial],
    *,
    stride: int = 5,
    table: Mapping[str, Surgeme] | None = None,
    levels: int = 2,
) -> Evaluation:
    """Measure `model` on the windows of `trials` (whole trials it was not trained on).

    Args:
        model: the recognizer.
        trials: held-out labelled trials.
        stride: a window ends at every `stride`-th sample.
        table: surgeme → precise degrees (default: the paper's Table I).
        levels: N for `xi_accuracy`.

    Raises:
        ValueError: no labelled window, or a surgeme the table does not know.
    """
    table = TABLE_I if table is None else table
    X, y = _windows(trials, model.window, stride)
    pred = model.predict(X)
    classes = list(model.classes) + sorted(set(y.tolist()) - set(model.classes))
    index = {c: i for i, c in enumerate(classes)}
    k = len(classes)
    confusion = np.zeros((k, k), dtype=np.int64)
    np.add.at(confusion, ([index[c] for c in y], [index[c] for c in pred]), 1)
    diag = np.diag(confusion)
    rows, cols = confusion.sum(axis=1), confusion.sum(axis=0)
    xi_true = np.array([_xi(table, levels, c) for c in y])
    xi_pred = np.array([_xi(table, levels, c) for c in pred])
    return Evaluation(
        classes=tuple(classes),
        confusion=confusion,
        accuracy=float(diag.sum() / len(y)),
        recall={c: (float(diag[i] / rows[i]) if rows[i] else None) for i, c in enumerate(classes)},
        precision={
            c: (float(diag[i] / cols[i]) if cols[i] else None) for i, c in enumerate(classes)
        },
        support={c: int(rows[i]) for i, c in enumerate(classes)},
        xi_levels=levels,
        xi_accuracy=float(np.mean(xi_true == xi_pred)),
        windows=len(y),
    )


# ======================================================================================
# Online recognition
# ======================================================================================


class OnlineSurgemeRecognizer:
    """Recognizes the current surgeme sample by sample and gives its precise degree ξ.

    It keeps the last window of samples, predicts at `predict_hz` once a full window is
    there (the first at the first sample `window_s` after the first one) and holds its
    answer between predictions.

    Attributes:
        xi: ξ of the surgeme recognized last (what `update` returns), or None.
        surgeme: the surgeme recognized last, or None.
        probability: its probability by the model, or None.
        probabilities: (K,) every class's probability (in `model.classes` order), or None.
        features: (F,) the features of the window it was recognized from, or None.

    Args:
        model: the trained recognizer (`load_surgeme_model`).
        centres_m: (q, 3) the critical areas' centres [m], in the frame of the tips.
        table: surgeme → precise degrees (default: the paper's Table I;
            `load_scaling_config().task.surgemes` for the YAML's).
        levels: N, the column of the table ξ is read from (the paper's 2).
        predict_hz: how often it predicts [Hz].

    Raises:
        ValueError: bad centres, a non-positive rate, or a model class the table does not
            give a precise degree for N levels.
    """

    def __init__(
        self,
        model: SurgemeModel,
        centres_m: npt.ArrayLike,
        table: Mapping[str, Surgeme] | None = None,
        levels: int = 2,
        predict_hz: float = 10.0,
    ) -> None:
        if not 0.0 < predict_hz < math.inf:
            raise ValueError(f"predict_hz must be positive, not {predict_hz!r}")
        self.model = model
        self.centres_m = _as_centres(centres_m)
        table = TABLE_I if table is None else table
        self.levels = levels
        self._xi = {c: _xi(table, levels, c) for c in model.classes}
        self.period_s = 1.0 / predict_hz
        self._t: deque[float] = deque()
        self._rows: deque[list[float]] = deque()
        self._prev: tuple[float, tuple[float, ...], tuple[float, ...]] | None = None
        self._centres = [tuple(c) for c in self.centres_m.tolist()]
        self._next_s: float | None = None
        self.xi: int | None = None
        self.surgeme: str | None = None
        self.probability: float | None = None
        self.probabilities: npt.NDArray[np.float64] | None = None
        self.features: npt.NDArray[np.float64] | None = None

    def reset(self) -> None:
        """Forget every sample (a new trial)."""
        self._t.clear()
        self._rows.clear()
        self._prev = self._next_s = None
        self.xi = self.surgeme = self.probability = self.probabilities = self.features = None

    def update(
        self,
        t_s: float,
        right_tip_m: npt.ArrayLike,
        left_tip_m: npt.ArrayLike,
        right_gripper_rad: float,
        left_gripper_rad: float,
        clutch: bool,
    ) -> int | None:
        """Take one sample; ξ of the surgeme recognized last (None before a full window).

        Args:
            t_s: the sample's time [s], later than the previous sample's.
            right_tip_m: (3,) the right slave tip [m]; `left_tip_m` the left.
            right_gripper_rad: the right gripper's opening [rad]; `left_gripper_rad` the left.
            clutch: whether the clutch is held.

        Raises:
            ValueError: a time not after the previous one, or non-finite values.
        """
        t = float(t_s)
        rx, ry, rz = (float(v) for v in np.asarray(right_tip_m, dtype=np.float64).reshape(3))
        lx, ly, lz = (float(v) for v in np.asarray(left_tip_m, dtype=np.float64).reshape(3))
        rg, lg = float(right_gripper_rad), float(left_gripper_rad)
        if not all(map(math.isfinite, (t, rx, ry, rz, lx, ly, lz, rg, lg))):
            raise ValueError("a sample's time, tips and grippers must be finite")
        if self._t and not t > self._t[-1]:
            raise ValueError(f"sample times must increase: {t} s after {self._t[-1]} s")
        # `sample_channels` for one sample, in plain Python (a tenth of its cost) and with
        # the same operations in the same order, so that the features are bit-identical.
        if self._prev is None:
            r_step = l_step = 0.0
            dt = 1.0
        else:
            tp, (px, py, pz), (qx, qy, qz) = self._prev
            dt = t - tp
            r_step = _hypot3(rx - px, ry - py, rz - pz)
            l_step = _hypot3(lx - qx, ly - qy, lz - qz)
        self._prev = (t, (rx, ry, rz), (lx, ly, lz))
        row = [
            rx, ry, rz, lx, ly, lz, r_step / dt, l_step / dt, rg, lg,
            1.0 if clutch else 0.0,
            _hypot3(rx - lx, ry - ly, rz - lz),
            min(_hypot3(rx - cx, ry - cy, rz - cz) for cx, cy, cz in self._centres),
            min(_hypot3(lx - cx, ly - cy, lz - cz) for cx, cy, cz in self._centres),
            r_step, l_step,
        ]  # fmt: skip
        self._t.append(t)
        self._rows.append(row)
        w = self.model.window.window_s
        # Keep exactly the window: the latest sample at or before t − window_s, and after.
        while len(self._t) > 1 and self._t[1] <= t - w:
            self._t.popleft()
            self._rows.popleft()
        if not self._t[0] <= t - w:
            return None
        if self._next_s is not None and t + 1e-9 < self._next_s:
            return self.xi
        self._next_s = t + self.period_s
        ts = np.fromiter(self._t, dtype=np.float64, count=len(self._t))
        x = window_features(ts, np.array(self._rows, dtype=np.float64), self.model.window)
        p = self.model.predict_proba(x)[0]
        self.features = x
        k = int(np.argmax(p))
        self.probabilities = p
        self.surgeme = self.model.classes[k]
        self.probability = float(p[k])
        self.xi = self._xi[self.surgeme]
        return self.xi
