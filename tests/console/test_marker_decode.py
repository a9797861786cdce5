"""The marker decoder: status byte, neutral capture, debounce, and `contactless decode --input marker`."""

from __future__ import annotations

import json
import math

import cv2
import numpy as np
import pytest

from console.cli import main
from console.commands import EventKind, FineCommand, Reason, Source
from console.decode.marker import (
    MarkerConfig,
    MarkerDecoder,
    command_of,
    load_marker_config,
    status_byte,
)
from console.frontend import MarkerFrontEnd
from inputs.frames import MarkerFrame, MarkerObservation, RejectedFrame
from inputs.marker.camera import CameraModel, save_camera
from inputs.marker.render import RenderConfig, render_marker
from sim.errors import ConfigError

T_THR_M = 0.020
R_THR_RAD = math.radians(20.0)
# A marker facing the camera: its +z (out of the print) toward the camera, +y up.
FACING = np.array([math.pi, 0.0, 0.0])
T0_M = np.array([0.0, 0.0, 0.4])
ZERO = np.zeros(3)


def rot(axis: int, angle_rad: float) -> np.ndarray:
    """Rotation matrix of `angle_rad` about unit axis `axis` (0 = x, 1 = y, 2 = z)."""
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    r = np.eye(3)
    r[i, i], r[i, j], r[j, i], r[j, j] = c, -s, s, c
    return r


def rvec_of(r: np.ndarray) -> np.ndarray:
    return cv2.Rodrigues(r)[0].reshape(3)


# --- status byte ----------------------------------------------------------------------

# (displacement in the camera frame [m], (axis, angle [rad]) about the neutral marker's
# own axis, expected S = (x, y, z, pitch, roll, yaw), command)
SINGLE_MOVES = [
    ((0.025, 0, 0), None, (1, 0, 0, 0, 0, 0), FineCommand.X_POS),
    ((-0.025, 0, 0), None, (-1, 0, 0, 0, 0, 0), FineCommand.X_NEG),
    ((0, 0.025, 0), None, (0, 1, 0, 0, 0, 0), FineCommand.Y_POS),
    ((0, -0.025, 0), None, (0, -1, 0, 0, 0, 0), FineCommand.Y_NEG),
    ((0, 0, 0.025), None, (0, 0, 1, 0, 0, 0), FineCommand.Z_POS),
    ((0, 0, -0.025), None, (0, 0, -1, 0, 0, 0), FineCommand.Z_NEG),
    ((0, 0, 0), (0, math.radians(25)), (0, 0, 0, 1, 0, 0), FineCommand.PITCH_POS),
    ((0, 0, 0), (0, math.radians(-25)), (0, 0, 0, -1, 0, 0), FineCommand.PITCH_NEG),
    ((0, 0, 0), (2, math.radians(25)), (0, 0, 0, 0, 1, 0), FineCommand.ROLL_POS),
    ((0, 0, 0), (2, math.radians(-25)), (0, 0, 0, 0, -1, 0), FineCommand.ROLL_NEG),
    ((0, 0, 0), (1, math.radians(25)), (0, 0, 0, 0, 0, 1), FineCommand.YAW_POS),
    ((0, 0, 0), (1, math.radians(-25)), (0, 0, 0, 0, 0, -1), FineCommand.YAW_NEG),
]


@pytest.mark.parametrize("d_m, turn, expected, command", SINGLE_MOVES)
@pytest.mark.parametrize("neutral_rvec", [ZERO, FACING], ids=["identity", "facing"])
def test_status_byte_of_each_single_axis_move(neutral_rvec, d_m, turn, expected, command):
    r_n = cv2.Rodrigues(neutral_rvec)[0]
    # A turn about the marker's own axis composes on the right: R = R_n R_axis.
    r = r_n if turn is None else r_n @ rot(*turn)
    s = status_byte(neutral_rvec, T0_M, rvec_of(r), T0_M + np.array(d_m), T_THR_M, R_THR_RAD)
    assert s == expected
    assert command_of(s) == command


def test_status_byte_hand_worked_pitch_of_a_facing_marker():
    # Rx(pi) Rx(25 deg) = Rx(205 deg), whose rotation vector is -(155 deg) about x.
    rvec = np.array([-math.radians(155.0), 0.0, 0.0])
    assert status_byte(FACING, T0_M, rvec, T0_M, T_THR_M, R_THR_RAD) == (0, 0, 0, 1, 0, 0)


def test_roll_is_about_the_marker_normal_not_the_camera_axis():
    # A facing marker's normal is the camera's -z: rolling it is a turn about camera z.
    r = rot(2, math.radians(-25)) @ cv2.Rodrigues(FACING)[0]
    assert status_byte(FACING, T0_M, rvec_of(r), T0_M, T_THR_M, R_THR_RAD) == (0, 0, 0, 0, 1, 0)


