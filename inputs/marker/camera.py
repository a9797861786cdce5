"""A calibrated pinhole camera, and its file: OpenCV's own FileStorage YAML.

The file holds the four keys OpenCV's calibration sample writes, so a calibration made
with OpenCV's tools loads here and one saved here loads there::

    %YAML 1.2
    ---
    camera_matrix: !!opencv-matrix        # (3, 3) [px]: fx 0 cx / 0 fy cy / 0 0 1
       rows: 3
       cols: 3
       dt: d
       data: [ ... ]
    distortion_coefficients: !!opencv-matrix   # (N, 1), N in 4, 5, 8, 12, 14
       ...
    image_width: 640                       # [px]
    image_height: 480                      # [px]

Pixel coordinates follow OpenCV: the centre of the top-left pixel is (0, 0), x right,
y down; the camera frame has z along the optical axis, x right, y down.
"""

from __future__ import annotations

import contextlib
import math
import re
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import numpy.typing as npt

from inputs.errors import InputError

# Distortion vector lengths OpenCV's calibration and projection functions accept.
VALID_DIST_COEFF_COUNTS: tuple[int, ...] = (4, 5, 8, 12, 14)

KEY_CAMERA_MATRIX = "camera_matrix"
KEY_DIST_COEFFS = "distortion_coefficients"
KEY_IMAGE_WIDTH = "image_width"
KEY_IMAGE_HEIGHT = "image_height"

# OpenCV names the line of a parse error like "in function 'file.yaml(12): Missing , ...'".
_PARSE_ERROR_RE = re.compile(r"\((\d+)\): (.*?)'?\s*$", re.DOTALL)


