"""Camera model files, printable markers and ChArUco calibration against a known camera."""

from __future__ import annotations

import re
import struct
import zlib
from pathlib import Path

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from inputs.errors import InputError
from inputs.marker.calibrate import (
    MIN_USABLE_VIEWS,
    calibrate_charuco,
    charuco_board,
    look_at_pose,
    render_charuco_views,
)
from inputs.marker.camera import (
    KEY_CAMERA_MATRIX,
    KEY_DIST_COEFFS,
    KEY_IMAGE_HEIGHT,
    KEY_IMAGE_WIDTH,
    CameraModel,
    load_camera,
    save_camera,
)
from inputs.marker.printable import (
    A4_SIZE_MM,
    MM_PER_INCH,
    PT_PER_INCH,
    marker_image,
    png_phys,
    write_marker,
)

# The board: 7x5 squares of 30 mm with 22 mm DICT_4X4_50 markers (210 x 150 mm).
BOARD = (7, 5, 30.0, 22.0)
BOARD_CENTRE_M = (0.105, 0.075, 0.0)
# (distance [m], tilt about board x [deg], tilt about board y [deg], roll [deg],
#  board centre offset from the principal point [px]): eight views a user might take.
VIEWS = [
    (0.45, 0, 0, 0, (0, 0)),
    (0.40, 25, 0, 5, (-60, 20)),
    (0.40, -25, 0, -5, (60, -20)),
    (0.42, 0, 25, 10, (40, 40)),
    (0.42, 0, -25, -10, (-40, -40)),
    (0.38, 20, 20, 0, (0, 0)),
    (0.38, -20, 20, 15, (-30, 30)),
    (0.50, 15, -20, -15, (50, -30)),
]


def _views(camera: CameraModel, seed: int = 1) -> list[np.ndarray]:
    board = charuco_board(*BOARD)
    poses = [look_at_pose(BOARD_CENTRE_M, d, tx, ty, r, off, camera) for d, tx, ty, r, off in VIEWS]
    return render_charuco_views(camera, board, poses, seed=seed)


@pytest.fixture(scope="module")
def true_camera() -> CameraModel:
    return CameraModel.synthetic(640, 480, 60.0)


@pytest.fixture(scope="module")
def views(true_camera) -> list[np.ndarray]:
    return _views(true_camera)


# --- calibration -----------------------------------------------------------------------


def test_calibration_recovers_the_camera_that_took_the_views(true_camera, views):
    cam, rms_px, n_used = calibrate_charuco(views, *BOARD)
    assert n_used == len(VIEWS)
    assert rms_px < 0.5  # measured 0.07 px with 2 grey levels of noise
    assert cam.image_size == true_camera.image_size
    assert cam.fx == pytest.approx(true_camera.fx, rel=0.01)  # measured -0.2 %
    assert cam.fy == pytest.approx(true_camera.fy, rel=0.01)
    assert abs(cam.cx - true_camera.cx) < 3.0  # measured 1.3 px
    assert abs(cam.cy - true_camera.cy) < 3.0


def test_calibration_recovers_lens_distortion():
    k = CameraModel.synthetic(640, 480, 60.0).camera_matrix
    true_camera = CameraModel(k, np.array([-0.20, 0.08, 0.0, 0.0, 0.0]), 640, 480)
    cam, rms_px, n_used = calibrate_charuco(_views(true_camera, seed=2), *BOARD)
    assert n_used == len(VIEWS)
    assert rms_px < 0.5
    assert cam.fx == pytest.approx(true_camera.fx, rel=0.02)
    assert cam.dist_coeffs[0] == pytest.approx(-0.20, abs=0.05)
    # What matters: rays over the part of the image the views covered (out to 80 % of the
    # half-diagonal) land within a pixel or two of where the true camera puts them.
    uv = np.stack(np.meshgrid(np.linspace(64, 576, 9), np.linspace(48, 432, 9)), -1).reshape(-1, 2)
    rays = cv2.undistortPoints(
        uv.reshape(-1, 1, 2), true_camera.camera_matrix, true_camera.dist_coeffs
    ).reshape(-1, 2)
    pts = np.c_[rays, np.ones(len(rays))]
    fit_uv, _ = cv2.projectPoints(pts, np.zeros(3), np.zeros(3), cam.camera_matrix, cam.dist_coeffs)
    assert np.abs(fit_uv.reshape(-1, 2) - uv).max() < 2.5  # measured 1.5 px


