"""Camera calibration from photographs of a ChArUco board, and synthetic views to test it.

A ChArUco board is a chessboard whose white squares hold ArUco markers: the markers name
the chessboard corners, so a view that shows only part of the board still counts. Each
image's corners are found with `cv2.aruco.CharucoDetector`, matched to the board's 3-D
corner positions with `CharucoBoard.matchImagePoints` and the lot handed to
`cv2.calibrateCamera` (OpenCV 4.7 moved ChArUco into `objdetect` and dropped
`calibrateCameraCharuco`; this is the replacement its documentation gives).

Board frame (as OpenCV's `CharucoBoard`): origin at the board's top-left outer corner,
x along the rows to the right, y down the columns, z into the board, in metres.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import NamedTuple

import cv2
import numpy as np
import numpy.typing as npt

from inputs.errors import InputError
from inputs.marker.camera import CameraModel
from inputs.marker.detect import get_dictionary
from inputs.marker.printable import dictionary_size

# Fewer views than this leave the intrinsics poorly determined (OpenCV's own samples ask
# for more; three is the floor below which we refuse).
MIN_USABLE_VIEWS = 3
# A view must show at least this many ChArUco corners, not all on one line.
MIN_CHARUCO_CORNERS = 6

ImageInput = str | Path | npt.NDArray[np.uint8]
Pose = tuple[npt.ArrayLike, npt.ArrayLike]  # (rvec (3,), tvec (3,) [m]): board -> camera


class CharucoCalibration(NamedTuple):
    """The result of `calibrate_charuco`.

    Attributes:
        camera: the calibrated intrinsics.
        rms_px: [px] RMS reprojection error over all corners of the views used.
        n_used: how many views had enough corners to be used.
    """

    camera: CameraModel
    rms_px: float
    n_used: int


def charuco_board(
    squares_x: int,
    squares_y: int,
    square_mm: float,
    marker_mm: float,
    dictionary: str = "DICT_4X4_50",
) -> cv2.aruco.CharucoBoard:
    """The ChArUco board with these squares and lengths (in metres in the board object).

    Args:
        squares_x: squares along x (across the rows).
        squares_y: squares along y.
        square_mm: [mm] side of a chessboard square.
        marker_mm: [mm] side of a marker, less than square_mm.
        dictionary: predefined dictionary name; it must hold squares_x*squares_y/2 markers.

    Raises:
        InputError: the numbers do not make a board; `field` names the one at fault.
    """
    for name, n in (("squares_x", squares_x), ("squares_y", squares_y)):
        if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 2:
            raise InputError(f"must be an integer of at least 2, got {n!r}", field=name)
    if not (math.isfinite(square_mm) and square_mm > 0.0):
        raise InputError(f"must be positive, got {square_mm!r}", field="square_mm")
    if not (math.isfinite(marker_mm) and 0.0 < marker_mm < square_mm):
        raise InputError(
            f"must be positive and less than the square ({square_mm:g} mm), got {marker_mm!r}",
            field="marker_mm",
        )
    d = get_dictionary(dictionary)
    needed = (squares_x * squares_y) // 2
    if needed > dictionary_size(dictionary):
        raise InputError(
            f"a {squares_x}x{squares_y} board needs {needed} markers, "
            f"{dictionary} has {dictionary_size(dictionary)}",
            field="dictionary",
        )
    return cv2.aruco.CharucoBoard(
        (int(squares_x), int(squares_y)), square_mm / 1000.0, marker_mm / 1000.0, d
    )


def detect_charuco_corners(
    detector: cv2.aruco.CharucoDetector, image: npt.NDArray[np.uint8]
) -> tuple[npt.NDArray[np.float32], npt.NDArray[np.int32]]:
    """ChArUco corners of one image: ((N, 1, 2) float32 [px], (N, 1) int32 ids); N may be 0."""
    corners, ids, _, _ = detector.detectBoard(image)
    if corners is None or ids is None or len(ids) == 0:
        return np.zeros((0, 1, 2), np.float32), np.zeros((0, 1), np.int32)
    return corners.astype(np.float32), ids.astype(np.int32)


def calibrate_charuco(
    images: Sequence[ImageInput],
    squares_x: int,
    squares_y: int,
    square_mm: float,
    marker_mm: float,
    dictionary: str = "DICT_4X4_50",
) -> CharucoCalibration:
    """Calibrate a camera from views of a ChArUco board.

    Args:
        images: image files, or grayscale/BGR arrays, all the same size.
        squares_x, squares_y, square_mm, marker_mm, dictionary: the board, as for
            `charuco_board`.

    Returns:
        (camera, rms_px, n_used); OpenCV's default model (k1, k2, p1, p2, k3).

    Raises:
        InputError: unreadable images (all named), images of different sizes, or fewer
            than `MIN_USABLE_VIEWS` views with enough corners (the message says how many).
    """
    board = charuco_board(squares_x, squares_y, square_mm, marker_mm, dictionary)
    grays, names = _read_images(images)
    size = (grays[0].shape[1], grays[0].shape[0])
    for gray, name in zip(grays, names, strict=True):
        if (gray.shape[1], gray.shape[0]) != size:
            raise InputError(
                f"image is {gray.shape[1]}x{gray.shape[0]}, the first was {size[0]}x{size[1]}; "
                "all views must come from one camera mode",
                path=name,
            )
    detector = cv2.aruco.CharucoDetector(board)
    object_points: list[npt.NDArray[np.float32]] = []
    image_points: list[npt.NDArray[np.float32]] = []
    for gray in grays:
        corners, ids = detect_charuco_corners(detector, gray)
        if len(ids) < MIN_CHARUCO_CORNERS or board.checkCharucoCornersCollinear(ids):
            continue
        # The stubs only declare the vector-of-Mat overload; a (N, 1, 2) Mat is what ChArUco takes.
        obj, img = board.matchImagePoints(corners, ids)  # pyright: ignore[reportCallIssue, reportArgumentType]
        object_points.append(np.asarray(obj, np.float32).reshape(-1, 1, 3))
        image_points.append(np.asarray(img, np.float32).reshape(-1, 1, 2))
    n_used = len(object_points)
    if n_used < MIN_USABLE_VIEWS:
        raise InputError(
            f"only {n_used} of {len(grays)} images show the "
            f"{squares_x}x{squares_y} {dictionary} ChArUco board "
            f"with at least {MIN_CHARUCO_CORNERS} corners; at least {MIN_USABLE_VIEWS} are needed",
            field="images",
        )
    try:
        rms, k, dist, _, _ = cv2.calibrateCamera(object_points, image_points, size, None, None)
    except cv2.error as e:
        raise InputError(f"OpenCV calibration failed: {e}", field="images") from None
    try:
        k_px = np.asarray(k, dtype=np.float64)
        dist_v = np.asarray(dist, dtype=np.float64).reshape(-1)
        camera = CameraModel(k_px, dist_v, size[0], size[1])
    except InputError as e:
        raise InputError(
            f"calibration gave an implausible camera ({e.reason}); take views that fill more "
            "of the image at several tilts",
            field="images",
        ) from None
    return CharucoCalibration(camera, float(rms), n_used)


def _read_images(
    images: Sequence[ImageInput],
) -> tuple[list[npt.NDArray[np.uint8]], list[str]]:
    if len(images) == 0:
        raise InputError("no images given", field="images")
    grays: list[npt.NDArray[np.uint8]] = []
    names: list[str] = []
    unreadable: list[str] = []
    for i, item in enumerate(images):
        if isinstance(item, str | Path):
            name = str(item)
            img = cv2.imread(name, cv2.IMREAD_GRAYSCALE) if Path(item).is_file() else None
            if img is None:
                unreadable.append(name)
                continue
        else:
            name = f"images[{i}]"
            img = np.asarray(item)
            if img.ndim == 3 and img.shape[2] in (3, 4):
                code = cv2.COLOR_BGR2GRAY if img.shape[2] == 3 else cv2.COLOR_BGRA2GRAY
                img = cv2.cvtColor(img, code)
            if img.ndim != 2 or img.dtype != np.uint8:
                unreadable.append(name)
                continue
        grays.append(np.asarray(img, dtype=np.uint8))
        names.append(name)
    if unreadable:
        raise InputError(
            f"cannot read {len(unreadable)} image(s) as pictures: {', '.join(unreadable)}",
            path=unreadable[0] if len(unreadable) == 1 else None,
            field="images",
        )
    return grays, names


# --- synthetic views -------------------------------------------------------------------


def render_plane_view(
    camera: CameraModel,
    texture: npt.NDArray[np.uint8],
    m_per_px: float,
    rvec: npt.ArrayLike,
    tvec: npt.ArrayLike,
    *,
    origin_px: tuple[float, float] = (0.0, 0.0),
    background: int = 96,
    supersample: int = 2,
) -> npt.NDArray[np.uint8]:
    """Image a flat grayscale texture (a printed sheet) with `camera`, distortion included.

    The texture lies in its plane's z = 0 with x along its columns and y down its rows;
    texture pixel (col, row) covers plane points x in [(col - origin_x) * m_per_px, ...+1),
    so `origin_px` is the texture position (in pixel edges) of the plane's origin.

    Args:
        camera: the camera; its image size is the output size.
        texture: (H, W) uint8.
        m_per_px: [m] side of one texture pixel on the plane.
        rvec, tvec: (3,) plane -> camera pose (Rodrigues vector, [m]).
        origin_px: plane origin in texture pixel-edge coordinates.
        background: grey level where the plane is not seen.
        supersample: samples per output pixel along each axis (anti-aliasing).

    Returns:
        (height, width) uint8, noise-free.
    """
    rays = _pixel_rays(camera, supersample)
    return _render_rays(
        camera, rays, supersample, texture, m_per_px, rvec, tvec, origin_px, background
    )


def _pixel_rays(camera: CameraModel, supersample: int) -> npt.NDArray[np.float64]:
    """(H*ss*W*ss, 2) undistorted normalised rays of the supersampled pixel centres."""
    w, h = camera.image_size
    ss = int(supersample)
    uu, vv = np.meshgrid((np.arange(w * ss) + 0.5) / ss - 0.5, (np.arange(h * ss) + 0.5) / ss - 0.5)
    pix = np.stack([uu.ravel(), vv.ravel()], axis=1)
    if np.any(camera.dist_coeffs != 0.0):
        rays = cv2.undistortPoints(pix.reshape(-1, 1, 2), camera.camera_matrix, camera.dist_coeffs)
        return np.asarray(rays, dtype=np.float64).reshape(-1, 2)
    k_inv = np.linalg.inv(camera.camera_matrix)
    return (np.c_[pix, np.ones(len(pix))] @ k_inv.T)[:, :2]


def _render_rays(
    camera: CameraModel,
    norm: npt.NDArray[np.float64],
    supersample: int,
    texture: npt.NDArray[np.uint8],
    m_per_px: float,
    rvec: npt.ArrayLike,
    tvec: npt.ArrayLike,
    origin_px: tuple[float, float],
    background: int,
) -> npt.NDArray[np.uint8]:
    w, h = camera.image_size
    ss = int(supersample)
    rot, _ = cv2.Rodrigues(np.asarray(rvec, np.float64).reshape(3))
    h_plane = np.c_[rot[:, 0], rot[:, 1], np.asarray(tvec, np.float64).reshape(3)]
    h_inv = np.linalg.inv(h_plane)
    q = norm @ h_inv[:, :2].T + h_inv[:, 2]  # plane (x, y, 1) / depth, per ray
    in_front = q[:, 2] > 0.0
    with np.errstate(divide="ignore", invalid="ignore"):
        xy_m = q[:, :2] / q[:, 2:3]
    # Texture pixel centres sit at (index + 0.5) in edge coordinates.
    map_x = (xy_m[:, 0] / m_per_px + origin_px[0] - 0.5).astype(np.float32)
    map_y = (xy_m[:, 1] / m_per_px + origin_px[1] - 0.5).astype(np.float32)
    map_x[~in_front] = -1e6
    map_y[~in_front] = -1e6
    big = cv2.remap(
        texture,
        map_x.reshape(h * ss, w * ss),
        map_y.reshape(h * ss, w * ss),
        interpolation=cv2.INTER_LINEAR,
        borderMode=cv2.BORDER_CONSTANT,
        borderValue=background,
    )
    if ss > 1:
        big = cv2.resize(big, (w, h), interpolation=cv2.INTER_AREA)
    return np.asarray(big, dtype=np.uint8)


def render_charuco_views(
    camera: CameraModel,
    board: cv2.aruco.CharucoBoard,
    poses: Sequence[Pose],
    seed: int,
    *,
    noise_sd: float = 2.0,
    px_per_square: int = 120,
) -> list[npt.NDArray[np.uint8]]:
    """Synthetic photographs of a printed ChArUco board, one per pose.

    The board image (`CharucoBoard.generateImage`, a white margin of half a square
    round it) is mapped through each pose and the camera, lens distortion included, and
    Gaussian pixel noise is added.

    Args:
        camera: the camera that takes the pictures.
        board: the board (lengths in metres, as `charuco_board` makes it).
        poses: (rvec, tvec [m]) board -> camera, as solvePnP would return them.
        seed: seeds the noise.
        noise_sd: [grey levels] standard deviation of the pixel noise.
        px_per_square: texture resolution; raise it for views closer than a few pixels
            per millimetre.

    Returns:
        (height, width) uint8 images.
    """
    sx, sy = board.getChessboardSize()
    margin = px_per_square // 2
    size = (sx * px_per_square + 2 * margin, sy * px_per_square + 2 * margin)
    texture = np.asarray(board.generateImage(size, marginSize=margin, borderBits=1), np.uint8)
    m_per_px = board.getSquareLength() / px_per_square
    rng = np.random.default_rng(seed)
    supersample = 2
    rays = _pixel_rays(camera, supersample)  # the same for every pose
    views = []
    for rvec, tvec in poses:
        origin = (float(margin), float(margin))
        img = _render_rays(
            camera, rays, supersample, texture, m_per_px, rvec, tvec, origin, background=96
        )
        noisy = img.astype(np.float64) + rng.normal(0.0, noise_sd, img.shape)
        views.append(np.clip(np.rint(noisy), 0, 255).astype(np.uint8))
    return views


def look_at_pose(
    target_board_m: npt.ArrayLike,
    distance_m: float,
    tilt_x_deg: float,
    tilt_y_deg: float,
    roll_deg: float = 0.0,
    offset_px: tuple[float, float] = (0.0, 0.0),
    camera: CameraModel | None = None,
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """A board -> camera pose that looks at a board point from `distance_m`.

    The board faces the camera (its z away from it), turned by `roll_deg` about the
    optical axis and tilted by `tilt_x_deg`, `tilt_y_deg` about the board's x and y;
    `offset_px` moves the target point off the principal point (needs `camera`).

    Returns:
        (rvec (3,), tvec (3,) [m]).
    """
    rx, _ = cv2.Rodrigues(np.array([math.radians(tilt_x_deg), 0.0, 0.0]))
    ry, _ = cv2.Rodrigues(np.array([0.0, math.radians(tilt_y_deg), 0.0]))
    rz, _ = cv2.Rodrigues(np.array([0.0, 0.0, math.radians(roll_deg)]))
    rot = rz @ rx @ ry
    target_cam = np.array([0.0, 0.0, distance_m])
    if camera is not None:
        target_cam[0] = offset_px[0] / camera.fx * distance_m
        target_cam[1] = offset_px[1] / camera.fy * distance_m
    tvec = target_cam - rot @ np.asarray(target_board_m, np.float64).reshape(3)
    rvec, _ = cv2.Rodrigues(rot)
    return np.asarray(rvec, dtype=np.float64).reshape(3), tvec
