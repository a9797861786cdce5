"""ArUco marker detection with OpenCV's current API (`cv2.aruco.ArucoDetector`).

OpenCV 4.7+ and 5.x only: `getPredefinedDictionary`, `DetectorParameters`,
`ArucoDetector.detectMarkers`. The older free functions (`Dictionary_get`,
`detectMarkers`, `estimatePoseSingleMarkers`) are gone and are not used.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, Literal

import cv2
import numpy as np
import numpy.typing as npt

from inputs.errors import InputError

Refine = Literal["subpix", "none", "contour", "apriltag"]

# Sub-pixel refinement is the default: OpenCV's own default (none) leaves the corners on
# the integer contour, which costs about 3x in pose error (see tests/inputs/test_marker_pose.py).
_REFINE_METHODS: dict[str, int] = {
    "subpix": cv2.aruco.CORNER_REFINE_SUBPIX,
    "none": cv2.aruco.CORNER_REFINE_NONE,
    "contour": cv2.aruco.CORNER_REFINE_CONTOUR,
    "apriltag": cv2.aruco.CORNER_REFINE_APRILTAG,
}


def dictionary_names() -> list[str]:
    """The predefined dictionary names this OpenCV knows ("DICT_4X4_50", ...)."""
    return sorted(n for n in dir(cv2.aruco) if n.startswith("DICT_"))


def get_dictionary(name: str) -> cv2.aruco.Dictionary:
    """A predefined ArUco dictionary by name.

    Raises:
        InputError: `name` is not a predefined dictionary (field "dictionary"); the
            message lists the valid names.
    """
    code = getattr(cv2.aruco, name, None) if name.startswith("DICT_") else None
    if not isinstance(code, int):
        raise InputError(
            f"unknown ArUco dictionary {name!r}. Valid names: {', '.join(dictionary_names())}",
            field="dictionary",
        )
    return cv2.aruco.getPredefinedDictionary(code)


class MarkerDetector:
    """Finds ArUco markers of one dictionary in an image.

    Args:
        dictionary: a predefined dictionary name (see `dictionary_names`).
        refine: corner refinement: "subpix" (default), "none", "contour", "apriltag".

    Raises:
        InputError: unknown dictionary (field "dictionary") or refinement (field "refine").
    """

    def __init__(self, dictionary: str = "DICT_4X4_50", refine: Refine = "subpix") -> None:
        if refine not in _REFINE_METHODS:
            raise InputError(
                f"unknown corner refinement {refine!r}. Valid: {', '.join(_REFINE_METHODS)}",
                field="refine",
            )
        self.dictionary_name = dictionary
        self.refine = refine
        self.dictionary = get_dictionary(dictionary)
        params = cv2.aruco.DetectorParameters()
        params.cornerRefinementMethod = _REFINE_METHODS[refine]
        self.parameters = params
        self._detector = cv2.aruco.ArucoDetector(self.dictionary, params)

    def detect(self, image: npt.NDArray[np.uint8]) -> list[tuple[int, npt.NDArray[np.float64]]]:
        """Markers in a grey (H, W) or BGR (H, W, 3) image.

        Returns:
            (id, corners_px) per marker, sorted by id then by position; corners_px is
            (4, 2) float64 in the order top-left, top-right, bottom-right, bottom-left of
            the marker's own image (OpenCV's order). Empty when nothing is found.

        Raises:
            ValueError: `image` is not a 2-D or 3-channel image.
        """
        img = np.asarray(image)
        if img.ndim == 3 and img.shape[2] == 3:
            img = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
        elif img.ndim == 3 and img.shape[2] == 1:
            img = img[:, :, 0]
        elif img.ndim != 2:
            raise ValueError(f"expected a (H, W) or (H, W, 3) image, got shape {img.shape}")
        corners, ids, _rejected = self._detector.detectMarkers(np.ascontiguousarray(img))
        return _normalise(corners, ids)


def _normalise(corners: Sequence[Any], ids: Any) -> list[tuple[int, npt.NDArray[np.float64]]]:
    """One shape for every OpenCV: 4.x gives ids (N, 1) or None when nothing is found,
    5.x gives ids (N,) or an empty array; corners are a sequence of (1, 4, 2)."""
    if ids is None:
        return []
    id_list = np.asarray(ids).reshape(-1).astype(int).tolist()
    if not id_list:
        return []
    found = [
        (int(i), np.asarray(c, dtype=np.float64).reshape(4, 2))
        for i, c in zip(id_list, corners, strict=True)
    ]
    found.sort(key=lambda t: (t[0], float(t[1][:, 1].mean()), float(t[1][:, 0].mean())))
    return found