def test_calibration_reads_image_files(tmp_path, true_camera, views):
    paths = []
    for i, v in enumerate(views[:4]):
        paths.append(tmp_path / f"view{i}.png")
        cv2.imwrite(str(paths[-1]), v)
    cam, _, n_used = calibrate_charuco(paths, *BOARD)
    assert n_used == 4
    assert cam.fx == pytest.approx(true_camera.fx, rel=0.05)


def test_too_few_usable_views_says_how_many(views):
    blank = np.full_like(views[0], 128)
    with pytest.raises(InputError, match=rf"only 2 of 4 .* at least {MIN_USABLE_VIEWS}"):
        calibrate_charuco([views[0], blank, views[1], blank], *BOARD)


def test_a_board_of_the_wrong_size_finds_no_views(views):
    with pytest.raises(InputError, match="only 0 of 8"):
        calibrate_charuco(views, 5, 7, 30.0, 22.0)


def test_unreadable_images_are_all_named(tmp_path, views):
    good = tmp_path / "good.png"
    cv2.imwrite(str(good), views[0])
    junk = tmp_path / "junk.png"
    junk.write_text("not a picture")
    missing = tmp_path / "missing.png"
    with pytest.raises(InputError) as e:
        calibrate_charuco([good, junk, missing], *BOARD)
    assert "junk.png" in str(e.value) and "missing.png" in str(e.value)
    assert "good.png" not in str(e.value)


def test_images_of_different_sizes_are_refused(views):
    with pytest.raises(InputError, match="all views must come from one camera mode"):
        calibrate_charuco([views[0], views[1], cv2.resize(views[2], (320, 240))], *BOARD)


@pytest.mark.parametrize(
    ("args", "field"),
    [
        ((1, 5, 30.0, 22.0), "squares_x"),
        ((7, 5, 30.0, 30.0), "marker_mm"),
        ((7, 5, -1.0, 22.0), "square_mm"),
        ((12, 10, 30.0, 22.0, "DICT_4X4_50"), "dictionary"),  # 60 markers > 50
        ((7, 5, 30.0, 22.0, "DICT_NOPE"), "dictionary"),
    ],
)
def test_bad_board_names_the_field(args, field):
    with pytest.raises(InputError) as e:
        charuco_board(*args)
    assert e.value.field == field


# --- camera model and its file ---------------------------------------------------------


def test_synthetic_camera_has_the_field_of_view_asked_for():
    cam = CameraModel.synthetic(1280, 720, 90.0)
    assert cam.fx == pytest.approx(640.0) and cam.fy == pytest.approx(640.0)
    assert (cam.cx, cam.cy) == (639.5, 359.5)
    assert cam.dist_coeffs.shape == (5,)


@pytest.mark.parametrize(
    ("k", "dist", "size", "field"),
    [
        ([[-500, 0, 320], [0, 500, 240], [0, 0, 1]], [0] * 5, (640, 480), "camera_matrix"),
        ([[500, 0, 700], [0, 500, 240], [0, 0, 1]], [0] * 5, (640, 480), "camera_matrix"),
        ([[500, 0, 320], [0, np.nan, 240], [0, 0, 1]], [0] * 5, (640, 480), "camera_matrix"),
        ([[500, 0, 320], [0, 500, 240], [0, 0, 1]], [0] * 3, (640, 480), "dist_coeffs"),
        ([[500, 0, 320], [0, 500, 240], [0, 0, 1]], [np.inf] * 5, (640, 480), "dist_coeffs"),
        ([[500, 0, 320], [0, 500, 240], [0, 0, 1]], [0] * 5, (0, 480), "image_width"),
    ],
)
def test_camera_model_validates(k, dist, size, field):
    with pytest.raises(InputError) as e:
        CameraModel(np.array(k, float), np.array(dist, float), *size)
    assert e.value.field == field


def test_camera_model_is_immutable():
    cam = CameraModel.synthetic(640, 480, 60.0)
    with pytest.raises(ValueError):
        cam.camera_matrix[0, 0] = 1.0


@settings(max_examples=25, deadline=None)
@given(
    f=st.floats(50.0, 5000.0),
    aspect=st.floats(0.9, 1.1),
    c=st.tuples(st.floats(0.0, 1.0), st.floats(0.0, 1.0)),
    dist=st.lists(st.floats(-2.0, 2.0), min_size=5, max_size=5),
    size=st.tuples(st.integers(16, 4096), st.integers(16, 4096)),
)
def test_camera_file_round_trip_is_exact(tmp_path_factory, f, aspect, c, dist, size):
    w, h = size
    k = np.array([[f, 0.0, c[0] * (w - 1)], [0.0, f * aspect, c[1] * (h - 1)], [0.0, 0.0, 1.0]])
    cam = CameraModel(k, np.array(dist), w, h)
    path = tmp_path_factory.mktemp("cam") / "camera.yaml"
    save_camera(path, cam, comment="a test camera")
    back = load_camera(path)
    assert back == cam
    assert np.array_equal(back.camera_matrix, cam.camera_matrix)
    assert np.array_equal(back.dist_coeffs, cam.dist_coeffs)