@pytest.mark.parametrize(
    "dx_m, expected", [(0.0199, 0), (0.0200, 1), (0.0201, 1), (-0.0199, 0), (-0.0201, -1)]
)
def test_translation_threshold_just_below_and_above(dx_m, expected):
    s = status_byte(ZERO, T0_M, ZERO, T0_M + [dx_m, 0, 0], T_THR_M, R_THR_RAD)
    assert s == (expected, 0, 0, 0, 0, 0)


@pytest.mark.parametrize("deg, expected", [(19.9, 0), (20.1, 1), (-19.9, 0), (-20.1, -1)])
def test_rotation_threshold_just_below_and_above(deg, expected):
    s = status_byte(ZERO, T0_M, [math.radians(deg), 0, 0], T0_M, T_THR_M, R_THR_RAD)
    assert s == (0, 0, 0, expected, 0, 0)


def test_two_axes_at_once_is_ambiguous_and_no_command():
    s = status_byte(ZERO, T0_M, [0, 0, math.radians(25)], T0_M + [0.025, 0, 0], T_THR_M, R_THR_RAD)
    assert s == (1, 0, 0, 0, 1, 0)
    assert command_of(s) is None
    assert command_of((0, 0, 0, 0, 0, 0)) is None


# --- the decoder ----------------------------------------------------------------------


def obs(tvec_m=T0_M, rvec=FACING, marker_id: int = 3, ambiguous: bool = False) -> MarkerObservation:
    return MarkerObservation(
        id=marker_id,
        corners_px=np.zeros((4, 2)),
        rvec=np.asarray(rvec, dtype=np.float64),
        tvec_m=np.asarray(tvec_m, dtype=np.float64),
        reprojection_error_px=0.1,
        rvec_alt=np.asarray(rvec, dtype=np.float64),
        tvec_alt_m=np.asarray(tvec_m, dtype=np.float64),
        reprojection_error_alt_px=0.1,
        ambiguous=ambiguous,
    )


class Frames:
    """Marker frames at 30 Hz with consecutive ids."""

    def __init__(self) -> None:
        self.i = 0

    def __call__(self, *markers: MarkerObservation) -> MarkerFrame:
        f = MarkerFrame(
            self.i, round(self.i * 1e6 / 30), tuple(sorted(markers, key=lambda m: m.id))
        )
        self.i += 1
        return f


MOVED_X = T0_M + [0.030, 0, 0]


def test_shipped_config_has_the_documented_defaults():
    c = load_marker_config()
    assert c.marker_id is None
    assert (c.translation_threshold_mm, c.rotation_threshold_deg) == (20.0, 20.0)
    assert (c.still_frames, c.still_translation_mm, c.still_rotation_deg) == (15, 3.0, 3.0)


@pytest.mark.parametrize(
    "text, field",
    [
        (
            "translation_threshold_mm: -1\nrotation_threshold_deg: 20\nneutral: {still_frames: 1, still_translation_mm: 1, still_rotation_deg: 1}\n",
            "translation_threshold_mm",
        ),
        (
            "translation_threshold_mm: 20\nrotation_threshold_deg: 20\nneutral: {still_frames: 0, still_translation_mm: 1, still_rotation_deg: 1}\n",
            "neutral.still_frames",
        ),
        ("translation_threshold_mm: 20\nrotation_threshold_deg: 20\nthreshold: 3\n", "threshold"),
    ],
)
def test_bad_config_names_file_line_field(tmp_path, text, field):
    p = tmp_path / "marker.yaml"
    p.write_text(text)
    with pytest.raises(ConfigError) as e:
        load_marker_config(p)
    msg = str(e.value)
    assert str(p) in msg and field in msg and ":" + str(e.value.line) in msg


def test_neutral_is_captured_after_the_still_frames_and_recaptured_on_request():
    dec = MarkerDecoder(MarkerConfig(still_frames=15))
    f = Frames()
    for _ in range(14):
        assert dec.decode(f(obs())).reason == Reason.NEUTRAL
    assert not dec.has_neutral and dec.still_count == 14
    c = dec.decode(f(obs()))  # the 15th still frame captures, and is itself neutral
    assert dec.has_neutral and c.reason == Reason.NO_MATCH and c.status == (0,) * 6
    assert dec.decode(f(obs(MOVED_X))).command == FineCommand.X_POS

    dec.recapture_neutral()
    assert not dec.has_neutral
    for _ in range(14):
        assert dec.decode(f(obs(MOVED_X))).reason == Reason.NEUTRAL
    assert dec.decode(f(obs(MOVED_X))).reason == Reason.NO_MATCH  # new neutral: here
    assert dec.neutral is not None and np.allclose(dec.neutral.tvec_m, MOVED_X)
    assert dec.decode(f(obs(T0_M))).command == FineCommand.X_NEG


