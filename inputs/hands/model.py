"""A kinematic hand model: a pose in, the `Hand` a tracking device would report out.

Geometry (all lengths in mm, device frame):

* The palm frame has its origin at the palm centre `P`, the unit palm direction `d`
  (wrist -> fingers), the unit palm normal `n` (out of the palm surface, the way the palm
  faces) and the lateral axis `r = d x n`. On a right hand `r` points to the thumb side
  (palm down, fingers away from the operator: `n = -y`, `d = -z`, `r = -x`, thumb on the
  left); on a left hand the thumb side is `-r`. Writing `s = +1` (right) or `-1` (left),
  the thumb side is `t = s * r`. The two hands are therefore exact mirror images: reflect
  a right-hand pose and its hand in any plane and you get the left-hand pose and its hand.
* Knuckles (MCP joints) of index..pinky lie on the palm plane at `P + u_f d + v_f t`,
  fanned across the palm width; each metacarpal runs back from its knuckle to a base that
  sits closer to the hand's midline. The wrist (LeapC's `arm.next_joint`) is on the palm
  axis, behind the middle metacarpal's base by the carpal length.
* A finger's chain bends in the plane spanned by its axis `a_f` and the normal `n`. `a_f`
  is `d` turned about `n` by the finger's spread angle (0 for every finger at spread 0).
  With flexion `f` the MCP, PIP and DIP joints bend by `f * (70, 90, 45)` degrees toward
  `n` (the palm side): a bone whose cumulative bend is `phi` points along
  `cos(phi) a_f + sin(phi) n`. At `f = 0` the phalanges lie along `a_f` (along `d` at
  spread 0); at `f = 1` the fingertip comes back over the palm, at about 0.4-0.5 of the
  straight finger's tip-to-wrist distance.
* The thumb has, as in LeapC, a zero-length metacarpal at its carpometacarpal (CMC) joint
  beside the wrist on the thumb side; its "proximal" bone is the anatomical first
  metacarpal. At rest it points forward and out toward the thumb side and a little toward
  the palm side; flexion swings it across the palm (CMC 35 deg, MCP 45 deg, IP 55 deg at
  `f = 1`, bending toward the palm midline and the palm side).

`grab_strength` is the mean flexion of index..pinky; `pinch_strength` rises from 0 to 1
as the thumb tip comes from 60 mm to 15 mm (times the hand size) of the nearest other
fingertip; a digit `is_extended` when its flexion is below 0.5.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from inputs.errors import InputError
from inputs.frames import Hand, HandType

Vec3 = npt.NDArray[np.float64]  # (3,)
Tuple3 = tuple[float, float, float]
Tuple5 = tuple[float, float, float, float, float]

# Average adult bone lengths [mm], rows thumb..pinky, columns metacarpal, proximal,
# intermediate, distal (LeapC's bones; the thumb's metacarpal has zero length and its
# "proximal" is the anatomical first metacarpal). The distal values include the pulp.
AVERAGE_BONE_LENGTHS_MM: tuple[tuple[float, float, float, float], ...] = (
    (0.0, 46.0, 32.0, 25.0),
    (68.0, 40.0, 23.0, 19.0),
    (64.0, 45.0, 27.0, 20.0),
    (58.0, 42.0, 26.0, 19.0),
    (53.0, 33.0, 19.0, 18.0),
)
AVERAGE_PALM_WIDTH_MM = 85.0
# Finger widths [mm] per digit, thumb..pinky (LeapC reports one width per bone).
AVERAGE_DIGIT_WIDTHS_MM: Tuple5 = (20.0, 18.0, 17.5, 16.5, 15.0)
# Carpal length [mm]: wrist to the base of the middle metacarpal, at size 1.
CARPAL_LENGTH_MM = 32.0

# Flexion angles [deg] at flexion 1 for the MCP, PIP, DIP joints of index..pinky.
_FINGER_FLEX_DEG = (70.0, 90.0, 45.0)
# Thumb CMC, MCP, IP angles [deg] at flexion 1.
_THUMB_FLEX_DEG = (35.0, 45.0, 55.0)
# Spread (abduction) angles [deg] at spread 1, toward the thumb side, thumb..pinky.
_SPREAD_DEG = (25.0, 10.0, 0.0, -8.0, -16.0)
# Knuckle layout at size 1: (u along d [mm] from the palm centre, v toward the thumb as
# a fraction of the palm width), index..pinky; metacarpal bases at half the lateral offset.
_KNUCKLE_U_MM = (30.0, 32.0, 29.0, 22.0)
_KNUCKLE_V_FRAC = (0.30, 0.08, -0.14, -0.34)
# Thumb CMC at size 1: u [mm], v [palm-width fraction], w (palm side) [mm].
_THUMB_CMC = (-22.0, 0.22, 5.0)
# Thumb rest axis: angle [deg] from d toward the thumb side, and tilt toward the palm side.
_THUMB_REST_DEG = 40.0
_THUMB_TILT = 0.15
# Thumb bend direction: toward the palm midline (-t) plus this much toward the palm side.
_THUMB_BEND_N = 0.4


class PoseError(InputError, ValueError):
    """A hand shape, pose or synth setting the model cannot use (bad vector, value out of range).

    Also a `ValueError`, so callers that check arguments generically catch it.
    """


def _vec3(value: Sequence[float] | npt.ArrayLike, name: str) -> Tuple3:
    arr = np.asarray(value, dtype=np.float64)
    if arr.shape != (3,):
        raise PoseError(f"expected 3 numbers, got shape {arr.shape}", field=name)
    if not np.isfinite(arr).all():
        raise PoseError("not finite", field=name)
    return (float(arr[0]), float(arr[1]), float(arr[2]))


def _unit(v: Vec3) -> Vec3:
    return v / np.linalg.norm(v)


@dataclass(frozen=True)
class HandShape:
    """The sizes of one person's hand.

    Attributes:
        size: scale factor on every length; 1.0 is the average adult hand, 0.8-1.2 covers
            most adults. Must lie in [0.5, 2.0].
        base_bone_lengths_mm: (5, 4) bone lengths at size 1, digits thumb..pinky, bones
            metacarpal..distal.
        base_palm_width_mm: palm width at size 1.
    """

    size: float = 1.0
    base_bone_lengths_mm: tuple[tuple[float, float, float, float], ...] = AVERAGE_BONE_LENGTHS_MM
    base_palm_width_mm: float = AVERAGE_PALM_WIDTH_MM

    def __post_init__(self) -> None:
        if not (isinstance(self.size, (int, float)) and 0.5 <= self.size <= 2.0):
            raise PoseError(f"size {self.size!r} outside [0.5, 2.0]", field="size")
        lengths = np.asarray(self.base_bone_lengths_mm, dtype=np.float64)
        if lengths.shape != (5, 4) or not np.isfinite(lengths).all() or (lengths < 0).any():
            raise PoseError("expected (5, 4) non-negative lengths", field="base_bone_lengths_mm")
        if not self.base_palm_width_mm > 0:
            raise PoseError("must be positive", field="base_palm_width_mm")

    @property
    def bone_lengths_mm(self) -> npt.NDArray[np.float64]:
        """(5, 4) bone lengths [mm] at this size."""
        return np.asarray(self.base_bone_lengths_mm, dtype=np.float64) * self.size

    @property
    def palm_width_mm(self) -> float:
        return self.base_palm_width_mm * self.size

    @property
    def digit_widths_mm(self) -> npt.NDArray[np.float64]:
        """(5,) finger widths [mm] at this size."""
        return np.asarray(AVERAGE_DIGIT_WIDTHS_MM) * self.size


@dataclass(frozen=True)
class HandPose:
    """What a hand is doing, independent of its size.

    The constructor checks the values and stores vectors as float tuples (so poses compare
    and hash). `palm_normal` is normalised and `palm_direction` is made exactly
    perpendicular to it (Gram-Schmidt); both must be unit and perpendicular within 0.01.

    Attributes:
        type: "left" or "right".
        palm_position_mm: (3,) palm centre in the device frame [mm].
        palm_normal: (3,) unit vector out of the palm (the way the palm faces).
        palm_direction: (3,) unit vector wrist -> fingers, perpendicular to the normal.
        flexion: per digit thumb..pinky, 0.0 straight (extended) .. 1.0 curled into a fist.
        spread: 0.0 fingers together .. 1.0 fully spread.
        palm_velocity_mm_s: (3,) palm velocity [mm/s] to report.
    """

    type: HandType
    palm_position_mm: Tuple3
    palm_normal: Tuple3 = (0.0, -1.0, 0.0)
    palm_direction: Tuple3 = (0.0, 0.0, -1.0)
    flexion: Tuple5 = (0.0, 0.0, 0.0, 0.0, 0.0)
    spread: float = 0.3
    palm_velocity_mm_s: Tuple3 = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        if self.type not in ("left", "right"):
            raise PoseError(f"type {self.type!r}; expected 'left' or 'right'", field="type")
        pos = _vec3(self.palm_position_mm, "palm_position_mm")
        n = np.asarray(_vec3(self.palm_normal, "palm_normal"))
        d = np.asarray(_vec3(self.palm_direction, "palm_direction"))
        for name, v in (("palm_normal", n), ("palm_direction", d)):
            if abs(float(np.linalg.norm(v)) - 1.0) > 0.01:
                raise PoseError(f"not a unit vector (norm {np.linalg.norm(v):.4f})", field=name)
        if abs(float(n @ d)) > 0.01:
            raise PoseError(
                f"not perpendicular to palm_normal (dot {float(n @ d):.4f})",
                field="palm_direction",
            )
        n = _unit(n)
        d = _unit(d - (d @ n) * n)
        flex = tuple(float(f) for f in self.flexion)
        if len(flex) != 5 or not all(0.0 <= f <= 1.0 for f in flex):
            raise PoseError("expected 5 values in [0, 1], thumb..pinky", field="flexion")
        if not 0.0 <= float(self.spread) <= 1.0:
            raise PoseError(f"spread {self.spread!r} outside [0, 1]", field="spread")
        vel = _vec3(self.palm_velocity_mm_s, "palm_velocity_mm_s")
        object.__setattr__(self, "palm_position_mm", pos)
        object.__setattr__(self, "palm_normal", (float(n[0]), float(n[1]), float(n[2])))
        object.__setattr__(self, "palm_direction", (float(d[0]), float(d[1]), float(d[2])))
        object.__setattr__(self, "flexion", flex)
        object.__setattr__(self, "spread", float(self.spread))
        object.__setattr__(self, "palm_velocity_mm_s", vel)

    def replace(self, **changes: object) -> HandPose:
        """A copy with some fields changed (and checked again)."""
        values = {f: getattr(self, f) for f in self.__dataclass_fields__}
        values.update(changes)
        return HandPose(**values)  # type: ignore[arg-type]

    def mirrored(self) -> HandPose:
        """The other hand's pose, reflected in the device's x = 0 plane."""
        m = np.array([-1.0, 1.0, 1.0])
        return HandPose(
            type="left" if self.type == "right" else "right",
            palm_position_mm=tuple(np.asarray(self.palm_position_mm) * m),
            palm_normal=tuple(np.asarray(self.palm_normal) * m),
            palm_direction=tuple(np.asarray(self.palm_direction) * m),
            flexion=self.flexion,
            spread=self.spread,
            palm_velocity_mm_s=tuple(np.asarray(self.palm_velocity_mm_s) * m),
        )


@dataclass(frozen=True)
class _Frame:
    """Orthonormal palm axes (3,) each."""

    d: Vec3
    n: Vec3
    r: Vec3 = field(init=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "r", np.cross(self.d, self.n))


def digit_joints_mm(shape: HandShape, pose: HandPose) -> tuple[npt.NDArray[np.float64], Vec3]:
    """Forward kinematics without noise.

    Args:
        shape: hand sizes.
        pose: what the hand does.

    Returns:
        (joints_mm, wrist_mm): joints_mm is (5, 5, 3), for each digit thumb..pinky the chain
        base (metacarpal prev_joint), MCP, PIP, DIP, tip; for the thumb the first two are
        the same CMC point (zero-length metacarpal). wrist_mm is (3,).
    """
    P = np.asarray(pose.palm_position_mm)
    fr = _Frame(np.asarray(pose.palm_direction), np.asarray(pose.palm_normal))
    d, n = fr.d, fr.n
    s = 1.0 if pose.type == "right" else -1.0
    t = s * fr.r  # thumb side
    k = shape.size
    pw = shape.palm_width_mm
    lengths = shape.bone_lengths_mm
    joints = np.empty((5, 5, 3))

    for f in range(1, 5):
        knuckle = P + _KNUCKLE_U_MM[f - 1] * k * d + _KNUCKLE_V_FRAC[f - 1] * pw * t
        dv = 0.5 * _KNUCKLE_V_FRAC[f - 1] * pw
        meta = lengths[f, 0]
        du = math.sqrt(max(meta * meta - dv * dv, 0.0))
        joints[f, 0] = knuckle - du * d - dv * t
        joints[f, 1] = knuckle
        spread = math.radians(_SPREAD_DEG[f] * pose.spread)
        axis = math.cos(spread) * d + math.sin(spread) * t
        phi = 0.0
        p = knuckle
        for j in range(3):
            phi += math.radians(_FINGER_FLEX_DEG[j] * pose.flexion[f])
            p = p + lengths[f, j + 1] * (math.cos(phi) * axis + math.sin(phi) * n)
            joints[f, j + 2] = p

    # Thumb.
    cmc = P + _THUMB_CMC[0] * k * d + _THUMB_CMC[1] * pw * t + _THUMB_CMC[2] * k * n
    rest = math.radians(_THUMB_REST_DEG + _SPREAD_DEG[0] * (pose.spread - 0.3))
    axis = _unit(math.cos(rest) * d + math.sin(rest) * t + _THUMB_TILT * n)
    # Bend toward the palm midline and the palm side, perpendicular to the thumb axis.
    q = _THUMB_BEND_N * n - t
    bend = _unit(q - (q @ axis) * axis)
    joints[0, 0] = cmc
    joints[0, 1] = cmc
    phi = 0.0
    p = cmc
    for j in range(3):
        phi += math.radians(_THUMB_FLEX_DEG[j] * pose.flexion[0])
        p = p + lengths[0, j + 1] * (math.cos(phi) * axis + math.sin(phi) * bend)
        joints[0, j + 2] = p

    mid_base = joints[2, 0]
    wrist = P + ((mid_base - P) @ d - CARPAL_LENGTH_MM * k) * d
    return joints, wrist


def make_hand(
    shape: HandShape,
    pose: HandPose,
    hand_id: int,
    rng: np.random.Generator | None = None,
    noise_mm: float = 0.0,
    *,
    confidence: float = 1.0,
) -> Hand:
    """The `Hand` a tracking device would report for `pose`.

    Args:
        shape: hand sizes.
        pose: the pose to show.
        hand_id: the device's id for this hand.
        rng: source of tracking noise; needed when `noise_mm > 0`.
        noise_mm: standard deviation [mm] of independent Gaussian noise on every joint, the
            wrist and the palm position; the palm normal and direction get angular noise of
            `noise_mm / palm_width` rad.
        confidence: the confidence to report, in [0, 1].

    Returns:
        The hand, with `bones_mm` (5, 4, 2, 3) built from consecutive chain joints, so a
        bone's next_joint is the next bone's prev_joint.

    Raises:
        PoseError: noise without an rng, or a confidence outside [0, 1].
    """
    if noise_mm < 0 or (noise_mm > 0 and rng is None):
        raise PoseError("noise_mm > 0 needs an rng; noise_mm must be >= 0", field="noise_mm")
    if not 0.0 <= confidence <= 1.0:
        raise PoseError(f"confidence {confidence!r} outside [0, 1]", field="confidence")
    joints, wrist = digit_joints_mm(shape, pose)
    palm = np.asarray(pose.palm_position_mm, dtype=np.float64)
    n = np.asarray(pose.palm_normal, dtype=np.float64)
    d = np.asarray(pose.palm_direction, dtype=np.float64)
    if noise_mm > 0 and rng is not None:
        jitter = rng.normal(0.0, noise_mm, size=(5, 5, 3))
        jitter[0, 1] = jitter[0, 0]  # the thumb's zero-length metacarpal stays zero
        joints = joints + jitter
        wrist = wrist + rng.normal(0.0, noise_mm, size=3)
        palm = palm + rng.normal(0.0, noise_mm, size=3)
        ang = noise_mm / shape.palm_width_mm
        n = _unit(n + rng.normal(0.0, ang, size=3))
        d = d + rng.normal(0.0, ang, size=3)
        d = _unit(d - (d @ n) * n)
    bones = np.stack([joints[:, :4], joints[:, 1:]], axis=2)  # (5, 4, 2, 3)
    widths = np.repeat(shape.digit_widths_mm[:, None], 4, axis=1)
    flex = pose.flexion
    tips = joints[:, 4]
    pinch_d = float(np.min(np.linalg.norm(tips[1:] - tips[0], axis=1)))
    k = shape.size
    pinch = min(max((60.0 * k - pinch_d) / (45.0 * k), 0.0), 1.0)
    return Hand(
        id=int(hand_id),
        type=pose.type,
        confidence=float(confidence),
        palm_position_mm=palm,
        palm_normal=n,
        palm_direction=d,
        palm_velocity_mm_s=np.asarray(pose.palm_velocity_mm_s, dtype=np.float64),
        palm_width_mm=shape.palm_width_mm,
        wrist_mm=wrist,
        grab_strength=float(sum(flex[1:]) / 4.0),
        pinch_strength=pinch,
        bones_mm=bones,
        bone_widths_mm=widths,
        is_extended=tuple(f < 0.5 for f in flex),  # type: ignore[arg-type]
    )


# --- rotations for interpolate --------------------------------------------------------


def _basis(pose: HandPose) -> npt.NDArray[np.float64]:
    d = np.asarray(pose.palm_direction)
    n = np.asarray(pose.palm_normal)
    return np.column_stack([d, n, np.cross(d, n)])  # (3, 3) rotation


def _quat_from_matrix(m: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    # Shepperd's method: pick the largest of w, x, y, z to divide by.
    tr = m[0, 0] + m[1, 1] + m[2, 2]
    cands = (tr, m[0, 0], m[1, 1], m[2, 2])
    i = int(np.argmax(cands))
    if i == 0:
        w = math.sqrt(1.0 + tr) / 2.0
        q = [
            w,
            (m[2, 1] - m[1, 2]) / (4 * w),
            (m[0, 2] - m[2, 0]) / (4 * w),
            (m[1, 0] - m[0, 1]) / (4 * w),
        ]
    elif i == 1:
        x = math.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2]) / 2.0
        q = [
            (m[2, 1] - m[1, 2]) / (4 * x),
            x,
            (m[0, 1] + m[1, 0]) / (4 * x),
            (m[0, 2] + m[2, 0]) / (4 * x),
        ]
    elif i == 2:
        y = math.sqrt(1.0 - m[0, 0] + m[1, 1] - m[2, 2]) / 2.0
        q = [
            (m[0, 2] - m[2, 0]) / (4 * y),
            (m[0, 1] + m[1, 0]) / (4 * y),
            y,
            (m[1, 2] + m[2, 1]) / (4 * y),
        ]
    else:
        z = math.sqrt(1.0 - m[0, 0] - m[1, 1] + m[2, 2]) / 2.0
        q = [
            (m[1, 0] - m[0, 1]) / (4 * z),
            (m[0, 2] + m[2, 0]) / (4 * z),
            (m[1, 2] + m[2, 1]) / (4 * z),
            z,
        ]
    return np.asarray(q) / np.linalg.norm(q)


def _matrix_from_quat(q: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    w, x, y, z = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def _slerp(
    qa: npt.NDArray[np.float64], qb: npt.NDArray[np.float64], u: float
) -> npt.NDArray[np.float64]:
    dot = float(qa @ qb)
    if dot < 0.0:  # take the short way round
        qb, dot = -qb, -dot
    if dot > 0.9995:
        q = qa + u * (qb - qa)
        return q / np.linalg.norm(q)
    theta = math.acos(min(dot, 1.0))
    return (math.sin((1 - u) * theta) * qa + math.sin(u * theta) * qb) / math.sin(theta)


def interpolate(pose_a: HandPose, pose_b: HandPose, u: float) -> HandPose:
    """The pose a fraction `u` of the way from `pose_a` to `pose_b`.

    Palm position, velocity, flexions and spread are interpolated linearly; the palm
    orientation (normal and direction together) by quaternion slerp, so a palm that turns
    over (normal reversed) turns smoothly the short way round.

    Args:
        pose_a: the pose at u = 0.
        pose_b: the pose at u = 1, of the same hand type.
        u: in [0, 1].

    Raises:
        PoseError: different hand types or u outside [0, 1].
    """
    if pose_a.type != pose_b.type:
        raise PoseError(f"cannot blend a {pose_a.type} and a {pose_b.type} hand", field="type")
    if not 0.0 <= u <= 1.0:
        raise PoseError(f"u {u!r} outside [0, 1]", field="u")
    if u == 0.0:
        return pose_a
    if u == 1.0:
        return pose_b

    def lerp(a: Sequence[float], b: Sequence[float]) -> tuple[float, ...]:
        return tuple(x + u * (y - x) for x, y in zip(a, b, strict=True))

    rot = _matrix_from_quat(
        _slerp(_quat_from_matrix(_basis(pose_a)), _quat_from_matrix(_basis(pose_b)), u)
    )
    return HandPose(
        type=pose_a.type,
        palm_position_mm=lerp(pose_a.palm_position_mm, pose_b.palm_position_mm),  # type: ignore[arg-type]
        palm_normal=tuple(rot[:, 1]),  # type: ignore[arg-type]
        palm_direction=tuple(rot[:, 0]),  # type: ignore[arg-type]
        flexion=lerp(pose_a.flexion, pose_b.flexion),  # type: ignore[arg-type]
        spread=pose_a.spread + u * (pose_b.spread - pose_a.spread),
        palm_velocity_mm_s=lerp(pose_a.palm_velocity_mm_s, pose_b.palm_velocity_mm_s),  # type: ignore[arg-type]
    )