def test_camera_file_is_opencv_filestorage(tmp_path):
    path = save_camera(tmp_path / "camera.yaml", CameraModel.synthetic(640, 480, 60.0))
    text = path.read_text()
    assert text.startswith("%YAML")
    assert "camera_matrix: !!opencv-matrix" in text
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
    assert fs.getNode("image_width").real() == 640
    assert fs.getNode("distortion_coefficients").mat().shape == (5, 1)
    fs.release()


def _write_camera_yaml(path: Path, **overrides) -> Path:
    """A FileStorage YAML camera with keys replaced (value None drops the key)."""
    values = {
        KEY_CAMERA_MATRIX: np.array([[500.0, 0, 320], [0, 500, 240], [0, 0, 1]]),
        KEY_DIST_COEFFS: np.zeros((5, 1)),
        KEY_IMAGE_WIDTH: 640,
        KEY_IMAGE_HEIGHT: 480,
    }
    values.update(overrides)
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_WRITE | cv2.FILE_STORAGE_FORMAT_YAML)
    for key, value in values.items():
        if value is not None:
            fs.write(key, value)
    fs.release()
    return path


def test_missing_camera_file(tmp_path):
    with pytest.raises(InputError, match="no such camera calibration file") as e:
        load_camera(tmp_path / "nope.yaml")
    assert e.value.path == str(tmp_path / "nope.yaml")


@pytest.mark.parametrize(
    "content",
    [b"", b"just some words\n", b"camera_matrix: [1, 2\n", b"\x89PNG\r\n\x1a\n\x00\x01\xff"],
    ids=["empty", "plain-text", "broken-yaml", "binary"],
)
def test_a_file_that_is_not_filestorage_yaml(tmp_path, content):
    path = tmp_path / "camera.yaml"
    path.write_bytes(content)
    with pytest.raises(InputError, match="not an OpenCV FileStorage YAML file") as e:
        load_camera(path)
    assert e.value.path == str(path)


@pytest.mark.parametrize(
    "key", [KEY_CAMERA_MATRIX, KEY_DIST_COEFFS, KEY_IMAGE_WIDTH, KEY_IMAGE_HEIGHT]
)
def test_a_missing_key_is_named(tmp_path, key):
    path = _write_camera_yaml(tmp_path / "camera.yaml", **{key: None})
    with pytest.raises(InputError, match="missing key") as e:
        load_camera(path)
    assert (e.value.path, e.value.field) == (str(path), key)
    assert f"field '{key}'" in str(e.value)


@pytest.mark.parametrize(
    ("key", "value", "message"),
    [
        (KEY_CAMERA_MATRIX, np.eye(3)[:2], "must be 3x3"),
        (KEY_CAMERA_MATRIX, 5.0, "must be an !!opencv-matrix"),
        (KEY_CAMERA_MATRIX, np.array([[500.0, 0, 320], [0, np.nan, 240], [0, 0, 1]]), "non-finite"),
        (KEY_DIST_COEFFS, np.zeros((3, 1)), "vector of 4, 5, 8, 12 or 14"),
        (KEY_DIST_COEFFS, np.zeros((2, 5)), "row or column vector"),
        (KEY_DIST_COEFFS, np.array([[0.1], [np.nan], [0], [0], [0]]), "non-finite"),
        (KEY_IMAGE_WIDTH, 640.5, "must be an integer"),
        (KEY_IMAGE_HEIGHT, "tall", "must be an integer"),
        (KEY_IMAGE_WIDTH, 300, "principal point"),  # cx = 320 outside a 300 px wide image
    ],
)
def test_a_bad_value_is_named(tmp_path, key, value, message):
    path = _write_camera_yaml(tmp_path / "camera.yaml", **{key: value})
    with pytest.raises(InputError, match=re.escape(message)) as e:
        load_camera(path)
    expected_field = KEY_CAMERA_MATRIX if message == "principal point" else key
    assert (e.value.path, e.value.field) == (str(path), expected_field)


# --- printable markers -----------------------------------------------------------------