def test_a_moving_marker_does_not_capture_a_neutral():
    dec = MarkerDecoder(MarkerConfig(still_frames=5, still_translation_mm=3.0))
    f = Frames()
    for i in range(20):  # 2 mm per frame: still frame to frame, not over the run
        dec.decode(f(obs(T0_M + [0.002 * i, 0, 0])))
    assert not dec.has_neutral
    # A loss restarts the count.
    for _ in range(4):
        dec.decode(f(obs()))
    dec.decode(f())
    for _ in range(4):
        dec.decode(f(obs()))
    assert not dec.has_neutral
    dec.decode(f(obs()))
    assert dec.has_neutral


def test_an_ambiguous_observation_matches_nothing_and_is_not_still():
    dec = MarkerDecoder(MarkerConfig(still_frames=3))
    f = Frames()
    for _ in range(2):
        dec.decode(f(obs()))
    assert dec.decode(f(obs(ambiguous=True))).reason == Reason.AMBIGUOUS
    assert not dec.has_neutral and dec.still_count == 0
    for _ in range(3):
        dec.decode(f(obs()))
    assert dec.has_neutral
    # A flipped pose far from neutral: no command even though it would read as x+.
    c = dec.decode(f(obs(MOVED_X, ambiguous=True)))
    assert c.command is None and c.reason == Reason.AMBIGUOUS and dec.status is None


def test_followed_marker_is_the_lowest_id_then_locked_to_the_neutral_one():
    dec = MarkerDecoder(MarkerConfig(still_frames=2))
    f = Frames()
    dec.decode(f(obs(marker_id=7), obs(marker_id=4)))
    dec.decode(f(obs(marker_id=7), obs(marker_id=4)))
    assert dec.neutral is not None and dec.neutral.marker_id == 4
    # Marker 1 comes into view: still following 4.
    assert dec.decode(f(obs(marker_id=1, tvec_m=MOVED_X), obs(marker_id=4))).marker_id == 4
    assert dec.decode(f(obs(marker_id=7))).reason == Reason.MARKER_LOST

    fixed = MarkerDecoder(MarkerConfig(marker_id=7, still_frames=1))
    c = fixed.decode(Frames()(obs(marker_id=7), obs(marker_id=4)))
    assert c.marker_id == 7
    assert fixed.decode(Frames()(obs(marker_id=4))).reason == Reason.MARKER_LOST


def test_two_flags_at_once_is_reason_ambiguous():
    dec = MarkerDecoder(MarkerConfig(still_frames=1))
    f = Frames()
    dec.decode(f(obs()))
    c = dec.decode(f(obs(T0_M + [0.03, 0.03, 0])))
    assert c.command is None and c.reason == Reason.AMBIGUOUS and c.status == (1, 1, 0, 0, 0, 0)
    rejected = RejectedFrame("x.png", 0, None, "cannot read image")
    assert dec.decode(rejected).reason == Reason.REJECTED


# --- debounce -------------------------------------------------------------------------


def engaged_front() -> tuple[MarkerFrontEnd, Frames]:
    """A front end with a neutral, and x+ engaged on the 30th moved frame."""
    front = MarkerFrontEnd(MarkerConfig(still_frames=15), required_frames=30, timeout_s=0.25)
    f = Frames()
    for _ in range(15):
        front.clock(fr := f(obs()))
        assert front.feed(fr)[1] == []
    for i in range(29):
        front.clock(fr := f(obs(MOVED_X)))
        assert front.feed(fr)[1] == [], f"engaged early, on moved frame {i + 1}"
    front.clock(fr := f(obs(MOVED_X)))
    cand, events = front.feed(fr)
    assert cand.command == FineCommand.X_POS
    assert [(e.kind, e.command, e.source, e.frame_id) for e in events] == [
        (EventKind.ENGAGE, FineCommand.X_POS, Source.MARKER, fr.frame_id)
    ]
    return front, f


def test_29_frames_do_not_engage_the_30th_does_and_the_first_mismatch_releases():
    front, f = engaged_front()
    front.clock(fr := f(obs(MOVED_X)))
    assert front.feed(fr)[1] == []  # still held: nothing new
    front.clock(fr := f(obs()))
    (ev,) = front.feed(fr)[1]
    assert (ev.kind, ev.command, ev.reason) == (
        EventKind.RELEASE,
        FineCommand.X_POS,
        Reason.NO_MATCH,
    )
    assert ev.to_json()["source"] == "marker" and ev.to_json()["command"] == "x+"


