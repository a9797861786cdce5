"""`contactless marker`, `calibrate` and `aruco-pose`: what they write and print."""

from __future__ import annotations

import argparse
import json
import math

import cv2
import numpy as np
import pytest

from console.errors import ConsoleError
from console.marker_tools import best_marker_pose, cmd_aruco_pose, cmd_calibrate, cmd_marker
from inputs.errors import InputError
from inputs.marker.calibrate import (
    charuco_board,
    look_at_pose,
    render_charuco_views,
    render_plane_view,
)
from inputs.marker.camera import CameraModel, load_camera, save_camera
from inputs.marker.printable import png_phys, write_marker

MARKER_MM = 40.0
# Texture frame (image x right, y down, z into the sheet) -> marker frame (x right,
# y up, z out of the marker, the frame IPPE's corner order implies).
TEX_TO_MARKER = np.diag([1.0, -1.0, -1.0])


def ns(**kw) -> argparse.Namespace:
    return argparse.Namespace(**kw)


@pytest.fixture(scope="module")
def camera() -> CameraModel:
    return CameraModel.synthetic(640, 480, 60.0)


@pytest.fixture(scope="module")
def camera_file(tmp_path_factory, camera):
    return save_camera(tmp_path_factory.mktemp("cam") / "camera.yaml", camera)


def _photo_of_printed_marker(tmp_path, camera, rvec_tex, tvec_m, marker_id=5):
    """The PNG `contactless marker` writes, on white paper, photographed at a pose."""
    printed = write_marker(tmp_path / "printed.png", "DICT_4X4_50", marker_id, MARKER_MM)
    img = cv2.imread(str(printed.path), cv2.IMREAD_GRAYSCALE)
    pad = printed.size_px // 4
    sheet = cv2.copyMakeBorder(img, pad, pad, pad, pad, cv2.BORDER_CONSTANT, value=255)
    m_per_px = printed.size_mm / 1000.0 / printed.size_px
    centre = pad + printed.size_px / 2.0
    return render_plane_view(
        camera, sheet, m_per_px, rvec_tex, tvec_m, origin_px=(centre, centre), supersample=3
    )


def test_marker_command_writes_png_and_pdf(tmp_path, capsys):
    assert cmd_marker(ns(id=0, dictionary="DICT_4X4_50", size_mm=40.0, out=tmp_path / "m.png")) == 0
    out = capsys.readouterr().out
    assert "DICT_4X4_50 id 0, 40.00 mm (472 px" in out
    assert png_phys((tmp_path / "m.png").read_bytes()) == (11800, 11800, 1)
    args = ns(id=3, dictionary="DICT_5X5_100", size_mm=60.0, out=tmp_path / "m.pdf", dpi=600.0)
    assert cmd_marker(args) == 0
    assert (tmp_path / "m.pdf").read_bytes().startswith(b"%PDF")
    assert "actual size" in capsys.readouterr().out


def test_marker_command_bad_id_names_the_option(tmp_path):
    with pytest.raises(ConsoleError, match=r"^--id: marker id 99 .* ids are 0\.\.49"):
        cmd_marker(ns(id=99, dictionary="DICT_4X4_50", size_mm=40.0, out=tmp_path / "m.png"))


def test_calibrate_command_writes_a_loadable_camera(tmp_path, capsys, camera):
    board = charuco_board(7, 5, 30.0, 22.0)
    specs = [(0.45, 0, 0, 0), (0.4, 25, 0, 5), (0.4, -25, 0, -5), (0.42, 0, 25, 10),
             (0.42, 0, -25, -10), (0.38, 20, 20, 0)]  # fmt: skip
    poses = [look_at_pose((0.105, 0.075, 0.0), d, tx, ty, r) for d, tx, ty, r in specs]
    images = []
    for i, view in enumerate(render_charuco_views(camera, board, poses, seed=4)):
        images.append(tmp_path / f"view{i}.png")
        cv2.imwrite(str(images[-1]), view)
    out = tmp_path / "calib.yaml"
    args = ns(images=images, charuco=["7", "5", "30", "22"], dictionary="DICT_4X4_50", out=out)
    assert cmd_calibrate(args) == 0
    text = capsys.readouterr().out
    assert "views used         6 of 6" in text
    rms = float(text.split("rms reprojection")[1].split()[0])
    assert rms < 0.5
    cam = load_camera(out)
    assert cam.fx == pytest.approx(camera.fx, rel=0.02)
    assert "RMS reprojection error" in out.read_text()  # the provenance comment


