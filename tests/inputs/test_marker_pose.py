"""Pose of a rendered marker against its known pose: accuracy over distance and tilt,
sub-pixel refinement against none, and the IPPE conventions."""

from __future__ import annotations

import dataclasses
import math

import cv2
import numpy as np
import pytest

from inputs.marker.camera import CameraModel
from inputs.marker.detect import MarkerDetector, Refine
from inputs.marker.pose import estimate_pose, marker_object_points_m, rotation_angle_deg
from inputs.marker.render import RenderConfig, project_corners_px, render_marker

CAMERA = CameraModel.synthetic(640, 480, 60.0)  # fx = fy = 554 px
MARKER_LENGTH_M = 0.05
DISTANCES_M = (0.3, 0.45, 0.6, 0.8)
TILTS_DEG = (0.0, 15.0, 30.0, 45.0)
TILT_AXES = ((0.0, 1.0, 0.0), (1.0, 0.0, 0.0), (math.sqrt(0.5), math.sqrt(0.5), 0.0))
# Noise and blur of a modest webcam image.
IMAGE = RenderConfig(noise_sigma=2.0, blur_sigma_px=0.5)

# Bounds measured on this grid (48 poses, see `accuracy`; the figures below are the worst
# over three noise seeds), with margin.
MAX_TRANSLATION_ERROR_FRACTION = 0.035  # of the distance; measured max 2.05 % (16 mm at 0.8 m)
MEAN_TRANSLATION_ERROR_FRACTION = 0.01  # measured 0.59 %
# A marker facing the camera squarely has a poorly observed tilt: the lower-error IPPE
# solution is then off by up to 6.6 deg at 0.8 m (the other one by 1-3.5 deg).
MAX_ROTATION_ERROR_DEG = 10.0  # measured 6.6 deg (0.8 m, tilt 0)
MAX_ROTATION_ERROR_TILTED_DEG = 4.0  # tilt >= 15 deg; measured 1.9 deg
MEAN_ROTATION_ERROR_DEG = 1.3  # measured 0.78 deg


def marker_pose(distance_m, tilt_deg, axis, spin_deg=0.0, offset_m=(0.03, -0.02)):
    """(rvec, tvec_m) of a marker facing the camera, tilted by `tilt_deg` about `axis`
    (camera frame), spun by `spin_deg` about its own normal."""
    facing = cv2.Rodrigues(np.array([math.pi, 0.0, 0.0]))[0]  # marker +z toward the camera
    tilt = cv2.Rodrigues(np.asarray(axis, dtype=np.float64) * math.radians(tilt_deg))[0]
    spin = cv2.Rodrigues(np.array([0.0, 0.0, math.radians(spin_deg)]))[0]
    rvec = cv2.Rodrigues(tilt @ facing @ spin)[0].reshape(3)
    return rvec, np.array([offset_m[0], offset_m[1], distance_m])


def _grid():
    i = 0
    for d in DISTANCES_M:
        for tilt in TILTS_DEG:
            for axis in TILT_AXES:
                yield i, d, tilt, axis
                i += 1


def accuracy(refine: Refine) -> dict[str, np.ndarray]:
    det = MarkerDetector(refine=refine)
    t_frac, rot, corner, tilts = [], [], [], []
    for i, d, tilt, axis in _grid():
        rvec, tvec = marker_pose(d, tilt, axis, spin_deg=17.0 * i)
        img = render_marker(
            CAMERA, 3, MARKER_LENGTH_M, rvec, tvec, dataclasses.replace(IMAGE, seed=i)
        )
        found = det.detect(img)
        assert [mid for mid, _ in found] == [3], (d, tilt, axis)
        corners = found[0][1]
        corner.append(
            np.abs(corners - project_corners_px(CAMERA, MARKER_LENGTH_M, rvec, tvec)).max()
        )
        best, _alt = estimate_pose(corners, MARKER_LENGTH_M, CAMERA)
        t_frac.append(np.linalg.norm(best.tvec_m - tvec) / d)
        rot.append(rotation_angle_deg(best.rvec, rvec))
        tilts.append(tilt)
    return {
        "t_frac": np.array(t_frac),
        "rot_deg": np.array(rot),
        "corner_px": np.array(corner),
        "tilt_deg": np.array(tilts),
    }


