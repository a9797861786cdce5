"""A synthetic camera: images of an ArUco marker at a known pose.

The marker image (`cv2.aruco.generateImageMarker`, with a white quiet border around its
black square) is projected through the camera by a homography (`cv2.warpPerspective`)
onto a plain or textured background. Rendering is supersampled and then area-averaged,
so edges are anti-aliased as a real sensor would see them, and sub-pixel corner
refinement has something to refine. With non-zero distortion the image is mapped pixel by
pixel instead (`cv2.undistortPoints` + `cv2.remap`). Everything is deterministic given a
seed.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, Protocol

import cv2
import numpy as np
import numpy.typing as npt

from inputs.marker.detect import get_dictionary
from inputs.marker.pose import CameraLike, marker_object_points_m

Background = Literal["plain", "textured"]


@dataclass(frozen=True)
class RenderConfig:
    """How the synthetic camera images a marker.

    Attributes:
        dictionary: predefined ArUco dictionary name.
        quiet_zone_fraction: width of the white border around the black square, as a
            fraction of the marker length (ArUco wants at least one module).
        background: "plain" (grey `background_level`) or "textured" (smooth random blobs).
        background_level: grey level of a plain background (0-255).
        supersample: rendering scale before area-averaging down (1 turns it off).
        blur_sigma_px: Gaussian blur of the final image [px] (0: none).
        noise_sigma: standard deviation of additive Gaussian noise [grey levels].
        gain: multiplies the image (lighting).
        offset: added to the image after `gain` [grey levels].
        seed: seed of the background texture and the noise.
    """

    dictionary: str = "DICT_4X4_50"
    quiet_zone_fraction: float = 0.25
    background: Background = "textured"
    background_level: int = 128
    supersample: int = 4
    blur_sigma_px: float = 0.0
    noise_sigma: float = 0.0
    gain: float = 1.0
    offset: float = 0.0
    seed: int = 0

    def __post_init__(self) -> None:
        if self.supersample < 1:
            raise ValueError(f"supersample must be >= 1, got {self.supersample}")
        if self.quiet_zone_fraction < 0.0:
            raise ValueError("quiet_zone_fraction must be >= 0")
        if self.background not in ("plain", "textured"):
            raise ValueError(f"background must be 'plain' or 'textured', got {self.background!r}")


def _background(w: int, h: int, cfg: RenderConfig, rng: np.random.Generator) -> np.ndarray:
    if cfg.background == "plain":
        return np.full((h, w, 3), cfg.background_level, dtype=np.float32)
    coarse = rng.uniform(40.0, 215.0, size=(max(2, h // 24), max(2, w // 24), 3))
    tex = cv2.resize(coarse.astype(np.float32), (w, h), interpolation=cv2.INTER_CUBIC)
    fine = rng.standard_normal(size=(h, w, 3), dtype=np.float32) * np.float32(6.0)
    return np.clip(tex + fine, 0.0, 255.0)


class ImagingCamera(CameraLike, Protocol):
    """A camera with an image size (`inputs.marker.camera.CameraModel`)."""

    @property
    def image_width(self) -> int: ...

    @property
    def image_height(self) -> int: ...


def render_marker(
    camera: ImagingCamera,
    marker_id: int,
    marker_length_m: float,
    rvec: npt.ArrayLike,
    tvec_m: npt.ArrayLike,
    config: RenderConfig | None = None,
) -> npt.NDArray[np.uint8]:
    """A BGR image (H, W, 3) of one marker at pose (rvec, tvec_m) in the camera frame.

    Args:
        camera: intrinsics (`camera_matrix`), distortion (`dist_coeffs`) and image size
            (`image_width`, `image_height` [px]).
        marker_id: id in `config.dictionary`.
        marker_length_m: side of the black square [m].
        rvec: (3,) Rodrigues rotation marker -> camera [rad].
        tvec_m: (3,) marker centre in the camera frame [m].
        config: rendering options (defaults: textured background, no noise).

    Raises:
        ValueError: the marker is not in front of the camera, or a bad argument.
        InputError: unknown dictionary.
    """
    cfg = config or RenderConfig()
    image_width, image_height = int(camera.image_width), int(camera.image_height)
    rng = np.random.default_rng(cfg.seed)
    s = cfg.supersample
    w_hi, h_hi = image_width * s, image_height * s
    k = np.asarray(camera.camera_matrix, dtype=np.float64)
    dist = np.asarray(camera.dist_coeffs, dtype=np.float64).reshape(-1)
    distorted = bool(np.any(dist != 0.0))
    # Pixel centres: low-res pixel u covers high-res [s*u, s*u + s), centre s*u + (s-1)/2.
    scale = np.array([[s, 0.0, (s - 1) / 2.0], [0.0, s, (s - 1) / 2.0], [0.0, 0.0, 1.0]])
    k_hi = scale @ k

    rvec_a = np.asarray(rvec, dtype=np.float64).reshape(3)
    tvec_a = np.asarray(tvec_m, dtype=np.float64).reshape(3)
    r = cv2.Rodrigues(rvec_a)[0]
    corners_unit = np.array(
        [[-1.0, 1.0, 0.0], [1.0, 1.0, 0.0], [1.0, -1.0, 0.0], [-1.0, -1.0, 0.0]]
    )  # TL, TR, BR, BL
    nominal = corners_unit * marker_length_m * (0.5 + cfg.quiet_zone_fraction) @ r.T + tvec_a
    if np.any(nominal[:, 2] <= 1e-6):
        raise ValueError("the marker is not entirely in front of the camera (z <= 0)")

    # The marker texture: black square with its bits, inside a white quiet border. Its
    # resolution roughly matches the supersampled apparent size so warping does not alias.
    proj = nominal[:, :2] / nominal[:, 2:3]
    span_px = float(np.max(np.ptp(proj, axis=0)) * max(k[0, 0], k[1, 1])) * s
    dictionary = get_dictionary(cfg.dictionary)
    bits = dictionary.markerSize + 2
    module_px = int(np.clip(np.ceil(span_px / (bits * (1 + 2 * cfg.quiet_zone_fraction))), 4, 64))
    side_px = bits * module_px
    quiet_px = int(round(cfg.quiet_zone_fraction * side_px))
    marker = cv2.aruco.generateImageMarker(dictionary, int(marker_id), side_px, borderBits=1)
    tex = cv2.copyMakeBorder(
        marker, quiet_px, quiet_px, quiet_px, quiet_px, cv2.BORDER_CONSTANT, value=255
    )
    # The quiet zone as drawn (rounded to whole texels) sets the outer square, so the black
    # square keeps exactly `marker_length_m`.
    half_outer = marker_length_m / 2.0 * (side_px + 2 * quiet_px) / side_px
    cam_pts = corners_unit * half_outer @ r.T + tvec_a
    n = tex.shape[0]
    # Texture edges (not centres) map to the marker's outer corners.
    tex_corners = np.array(
        [[-0.5, -0.5], [n - 0.5, -0.5], [n - 0.5, n - 0.5], [-0.5, n - 0.5]], dtype=np.float64
    )
    tex_f = tex.astype(np.float32)
    mask_src = np.ones((n, n), dtype=np.float32)

    if not distorted:
        img_corners = cam_pts[:, :2] / cam_pts[:, 2:3] @ k_hi[:2, :2].T + k_hi[:2, 2]
        h = cv2.getPerspectiveTransform(
            tex_corners.astype(np.float32), img_corners.astype(np.float32)
        )
        warped = cv2.warpPerspective(
            tex_f,
            h,
            (w_hi, h_hi),
            flags=cv2.INTER_LINEAR,
            borderMode=cv2.BORDER_CONSTANT,
            borderValue=0,
        )
        mask = cv2.warpPerspective(
            mask_src,
            h,
            (w_hi, h_hi),
            flags=cv2.INTER_LINEAR,
            borderMode=cv2.BORDER_CONSTANT,
            borderValue=0,
        )
    else:
        # For each output pixel: its undistorted normalised ray, then the texture point.
        uu, vv = np.meshgrid(np.arange(w_hi, dtype=np.float64), np.arange(h_hi, dtype=np.float64))
        pix = np.stack([uu.ravel(), vv.ravel()], axis=1).reshape(-1, 1, 2)
        norm = cv2.undistortPoints(pix, k_hi, dist).reshape(-1, 2)
        plane_to_tex = cv2.getPerspectiveTransform(
            (cam_pts[:, :2] / cam_pts[:, 2:3]).astype(np.float32), tex_corners.astype(np.float32)
        )
        hom = np.concatenate([norm, np.ones((norm.shape[0], 1))], axis=1) @ plane_to_tex.T
        with np.errstate(divide="ignore", invalid="ignore"):
            map_xy = (hom[:, :2] / hom[:, 2:3]).astype(np.float32).reshape(h_hi, w_hi, 2)
        map_xy[~np.isfinite(map_xy)] = -1e6
        warped = cv2.remap(
            tex_f, map_xy, None, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=0
        )
        mask = cv2.remap(
            mask_src, map_xy, None, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=0
        )
    # The marker is premultiplied by its coverage (`mask`), so averaging down first and
    # compositing over the background at the final size is exact, and cheaper.
    if s > 1:
        size = (image_width, image_height)
        warped = cv2.resize(warped, size, interpolation=cv2.INTER_AREA)
        mask = cv2.resize(mask, size, interpolation=cv2.INTER_AREA)
    bg = _background(image_width, image_height, cfg, rng)
    out = bg * (1.0 - mask[:, :, None]) + warped[:, :, None]
    out = out * cfg.gain + cfg.offset
    if cfg.blur_sigma_px > 0.0:
        out = cv2.GaussianBlur(out, (0, 0), cfg.blur_sigma_px)
    if cfg.noise_sigma > 0.0:
        out = out + rng.normal(0.0, cfg.noise_sigma, size=out.shape).astype(np.float32)
    return np.clip(np.rint(out), 0, 255).astype(np.uint8)


def project_corners_px(
    camera: CameraLike, marker_length_m: float, rvec: npt.ArrayLike, tvec_m: npt.ArrayLike
) -> npt.NDArray[np.float64]:
    """(4, 2) true image corners (TL, TR, BR, BL) of the black square at a pose [px]."""
    pts, _ = cv2.projectPoints(
        marker_object_points_m(marker_length_m),
        np.asarray(rvec, dtype=np.float64).reshape(3, 1),
        np.asarray(tvec_m, dtype=np.float64).reshape(3, 1),
        np.asarray(camera.camera_matrix, dtype=np.float64),
        np.asarray(camera.dist_coeffs, dtype=np.float64).reshape(-1),
    )
    return np.asarray(pts, dtype=np.float64).reshape(4, 2)
