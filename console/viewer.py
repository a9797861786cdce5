"""The web viewer: the robot, the phantom and its plan, the tip trail, hands and controls.

An observer: it reads the session after the player has stepped it and never steers it,
except through the operator's own controls (play, speed, target, emergency stop, the
marker's neutral pose, and in a two-stage session the switch of who moves the needle).

A master-tool session (`session.teleop`) shows, instead of the hands, the left
(kinematic) instrument with its trail, the transfer task's critical areas and hand-over
point (the place of the step in progress highlighted), and a "Motion scaling" panel:
every factor of R(t), the clutch, the surgeme, the task step and a running plot of R(t).

A gesture or marker session has a "Command speed" panel: the switch of the adaptive
command speed (`mapping.command_scaling`, off or adaptive, live), the multiplier m(t) the
mappers apply and the factors of R(t) it comes from.

The scene is built once from the MuJoCo model (one mesh per geom, from its type and
size) and then only poses, values and texts that changed are sent: every viser message
goes to every browser.
"""

from __future__ import annotations

import errno
import math
import socket
import sys
import threading
import time
import traceback
from collections import deque
from collections.abc import Callable
from typing import TYPE_CHECKING, Any, NamedTuple

import cv2
import mujoco
import numpy as np
import numpy.typing as npt
import viser

from console.clock import WallClock
from console.commands import Source
from console.decode.marker import STATUS_NAMES
from console.errors import ConsoleError
from console.frontend import MarkerFrontEnd
from console.handover import HandoverMode
from console.player import SPEED_MAX, SPEED_MIN, Player, SessionFactory
from inputs.marker.driver import DEFAULT_MARKER_LENGTH_M

if TYPE_CHECKING:
    from console.session import Channel, Session
    from console.teleop import Teleoperation
    from sim.command import RobotState

UPDATE_HZ = 30.0

# Tip trail: kept in chunks so that only the newest chunk is re-sent as it grows.
TRAIL_POINTS = 2000
TRAIL_CHUNK_POINTS = 100
TRAIL_MIN_STEP_M = 2e-4

# Pose changes below these are not sent.
_POS_EPS_M = 1e-6
_QUAT_EPS = 1e-6

# The needle is 0.8 mm in radius; drawn at least this thick so that it can be seen.
NEEDLE_MIN_DISPLAY_RADIUS_M = 0.002
NEEDLE_COLOR = (255, 110, 20)
ENTRY_COLOR = (30, 200, 60)
TARGET_COLOR = (220, 30, 30)
PATH_COLOR = (60, 140, 255)
ACTIVE_COLOR = (255, 215, 0)
TRAIL_COLOR = (255, 60, 200)
HAND_COLORS = {"left": (80, 160, 255), "right": (255, 170, 60)}

# Where the small hand view sits, beside the robot: the Leap device origin in the base
# frame, turned so that the device's +y (up) is the world's +z.
HANDS_ORIGIN_BASE_M = (0.25, -0.6, 0.0)
HANDS_WXYZ = (np.cos(np.pi / 4), np.sin(np.pi / 4), 0.0, 0.0)  # Rx(+90 deg)

CAMERA_POSITION_BASE_M = (1.25, -0.95, 0.85)
CAMERA_LOOK_AT_BASE_M = (0.3, -0.1, 0.25)

# The marker's camera image in the GUI: at most this often, this wide, as JPEG.
MARKER_IMAGE_HZ = 10.0
MARKER_IMAGE_MAX_WIDTH_PX = 320
MARKER_IMAGE_JPEG_QUALITY = 75
MARKER_OUTLINE_BGR = (0, 255, 0)
MARKER_AMBIGUOUS_BGR = (0, 0, 255)
# Without camera images (a recorded session holds the corners only) the marker is drawn
# on a plain canvas of the camera's image size.
MARKER_CANVAS_GREY = 128

# The two-stage switch: who moves the needle (`console.handover.HandoverMode` values).
HANDOVER_CHOICES = tuple(m.value for m in HandoverMode)
COMMAND_SCALING_CHOICES = ("off", "adaptive")

EVENTS_SHOWN = 10
MESSAGES_SHOWN = 5

# Master-tool sessions: the left instrument (a shaft standing on its tip), the task.
LEFT_TOOL_COLOR = (60, 200, 255)
LEFT_TRAIL_COLOR = (40, 120, 255)
LEFT_SHAFT_LENGTH_M = 0.15
LEFT_SHAFT_RADIUS_M = 0.002
LEFT_TIP_RADIUS_M = 0.003
# The critical areas are drawn at least this big (their tolerance is 2 mm).
AREA_MIN_DISPLAY_RADIUS_M = 0.008
AREA_COLOR = (0, 190, 170)
AREA_OPACITY = 0.35
HANDOVER_COLOR = (170, 90, 255)
# The running plot of R(t): the last this many seconds of session time, sampled at most
# this often [Hz, session time] and re-sent on each new step of this many [Hz, session
# time]: twice a second at recorded speed, at most 20 times at the fastest replay.
RATIO_PLOT_WINDOW_S = 30.0
RATIO_PLOT_SAMPLE_HZ = 20.0
RATIO_PLOT_HZ = 2.0
RATIO_PLOT_STROKE = "#e6194b"

Mesh = tuple[npt.NDArray[np.float32], npt.NDArray[np.uint32]]


# -- meshes from MuJoCo geom sizes ---------------------------------------------------------


def _lathe(profile_rz: list[tuple[float, float]], segments: int) -> Mesh:
    """Revolve a (radius, z) profile, listed bottom to top, about z; outward faces."""
    ang = np.linspace(0.0, 2 * np.pi, segments, endpoint=False)
    c, s = np.cos(ang), np.sin(ang)
    verts = np.array(
        [[r * ci, r * si, z] for r, z in profile_rz for ci, si in zip(c, s, strict=True)]
    )
    faces = []
    for i in range(len(profile_rz) - 1):
        for j in range(segments):
            a = i * segments + j
            b = i * segments + (j + 1) % segments
            cc = a + segments
            d = b + segments
            faces += [(a, b, d), (a, d, cc)]
    return verts.astype(np.float32), np.array(faces, dtype=np.uint32)


def _sphere_profile(
    radius: float, z_offset_lo: float, z_offset_hi: float, rings: int
) -> list[tuple[float, float]]:
    """Bottom hemisphere shifted to z_offset_lo, top one to z_offset_hi (capsule if apart)."""
    half = rings // 2
    lo = [
        (radius * np.cos(t), z_offset_lo + radius * np.sin(t))
        for t in np.linspace(-np.pi / 2, 0.0, half + 1)
    ]
    hi = [
        (radius * np.cos(t), z_offset_hi + radius * np.sin(t))
        for t in np.linspace(0.0, np.pi / 2, half + 1)
    ]
    return lo + hi


