"""The marker commands: print a marker, calibrate a camera, measure a marker's pose.

    contactless marker --id 0 --dictionary DICT_4X4_50 --size-mm 40 --out marker.pdf
    contactless calibrate views/*.png --charuco 7 5 30 22 --out camera.yaml
    contactless aruco-pose photo.png --camera camera.yaml --marker-length-mm 40 --json

Each `cmd_*` takes the parsed arguments and returns the exit code; bad files and values
raise `InputError` or `ConsoleError`, which the command line reports with exit code 2.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from console.errors import ConsoleError
from inputs.errors import InputError

DEFAULT_DICTIONARY = "DICT_4X4_50"
MM_PER_M = 1000.0

# InputError fields that are really command-line options: reported as "--option: ...".
_OPTION_OF_FIELD = {
    "id": "--id",
    "dictionary": "--dictionary",
    "size_mm": "--size-mm",
    "dpi": "--dpi",
    "squares_x": "--charuco",
    "squares_y": "--charuco",
    "square_mm": "--charuco",
    "marker_mm": "--charuco",
    "images": "IMAGES",
}


@contextlib.contextmanager
def _options_named() -> Iterator[None]:
    """Re-raise a file-less InputError about an option as a ConsoleError naming it."""
    try:
        yield
    except InputError as e:
        option = _OPTION_OF_FIELD.get(e.field or "")
        if e.path is not None or option is None:
            raise
        raise ConsoleError(f"{option}: {e.reason}") from None


def cmd_marker(args: argparse.Namespace) -> int:
    """Write a printable marker (`args.out`, .png or .pdf) and say what was written."""
    from inputs.marker.printable import write_marker

    dpi = float(getattr(args, "dpi", None) or 300.0)
    with _options_named():
        printed = write_marker(args.out, args.dictionary, args.id, args.size_mm, dpi=dpi)
    print(
        f"wrote {printed.path}: {printed.dictionary} id {printed.marker_id}, "
        f"{printed.size_mm:.2f} mm ({printed.size_px} px at {printed.dpi:.1f} dpi)"
    )
    if printed.path.suffix.lower() == ".pdf":
        print("print at actual size (100 %, not 'fit to page') and measure the black square")
    return 0


def _charuco_spec(values: list[str]) -> tuple[int, int, float, float]:
    if len(values) != 4:
        raise ConsoleError(
            f"--charuco takes SQUARES_X SQUARES_Y SQUARE_MM MARKER_MM, got {len(values)} values"
        )
    try:
        sx, sy = int(values[0]), int(values[1])
    except ValueError:
        raise ConsoleError(
            f"--charuco: SQUARES_X and SQUARES_Y must be integers, got {values[0]!r} {values[1]!r}"
        ) from None
    try:
        square_mm, marker_mm = float(values[2]), float(values[3])
    except ValueError:
        raise ConsoleError(
            f"--charuco: SQUARE_MM and MARKER_MM must be numbers, got {values[2]!r} {values[3]!r}"
        ) from None
    return sx, sy, square_mm, marker_mm


def cmd_calibrate(args: argparse.Namespace) -> int:
    """Calibrate from ChArUco views, write `args.out` (FileStorage YAML), print the fit."""
    from inputs.marker.calibrate import calibrate_charuco
    from inputs.marker.camera import save_camera

    sx, sy, square_mm, marker_mm = _charuco_spec([str(v) for v in args.charuco])
    dictionary = getattr(args, "dictionary", None) or DEFAULT_DICTIONARY
    images = [Path(p) for p in args.images]
    with _options_named():
        result = calibrate_charuco(images, sx, sy, square_mm, marker_mm, dictionary)
    cam = result.camera
    comment = (
        f"contactless calibrate: {result.n_used} of {len(images)} views of a {sx}x{sy} "
        f"{dictionary} ChArUco board ({square_mm:g} mm squares, {marker_mm:g} mm markers), "
        f"RMS reprojection error {result.rms_px:.3f} px"
    )
    save_camera(args.out, cam, comment=comment)
    if getattr(args, "json", False):
        print(
            json.dumps(
                {
                    "out": str(args.out),
                    "rms_px": result.rms_px,
                    "views_used": result.n_used,
                    "views": len(images),
                    "image_size": list(cam.image_size),
                    "camera_matrix": cam.camera_matrix.tolist(),
                    "dist_coeffs": cam.dist_coeffs.tolist(),
                }
            )
        )
        return 0
    print(f"views used         {result.n_used} of {len(images)}")
    print(f"rms reprojection   {result.rms_px:.3f} px")
    print(f"image size         {cam.image_width}x{cam.image_height} px")
    print(f"fx, fy             {cam.fx:.2f}, {cam.fy:.2f} px")
    print(f"cx, cy             {cam.cx:.2f}, {cam.cy:.2f} px")
    print(f"distortion         {' '.join(f'{d:.5g}' for d in cam.dist_coeffs)}")
    print(f"wrote              {args.out}")
    return 0


def marker_poses(
    image: np.ndarray, camera: Any, marker_length_m: float, dictionary: str = DEFAULT_DICTIONARY
) -> list[dict[str, Any]]:
    """Pose of every marker of `dictionary` in `image`.

    Detection: `cv2.aruco.ArucoDetector` with sub-pixel corner refinement; pose: IPPE
    square (`cv2.solvePnPGeneric`), the solution with the smaller reprojection error.

    Args:
        image: (H, W) grey or (H, W, 3) BGR uint8.
        camera: an `inputs.marker.camera.CameraModel`.
        marker_length_m: [m] side of the black square.
        dictionary: predefined dictionary name.

    Returns:
        One dict per marker, sorted by id: {"id": int, "rvec": [3] (marker -> camera,
        Rodrigues [rad]), "tvec": [3] (marker centre in the camera frame [m]),
        "reprojection_error_px": RMS over the four corners [px]}.
    """
    from inputs.marker.detect import MarkerDetector

    detector = MarkerDetector(dictionary, refine="subpix")
    out = []
    for marker_id, corners_px in detector.detect(image):
        rvec, tvec_m, err_px = best_marker_pose(corners_px, marker_length_m, camera)
        out.append(
            {
                "id": int(marker_id),
                "rvec": [float(v) for v in rvec],
                "tvec": [float(v) for v in tvec_m],
                "reprojection_error_px": float(err_px),
            }
        )
    return out


def best_marker_pose(
    corners_px: np.ndarray, marker_length_m: float, camera: Any
) -> tuple[np.ndarray, np.ndarray, float]:
    """(rvec (3,), tvec (3,) [m], RMS reprojection error [px]) of one marker: the IPPE
    solution with the smaller reprojection error (`inputs.marker.pose.estimate_pose`)."""
    from inputs.marker.pose import estimate_pose

    best, _alt = estimate_pose(corners_px, marker_length_m, camera)
    return best.rvec, best.tvec_m, best.reprojection_error_px


def cmd_aruco_pose(args: argparse.Namespace) -> int:
    """Print the pose of each marker in one image; exit code 1 when none is found."""
    from inputs.marker.camera import load_camera
    from inputs.marker.detect import get_dictionary

    length_mm = float(args.marker_length_mm)
    if not (math.isfinite(length_mm) and length_mm > 0.0):
        raise ConsoleError(f"--marker-length-mm must be positive, got {args.marker_length_mm!r}")
    dictionary = getattr(args, "dictionary", None) or DEFAULT_DICTIONARY
    with _options_named():
        get_dictionary(dictionary)  # an unknown name fails before any file is read
    camera = load_camera(args.camera)
    path = Path(args.image)
    image = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE) if path.is_file() else None
    if image is None:
        raise InputError("cannot read the image", path=path)
    if (image.shape[1], image.shape[0]) != camera.image_size:
        raise ConsoleError(
            f"{path} is {image.shape[1]}x{image.shape[0]} px but {args.camera} was calibrated "
            f"for {camera.image_width}x{camera.image_height} px; calibrate at this resolution"
        )
    poses = marker_poses(image, camera, length_mm / MM_PER_M, dictionary)
    if getattr(args, "json", False):
        print(json.dumps(poses))
    elif not poses:
        print(f"no {dictionary} markers found in {path}")
    else:
        for p in poses:
            t_mm = ", ".join(f"{v * MM_PER_M:8.1f}" for v in p["tvec"])
            r = ", ".join(f"{v:7.4f}" for v in p["rvec"])
            print(
                f"id {p['id']:3d}  tvec [{t_mm}] mm  rvec [{r}] rad  "
                f"reprojection {p['reprojection_error_px']:.3f} px"
            )
    return 0 if poses else 1