def test_marker_png_has_the_physical_size_in_pixels_and_phys(tmp_path):
    printed = write_marker(tmp_path / "m.png", "DICT_4X4_50", 7, 40.0, dpi=300)
    expected_px = round(40.0 / MM_PER_INCH * 300)  # 472
    data = printed.path.read_bytes()
    img = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED)
    assert img.shape == (expected_px, expected_px)
    phys = png_phys(data)
    assert phys is not None
    px_per_m_x, px_per_m_y, unit = phys
    assert unit == 1 and px_per_m_x == px_per_m_y
    assert expected_px / px_per_m_x * 1000.0 == pytest.approx(40.0, abs=0.01)
    assert px_per_m_x / 1000.0 * MM_PER_INCH == pytest.approx(300.0, rel=0.01)
    # Every chunk's CRC holds (a reader would reject the file otherwise).
    pos = 8
    while pos < len(data):
        (n,) = struct.unpack(">I", data[pos : pos + 4])
        body = data[pos + 4 : pos + 8 + n]
        assert struct.unpack(">I", data[pos + 8 + n : pos + 12 + n])[0] == zlib.crc32(body)
        pos += 12 + n
    # And it is the marker: detected, with its id, once a white margin is added.
    padded = cv2.copyMakeBorder(img, 40, 40, 40, 40, cv2.BORDER_CONSTANT, value=255)
    det = cv2.aruco.ArucoDetector(cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_4X4_50))
    _, ids, _ = det.detectMarkers(padded)
    assert np.asarray(ids).ravel().tolist() == [7]


def test_marker_image_is_the_canonical_marker():
    img = marker_image("DICT_4X4_50", 3, 60)
    expected = cv2.aruco.generateImageMarker(
        cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_4X4_50), 3, 60
    )
    assert np.array_equal(img, expected)


def test_marker_pdf_is_an_a4_page_with_the_marker_at_size(tmp_path):
    printed = write_marker(tmp_path / "m.pdf", "DICT_4X4_50", 0, 40.0, dpi=300)
    data = printed.path.read_bytes()
    assert data.startswith(b"%PDF-1.")
    assert data.rstrip().endswith(b"%%EOF")
    assert b"/Type /Catalog" in data and b"/Type /Pages" in data and b"/Type /Page " in data
    w_pt, h_pt = (mm / MM_PER_INCH * PT_PER_INCH for mm in A4_SIZE_MM)
    assert f"/MediaBox [0 0 {w_pt:.4f} {h_pt:.4f}]".encode() in data
    assert b"/Subtype /Image" in data
    assert b"(DICT_4X4_50 id 0, 40 mm) Tj" in data
    # The image is drawn at exactly 40 mm.
    side_pt = 40.0 / MM_PER_INCH * PT_PER_INCH
    assert f"{side_pt:.4f} 0 0 {side_pt:.4f} ".encode() in data
    # Each xref offset points at its object.
    xref_at = int(data[data.rindex(b"startxref") :].split()[1])
    rows = data[xref_at:].split(b"\n")
    n_objects = int(rows[1].split()[1])
    for i in range(1, n_objects):
        off = int(rows[2 + i].split()[0])
        assert data[off:].startswith(f"{i} 0 obj".encode())
    # The embedded image is the marker.
    m = re.search(rb"/Width (\d+) /Height (\d+).*?/Length (\d+) >>\nstream\n", data, re.DOTALL)
    assert m is not None
    side_px, length = int(m.group(1)), int(m.group(3))
    pixels = zlib.decompress(data[m.end() : m.end() + length])
    assert side_px == printed.size_px and side_px % 6 == 0 and side_px >= 472
    img = np.frombuffer(pixels, np.uint8).reshape(side_px, side_px)
    assert np.array_equal(img, marker_image("DICT_4X4_50", 0, side_px))


def test_unknown_dictionary_lists_the_valid_names(tmp_path):
    with pytest.raises(InputError, match="DICT_4X4_50.*DICT_ARUCO_ORIGINAL") as e:
        write_marker(tmp_path / "m.png", "DICT_9X9_7", 0, 40.0)
    assert e.value.field == "dictionary"


@pytest.mark.parametrize("marker_id", [-1, 50])
def test_marker_id_out_of_range(tmp_path, marker_id):
    with pytest.raises(InputError, match=r"ids are 0\.\.49") as e:
        write_marker(tmp_path / "m.png", "DICT_4X4_50", marker_id, 40.0)
    assert e.value.field == "id"


def test_marker_too_big_for_a4_and_unknown_suffix(tmp_path):
    with pytest.raises(InputError, match="does not fit on A4"):
        write_marker(tmp_path / "m.pdf", "DICT_4X4_50", 0, 180.0)
    with pytest.raises(InputError, match=r"\.png, \.pdf"):
        write_marker(tmp_path / "m.svg", "DICT_4X4_50", 0, 40.0)