def _box(half_m: npt.NDArray[np.float64]) -> Mesh:
    verts: list[npt.NDArray[np.float64]] = []
    faces: list[tuple[int, int, int]] = []
    eye = np.eye(3)
    for k in range(3):
        for sign in (-1.0, 1.0):
            n = sign * eye[k]
            u = eye[(k + 1) % 3]
            v = np.cross(n, u)  # u x v = n: counter-clockwise seen from outside
            base = len(verts)
            for a, b in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
                verts.append((n + a * u + b * v) * half_m)
            faces += [(base, base + 1, base + 2), (base, base + 2, base + 3)]
    return np.array(verts, dtype=np.float32), np.array(faces, dtype=np.uint32)


def geom_mesh(geom_type: int, size: npt.ArrayLike, segments: int = 24) -> Mesh | None:
    """A triangle mesh of a MuJoCo primitive geom, in the geom's own frame.

    Args:
        geom_type: a `mujoco.mjtGeom` value.
        size: (3,) `model.geom_size` row: radius / half-length / half sizes [m] as MuJoCo
            defines them for the type.
        segments: divisions around the axis of round shapes.

    Returns:
        (vertices (V, 3) float32 [m], faces (F, 3) uint32), or None for a type that is
        not drawn as a mesh (plane, mesh, height field, ...).
    """
    sz = np.asarray(size, dtype=np.float64)
    t = mujoco.mjtGeom
    if geom_type == t.mjGEOM_BOX:
        return _box(sz)
    if geom_type == t.mjGEOM_SPHERE:
        return _lathe(_sphere_profile(sz[0], 0.0, 0.0, segments // 2), segments)
    if geom_type == t.mjGEOM_ELLIPSOID:
        v, f = _lathe(_sphere_profile(1.0, 0.0, 0.0, segments // 2), segments)
        return (v * sz.astype(np.float32)).astype(np.float32), f
    if geom_type == t.mjGEOM_CAPSULE:
        r, h = sz[0], sz[1]
        return _lathe(_sphere_profile(r, -h, h, segments // 2), segments)
    if geom_type == t.mjGEOM_CYLINDER:
        r, h = sz[0], sz[1]
        # Rings repeated at the rims so the caps get their own (flat) normals.
        profile = [(0.0, -h), (r, -h), (r, -h), (r, h), (r, h), (0.0, h)]
        return _lathe(profile, segments)
    return None


def _rgb(rgba: npt.NDArray[np.float64]) -> tuple[int, int, int]:
    r, g, b = (int(round(255 * float(c))) for c in rgba[:3])
    return (r, g, b)


def _mat_to_wxyz(xmat: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    q = np.empty(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(xmat, dtype=np.float64).ravel())
    return q


# -- texts -----------------------------------------------------------------------------------


def format_progress(command: Any, count: int, required: int) -> str:
    """ "forward 12/30", or "—" when nothing is building up."""
    if command is None or count <= 0:
        return "—"
    return f"{getattr(command, 'value', command)} {count}/{required}"


_STOP_KINDS = {"not_reachable": "not reachable", "estop": "emergency stop"}


def format_status(state: RobotState, last_stop: Any = None) -> str:
    """The robot's status, and its latest stop of its own if it had one.

    The session holds the robot right after a "not reachable" stop, so the status is
    back to "ok" at once; the last stop is what tells the operator that it happened.

    Args:
        state: the robot's state now.
        last_stop: the session's `last_stop` (with `t_s` [s], `kind`, `message`), or None.

    Returns:
        e.g. "ok — last stop at 3.42 s: not reachable: near singularity".
    """
    text = state.status.value
    if state.message:
        text += f": {state.message}"
    if last_stop is not None:
        kind = _STOP_KINDS.get(last_stop.kind, last_stop.kind)
        why = kind if last_stop.message in ("", kind) else f"{kind}: {last_stop.message}"
        text += f" — last stop at {last_stop.t_s:.2f} s: {why}"
    return text


def format_marker_status(status: Any) -> str:
    """The status byte as six flags: "x + · y 0 · z 0 · pitch 0 · roll 0 · yaw -"."""
    if status is None:
        return "—"
    signs = {1: "+", 0: "0", -1: "-"}
    return " · ".join(
        f"{name} {signs.get(int(v), str(v))}" for name, v in zip(STATUS_NAMES, status, strict=True)
    )


def format_neutral(decoder: Any) -> str:
    """ "neutral captured at frame 42", or "neutral: held still 7/15" while waiting."""
    neutral = getattr(decoder, "neutral", None)
    if neutral is not None:
        return f"neutral captured at frame {neutral.frame_id}"
    return f"neutral: held still {decoder.still_count}/{decoder.config.still_frames}"


def format_owner(owner: Any, distance_mm: float, target_name: str, pending: bool = False) -> str:
    """ "marker · 3.2 mm from T1", with " (switch pending)" while a hand-over waits.

    Args:
        owner: the input that moves the needle (a `Source`, or its name).
        distance_mm: tip to the active target [mm].
        target_name: the active target's name.
        pending: the wanted owner is not the owner yet (the outgoing input is still
            engaged, or its mapping has not come to rest).
    """
    text = f"{getattr(owner, 'value', owner)} · {distance_mm:.1f} mm from {target_name}"
    return f"{text} (switch pending)" if pending else text


def switch_pending(session: Session) -> bool:
    """True while the input that should move the needle (the switch, or in auto mode the
    tip's distance) is not the one that does."""
    return bool(session.switch_pending)


# The factors of R(t) the motion-scaling panel shows: `ScalingState` attribute, label, hint.
SCALING_FACTORS: tuple[tuple[str, str, str], ...] = (
    ("alpha_s", "α_s", "P(tool-tissue interaction), from the distance to the critical areas"),
    ("alpha_m", "α_m", "P(dexterous operation), from the tools' speeds"),
    ("alpha_i", "α_i", "P(bimanual operation), from the distance between the tools"),
    ("p_alpha", "P(α)", "P(precise operation): situation awareness"),
    ("beta_b", "β_b", "baseline skill, from the operator's previous trials (eq. 3)"),
    ("beta_r", "β_r", "real-time skill of the last segment (eq. 8)"),
    ("gamma_d", "γ_d", "pre-operative data: the distance to the critical areas (eq. 9)"),
    ("gamma_m", "γ_m", "pre-trained model: the surgeme's precise degree (eq. 10)"),
)


def format_factor(value: float | None, digits: int = 3) -> str:
    """A factor of R(t) with `digits` decimals, "—" for none (None or NaN)."""
    if value is None or not math.isfinite(value):
        return "—"
    return f"{value:.{digits}f}"


def format_ratio(state: Any) -> str:
    """ "0.312 (eq. 11: 0.305)": R(t) as applied, then (adaptive scaling) eq. 11 before
    its bounds and smoothing; "—" before the first master sample.

    Args:
        state: the scaler's latest `mapping.scaling.ScalingState`, or None.
    """
    if state is None:
        return "—"
    text = format_factor(state.ratio)
    if state.adaptive:
        text += f" (eq. 11: {format_factor(state.ratio_raw)})"
    return text


def format_multiplier(state: Any) -> str:
    """ "0.42 (goal 0.35, 12.3 mm)": the command speed multiplier m(t), the bounded
    R / R_ref it moves toward and θ as the factors see it; "1 (off)" without a state.

    Args:
        state: the session's `mapping.command_scaling.CommandScalingState`, or None.
    """
    if state is None:
        return "1 (off)"
    theta = state.distance_mm
    where = f"{theta:.1f} mm" if math.isfinite(theta) else "no critical area"
    return f"{state.multiplier:.2f} (goal {state.goal:.2f}, {where})"


def format_task_step(task: Any, index: int) -> str:
    """ "3/12 right → C release": the step in progress, "done (12/12)" after the last.

    Args:
        task: the `sim.task.TransferTask`.
        index: the task monitor's `index` (0-based, the step in progress).
    """
    n = len(task.steps)
    if index >= n:
        return f"done ({n}/{n})"
    step = task.steps[index]
    return f"{index + 1}/{n} {step.arm} → {step.to} {step.action}"


def format_clutch(held: bool, presses: int) -> str:
    """ "held · 3 presses", or "released · 1 press"."""
    return f"{'held' if held else 'released'} · {presses} press{'' if presses == 1 else 'es'}"


def format_surgeme(recognizer: Any, label: str | None) -> str:
    """The surgeme the recognition model sees and its precise degree, then the
    recording's own label: "S4 (ξ 1, p 0.82) · label S4".

    Args:
        recognizer: the online surgeme recognizer (with `surgeme`, `xi`, `probability`),
            None for fixed scaling (which needs none).
        label: the latest master sample's `surgeme`, or None.
    """
    parts = []
    if recognizer is not None:
        name = getattr(recognizer, "surgeme", None)
        if name is None:
            parts.append("none yet (window filling)")
        else:
            p = getattr(recognizer, "probability", None)
            prob = f", p {p:.2f}" if p is not None else ""
            parts.append(f"{name} (ξ {getattr(recognizer, 'xi', None)}{prob})")
    if label:
        parts.append(f"label {label}")
    return " · ".join(parts) or "—"


def ratio_axis_max(scaler: Any) -> float | None:
    """Top of the R(t) plot's axis: a little above the adaptive ratio's upper bound or the
    fixed ratio; None (the plot's own range) for a scaler that tells neither."""
    top = getattr(getattr(getattr(scaler, "config", None), "ratio", None), "maximum", None)
    if top is None:
        top = getattr(scaler, "ratio", None)
    if not isinstance(top, int | float) or not math.isfinite(top) or top <= 0:
        return None
    return 1.15 * float(top)


class MarkerView(NamedTuple):
    """Where the marker panel reads from, found on a session's driver.

    Attributes:
        images: the driver whose `last_image` is the marker camera's latest image (the
            session's driver, or one of a merged driver's `drivers`); None when there are
            no images (a recorded session holds the marker corners only).
        camera: the camera model (`CameraModel`), None if no driver has one.
        marker_length_m: side of the marker's black square [m].
    """

    images: Any
    camera: Any
    marker_length_m: float


def _driver_tree(driver: Any) -> list[Any]:
    """The driver, then (depth first) the sub-drivers of a driver that merges several."""
    out: list[Any] = []
    seen: set[int] = set()

    def walk(d: Any) -> None:
        if d is None or id(d) in seen:
            return
        seen.add(id(d))
        out.append(d)
        for sub in getattr(d, "drivers", None) or ():
            walk(sub)

    walk(driver)
    return out


def _length_m(driver: Any) -> float | None:
    for holder in (driver, getattr(driver, "config", None)):
        v = getattr(holder, "marker_length_m", None)
        if isinstance(v, int | float) and not isinstance(v, bool) and v > 0:
            return float(v)
    return None


def marker_view(driver: Any) -> MarkerView:
    """Find the marker camera's images, camera model and marker length on `driver` or,
    for a driver that merges several inputs, on its `drivers` (the first that has each).

    Args:
        driver: the session's driver (None: nothing found).
    """
    tree = _driver_tree(driver)
    images = next((d for d in tree if hasattr(d, "last_image")), None)
    camera = next((c for c in (getattr(d, "camera", None) for d in tree) if c is not None), None)
    length = next((n for n in map(_length_m, tree) if n is not None), DEFAULT_MARKER_LENGTH_M)
    return MarkerView(images, camera, length)


def marker_canvas(camera: Any, frame: Any) -> npt.NDArray[np.uint8] | None:
    """A plain grey BGR image of the camera's size (else the frame's), to draw a marker
    on when there is no camera image; None when neither tells a size.

    Args:
        camera: a `CameraModel` (with `image_width`, `image_height` [px]) or None.
        frame: a `MarkerFrame` (with `image_width_px`, `image_height_px`) or None.
    """
    w = int(getattr(camera, "image_width", 0) or getattr(frame, "image_width_px", 0) or 0)
    h = int(getattr(camera, "image_height", 0) or getattr(frame, "image_height_px", 0) or 0)
    if w <= 0 or h <= 0:
        return None
    return np.full((h, w, 3), MARKER_CANVAS_GREY, np.uint8)


def marker_overlay(
    image_bgr: npt.NDArray[np.uint8],
    frame: Any,
    camera: Any,
    axis_length_m: float,
    max_width_px: int = MARKER_IMAGE_MAX_WIDTH_PX,
) -> npt.NDArray[np.uint8]:
    """An RGB copy of a camera image, markers outlined (red if ambiguous) with their axes,
    downscaled to at most `max_width_px` wide.

    Args:
        image_bgr: (H, W, 3) the camera image, BGR.
        frame: its `MarkerFrame` (or anything with `markers`), None for no drawing.
        camera: the driver's `CameraModel` (None: outlines only).
        axis_length_m: length of the drawn axes [m].
    """
    img = np.ascontiguousarray(image_bgr, dtype=np.uint8).copy()
    h, w = img.shape[:2]
    thick = max(1, round(w / max_width_px))
    for m in getattr(frame, "markers", ()):
        color = MARKER_AMBIGUOUS_BGR if m.ambiguous else MARKER_OUTLINE_BGR
        pts = np.round(np.asarray(m.corners_px, dtype=np.float64)).astype(np.int32)
        cv2.polylines(img, [pts.reshape(-1, 1, 2)], True, color, thick, cv2.LINE_AA)
        if camera is not None:
            cv2.drawFrameAxes(
                img,
                np.asarray(camera.camera_matrix, dtype=np.float64),
                np.asarray(camera.dist_coeffs, dtype=np.float64),
                np.asarray(m.rvec, dtype=np.float64).reshape(3, 1),
                np.asarray(m.tvec_m, dtype=np.float64).reshape(3, 1),
                axis_length_m,
                thick,
            )
    if w > max_width_px:
        new_h = max(1, round(h * max_width_px / w))
        img = cv2.resize(img, (max_width_px, new_h), interpolation=cv2.INTER_AREA)
    return np.ascontiguousarray(img[:, :, ::-1], dtype=np.uint8)


def _format_events(session: Session) -> str:
    events = session.stats.events[-EVENTS_SHOWN:]
    if not events:
        return "*no events yet*"
    lines = [
        f"`{e.t_s:8.2f} s` {e.kind.value} **{e.command.value}** ({e.reason.value})"
        for e in reversed(events)
    ]
    return "  \n".join(lines)


def _format_messages(session: Session) -> str:
    msgs = session.stats.messages[-MESSAGES_SHOWN:]
    if not msgs:
        return "*no messages*"
    return "  \n".join(f"`{m.t_s:8.2f} s` {m.level}: {m.text}" for m in reversed(msgs))


class Trail:
    """A polyline of a moving point, kept in chunks so that only the newest chunk is
    re-sent as it grows; the oldest chunks go once there are more than `TRAIL_POINTS`.

    Args:
        prefix: scene path of the chunks (`prefix/1`, `prefix/2`, ...).
        color: RGB.
    """

    def __init__(self, prefix: str, color: tuple[int, int, int]) -> None:
        self.prefix = prefix
        self.color = color
        self._done: deque[Any] = deque()
        self._live: Any = None
        self._points: list[npt.NDArray[np.float64]] = []
        self._serial = 0

    def reset(self) -> None:
        """Remove every chunk from the scene."""
        for h in self._done:
            h.remove()
        self._done.clear()
        if self._live is not None:
            self._live.remove()
            self._live = None
        self._points = []

    def add(self, scene: Any, pos_m: npt.NDArray[np.float64]) -> None:
        """Grow the live chunk by (3,) `pos_m` [m] (if it moved at least `TRAIL_MIN_STEP_M`);
        a full chunk is left as sent and a new one begins."""
        pts = self._points
        if pts and np.linalg.norm(pts[-1] - pos_m) < TRAIL_MIN_STEP_M:
            return
        pts.append(np.array(pos_m, dtype=np.float64))
        if len(pts) < 2:
            return
        arr = np.asarray(pts, dtype=np.float32)
        segs = np.stack([arr[:-1], arr[1:]], axis=1)  # (N-1, 2, 3)
        if self._live is None:
            self._serial += 1
            self._live = scene.add_line_segments(
                f"{self.prefix}/{self._serial}",
                segs,
                self.color,
                thickness=3.0,
                thickness_units="screen",
            )
        else:
            self._live.points = segs
        if len(pts) >= TRAIL_CHUNK_POINTS:
            self._done.append(self._live)
            self._live = None
            self._points = [pts[-1]]
            while len(self._done) * (TRAIL_CHUNK_POINTS - 1) > TRAIL_POINTS:
                self._done.popleft().remove()


# -- the viewer ------------------------------------------------------------------------------


class Viewer:
    """A viser page that replays a session.

    Args:
        session_factory: makes a fresh session (now and on every restart).
        host: address to bind; the default serves this machine only (viser has no
            authentication).
        port: port to ask for; viser takes the next free one if it is busy, and 0 lets the
            system choose. `url` tells the one bound.
        speed: replay speed factor, `SPEED_MIN` to `SPEED_MAX` (0.1 to 10).
        paused: start paused.
    """

    def __init__(
        self,
        session_factory: SessionFactory,
        host: str = "127.0.0.1",
        port: int = 8080,
        speed: float = 1.0,
        paused: bool = False,
    ) -> None:
        self._factory = session_factory
        self.host = host
        self.requested_port = port
        self._speed = speed
        self._paused = paused
        self.player: Player | None = None
        self.server: viser.ViserServer | None = None
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._sent: dict[str, Any] = {}
        self._geoms: list[tuple[int, Any]] = []
        self._trail = Trail("/trail", TRAIL_COLOR)
        self._left_trail = Trail("/left_tool_trail", LEFT_TRAIL_COLOR)
        self._teleop_gui = False
        self._ratio_t_s: deque[float] = deque()
        self._ratio: deque[float] = deque()
        self._generation = -1
        self._last_frame: Any = None
        self._marker_gui = False
        self._handover_gui = False
        self._command_scaling_gui = False
        self._command_scaling_choice: str | None = None
        self._image_frame: Any = None
        self._image_sent_s = -np.inf
        self.update_error: str | None = None

    # -- lifecycle --------------------------------------------------------------------------

    def start(self) -> Viewer:
        """Make the session, bind the server, build the page and start updating it.

        Raises:
            ConsoleError: if the speed is out of range, or the server cannot bind
                (an address not on this machine, a port it may not use).
        """
        self._stop.clear()
        self.player = Player(
            self._factory, speed=self._speed, paused=self._paused, clock=WallClock()
        )
        try:
            self.server = _bind_server(self.host, self.requested_port)
        except ConsoleError:
            self.player.close()
            self.player = None
            raise
        with self.player.lock:
            self._build_scene(self.player.session)
            self._build_gui(self.player.session)
            self._update(self.player.session)
        self._thread = threading.Thread(target=self._run, name="contactless-viewer", daemon=True)
        self._thread.start()
        return self

    def _live(self) -> tuple[viser.ViserServer, Player]:
        if self.server is None or self.player is None:
            raise RuntimeError("the viewer is not started (call start() first)")
        return self.server, self.player

    @property
    def port(self) -> int:
        if self.server is None:
            raise RuntimeError("the viewer is not started")
        return self.server.get_port()

    @property
    def url(self) -> str:
        """http://HOST:PORT with the port actually bound."""
        return f"http://{self.host}:{self.port}"

    def stop(self) -> None:
        """Stop updating, close the server and release the session's input. Idempotent."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
            self._thread = None
        if self.server is not None:
            self.server.stop()
            self.server = None
        if self.player is not None:
            self.player.close()

    def __enter__(self) -> Viewer:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def _run(self) -> None:
        period_s = 1.0 / UPDATE_HZ
        _, player = self._live()
        while not self._stop.is_set():
            t0 = time.monotonic()
            try:
                player.tick()
                with player.lock:
                    self._update(player.session)
            except Exception:  # keep the page alive; show what went wrong and stop playing
                error = traceback.format_exc()
                if error != self.update_error:  # once, not 30 times a second
                    print(f"contactless: viewer: {error}", file=sys.stderr)
                self.update_error = error
                player.pause()
                self._show_error(error.strip().splitlines()[-1])
            self._stop.wait(max(0.0, period_s - (time.monotonic() - t0)))

    # -- change-only sends ------------------------------------------------------------------------

    def _send(self, key: str, value: Any, apply: Callable[[Any], None]) -> None:
        if key in self._sent and self._sent[key] == value:
            return
        self._sent[key] = value
        apply(value)

    def _set_attr(self, key: str, handle: Any, attr: str, value: Any) -> None:
        self._send(key, value, lambda v: setattr(handle, attr, v))

    # -- scene ------------------------------------------------------------------------------------

    def _build_scene(self, session: Session) -> None:
        server, _ = self._live()
        scene = server.scene
        scene.set_up_direction("+z")
        cam = server.initial_camera
        cam.position = CAMERA_POSITION_BASE_M
        cam.look_at = CAMERA_LOOK_AT_BASE_M
        cam.up = (0.0, 0.0, 1.0)
        scene.add_grid("/floor", width=2.0, height=2.0, cell_size=0.1, section_size=0.5)
        model = session.robot.model
        self._geoms = []
        for i in range(model.ngeom):
            gtype = int(model.geom_type[i])
            size = model.geom_size[i].copy()
            name = model.geom(i).name or f"geom{i}"
            is_needle = name == "needle"
            if is_needle:
                size[0] = max(size[0], NEEDLE_MIN_DISPLAY_RADIUS_M)
            mesh = geom_mesh(gtype, size)
            if mesh is None:
                continue  # the floor plane is the grid
            rgba = model.geom_rgba[i]
            color = NEEDLE_COLOR if is_needle else _rgb(rgba)
            opacity = float(rgba[3]) if rgba[3] < 1.0 else None
            handle = scene.add_mesh_simple(
                f"/model/{name}",
                mesh[0],
                mesh[1],
                color=color,
                opacity=opacity,
                flat_shading=gtype == mujoco.mjtGeom.mjGEOM_BOX,
                side="double" if opacity is not None else "front",
            )
            self._geoms.append((i, handle))

        plan = session.plan
        for t in plan.targets:
            scene.add_icosphere(
                f"/plan/{t.name}/entry", radius=0.004, color=ENTRY_COLOR, position=t.entry_base_m
            )
            scene.add_icosphere(
                f"/plan/{t.name}/target", radius=0.004, color=TARGET_COLOR, position=t.target_base_m
            )
            scene.add_label(
                f"/plan/{t.name}/label",
                t.name,
                position=t.entry_base_m + np.array([0.0, 0.0, 0.012]),
                font_screen_scale=0.6,
                anchor="bottom-center",
            )
        paths = np.array(
            [[t.entry_base_m, t.target_base_m] for t in plan.targets], dtype=np.float32
        )
        scene.add_line_segments(
            "/plan/paths", paths, PATH_COLOR, thickness=2.0, thickness_units="screen"
        )
        self._active_line = scene.add_line_segments(
            "/plan/active/path", paths[:1], ACTIVE_COLOR, thickness=6.0, thickness_units="screen"
        )
        self._active_marker = scene.add_icosphere(
            "/plan/active/target", radius=0.007, color=ACTIVE_COLOR, opacity=0.6
        )
        self._tip = scene.add_icosphere("/tip", radius=0.003, color=TRAIL_COLOR)

        self._hands: dict[str, Any] = {}
        teleop = getattr(session, "teleop", None)
        if teleop is not None:  # master tools, not hands
            self._build_teleop_scene(teleop)
            return
        scene.add_frame("/hands", show_axes=False, position=HANDS_ORIGIN_BASE_M, wxyz=HANDS_WXYZ)
        scene.add_box("/hands/device", color=(40, 40, 40), dimensions=(0.08, 0.012, 0.03))
        scene.add_label(
            "/hands/label", "tracked hands", position=(0.0, 0.0, 0.0), font_screen_scale=0.7
        )
        for side, color in HAND_COLORS.items():
            self._hands[side] = scene.add_line_segments(
                f"/hands/{side}",
                np.zeros((20, 2, 3), dtype=np.float32),
                color,
                thickness=3.0,
                thickness_units="screen",
                visible=False,
            )

    def _build_teleop_scene(self, teleop: Teleoperation) -> None:
        """The left instrument, the task's critical areas and hand-over point, and the
        marker of the place the step in progress goes to."""
        server, _ = self._live()
        scene = server.scene
        task = teleop.task
        radius = max(task.tolerance_m, AREA_MIN_DISPLAY_RADIUS_M)
        places = [*task.critical_areas_m.items(), ("hand-over", task.handover_m)]
        for name, pos in places:
            color = HANDOVER_COLOR if name == "hand-over" else AREA_COLOR
            scene.add_icosphere(
                f"/task/{name}/area", radius=radius, color=color, opacity=AREA_OPACITY, position=pos
            )
            scene.add_label(
                f"/task/{name}/label",
                name,
                position=np.asarray(pos) + np.array([0.0, 0.0, radius + 0.004]),
                font_screen_scale=0.6,
                anchor="bottom-center",
            )
        self._next_place = scene.add_icosphere(
            "/task/next", radius=1.4 * radius, color=ACTIVE_COLOR, opacity=0.5, visible=False
        )

        # The left instrument: a shaft standing on its tip (it has no orientation).
        self._left_tool = scene.add_frame(
            "/left_tool", show_axes=False, position=teleop.left.tip_pos_m.copy()
        )
        shaft = geom_mesh(
            mujoco.mjtGeom.mjGEOM_CYLINDER,
            (LEFT_SHAFT_RADIUS_M, 0.5 * LEFT_SHAFT_LENGTH_M, 0.0),
        )
        if shaft is not None:
            verts = shaft[0] + np.array([0.0, 0.0, 0.5 * LEFT_SHAFT_LENGTH_M], dtype=np.float32)
            scene.add_mesh_simple("/left_tool/shaft", verts, shaft[1], color=LEFT_TOOL_COLOR)
        scene.add_icosphere("/left_tool/tip", radius=LEFT_TIP_RADIUS_M, color=LEFT_TOOL_COLOR)
        scene.add_label(
            "/left_tool/label",
            "left instrument",
            position=(0.0, 0.0, LEFT_SHAFT_LENGTH_M + 0.01),
            font_screen_scale=0.6,
            anchor="bottom-center",
        )

    def _update_teleop_scene(self, teleop: Teleoperation) -> None:
        server, _ = self._live()
        tip = np.array(teleop.left.tip_pos_m, dtype=np.float64)
        self._left_trail.add(server.scene, tip)
        self._send(
            "left_tip", tuple(np.round(tip, 6)), lambda _: setattr(self._left_tool, "position", tip)
        )
        index = teleop.monitor.index
        task = teleop.task

        def show_next(_: Any) -> None:
            if index < len(task.steps):
                self._next_place.position = np.asarray(task.place_m(task.steps[index].to))
                self._next_place.visible = True
            else:
                self._next_place.visible = False

        self._send("next_place", (self._generation, index), show_next)

    def _update_geoms(self, session: Session) -> None:
        data = session.robot.data
        for i, handle in self._geoms:
            pos = data.geom_xpos[i]
            quat = _mat_to_wxyz(data.geom_xmat[i])
            key = f"geom{i}"
            last = self._sent.get(key)
            if (
                last is not None
                and np.max(np.abs(last[0] - pos)) < _POS_EPS_M
                and np.max(np.abs(last[1] - quat)) < _QUAT_EPS
            ):
                continue
            self._sent[key] = (pos.copy(), quat)
            handle.position = pos.copy()
            handle.wxyz = quat

    def _update_active_target(self, session: Session) -> None:
        t = session.target

        def apply(_: str) -> None:
            self._active_line.points = np.array(
                [[t.entry_base_m, t.target_base_m]], dtype=np.float32
            )
            self._active_marker.position = t.target_base_m

        self._send("active_target", t.name, apply)

    def _update_hands(self, session: Session) -> None:
        # The hands' own latest frame: in a two-stage session the latest frame of all may
        # be the marker's, which would hide the hands every other frame.
        gesture = session.channels.get(Source.GESTURE)
        frame = gesture.last_frame if gesture is not None else None
        if frame is self._last_frame:
            return
        self._last_frame = frame
        hands = {h.type: h for h in getattr(frame, "hands", ())}
        for side, handle in self._hands.items():
            hand = hands.get(side)
            if hand is None:
                self._set_attr(f"hand_visible_{side}", handle, "visible", False)
                continue
            bones_m = np.asarray(hand.bones_mm, dtype=np.float32).reshape(20, 2, 3) * 1e-3
            handle.points = bones_m
            self._set_attr(f"hand_visible_{side}", handle, "visible", True)

    # -- GUI --------------------------------------------------------------------------------------

    def _build_gui(self, session: Session) -> None:
        server, player = self._live()
        gui = server.gui

        self._estop = gui.add_button(
            "EMERGENCY STOP", color="red", hint="Halt the robot now (latched)"
        )
        self._estop.on_click(lambda _: player.emergency_stop())
        self._clear = gui.add_button("Clear e-stop", hint="Release the emergency-stop latch")
        self._clear.on_click(lambda _: player.clear_emergency_stop())

        with gui.add_folder("Replay"):
            self._play = gui.add_button("Pause" if player.is_playing else "Play")
            self._play.on_click(self._on_play)
            self._restart = gui.add_button("Restart")
            self._restart.on_click(lambda _: player.restart())
            self._speed_slider = gui.add_slider(
                "Speed", min=SPEED_MIN, max=SPEED_MAX, step=0.1, initial_value=player.speed
            )
            # Clamped: a browser can send any number.
            self._speed_slider.on_update(
                lambda _: player.set_speed(
                    min(SPEED_MAX, max(SPEED_MIN, float(self._speed_slider.value)))
                )
            )
            self._time = gui.add_text("Time", "0.00 s", disabled=True)

        teleop = getattr(session, "teleop", None)
        if teleop is not None:
            self._build_teleop_gui(session, teleop)

        with gui.add_folder("Command"):
            self._engaged = gui.add_text("Engaged command", "—", disabled=True)
            self._building = gui.add_text("Building up", "—", disabled=True)
            self._progress = gui.add_progress_bar(0.0)

        if session.two_stage:
            self._build_handover_gui(session)
        if session.channels:
            self._build_command_scaling_gui(session)

        with gui.add_folder("Navigation"):
            names = list(session.plan.target_names)
            self._target = gui.add_dropdown("Target", names, initial_value=session.target.name)
            self._target.on_update(lambda _: player.set_target(str(self._target.value)))
            self._tip_error = gui.add_text("Tip error", "", disabled=True)
            self._axis_error = gui.add_text("Axis error", "", disabled=True)
            self._status = gui.add_text("Robot status", "", disabled=True)

        if _marker_channel(session) is not None:
            self._build_marker_gui(session)

        with gui.add_folder("Events"):
            self._events = gui.add_markdown("")
        with gui.add_folder("Messages", expand_by_default=False):
            self._messages = gui.add_markdown("")

    def _build_teleop_gui(self, session: Session, teleop: Teleoperation) -> None:
        server, _ = self._live()
        gui = server.gui
        self._teleop_gui = True
        with gui.add_folder("Motion scaling"):
            self._scaling_mode = gui.add_text(
                "Mode", str(session.scaling_mode or "—"), disabled=True
            )
            self._ratio_text = gui.add_text(
                "R(t)", "—", disabled=True, hint="R = β_b + β_r·γ_d − γ_m·P(α) (eq. 11)"
            )
            self._factors: dict[str, Any] = {}
            for attr, label, hint in SCALING_FACTORS:
                self._factors[attr] = gui.add_text(label, "—", disabled=True, hint=hint)
            self._clutch = gui.add_text("Clutch", format_clutch(False, 0), disabled=True)
            self._surgeme = gui.add_text("Surgeme", "—", disabled=True)
            self._task_step = gui.add_text(
                "Task step", format_task_step(teleop.task, teleop.monitor.index), disabled=True
            )
            top = ratio_axis_max(teleop.scaler)
            empty = np.zeros(0, dtype=np.float64)
            self._ratio_plot = gui.add_uplot(
                (empty, empty),
                (
                    viser.uplot.Series(label="t [s]"),
                    viser.uplot.Series(label="R(t)", stroke=RATIO_PLOT_STROKE, width=2),
                ),
                title=f"R(t), last {RATIO_PLOT_WINDOW_S:g} s",
                scales={
                    "x": viser.uplot.Scale(time=False, auto=True),
                    "y": viser.uplot.Scale(range=(0.0, top))
                    if top is not None
                    else viser.uplot.Scale(auto=True),
                },
                legend=viser.uplot.Legend(show=False),
                aspect=1.6,
            )

    def _update_teleop_gui(self, session: Session, teleop: Teleoperation) -> None:
        if not self._teleop_gui:
            return
        _, player = self._live()
        state = teleop.state
        self._set_attr("scaling_mode", self._scaling_mode, "value", str(session.scaling_mode))
        self._set_attr("ratio_text", self._ratio_text, "value", format_ratio(state))
        # Fixed scaling's factors are neutral placeholders, not evidence: not shown.
        shown = state is not None and state.adaptive
        for attr, handle in self._factors.items():
            value = format_factor(getattr(state, attr)) if shown else "—"
            self._set_attr(f"factor_{attr}", handle, "value", value)
        frame = teleop.last_frame
        held = frame is not None and frame.clutch
        self._set_attr(
            "clutch", self._clutch, "value", format_clutch(held, teleop.stats.clutch_count)
        )
        recognizer = getattr(getattr(teleop, "evidence", None), "recognizer", None)
        label = frame.surgeme if frame is not None else None
        self._set_attr("surgeme", self._surgeme, "value", format_surgeme(recognizer, label))
        self._set_attr(
            "task_step",
            self._task_step,
            "value",
            format_task_step(teleop.task, teleop.monitor.index),
        )
        if state is None:  # before the first master sample (and after a restart)
            empty = np.zeros(0, dtype=np.float64)
            self._send(
                "ratio_plot",
                (self._generation, "empty"),
                lambda _: setattr(self._ratio_plot, "data", (empty, empty)),
            )
            return
        # The plot's samples: the ratio as this update finds it, at most
        # `RATIO_PLOT_SAMPLE_HZ` of session time, over the last `RATIO_PLOT_WINDOW_S`.
        t_s = float(state.t_s)
        if not self._ratio_t_s or t_s - self._ratio_t_s[-1] >= 1.0 / RATIO_PLOT_SAMPLE_HZ - 1e-9:
            self._ratio_t_s.append(t_s)
            self._ratio.append(float(state.ratio))
        while self._ratio_t_s and self._ratio_t_s[0] < t_s - RATIO_PLOT_WINDOW_S:
            self._ratio_t_s.popleft()
            self._ratio.popleft()
        # Playing: re-sent on each new step of session time. Paused or at the end: on each
        # new sample, so that the plot then shows them all.
        if session.ended or not player.is_playing:
            when: tuple[Any, ...] = (self._generation, "still", self._ratio_t_s[-1])
        else:
            when = (self._generation, math.floor(t_s * RATIO_PLOT_HZ))
        self._send(
            "ratio_plot",
            when,
            lambda _: setattr(
                self._ratio_plot,
                "data",
                (
                    np.array(self._ratio_t_s, dtype=np.float64),
                    np.array(self._ratio, dtype=np.float64),
                ),
            ),
        )

    def _build_command_scaling_gui(self, session: Session) -> None:
        server, _ = self._live()
        gui = server.gui
        self._command_scaling_gui = True
        with gui.add_folder("Command speed"):
            self._command_scaling = gui.add_dropdown(
                "Adaptive speed",
                COMMAND_SCALING_CHOICES,
                initial_value=str(session.command_scaling_mode or "off"),
                hint="adaptive: the factors of R(t) slow the commands near the targets",
            )
            self._command_scaling.on_update(self._on_command_scaling)
            self._multiplier = gui.add_text(
                "Multiplier",
                format_multiplier(None),
                disabled=True,
                hint="m = R(t) / R_ref, bounded",
            )
            self._command_ratio = gui.add_text("R(t)", "—", disabled=True)
            self._command_factors: dict[str, Any] = {}
            for attr, label, hint in SCALING_FACTORS:
                if attr == "alpha_i":  # one tool: no bimanual operation
                    continue
                self._command_factors[attr] = gui.add_text(label, "—", disabled=True, hint=hint)

    def _on_command_scaling(self, _: Any) -> None:
        _, player = self._live()
        mode = str(self._command_scaling.value)
        if mode not in COMMAND_SCALING_CHOICES:  # a browser can send anything
            return
        with player.lock:
            session = player.session
            # The viewer also sets the dropdown to the session's mode: only a change is
            # the operator's.
            if session.channels and session.command_scaling_mode != mode:
                session.set_command_scaling(mode)
                self._command_scaling_choice = mode

    def _update_command_scaling(self, session: Session) -> None:
        if not self._command_scaling_gui or not session.channels:
            return
        choice = self._command_scaling_choice
        if choice is not None and session.command_scaling_mode != choice:
            # A restart is not a change of mind: the operator's choice stays.
            session.set_command_scaling(choice)
        mode = str(session.command_scaling_mode or "off")
        self._send(
            "command_scaling_mode",
            (self._generation, mode),
            lambda _: setattr(self._command_scaling, "value", mode),
        )
        state = session.command_scaling_state
        self._set_attr("multiplier", self._multiplier, "value", format_multiplier(state))
        ratio = state.ratio if state is not None else None
        self._set_attr("command_ratio", self._command_ratio, "value", format_ratio(ratio))
        for attr, handle in self._command_factors.items():
            value = format_factor(getattr(ratio, attr)) if ratio is not None else "—"
            self._set_attr(f"command_factor_{attr}", handle, "value", value)

    def _build_handover_gui(self, session: Session) -> None:
        server, _ = self._live()
        gui = server.gui
        self._handover_gui = True
        with gui.add_folder("Hand-over"):
            self._handover = gui.add_dropdown(
                "Moves the needle",
                HANDOVER_CHOICES,
                initial_value=session.handover_mode.value,
                hint="auto: the marker near the target, the gestures away from it",
            )
            self._handover.on_update(self._on_handover_mode)
            self._owner = gui.add_text("Owner", "", disabled=True)

    def _on_handover_mode(self, _: Any) -> None:
        _, player = self._live()
        mode = str(self._handover.value)
        if mode not in HANDOVER_CHOICES:  # a browser can send anything
            return
        with player.lock:
            session = player.session
            # The viewer also sets the dropdown to the session's mode (which calls this):
            # only a change is the operator's.
            if session.two_stage and session.handover_mode.value != mode:
                session.set_handover_mode(mode)

    def _update_handover(self, session: Session) -> None:
        if not self._handover_gui or not session.two_stage:
            return
        # Sent when the session's mode changes (a switch, a restart), not whenever the
        # dropdown differs: a choice just made in a browser may not have reached the
        # session yet, and must not be undone.
        mode = session.handover_mode.value
        self._send(
            "handover_mode",
            (self._generation, mode),
            lambda _: setattr(self._handover, "value", mode),
        )
        owner = format_owner(
            session.owner, session.distance_mm(), session.target.name, switch_pending(session)
        )
        self._set_attr("owner", self._owner, "value", owner)

    def _build_marker_gui(self, session: Session) -> None:
        server, _ = self._live()
        gui = server.gui
        self._marker_gui = True
        has_images = marker_view(session.driver).images is not None
        with gui.add_folder("Marker"):
            self._marker_image = gui.add_image(
                np.zeros(
                    (3 * MARKER_IMAGE_MAX_WIDTH_PX // 4, MARKER_IMAGE_MAX_WIDTH_PX, 3), np.uint8
                ),
                label="Camera" if has_images else "Marker (no camera image)",
                format="jpeg",
                jpeg_quality=MARKER_IMAGE_JPEG_QUALITY,
            )
            self._marker_status = gui.add_text("Status byte", "—", disabled=True)
            self._marker_neutral = gui.add_text("Neutral", "", disabled=True)
            self._recapture = gui.add_button(
                "Recapture neutral", hint="Forget the neutral pose; hold the marker still again"
            )
            self._recapture.on_click(self._on_recapture)

    def _on_recapture(self, _: Any) -> None:
        _, player = self._live()
        with player.lock:
            channel = _marker_channel(player.session)
            if channel is not None and isinstance(channel.front, MarkerFrontEnd):
                channel.front.recapture_neutral()

    def _update_marker(self, session: Session) -> None:
        channel = _marker_channel(session)
        if not self._marker_gui or channel is None:
            return
        # The marker's own decoder and frame, whichever input moves the needle.
        decoder = channel.front.decoder
        self._set_attr(
            "marker_status", self._marker_status, "value", format_marker_status(decoder.status)
        )
        self._set_attr("marker_neutral", self._marker_neutral, "value", format_neutral(decoder))

        frame = channel.last_frame
        now = time.monotonic()
        if frame is None or frame is self._image_frame:
            return
        if now - self._image_sent_s < 1.0 / MARKER_IMAGE_HZ:
            return
        view = marker_view(session.driver)
        if view.images is not None:
            # A driver that merges inputs reads each one frame ahead, so the marker
            # driver's image is that of the marker's frame only while that frame is the
            # session's latest of all (always so with the marker alone).
            if frame is not session.last_frame:
                return
            image = view.images.last_image
        else:
            image = marker_canvas(view.camera, frame)
        if image is None:
            return
        self._marker_image.image = marker_overlay(
            image, frame, view.camera, 0.5 * view.marker_length_m
        )
        self._image_frame = frame
        self._image_sent_s = now

    def _on_play(self, _: Any) -> None:
        _, player = self._live()
        player.toggle()

    def _show_error(self, text: str) -> None:
        self._set_attr("status", self._status, "value", f"viewer error: {text}")

    def _update_gui(self, session: Session, state: RobotState) -> None:
        _, player = self._live()
        self._set_attr("play_label", self._play, "label", "Pause" if player.is_playing else "Play")
        ended = " (end)" if session.ended else ""
        self._set_attr("time", self._time, "value", f"{session.t_s:.2f} s{ended}")

        if session.two_stage:  # the owner's machine: say whose
            owner = session.owner.value
            self._set_attr("engaged_label", self._engaged, "label", f"Engaged command ({owner})")
            self._set_attr("building_label", self._building, "label", f"Building up ({owner})")
        engaged = session.engaged
        self._set_attr(
            "engaged", self._engaged, "value", engaged.value if engaged is not None else "—"
        )
        p = session.progress
        self._set_attr(
            "building", self._building, "value", format_progress(p.command, p.count, p.required)
        )
        self._set_attr("progress", self._progress, "value", round(100.0 * p.fraction, 1))

        tip_mm, axis_deg = session.errors(state)
        self._set_attr("tip_error", self._tip_error, "value", f"{tip_mm:.1f} mm")
        self._set_attr("axis_error", self._axis_error, "value", f"{axis_deg:.1f}°")
        # getattr: sessions without `last_stop` show the status alone.
        status = format_status(state, getattr(session, "last_stop", None))
        self._set_attr("status", self._status, "value", status)
        self._set_attr("target", self._target, "value", session.target.name)
        self._set_attr("estop_disabled", self._clear, "disabled", not session.estopped)

        n_events, n_msgs = len(session.stats.events), len(session.stats.messages)
        self._send(
            "events",
            (self._generation, n_events),
            lambda _: setattr(self._events, "content", _format_events(session)),
        )
        self._send(
            "messages",
            (self._generation, n_msgs),
            lambda _: setattr(self._messages, "content", _format_messages(session)),
        )

    # -- one update -------------------------------------------------------------------------------

    def _update(self, session: Session) -> None:
        """Send what changed since the last update (called with the player's lock held)."""
        server, player = self._live()
        with server.atomic():
            if player.generation != self._generation:
                self._generation = player.generation
                self._trail.reset()
                self._left_trail.reset()
                self._ratio_t_s.clear()
                self._ratio.clear()
                self._last_frame = None
                self._image_frame = None
                self._image_sent_s = -np.inf
            self._update_geoms(session)
            self._update_active_target(session)
            # Once per update: each call runs the robot's kinematics and Jacobian.
            state = session.robot_state()
            tip = np.asarray(state.tip_pos_base_m, dtype=np.float64)
            self._trail.add(server.scene, tip)
            self._send(
                "tip", tuple(np.round(tip, 6)), lambda _: setattr(self._tip, "position", tip)
            )
            self._update_hands(session)
            teleop = getattr(session, "teleop", None)
            if teleop is not None:
                self._update_teleop_scene(teleop)
                self._update_teleop_gui(session, teleop)
            self._update_gui(session, state)
            self._update_handover(session)
            self._update_command_scaling(session)
            self._update_marker(session)


def _marker_channel(session: Session) -> Channel | None:
    """The session's marker input (one of two in a two-stage session), if it has one."""
    return session.channels.get(Source.MARKER)


def _check_bindable(host: str, port: int) -> None:
    """Raise `ConsoleError` if a server could not listen on `host`:`port`.

    viser retries the next port on any OSError and, when every try fails (an address
    that is not this machine's), never returns; so the address is tried here first.
    A port in use is fine: viser moves on to the next one.
    """
    where = f"{host}:{port}"
    try:
        infos = socket.getaddrinfo(
            host or None, port, type=socket.SOCK_STREAM, flags=socket.AI_PASSIVE
        )
    except OSError as e:  # socket.gaierror: a name that does not resolve
        raise ConsoleError(f"cannot serve on {where}: {e.strerror or e}") from e
    for family, kind, proto, _, addr in infos:
        try:
            with socket.socket(family, kind, proto) as s:
                # As asyncio's create_server does, so that the same ports pass.
                s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
                if family == socket.AF_INET6:
                    s.setsockopt(socket.IPPROTO_IPV6, socket.IPV6_V6ONLY, 1)
                s.bind(addr)
        except OSError as e:
            if e.errno != errno.EADDRINUSE:
                raise ConsoleError(f"cannot serve on {where}: {e.strerror or e}") from e


def _bind_server(host: str, port: int) -> viser.ViserServer:
    """A started viser server on `host` (`port`, or the next free one)."""
    _check_bindable(host, port)
    try:
        return viser.ViserServer(host=host, port=port, verbose=False)
    except OSError as e:  # should the address go away between the check and the bind
        raise ConsoleError(f"cannot serve on {host}:{port}: {e.strerror or e}") from e


def serve(
    session_factory: SessionFactory,
    host: str = "127.0.0.1",
    port: int = 8080,
    speed: float = 1.0,
    paused: bool = False,
) -> int:
    """Serve the viewer until Ctrl-C.

    Prints ``contactless: viewer at http://HOST:PORT`` with the port actually bound.

    Returns:
        0, the process exit status.

    Raises:
        ConsoleError: if the speed is out of range or the server cannot bind.
    """
    viewer = Viewer(session_factory, host=host, port=port, speed=speed, paused=paused).start()
    try:
        print(f"contactless: viewer at {viewer.url}", flush=True)
        while True:
            time.sleep(0.5)
    except KeyboardInterrupt:
        pass
    finally:
        viewer.stop()
    return 0
