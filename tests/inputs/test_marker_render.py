"""The synthetic camera: deterministic, geometrically right, distortion included."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from inputs.marker.camera import CameraModel
from inputs.marker.detect import MarkerDetector, get_dictionary
from inputs.marker.render import RenderConfig, project_corners_px, render_marker
from tests.inputs.test_marker_pose import CAMERA, MARKER_LENGTH_M, marker_pose


def test_same_seed_same_image_other_seed_other_image():
    rv, tv = marker_pose(0.5, 20.0, (0, 1, 0))
    cfg = RenderConfig(seed=5, noise_sigma=3.0, blur_sigma_px=0.7)
    a = render_marker(CAMERA, 3, MARKER_LENGTH_M, rv, tv, cfg)
    b = render_marker(CAMERA, 3, MARKER_LENGTH_M, rv, tv, cfg)
    c = render_marker(CAMERA, 3, MARKER_LENGTH_M, rv, tv, RenderConfig(seed=6, noise_sigma=3.0))
    assert a.shape == (480, 640, 3) and a.dtype == np.uint8
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)


@pytest.mark.parametrize("offset_x_m", [0.0, 0.0007, 0.0013])
def test_the_black_ink_has_the_projected_area_and_centroid(offset_x_m):
    """A marker parallel to the image plane on white: the dark "ink" in the image (sum of
    (255 - v) / 255) equals the projected area of its black modules, and sits where they
    project. Measured: area within 0.01 %, centroid within 0.003 px."""
    rv, tv = marker_pose(0.5, 0.0, (0, 1, 0), offset_m=(offset_x_m, 0.01))
    img = render_marker(
        CAMERA, 0, MARKER_LENGTH_M, rv, tv, RenderConfig(background="plain", background_level=255)
    )[:, :, 0].astype(np.float64)
    ink = (255.0 - img) / 255.0
    black = cv2.aruco.generateImageMarker(get_dictionary("DICT_4X4_50"), 0, 6, borderBits=1) < 128
    tl, tr = project_corners_px(CAMERA, MARKER_LENGTH_M, rv, tv)[:2]
    module_px = (tr[0] - tl[0]) / black.shape[0]
    ys, xs = np.nonzero(black)
    yy, xx = np.mgrid[: img.shape[0], : img.shape[1]]
    assert ink.sum() == pytest.approx(black.sum() * module_px**2, rel=1e-3)
    assert (ink * xx).sum() / ink.sum() == pytest.approx(
        tl[0] + (xs + 0.5).mean() * module_px, abs=0.02
    )
    assert (ink * yy).sum() / ink.sum() == pytest.approx(
        tl[1] + (ys + 0.5).mean() * module_px, abs=0.02
    )


def test_lighting_gain_and_offset():
    rv, tv = marker_pose(0.5, 0.0, (0, 1, 0))
    plain = RenderConfig(background="plain", background_level=200, supersample=1)
    base = render_marker(CAMERA, 0, MARKER_LENGTH_M, rv, tv, plain).astype(int)
    dim = render_marker(
        CAMERA,
        0,
        MARKER_LENGTH_M,
        rv,
        tv,
        RenderConfig(background="plain", background_level=200, supersample=1, gain=0.5, offset=10),
    ).astype(int)
    assert np.abs(dim - np.rint(base * 0.5 + 10)).max() <= 1


def test_with_distortion_the_corners_follow_opencv_projection():
    k = CAMERA.camera_matrix
    cam = CameraModel(k, np.array([-0.25, 0.08, 0.001, -0.001, 0.0]), 640, 480)
    rv, tv = marker_pose(0.4, 25.0, (1, 0, 0), spin_deg=30, offset_m=(0.12, 0.08))
    img = render_marker(cam, 3, MARKER_LENGTH_M, rv, tv, RenderConfig(seed=2, supersample=2))
    found = MarkerDetector().detect(img)
    truth = project_corners_px(cam, MARKER_LENGTH_M, rv, tv)
    undistorted = project_corners_px(CAMERA, MARKER_LENGTH_M, rv, tv)
    assert np.abs(truth - undistorted).max() > 3.0  # the distortion is visible
    assert np.abs(found[0][1] - truth).max() < 0.6


def test_a_marker_behind_the_camera_is_refused():
    rv, _ = marker_pose(0.5, 0.0, (0, 1, 0))
    with pytest.raises(ValueError, match="in front"):
        render_marker(CAMERA, 0, MARKER_LENGTH_M, rv, np.array([0.0, 0.0, -0.5]))