@pytest.mark.parametrize(
    "charuco",
    [["7", "5", "30"], ["7.5", "5", "30", "22"], ["7", "5", "x", "22"], ["7", "5", "30", "40"]],
)
def test_calibrate_command_bad_board_spec(tmp_path, charuco):
    with pytest.raises(ConsoleError, match="--charuco"):
        cmd_calibrate(
            ns(
                images=[tmp_path / "v.png"],
                charuco=charuco,
                dictionary=None,
                out=tmp_path / "c.yaml",
            )
        )


def test_aruco_pose_finds_the_printed_marker_where_it_is(tmp_path, capsys, camera, camera_file):
    rvec_tex = cv2.Rodrigues(
        cv2.Rodrigues(np.array([math.radians(20.0), 0.0, 0.0]))[0]
        @ cv2.Rodrigues(np.array([0.0, math.radians(15.0), 0.0]))[0]
    )[0].ravel()
    tvec_m = np.array([0.03, -0.02, 0.35])
    photo = tmp_path / "photo.png"
    cv2.imwrite(str(photo), _photo_of_printed_marker(tmp_path, camera, rvec_tex, tvec_m))
    args = ns(image=photo, camera=camera_file, marker_length_mm=MARKER_MM,
              dictionary="DICT_4X4_50", json=True)  # fmt: skip
    assert cmd_aruco_pose(args) == 0
    (found,) = json.loads(capsys.readouterr().out)
    assert set(found) == {"id", "rvec", "tvec", "reprojection_error_px"}
    assert found["id"] == 5
    err_mm = np.linalg.norm(np.array(found["tvec"]) - tvec_m) * 1000.0
    assert err_mm < 3.0  # measured 1.0 mm at 350 mm
    r_true = cv2.Rodrigues(rvec_tex)[0] @ TEX_TO_MARKER
    r_found = cv2.Rodrigues(np.array(found["rvec"]))[0]
    angle = math.degrees(math.acos(np.clip((np.trace(r_true.T @ r_found) - 1) / 2, -1, 1)))
    assert angle < 2.0
    assert found["reprojection_error_px"] < 0.5

    args.json = False
    assert cmd_aruco_pose(args) == 0
    assert "id   5  tvec [" in capsys.readouterr().out


def test_aruco_pose_without_markers_exits_1(tmp_path, capsys, camera_file):
    blank = tmp_path / "blank.png"
    cv2.imwrite(str(blank), np.full((480, 640), 128, np.uint8))
    args = ns(image=blank, camera=camera_file, marker_length_mm=40.0, dictionary=None, json=True)
    assert cmd_aruco_pose(args) == 1
    assert json.loads(capsys.readouterr().out) == []


def test_aruco_pose_bad_inputs(tmp_path, camera_file):
    small = tmp_path / "small.png"
    cv2.imwrite(str(small), np.full((240, 320), 128, np.uint8))
    base = dict(camera=camera_file, marker_length_mm=40.0, dictionary=None, json=False)
    with pytest.raises(ConsoleError, match="320x240 px but .* 640x480"):
        cmd_aruco_pose(ns(image=small, **base))
    with pytest.raises(InputError, match="cannot read the image"):
        cmd_aruco_pose(ns(image=tmp_path / "none.png", **base))
    with pytest.raises(InputError, match="no such camera calibration file"):
        cmd_aruco_pose(ns(image=small, **{**base, "camera": tmp_path / "none.yaml"}))
    with pytest.raises(ConsoleError, match="must be positive"):
        cmd_aruco_pose(ns(image=small, **{**base, "marker_length_mm": 0.0}))
    with pytest.raises(ConsoleError, match="--dictionary: unknown ArUco dictionary"):
        cmd_aruco_pose(ns(image=small, **{**base, "dictionary": "DICT_NOPE"}))


def test_a_marker_seen_exactly_face_on_still_gets_a_pose(camera):
    # Corners detected in a face-on render at 0.8 m: OpenCV 5.1's IPPE square returns NaN
    # for them (see best_marker_pose).
    corners = np.array(
        [
            [305.7167053222656, 225.7167205810547],
            [333.2832946777344, 225.7167205810547],
            [333.2832946777344, 253.2832794189453],
            [305.7167053222656, 253.2832794189453],
        ]
    )
    rvec, tvec_m, err_px = best_marker_pose(corners, 0.04, camera)
    assert np.all(np.isfinite(rvec)) and np.all(np.isfinite(tvec_m))
    assert np.allclose(tvec_m, [0.0, 0.0, 0.8], atol=0.01)
    assert np.allclose(cv2.Rodrigues(rvec)[0], TEX_TO_MARKER, atol=0.01)  # facing the camera
    assert err_px < 0.01