@dataclass(frozen=True, eq=False)
class CameraModel:
    """Intrinsics of a pinhole camera with OpenCV's distortion model.

    Args:
        camera_matrix: (3, 3) float64 [px], `[[fx, 0, cx], [0, fy, cy], [0, 0, 1]]`
            (a skew term in `[0, 1]` is kept as given).
        dist_coeffs: (N,) float64, N in `VALID_DIST_COEFF_COUNTS`, OpenCV's order
            `k1, k2, p1, p2[, k3[, k4, k5, k6[, s1..s4[, tx, ty]]]]`.
        image_width: [px] width of the images the calibration is valid for.
        image_height: [px] height of those images.

    Raises:
        InputError: a value is non-finite, of the wrong shape, a focal length is not
            positive or the principal point lies outside the image; `field` names it.
    """

    camera_matrix: npt.NDArray[np.float64]  # (3, 3) [px]
    dist_coeffs: npt.NDArray[np.float64]  # (N,)
    image_width: int  # [px]
    image_height: int  # [px]

    def __post_init__(self) -> None:
        k = np.array(self.camera_matrix, dtype=np.float64)
        if k.shape != (3, 3):
            raise InputError(
                f"camera matrix must be 3x3, got shape {k.shape}", field="camera_matrix"
            )
        if not np.all(np.isfinite(k)):
            raise InputError("camera matrix has a non-finite value", field="camera_matrix")
        if k[1, 0] != 0.0 or k[2, 0] != 0.0 or k[2, 1] != 0.0 or k[2, 2] != 1.0:
            raise InputError(
                "camera matrix must have the form [[fx, s, cx], [0, fy, cy], [0, 0, 1]]",
                field="camera_matrix",
            )
        if not (k[0, 0] > 0.0 and k[1, 1] > 0.0):
            raise InputError(
                f"focal lengths must be positive, got fx={k[0, 0]:g}, fy={k[1, 1]:g}",
                field="camera_matrix",
            )
        d = np.array(self.dist_coeffs, dtype=np.float64)
        if d.ndim == 2 and 1 in d.shape:
            d = d.reshape(-1)
        if d.ndim != 1 or d.size not in VALID_DIST_COEFF_COUNTS:
            raise InputError(
                f"distortion coefficients must be a vector of {_counts()} values, "
                f"got shape {d.shape}",
                field="dist_coeffs",
            )
        if not np.all(np.isfinite(d)):
            raise InputError("distortion coefficients have a non-finite value", field="dist_coeffs")
        for name in ("image_width", "image_height"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | np.integer) or value <= 0:
                raise InputError(f"must be a positive integer, got {value!r}", field=name)
        w, h = int(self.image_width), int(self.image_height)
        # Principal point inside the image: pixel centres run from 0 to w-1, the image's
        # edges are at -0.5 and w-0.5.
        if not (-0.5 <= k[0, 2] <= w - 0.5 and -0.5 <= k[1, 2] <= h - 0.5):
            raise InputError(
                f"principal point ({k[0, 2]:g}, {k[1, 2]:g}) lies outside the {w}x{h} image",
                field="camera_matrix",
            )
        k.flags.writeable = False
        d.flags.writeable = False
        object.__setattr__(self, "camera_matrix", k)
        object.__setattr__(self, "dist_coeffs", d)
        object.__setattr__(self, "image_width", w)
        object.__setattr__(self, "image_height", h)

    @classmethod
    def synthetic(cls, width: int, height: int, hfov_deg: float) -> CameraModel:
        """An ideal camera: square pixels, no distortion, principal point at the centre.

        Args:
            width: [px] image width.
            height: [px] image height.
            hfov_deg: [deg] horizontal field of view, in (0, 180).
        """
        if not (0.0 < hfov_deg < 180.0):
            raise InputError(f"hfov_deg must be in (0, 180), got {hfov_deg!r}", field="hfov_deg")
        f_px = (width / 2.0) / math.tan(math.radians(hfov_deg) / 2.0)
        k = np.array(
            [[f_px, 0.0, (width - 1) / 2.0], [0.0, f_px, (height - 1) / 2.0], [0.0, 0.0, 1.0]]
        )
        return cls(k, np.zeros(5), width, height)

    @property
    def fx(self) -> float:
        """[px] focal length along x."""
        return float(self.camera_matrix[0, 0])

    @property
    def fy(self) -> float:
        """[px] focal length along y."""
        return float(self.camera_matrix[1, 1])

    @property
    def cx(self) -> float:
        """[px] principal point, x."""
        return float(self.camera_matrix[0, 2])

    @property
    def cy(self) -> float:
        """[px] principal point, y."""
        return float(self.camera_matrix[1, 2])

    @property
    def image_size(self) -> tuple[int, int]:
        """(width, height) [px], the order OpenCV's functions take."""
        return (self.image_width, self.image_height)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, CameraModel):
            return NotImplemented
        return (
            self.image_size == other.image_size
            and np.array_equal(self.camera_matrix, other.camera_matrix)
            and np.array_equal(self.dist_coeffs, other.dist_coeffs)
        )

    __hash__ = None  # type: ignore[assignment]  # holds arrays; equal models need not hash equal


def load_camera(path: str | Path) -> CameraModel:
    """Read a camera calibration from an OpenCV FileStorage file.

    YAML as `save_camera` writes it is the documented format; OpenCV's XML and JSON
    FileStorage files with the same keys load too.

    Raises:
        InputError: the file is missing or unreadable, is not a FileStorage file, lacks a
            key, or a value has the wrong type, shape or a non-finite entry. The error
            names the file and the key (and the line, for a parse error).
    """
    path = Path(path)
    if not path.is_file():
        raise InputError("no such camera calibration file", path=path)
    if path.stat().st_size == 0:
        raise InputError("not an OpenCV FileStorage YAML file: the file is empty", path=path)
    with _opencv_quiet():
        try:
            fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
        except (cv2.error, SystemError) as e:
            # The bindings raise SystemError with the cv2.error as its cause.
            cause = e.__cause__ if isinstance(e, SystemError) and e.__cause__ else e
            text = str(cause).strip()
            m = _PARSE_ERROR_RE.search(text)
            reason = m.group(2) if m else (text.splitlines()[-1] if text else "unreadable")
            raise InputError(
                f"not an OpenCV FileStorage YAML file: {reason}",
                path=path,
                line=int(m.group(1)) if m else None,
            ) from None
    try:
        if not fs.isOpened():
            raise InputError("not an OpenCV FileStorage YAML file", path=path)
        k = _read_matrix(fs, KEY_CAMERA_MATRIX, path)
        if k.shape != (3, 3):
            raise InputError(f"must be 3x3, got {k.shape}", path=path, field=KEY_CAMERA_MATRIX)
        d = _read_matrix(fs, KEY_DIST_COEFFS, path)
        if d.ndim != 2 or 1 not in d.shape:
            raise InputError(
                f"must be a row or column vector, got {d.shape}", path=path, field=KEY_DIST_COEFFS
            )
        w = _read_int(fs, KEY_IMAGE_WIDTH, path)
        h = _read_int(fs, KEY_IMAGE_HEIGHT, path)
    finally:
        fs.release()
    try:
        return CameraModel(k, d.reshape(-1), w, h)
    except InputError as e:
        field = {"dist_coeffs": KEY_DIST_COEFFS}.get(e.field or "", e.field)
        raise InputError(e.reason, path=path, field=field) from None