@pytest.fixture(scope="module")
def subpix():
    return accuracy("subpix")


@pytest.fixture(scope="module")
def unrefined():
    return accuracy("none")


def test_pose_accuracy_over_distance_and_tilt(subpix):
    """0.3-0.8 m, 0-45 deg tilt, 50 mm marker, 640x480 60 deg camera, noise 2, blur 0.5 px.

    Measured (worst of three noise seeds): translation error max 2.05 % of the distance,
    mean 0.6 %; rotation error max 6.6 deg (0.8 m, facing the camera), 1.9 deg when tilted
    15 deg or more, mean 0.8 deg; corner error max 0.7 px, mean 0.25 px.
    """
    m = subpix
    print(
        f"subpix: t max {100 * m['t_frac'].max():.2f}% mean {100 * m['t_frac'].mean():.2f}%,"
        f" rot max {m['rot_deg'].max():.2f} mean {m['rot_deg'].mean():.2f} deg,"
        f" corner max {m['corner_px'].max():.2f} mean {m['corner_px'].mean():.2f} px"
    )
    assert subpix["t_frac"].max() < MAX_TRANSLATION_ERROR_FRACTION
    assert subpix["t_frac"].mean() < MEAN_TRANSLATION_ERROR_FRACTION
    assert subpix["rot_deg"].max() < MAX_ROTATION_ERROR_DEG
    assert subpix["rot_deg"][subpix["tilt_deg"] >= 15.0].max() < MAX_ROTATION_ERROR_TILTED_DEG
    assert subpix["rot_deg"].mean() < MEAN_ROTATION_ERROR_DEG


def test_subpixel_refinement_beats_none(subpix, unrefined):
    """Measured on the same images: mean translation error 0.59 % vs 1.56 % (2.7x), max
    2.05 % vs 4.0 %; mean rotation error 0.78 vs 5.6 deg (without refinement two poses at
    0.8 m flip to the wrong IPPE solution, 56 and 86 deg off); mean corner error 0.25 vs
    0.87 px."""
    m = unrefined
    print(
        f"none: t max {100 * m['t_frac'].max():.2f}% mean {100 * m['t_frac'].mean():.2f}%,"
        f" rot max {m['rot_deg'].max():.2f} mean {m['rot_deg'].mean():.2f} deg,"
        f" corner mean {m['corner_px'].mean():.2f} px"
    )
    assert subpix["t_frac"].mean() * 1.8 < unrefined["t_frac"].mean()
    assert subpix["corner_px"].mean() * 2.0 < unrefined["corner_px"].mean()
    assert subpix["rot_deg"].mean() * 2.0 < unrefined["rot_deg"].mean()


def test_detector_refines_subpixel_by_default():
    assert MarkerDetector().parameters.cornerRefinementMethod == cv2.aruco.CORNER_REFINE_SUBPIX


def test_object_points_are_tl_tr_br_bl_as_ippe_square_requires():
    h = 0.02
    np.testing.assert_array_equal(
        marker_object_points_m(2 * h), [[-h, h, 0], [h, h, 0], [h, -h, 0], [-h, -h, 0]]
    )


def test_exact_corners_give_the_exact_pose_first():
    rvec, tvec = marker_pose(0.5, 30.0, TILT_AXES[0], spin_deg=10.0)
    corners = project_corners_px(CAMERA, MARKER_LENGTH_M, rvec, tvec)
    best, alt = estimate_pose(corners, MARKER_LENGTH_M, CAMERA)
    assert rotation_angle_deg(best.rvec, rvec) < 1e-3
    np.testing.assert_allclose(best.tvec_m, tvec, atol=1e-6)
    assert best.reprojection_error_px <= alt.reprojection_error_px
    assert rotation_angle_deg(alt.rvec, rvec) > 10.0  # the mirror solution is really other


def test_estimate_pose_rejects_bad_corners():
    with pytest.raises(ValueError, match=r"\(4, 2\)"):
        estimate_pose(np.zeros((3, 2)), MARKER_LENGTH_M, CAMERA)
    with pytest.raises(ValueError, match="marker_length_m"):
        estimate_pose(np.eye(4, 2) * 100, 0.0, CAMERA)
