"""Marker pose from its four corners (IPPE), and the choice between IPPE's two solutions.

A square seen by one camera is explained by two poses, mirror images of each other about
the line of sight; `cv2.solvePnPGeneric` with `SOLVEPNP_IPPE_SQUARE` gives both. When
the marker looks small or faces the camera, noise decides which one fits the corners a
little better, and the wrong one often wins; picking by reprojection error alone then
makes the pose jump by tens of degrees from one frame to the next. `PoseTracker` picks by
continuity instead and flags what it cannot decide, so a flip never looks like a motion.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import cv2
import numpy as np
import numpy.typing as npt

Vec3 = npt.NDArray[np.float64]  # (3,)


class CameraLike(Protocol):
    """What pose estimation needs of a camera (`inputs.marker.camera.CameraModel`)."""

    @property
    def camera_matrix(self) -> npt.NDArray[np.float64]: ...  # (3, 3)

    @property
    def dist_coeffs(self) -> npt.NDArray[np.float64]: ...  # (N,)


@dataclass(frozen=True, eq=False, slots=True)
class PoseSolution:
    """One IPPE solution.

    Attributes:
        rvec: (3,) Rodrigues rotation marker -> camera [rad].
        tvec_m: (3,) marker centre in the camera frame [m].
        reprojection_error_px: RMS distance of the reprojected corners [px].
    """

    rvec: Vec3
    tvec_m: Vec3
    reprojection_error_px: float

    @property
    def rotation(self) -> npt.NDArray[np.float64]:
        """(3, 3) rotation matrix marker -> camera."""
        return np.asarray(cv2.Rodrigues(self.rvec)[0], dtype=np.float64)


def marker_object_points_m(marker_length_m: float) -> npt.NDArray[np.float64]:
    """(4, 3) corners in the marker frame [m], top-left, top-right, bottom-right,
    bottom-left: the order `detect` gives and `SOLVEPNP_IPPE_SQUARE` requires."""
    h = marker_length_m / 2.0
    return np.array([[-h, h, 0.0], [h, h, 0.0], [h, -h, 0.0], [-h, -h, 0.0]], dtype=np.float64)


def _quaternion(rvec: npt.ArrayLike) -> tuple[float, float, float, float]:
    """(w, x, y, z) unit quaternion of a Rodrigues vector."""
    x, y, z = (float(v) for v in np.asarray(rvec, dtype=np.float64).reshape(3))
    theta = math.sqrt(x * x + y * y + z * z)
    if theta < 1e-12:
        return 1.0, 0.0, 0.0, 0.0
    k = math.sin(0.5 * theta) / theta
    return math.cos(0.5 * theta), x * k, y * k, z * k


def rotation_angle_deg(rvec_a: npt.ArrayLike, rvec_b: npt.ArrayLike) -> float:
    """Angle of the rotation that takes orientation `rvec_a` to `rvec_b` [deg].

    From the relative quaternion conj(q_a) q_b as 2 atan2(|vector part|, |scalar part|):
    exact near 0 (where acos of a trace is not), and a few plain float operations where
    three Rodrigues conversions cost ten times more (the tracker calls it four times a
    marker a frame).
    """
    aw, ax, ay, az = _quaternion(rvec_a)
    bw, bx, by, bz = _quaternion(rvec_b)
    w = aw * bw + ax * bx + ay * by + az * bz
    x = aw * bx - ax * bw - ay * bz + az * by
    y = aw * by + ax * bz - ay * bw - az * bx
    z = aw * bz - ax * by + ay * bx - az * bw
    return math.degrees(2.0 * math.atan2(math.sqrt(x * x + y * y + z * z), abs(w)))


def estimate_pose(
    corners_px: npt.ArrayLike, marker_length_m: float, camera: CameraLike
) -> tuple[PoseSolution, PoseSolution]:
    """Both IPPE poses of a square marker, the better-fitting first.

    Args:
        corners_px: (4, 2) image corners, top-left, top-right, bottom-right, bottom-left.
        marker_length_m: side of the marker's black square [m].
        camera: intrinsics and distortion.

    Returns:
        (best, alt): the solutions sorted by reprojection error (equal errors keep
        OpenCV's order).

    Raises:
        ValueError: corners are not (4, 2) finite numbers, or the length is not > 0.
    """
    img = np.ascontiguousarray(np.asarray(corners_px, dtype=np.float64).reshape(-1, 2))
    if img.shape != (4, 2) or not np.isfinite(img).all():
        raise ValueError(f"expected (4, 2) finite corners, got shape {img.shape}")
    if not marker_length_m > 0.0:
        raise ValueError(f"marker_length_m must be > 0, got {marker_length_m!r}")
    obj = marker_object_points_m(marker_length_m)
    k = np.asarray(camera.camera_matrix, dtype=np.float64)
    dist = np.asarray(camera.dist_coeffs, dtype=np.float64).reshape(-1)
    n, rvecs, tvecs, errs = cv2.solvePnPGeneric(
        obj, img.reshape(4, 1, 2), k, dist, flags=cv2.SOLVEPNP_IPPE_SQUARE
    )
    if n < 1 or not all(
        np.isfinite(r).all() and np.isfinite(t).all() for r, t in zip(rvecs, tvecs, strict=False)
    ):
        # OpenCV 5.1's IPPE square returns NaN for a marker seen exactly face-on at the
        # principal point (measure zero, but synthetic images hit it); general planar IPPE
        # on the same four points answers then.
        n, rvecs, tvecs, errs = cv2.solvePnPGeneric(
            obj, img.reshape(4, 1, 2), k, dist, flags=cv2.SOLVEPNP_IPPE
        )
    if n < 1:  # pragma: no cover - IPPE always returns a pose for 4 points
        raise ValueError("IPPE found no pose for these corners")
    errs_px = np.asarray(errs, dtype=np.float64).reshape(-1)
    sols = [
        PoseSolution(
            np.asarray(r, dtype=np.float64).reshape(3),
            np.asarray(t, dtype=np.float64).reshape(3),
            float(e),
        )
        for r, t, e in zip(rvecs, tvecs, errs_px, strict=False)
    ]
    if len(sols) == 1:  # pragma: no cover
        sols.append(sols[0])
    sols.sort(key=lambda s: s.reprojection_error_px)
    return sols[0], sols[1]


@dataclass(frozen=True, slots=True)
class TrackedPose:
    """What `PoseTracker.update` decided for one observation.

    Attributes:
        chosen: the solution reported as the marker's pose.
        other: the other IPPE solution.
        ambiguous: the choice cannot be trusted as a motion (see `PoseTracker`).
        reason: why it is ambiguous ("" when it is not): "undecided", "switch" or "flip".
    """

    chosen: PoseSolution
    other: PoseSolution
    ambiguous: bool
    reason: str = ""


# Two solutions whose rotations differ by less than this are the same pose for a decoder
# (a marker facing the camera squarely): nothing to resolve [deg].
DEFAULT_SAME_POSE_DEG = 10.0
# Errors within this ratio (alt / best) fit about equally well: noise could swap them.
DEFAULT_AMBIGUITY_RATIO = 2.0
# Errors this far apart decide even against continuity. Measured on rendered markers at
# 0.6-1.6 m: the wrong solution had the lower error with ratios up to 8.8.
DEFAULT_DECISIVE_RATIO = 12.0
# Continuity decides when one solution is nearer the reference by this fraction of the
# two solutions' separation (and by `MIN_CONTINUITY_MARGIN_DEG`).
DEFAULT_CONTINUITY_FRACTION = 1.0 / 3.0
MIN_CONTINUITY_MARGIN_DEG = 3.0
# A chosen rotation this far from the reference in one step is a flip [deg].
DEFAULT_FLIP_DEG = 30.0
# Consecutive flipped observations that agree with each other before the tracker believes
# the marker really turned and takes the new pose as its reference.
DEFAULT_REACQUIRE_FRAMES = 5
# A reference older than this is forgotten; the next observation starts afresh [us].
DEFAULT_MAX_AGE_US = 500_000


class PoseTracker:
    """Chooses between IPPE's two solutions by continuity, per marker id.

    Reprojection error alone is not a safe guide: at small apparent size the wrong
    solution often fits the noisy corners better. The tracker keeps, per marker id, a
    reference: the last *accepted* (non-ambiguous) pose, forgotten after `max_age_us`.

    Without a reference (first sight, or expired): the lower-error solution is chosen. If
    the two solutions are different poses (more than `same_pose_deg` apart) and their
    errors are within `ambiguity_ratio`, the observation is `ambiguous` ("undecided") and
    does not become the reference; the tracker waits for one that decides.

    With a reference, in order:

    1. Errors `decisive_ratio` or more apart choose the lower-error solution.
    2. Otherwise continuity chooses: the solution nearer the reference, when it is nearer
       by a clear margin (`continuity_fraction` of the solutions' separation).
    3. Otherwise (both about equally near) the lower error chooses; if the errors are
       within `ambiguity_ratio` too, the observation is `ambiguous` ("undecided") and the
       reference is not moved.

    A choice that leaves the branch the reference is on (the chosen solution is not the
    nearer one, by rule 1 or 3) is reported `ambiguous` ("switch"): the reported pose
    jumps by about the solutions' separation, which is not a motion. The reference moves
    to it when rule 1 chose it.

    A flip: if the chosen solution is more than `flip_deg` from the reference, the
    observation is `ambiguous` ("flip") and the reference stays, so the next frames are
    still compared with the last good pose. Only after `reacquire_frames` consecutive
    flipped observations that agree with each other (within `flip_deg`) does the tracker
    take the new orientation as its reference (the marker really was turned fast); those
    frames stay ambiguous too.

    So between two consecutive non-ambiguous observations of a marker, the reported
    rotation changes by at most `flip_deg`, unless the reference expired or was re-acquired
    between them. A decoder must treat ambiguous observations as "no command".

    Args:
        same_pose_deg: solutions closer than this are one pose [deg].
        ambiguity_ratio: error ratio alt/best under which errors do not decide.
        decisive_ratio: error ratio alt/best from which errors override continuity.
        continuity_fraction: how much nearer (fraction of the separation) one solution
            must be for continuity to decide.
        flip_deg: largest believable rotation from the reference in one step [deg].
        reacquire_frames: agreeing flipped observations needed to move the reference.
        max_age_us: a reference not refreshed for this long is dropped [us].
    """

    def __init__(
        self,
        *,
        same_pose_deg: float = DEFAULT_SAME_POSE_DEG,
        ambiguity_ratio: float = DEFAULT_AMBIGUITY_RATIO,
        decisive_ratio: float = DEFAULT_DECISIVE_RATIO,
        continuity_fraction: float = DEFAULT_CONTINUITY_FRACTION,
        flip_deg: float = DEFAULT_FLIP_DEG,
        reacquire_frames: int = DEFAULT_REACQUIRE_FRAMES,
        max_age_us: int = DEFAULT_MAX_AGE_US,
    ) -> None:
        if not 1.0 <= ambiguity_ratio <= decisive_ratio:
            raise ValueError(
                f"need 1 <= ambiguity_ratio <= decisive_ratio, got {ambiguity_ratio!r}, "
                f"{decisive_ratio!r}"
            )
        if not flip_deg > 0.0 or not same_pose_deg >= 0.0 or not continuity_fraction >= 0.0:
            raise ValueError("flip_deg must be > 0, same_pose_deg and continuity_fraction >= 0")
        if reacquire_frames < 1:
            raise ValueError(f"reacquire_frames must be >= 1, got {reacquire_frames!r}")
        self.same_pose_deg = same_pose_deg
        self.ambiguity_ratio = ambiguity_ratio
        self.decisive_ratio = decisive_ratio
        self.continuity_fraction = continuity_fraction
        self.flip_deg = flip_deg
        self.reacquire_frames = reacquire_frames
        self.max_age_us = max_age_us
        self._ref: dict[int, tuple[PoseSolution, int]] = {}  # id -> (pose, timestamp_us)
        self._pending: dict[int, list[PoseSolution]] = {}  # id -> consecutive flips

    def reset(self, marker_id: int | None = None) -> None:
        """Forget the reference of one marker, or of all."""
        if marker_id is None:
            self._ref.clear()
            self._pending.clear()
        else:
            self._ref.pop(marker_id, None)
            self._pending.pop(marker_id, None)

    def reference(self, marker_id: int, timestamp_us: int | None = None) -> PoseSolution | None:
        """The last accepted pose of `marker_id`, if any (None if it is older than
        `max_age_us` at `timestamp_us`, when given: the next update drops it)."""
        ref = self._ref.get(marker_id)
        if ref is None:
            return None
        if timestamp_us is not None and timestamp_us - ref[1] > self.max_age_us:
            return None
        return ref[0]

    def _ratio(self, best: PoseSolution, alt: PoseSolution) -> float:
        b, a = best.reprojection_error_px, alt.reprojection_error_px
        if b <= 0.0:
            return math.inf if a > 0.0 else 1.0
        return a / b

    def update(
        self, marker_id: int, best: PoseSolution, alt: PoseSolution, timestamp_us: int
    ) -> TrackedPose:
        """Choose a solution for one observation (see the class docstring).

        Args:
            marker_id: which marker.
            best: the lower-error IPPE solution (as `estimate_pose` gives it).
            alt: the other one.
            timestamp_us: the observation's time [us], for the reference's age.
        """
        if best.reprojection_error_px > alt.reprojection_error_px:
            best, alt = alt, best
        ref = self._ref.get(marker_id)
        if ref is not None and timestamp_us - ref[1] > self.max_age_us:
            self.reset(marker_id)
            ref = None
        ratio = self._ratio(best, alt)
        sep = rotation_angle_deg(best.rvec, alt.rvec)
        if ref is None:
            if sep > self.same_pose_deg and ratio < self.ambiguity_ratio:
                return TrackedPose(best, alt, True, "undecided")
            self._ref[marker_id] = (best, timestamp_us)
            return TrackedPose(best, alt, False)
        prev = ref[0]
        d_best = rotation_angle_deg(prev.rvec, best.rvec)
        d_alt = rotation_angle_deg(prev.rvec, alt.rvec)
        near, far = (best, alt) if d_best <= d_alt else (alt, best)
        margin = max(MIN_CONTINUITY_MARGIN_DEG, self.continuity_fraction * sep)
        if sep <= self.same_pose_deg:  # one pose either way: only the flip check below
            chosen, other, reason, move_ref = best, alt, "", True
        elif ratio >= self.decisive_ratio:
            chosen, other, move_ref = best, alt, True
            reason = "" if best is near else "switch"
        elif abs(d_best - d_alt) >= margin:
            chosen, other, reason, move_ref = near, far, "", True
        elif ratio >= self.ambiguity_ratio:
            chosen, other, move_ref = best, alt, best is near
            reason = "" if best is near else "switch"
        else:
            return TrackedPose(near, far, True, "undecided")
        d = rotation_angle_deg(prev.rvec, chosen.rvec)
        if d > self.flip_deg:
            return self._flip(marker_id, chosen, other, timestamp_us)
        self._pending.pop(marker_id, None)
        if move_ref:
            self._ref[marker_id] = (chosen, timestamp_us)
        return TrackedPose(chosen, other, bool(reason), reason)

    def _flip(
        self, marker_id: int, chosen: PoseSolution, other: PoseSolution, timestamp_us: int
    ) -> TrackedPose:
        pending = self._pending.setdefault(marker_id, [])
        if pending and rotation_angle_deg(pending[-1].rvec, chosen.rvec) > self.flip_deg:
            pending.clear()
        pending.append(chosen)
        if len(pending) >= self.reacquire_frames:
            self._ref[marker_id] = (chosen, timestamp_us)
            self._pending.pop(marker_id, None)
        return TrackedPose(chosen, other, True, "flip")