def save_camera(path: str | Path, model: CameraModel, *, comment: str | None = None) -> Path:
    """Write `model` as OpenCV FileStorage YAML (whatever the file's suffix).

    Doubles are written with 17 significant digits, so `load_camera` gives back the
    same float64 values.

    Args:
        path: file to write; its parent folder must exist.
        model: the calibration.
        comment: optional text written as YAML comment lines at the top.

    Raises:
        InputError: the file cannot be written.
    """
    path = Path(path)
    with _opencv_quiet():
        try:
            fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_WRITE | cv2.FILE_STORAGE_FORMAT_YAML)
        except (cv2.error, SystemError):
            fs = None
    if fs is None or not fs.isOpened():
        raise InputError("cannot write camera calibration file", path=path)
    try:
        if comment:
            for line in comment.splitlines():
                fs.writeComment(line)
        fs.write(KEY_CAMERA_MATRIX, np.asarray(model.camera_matrix, dtype=np.float64))
        fs.write(KEY_DIST_COEFFS, np.asarray(model.dist_coeffs, dtype=np.float64).reshape(-1, 1))
        fs.write(KEY_IMAGE_WIDTH, int(model.image_width))
        fs.write(KEY_IMAGE_HEIGHT, int(model.image_height))
    finally:
        fs.release()
    return path


def _counts() -> str:
    return ", ".join(map(str, VALID_DIST_COEFF_COUNTS[:-1])) + f" or {VALID_DIST_COEFF_COUNTS[-1]}"


def _node(fs: Any, key: str, path: Path) -> Any:
    node = fs.getNode(key)
    if node.empty() or node.isNone():
        raise InputError("missing key", path=path, field=key)
    return node


def _read_matrix(fs: Any, key: str, path: Path) -> npt.NDArray[np.float64]:
    node = _node(fs, key, path)
    # An !!opencv-matrix is a map (rows, cols, dt, data); .mat() on anything else asserts.
    mat = node.mat() if node.isMap() else None
    if mat is None:
        raise InputError("must be an !!opencv-matrix (rows, cols, dt, data)", path=path, field=key)
    mat = np.asarray(mat, dtype=np.float64)
    if mat.ndim != 2:
        raise InputError(f"must be a single-channel matrix, got {mat.shape}", path=path, field=key)
    if not np.all(np.isfinite(mat)):
        raise InputError("has a non-finite value (NaN or infinity)", path=path, field=key)
    return mat


def _read_int(fs: Any, key: str, path: Path) -> int:
    node = _node(fs, key, path)
    if not node.isInt():
        raise InputError("must be an integer number of pixels", path=path, field=key)
    return int(node.real())


@contextlib.contextmanager
def _opencv_quiet() -> Iterator[None]:
    """Silence OpenCV's own log while we turn its failures into InputErrors."""
    logging = getattr(cv2, "utils", None) and getattr(cv2.utils, "logging", None)
    if logging is None:
        yield
        return
    level = logging.getLogLevel()
    logging.setLogLevel(logging.LOG_LEVEL_SILENT)
    try:
        yield
    finally:
        logging.setLogLevel(level)