@pytest.mark.parametrize(
    "frame_of, reason",
    [
        (lambda f: f(), Reason.MARKER_LOST),
        (lambda f: f(obs(marker_id=9)), Reason.MARKER_LOST),
        (lambda f: f(obs(MOVED_X, ambiguous=True)), Reason.AMBIGUOUS),
        (lambda f: f(obs(T0_M + [0.03, 0.03, 0])), Reason.AMBIGUOUS),
    ],
)
def test_marker_loss_and_ambiguity_release(frame_of, reason):
    front, f = engaged_front()
    front.clock(fr := frame_of(f))
    (ev,) = front.feed(fr)[1]
    assert (ev.kind, ev.reason) == (EventKind.RELEASE, reason)


def test_timeout_estop_and_recapture_release():
    front, f = engaged_front()
    deadline = front.timeout_before(front.t_s + 1.0)
    assert deadline is not None
    (ev,) = front.release_on_timeout(front.t_s + 1.0)
    assert ev.reason == Reason.TIMEOUT

    front, f = engaged_front()
    (ev,) = front.machine.emergency_stop(front.t_s)
    assert ev.reason == Reason.ESTOP

    front, f = engaged_front()
    front.recapture_neutral()
    front.clock(fr := f(obs(MOVED_X)))
    (ev,) = front.feed(fr)[1]
    assert ev.reason == Reason.NEUTRAL


# --- end to end through the CLI -------------------------------------------------------

CAMERA = CameraModel.synthetic(640, 480, 60.0)
LENGTH_M = 0.05


@pytest.fixture(scope="module")
def marker_folder(tmp_path_factory):
    """20 frames held still, 40 moved 30 mm along camera x, 5 back: rendered PNGs."""
    root = tmp_path_factory.mktemp("marker")
    cfg = RenderConfig(background="plain", noise_sigma=0.0)
    still = render_marker(CAMERA, 3, LENGTH_M, FACING, T0_M, cfg)
    moved = render_marker(CAMERA, 3, LENGTH_M, FACING, MOVED_X, cfg)
    folder = root / "frames"
    folder.mkdir()
    for i, img in enumerate([still] * 20 + [moved] * 40 + [still] * 5):
        cv2.imwrite(str(folder / f"frame_{i:04d}.png"), img)
    calib = save_camera(root / "camera.yaml", CAMERA)
    return folder, calib


def run(capsys, *argv) -> tuple[int, str, str]:
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def test_decode_marker_folder_prints_x_plus_engage_then_release(capsys, marker_folder):
    folder, calib = marker_folder
    code, out, err = run(
        capsys, "decode", folder, "--input", "marker", "--camera", calib,
        "--marker-length-mm", 50, "--json",
    )  # fmt: skip
    assert code == 0, err
    events = [json.loads(line) for line in out.splitlines()]
    # Neutral on frame 14; moved from frame 20, so the 30th moved frame is 49.
    assert events == [
        {"frame_id": 49, "t": round(49 / 30, 6), "event": "engage", "command": "x+", "source": "marker"},
        {"frame_id": 60, "t": round(60 / 30, 6), "event": "release", "command": "x+", "source": "marker"},
    ]  # fmt: skip


def test_decode_marker_spec_form_gives_the_same_events(capsys, marker_folder):
    folder, calib = marker_folder
    _, out_a, _ = run(capsys, "decode", folder, "--input", "marker", "--camera", calib, "--json")
    code, out_b, err = run(
        capsys, "decode", "--input", f"marker:{folder},camera={calib},length_m=0.05", "--json"
    )
    assert code == 0, err
    assert out_a == out_b and out_a


def test_missing_calibration_file_is_exit_2_naming_it(capsys, marker_folder, tmp_path):
    folder, _ = marker_folder
    missing = tmp_path / "nope" / "camera.yaml"
    code, out, err = run(capsys, "decode", folder, "--input", "marker", "--camera", missing)
    assert code == 2 and str(missing) in err and "Traceback" not in err and out == ""


def test_marker_input_without_camera_or_source_is_exit_2(capsys, marker_folder):
    folder, calib = marker_folder
    code, _, err = run(capsys, "decode", folder, "--input", "marker")
    assert code == 2 and "--camera" in err
    code, _, err = run(capsys, "decode", "--input", "marker", "--camera", calib)
    assert code == 2 and "source" in err


def test_bad_marker_config_is_exit_2_naming_it(capsys, marker_folder, tmp_path):
    folder, calib = marker_folder
    bad = tmp_path / "marker.yaml"
    bad.write_text("translation_threshold_mm: 20\nrotation_threshold_deg: nope\nneutral: {}\n")
    code, _, err = run(
        capsys, "decode", folder, "--input", "marker", "--camera", calib, "--marker-config", bad
    )
    assert code == 2 and str(bad) in err and "rotation_threshold_deg" in err


def test_marker_options_without_marker_input_are_exit_2(capsys, all_commands_session, tmp_path):
    code, _, err = run(capsys, "decode", all_commands_session, "--camera", tmp_path / "c.yaml")
    assert code == 2 and "--input marker" in err
