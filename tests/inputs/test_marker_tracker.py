"""Choosing between IPPE's two solutions: continuity, the ambiguous first sight, flips."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from inputs.marker.detect import MarkerDetector
from inputs.marker.pose import PoseSolution, PoseTracker, estimate_pose, rotation_angle_deg
from inputs.marker.render import RenderConfig, render_marker
from tests.inputs.test_marker_pose import CAMERA, MARKER_LENGTH_M, marker_pose

FRAME_US = 33_333


def sol(tilt_deg: float, err_px: float, axis=(0.0, 1.0, 0.0)) -> PoseSolution:
    """A pose facing the camera tilted by `tilt_deg` about `axis`, with an error."""
    rvec, tvec = marker_pose(0.5, tilt_deg, axis)
    return PoseSolution(np.asarray(rvec, dtype=np.float64), tvec, err_px)


# --- the rule, on hand-made solutions -------------------------------------------------


def test_first_sight_takes_the_lower_error_when_it_decides():
    tr = PoseTracker()
    t = tr.update(1, sol(20, 0.1), sol(-20, 0.5), 0)
    assert not t.ambiguous and rotation_angle_deg(t.chosen.rvec, sol(20, 0).rvec) < 1e-9
    assert tr.reference(1) is t.chosen


def test_first_sight_with_close_errors_is_ambiguous_and_not_kept():
    tr = PoseTracker()
    t = tr.update(1, sol(20, 0.30), sol(-20, 0.33), 0)
    assert t.ambiguous and t.reason == "undecided"
    assert tr.reference(1) is None


def test_two_solutions_of_one_pose_are_not_ambiguous():
    t = PoseTracker().update(1, sol(2, 0.30), sol(-2, 0.31), 0)
    assert not t.ambiguous


def test_continuity_beats_a_lower_error():
    tr = PoseTracker()
    tr.update(1, sol(20, 0.1), sol(-20, 0.9), 0)
    # The wrong (mirror) solution now fits a little better: continuity keeps the branch.
    t = tr.update(1, sol(-21, 0.20), sol(21, 0.25), FRAME_US)
    assert not t.ambiguous
    assert rotation_angle_deg(t.chosen.rvec, sol(21, 0).rvec) < 1e-9


def test_a_flip_is_ambiguous_and_does_not_move_the_reference():
    tr = PoseTracker()
    tr.update(1, sol(20, 0.1), sol(-20, 0.9), 0)
    ref = tr.reference(1)
    # Both solutions far from the reference (a bad detection): never a change.
    t = tr.update(1, sol(70, 0.1), sol(-70, 0.2), FRAME_US)
    assert t.ambiguous and t.reason == "flip"
    assert tr.reference(1) is ref
    t = tr.update(1, sol(21, 0.1), sol(-21, 0.9), 2 * FRAME_US)
    assert not t.ambiguous


def test_a_real_fast_turn_is_taken_after_the_reacquire_frames():
    tr = PoseTracker(reacquire_frames=3)
    tr.update(1, sol(0, 0.1, (1, 0, 0)), sol(0, 0.9), 0)
    flipped = [tr.update(1, sol(60, 0.1), sol(-60, 0.9), (i + 1) * FRAME_US) for i in range(3)]
    assert all(t.ambiguous and t.reason == "flip" for t in flipped)
    t = tr.update(1, sol(61, 0.1), sol(-61, 0.9), 4 * FRAME_US)
    assert not t.ambiguous and rotation_angle_deg(t.chosen.rvec, sol(61, 0).rvec) < 1e-9


def test_errors_far_apart_override_continuity_as_a_switch():
    tr = PoseTracker()
    tr.update(1, sol(20, 0.1), sol(-20, 0.9), 0)
    t = tr.update(1, sol(-8, 0.01), sol(8, 0.5), FRAME_US)  # ratio 50: errors decide
    assert t.ambiguous and t.reason == "switch"
    ref = tr.reference(1)
    assert ref is not None and rotation_angle_deg(ref.rvec, sol(-8, 0).rvec) < 1e-9


def test_an_old_reference_is_forgotten():
    tr = PoseTracker(max_age_us=100_000)
    tr.update(1, sol(20, 0.1), sol(-20, 0.9), 0)
    t = tr.update(1, sol(-60, 0.1), sol(60, 0.9), 200_000)
    assert not t.ambiguous and rotation_angle_deg(t.chosen.rvec, sol(-60, 0).rvec) < 1e-9


def test_markers_are_tracked_separately():
    tr = PoseTracker()
    tr.update(1, sol(20, 0.1), sol(-20, 0.9), 0)
    t = tr.update(2, sol(-20, 0.1), sol(20, 0.9), 0)
    assert rotation_angle_deg(t.chosen.rvec, sol(-20, 0).rvec) < 1e-9


_angles = st.floats(-60.0, 60.0)
_errors = st.floats(0.01, 2.0)


@settings(max_examples=150, deadline=None)
@given(st.lists(st.tuples(_angles, _angles, _errors, _errors, st.booleans()), max_size=25))
def test_an_unambiguous_pose_never_jumps_from_the_reference(steps):
    """The law a decoder relies on: a non-ambiguous pose is within `flip_deg` of the
    reference held before it (so a flip can never look like a motion), and becomes it;
    a reference not refreshed for `max_age_us` is forgotten, and the next pose starts
    afresh."""
    tr = PoseTracker()
    for i, (a_deg, b_deg, ea, eb, about_x) in enumerate(steps):
        axis = (1.0, 0.0, 0.0) if about_x else (0.0, 1.0, 0.0)
        ref = tr.reference(7, i * FRAME_US)
        t = tr.update(7, sol(a_deg, ea, axis), sol(b_deg, eb), i * FRAME_US)
        if not t.ambiguous:
            if ref is not None:
                assert rotation_angle_deg(ref.rvec, t.chosen.rvec) <= tr.flip_deg + 1e-9
            assert tr.reference(7) is t.chosen


# --- the flip on rendered images ------------------------------------------------------


def _receding_then_far(n: int = 36, near_frames: int = 8, far_m: float = 1.5, tilt_deg=12.0):
    """A marker moving from 0.35 m to `far_m` (about 18 px wide), then wandering there,
    tilted 9-15 deg: at that size the lower-error IPPE solution is often the mirror one."""
    for k in range(n):
        if k < near_frames:
            d = 0.35 + (far_m - 0.35) * k / near_frames
        else:
            d = far_m + 0.1 * math.sin(k / 5)
        tilt = tilt_deg + 3.0 * math.sin(k / 4)
        yield k, marker_pose(d, tilt, (0, 1, 0), spin_deg=10 + 0.5 * k, offset_m=(0.05, 0.0))


def test_tracker_keeps_continuity_where_the_lower_error_solution_flips():
    """Measured (this sequence, 50 mm marker at 1.4-1.6 m, 9-15 deg tilt): the lower-error
    solution is the mirror one (> 10 deg worse than the other) in 12 of 36 frames; the
    tracker reports the right one in 11 of them and marks the 12th ambiguous. Its
    unambiguous poses are within 10.7 deg of the truth (corner noise at 18 px) and move at
    most 15.4 deg from one to the next, where the lower-error choice jumps by 36.5 deg."""
    det = MarkerDetector()
    tr = PoseTracker()
    wrong_best = fixed = 0
    naive_prev = tracked_prev = None
    naive_jump = tracked_jump = tracked_err = 0.0
    for k, (rvec, tvec) in _receding_then_far():
        img = render_marker(
            CAMERA,
            3,
            MARKER_LENGTH_M,
            rvec,
            tvec,
            RenderConfig(seed=k, noise_sigma=3.0, blur_sigma_px=0.6),
        )
        found = det.detect(img)
        assert [mid for mid, _ in found] == [3]
        best, alt = estimate_pose(found[0][1], MARKER_LENGTH_M, CAMERA)
        t = tr.update(3, best, alt, k * FRAME_US)
        err_best = rotation_angle_deg(best.rvec, rvec)
        err_chosen = rotation_angle_deg(t.chosen.rvec, rvec)
        if err_best > rotation_angle_deg(alt.rvec, rvec) + 10.0:
            wrong_best += 1
            # Where the lower error is the mirror pose, the tracker is right or says "ambiguous".
            assert t.ambiguous or err_chosen < err_best - 10.0, k
            fixed += not t.ambiguous
        if naive_prev is not None:
            naive_jump = max(naive_jump, rotation_angle_deg(naive_prev, best.rvec))
        naive_prev = best.rvec
        if not t.ambiguous:
            tracked_err = max(tracked_err, err_chosen)
            if tracked_prev is not None:
                tracked_jump = max(tracked_jump, rotation_angle_deg(tracked_prev, t.chosen.rvec))
            tracked_prev = t.chosen.rvec
    print(
        f"wrong-best {wrong_best}, fixed {fixed}, naive jump {naive_jump:.1f}, "
        f"tracked jump {tracked_jump:.1f}, tracked err {tracked_err:.1f} deg"
    )
    assert wrong_best >= 6  # the sequence really does flip
    assert fixed >= wrong_best - 3
    assert naive_jump > 25.0
    assert tracked_jump < 25.0  # measured 15.4; flip_deg is 30
    assert tracked_err < 16.0  # measured 10.7


def test_a_reference_not_refreshed_for_its_max_age_is_forgotten():
    # (found by the law above) The marker seen tilted 40 deg about x, then frames that
    # keep flipping between two other poses (never re-acquired): after max_age the old
    # reference is dropped and the next pose is taken afresh, however far from it.
    tr = PoseTracker()
    tr.update(7, sol(40.0, 1.0, (1.0, 0.0, 0.0)), sol(0.0, 2.0), 0)
    t_us = tr.max_age_us + FRAME_US
    assert tr.reference(7) is not None and tr.reference(7, t_us) is None
    t = tr.update(7, sol(0.0, 1.0), sol(0.0, 1.0), t_us)
    assert not t.ambiguous and tr.reference(7, t_us) is t.chosen
