"""Detector: one result shape for every OpenCV, nothing found, dictionaries, refinement."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from inputs.errors import InputError
from inputs.marker.detect import MarkerDetector, _normalise, dictionary_names
from inputs.marker.render import RenderConfig, project_corners_px, render_marker
from tests.inputs.test_marker_pose import CAMERA, MARKER_LENGTH_M, marker_pose


def test_nothing_found_is_an_empty_list():
    det = MarkerDetector()
    assert det.detect(np.full((120, 160), 255, np.uint8)) == []
    assert det.detect(np.zeros((120, 160, 3), np.uint8)) == []


@pytest.mark.parametrize(
    "corners, ids",
    [
        ((), None),  # OpenCV 4.x: nothing found
        ((), np.array([], dtype=np.int32)),  # 5.x: nothing found
        ((), np.empty((0, 1), dtype=np.int32)),
    ],
)
def test_every_nothing_found_shape_normalises_to_empty(corners, ids):
    assert _normalise(corners, ids) == []


def test_4x_and_5x_id_shapes_give_the_same_result():
    c = (np.arange(8, dtype=np.float32).reshape(1, 4, 2), np.ones((1, 4, 2), np.float32))
    ids_5x = np.array([7, 2], dtype=np.int32)  # (N,)
    ids_4x = ids_5x.reshape(-1, 1)  # (N, 1)
    for ids in (ids_5x, ids_4x):
        out = _normalise(c, ids)
        assert [i for i, _ in out] == [2, 7]  # sorted by id
        assert all(k.shape == (4, 2) and k.dtype == np.float64 for _, k in out)
        np.testing.assert_array_equal(out[1][1], np.arange(8).reshape(4, 2))


def test_two_markers_grey_or_bgr_in_tl_tr_br_bl_order():
    rv, tv = marker_pose(0.4, 20.0, (0, 1, 0), offset_m=(-0.06, 0.0))
    img = render_marker(CAMERA, 9, MARKER_LENGTH_M, rv, tv, RenderConfig(seed=1))
    rv2, tv2 = marker_pose(0.4, 0.0, (0, 1, 0), offset_m=(0.06, 0.0))
    img2 = render_marker(CAMERA, 4, MARKER_LENGTH_M, rv2, tv2, RenderConfig(seed=1))
    both = np.where(np.arange(img.shape[1])[None, :, None] < img.shape[1] // 2, img, img2)
    det = MarkerDetector()
    found = det.detect(both)
    assert [i for i, _ in found] == [4, 9]
    grey = det.detect(np.asarray(cv2.cvtColor(both, cv2.COLOR_BGR2GRAY), dtype=np.uint8))
    assert [i for i, _ in grey] == [4, 9]
    for (_, a), (_, b) in zip(found, grey, strict=True):
        np.testing.assert_allclose(a, b)
    truth = project_corners_px(CAMERA, MARKER_LENGTH_M, rv, tv)
    assert np.abs(found[1][1] - truth).max() < 1.0  # same order as the object points


def test_unknown_dictionary_lists_the_valid_names():
    with pytest.raises(InputError, match="DICT_4X4_50.*DICT_6X6_250") as e:
        MarkerDetector("DICT_4X4_51")
    assert e.value.field == "dictionary"
    assert "DICT_ARUCO_ORIGINAL" in dictionary_names()


def test_unknown_refinement_is_named():
    with pytest.raises(InputError, match="subpix"):
        MarkerDetector(refine="best")  # type: ignore[arg-type]


def test_refinement_names_map_to_opencv_constants():
    assert MarkerDetector(refine="none").parameters.cornerRefinementMethod == (
        cv2.aruco.CORNER_REFINE_NONE
    )


def test_a_bad_image_shape_is_a_value_error():
    with pytest.raises(ValueError, match="shape"):
        MarkerDetector().detect(np.zeros((4, 4, 4), np.uint8))
