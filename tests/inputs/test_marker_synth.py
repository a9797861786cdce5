"""Synthetic marker sessions: script motion, determinism, and files that read back."""

from __future__ import annotations

import json
import math

import cv2
import numpy as np
import pytest

from inputs.errors import InputError
from inputs.frames import MarkerFrame
from inputs.marker.camera import load_camera
from inputs.marker.driver import MarkerDriver, MarkerSourceConfig
from inputs.marker.synth import (
    ALL_COMMAND_MOVES,
    MarkerPose,
    MarkerScript,
    MarkerSynthConfig,
    all_commands_script,
    minimum_jerk,
    neutral_rvec,
    read_truth,
    session_paths,
    synthesize_markers,
    write_marker_session,
)

# Small and quick: 0.5 s of a marker turning and sliding, 16 frames.
SMALL = MarkerSynthConfig(width=160, height=120, hfov_deg=40.0, seed=5)


def rot(rvec) -> np.ndarray:
    return cv2.Rodrigues(np.asarray(rvec, dtype=np.float64).reshape(3, 1))[0]


def short_script() -> MarkerScript:
    rv = neutral_rvec()
    turned = cv2.Rodrigues(rot(rv) @ rot([0.0, 0.0, math.radians(30)]))[0].reshape(3)
    return MarkerScript.from_segments(
        rv, (0.0, 0.0, 0.4), [(0.25, turned, (0.01, 0.0, 0.4)), (0.25, turned, (0.01, 0.0, 0.4))]
    )


def test_minimum_jerk_profile():
    assert minimum_jerk(0.0) == 0.0 and minimum_jerk(1.0) == 1.0
    assert minimum_jerk(0.5) == pytest.approx(0.5)
    assert minimum_jerk(-1.0) == 0.0 and minimum_jerk(2.0) == 1.0
    u = np.linspace(0.0, 1.0, 101)
    s = np.array([minimum_jerk(x) for x in u])
    assert np.all(np.diff(s) >= 0.0)
    # Zero velocity at both ends: the first and last steps are tiny.
    assert s[1] < 1e-4 and 1.0 - s[-2] < 1e-4


def test_script_passes_through_its_keyframes_and_turns_about_one_marker_axis():
    script = short_script()
    for k in script.keyframes:
        rvec, tvec = script.pose_at(k.t_s)
        np.testing.assert_allclose(rot(rvec), rot(k.rvec), atol=1e-12)
        np.testing.assert_allclose(tvec, k.tvec_m, atol=1e-12)
    r0 = rot(script.keyframes[0].rvec)
    for t_s in (0.05, 0.125, 0.2):
        rvec, tvec = script.pose_at(t_s)
        step = cv2.Rodrigues(r0.T @ rot(rvec))[0].reshape(3)
        s = minimum_jerk(t_s / 0.25)
        np.testing.assert_allclose(step, [0.0, 0.0, s * math.radians(30)], atol=1e-9)
        np.testing.assert_allclose(tvec, [0.01 * s, 0.0, 0.4], atol=1e-12)
    assert script.duration_s == pytest.approx(0.5)
    np.testing.assert_allclose(script.pose_at(9.0)[1], script.keyframes[-1].tvec_m)


def test_all_commands_script_holds_each_of_the_twelve_moves():
    script = all_commands_script()
    assert script.name == "all-commands"
    kfs = script.keyframes
    assert len(kfs) == 2 + 4 * len(ALL_COMMAND_MOVES) and len(ALL_COMMAND_MOVES) == 12
    assert kfs[1].t_s == pytest.approx(1.5)
    neutral = kfs[0]
    assert neutral.tvec_m == (0.0, 0.0, 0.45)
    # Facing the camera (marker z toward it) with a slight tilt.
    normal = rot(neutral.rvec)[:, 2]
    assert 5.0 < math.degrees(math.acos(-normal[2])) < 25.0
    for j, (_, kind, axis, sign) in enumerate(ALL_COMMAND_MOVES):
        target = kfs[2 + 4 * j]
        assert kfs[3 + 4 * j][1:] == target[1:]  # held
        assert kfs[4 + 4 * j][1:] == neutral[1:]  # and back
        d = np.subtract(target.tvec_m, neutral.tvec_m)
        turn = cv2.Rodrigues(rot(neutral.rvec).T @ rot(target.rvec))[0].reshape(3)
        expected_d, expected_turn = np.zeros(3), np.zeros(3)
        (expected_d if kind == "move" else expected_turn)[axis] = sign * (
            0.03 if kind == "move" else math.radians(30)
        )
        np.testing.assert_allclose(d, expected_d, atol=1e-12)
        np.testing.assert_allclose(turn, expected_turn, atol=1e-9)


@pytest.mark.parametrize(
    "kwargs, field",
    [
        ({"rate_hz": 0.0}, "rate_hz"),
        ({"width": 10}, "width"),
        ({"hfov_deg": 180.0}, "hfov_deg"),
        ({"noise_sigma": -1.0}, "noise_sigma"),
        ({"lost_frame_probability": 1.5}, "lost_frame_probability"),
        ({"marker_id": 50}, "marker_id"),
        ({"tremor_band_hz": (12.0, 8.0)}, "tremor_band_hz"),
        ({"lighting_drift": 1.0}, "lighting_drift"),
    ],
)
def test_config_is_checked_naming_the_field(kwargs, field):
    with pytest.raises(InputError) as e:
        MarkerSynthConfig(**kwargs)
    assert e.value.field == field


def test_script_is_checked():
    with pytest.raises(InputError, match="times must increase"):
        MarkerScript((MarkerPose(0.0, (0, 0, 0), (0, 0, 1)), MarkerPose(0.0, (0, 0, 0), (0, 0, 1))))
    with pytest.raises(InputError, match="in front of the camera"):
        MarkerScript((MarkerPose(0.0, (0, 0, 0), (0, 0, -1)),))
    with pytest.raises(InputError) as e:
        MarkerScript.from_segments((0, 0, 0), (0, 0, 1), [(0.0, (0, 0, 0), (0, 0, 1))])
    assert e.value.field == "segments[0]"


def test_same_seed_same_frames_other_seed_other_frames():
    a = list(synthesize_markers(short_script(), SMALL))
    b = list(synthesize_markers(short_script(), SMALL))
    c = list(synthesize_markers(short_script(), MarkerSynthConfig(**{**SMALL.__dict__, "seed": 6})))
    assert len(a) == SMALL.frame_count(short_script()) == 16
    for fa, fb in zip(a, b, strict=True):
        assert (fa.frame_index, fa.t_s, fa.visible) == (fb.frame_index, fb.t_s, fb.visible)
        assert np.array_equal(fa.image, fb.image)
        assert np.array_equal(fa.rvec, fb.rvec) and np.array_equal(fa.tvec_m, fb.tvec_m)
    assert not np.array_equal(a[3].image, c[3].image)
    assert not np.array_equal(a[3].tvec_m, c[3].tvec_m)
    # Tremor is small: within a millimetre of the script.
    for f in a:
        assert np.linalg.norm(f.tvec_m - short_script().pose_at(f.t_s)[1]) < 1e-3


def test_lost_frames_show_the_background_alone():
    cfg = MarkerSynthConfig(
        width=160, height=120, noise_sigma=0.0, lighting_drift=0.0, lost_frame_probability=0.5
    )
    frames = list(synthesize_markers(short_script(), cfg))
    lost = [f for f in frames if not f.visible]
    seen = [f for f in frames if f.visible]
    assert lost and seen
    assert all(np.array_equal(f.image, lost[0].image) for f in lost)
    assert not np.array_equal(seen[0].image, lost[0].image)


def test_video_reads_back_through_the_driver_frame_for_frame(tmp_path):
    out = tmp_path / "take.mkv"
    written = write_marker_session(out, short_script(), SMALL, header_extra={"note": "x"})
    assert (written.images, written.camera, written.truth) == session_paths(out)
    assert written.codec == "FFV1" and written.frames == 16 and written.bytes > 0
    assert load_camera(written.camera) == SMALL.camera()
    header, rows = read_truth(written.truth)
    assert header["frames"] == 16 and header["codec"] == "FFV1" and header["note"] == "x"
    assert header["camera"] == "take_camera.yaml" and header["config"]["seed"] == 5
    assert [r["frame_index"] for r in rows] == list(range(16))
    expected = list(synthesize_markers(short_script(), SMALL))
    for r, f in zip(rows, expected, strict=True):
        assert r["t_s"] == f.t_s and r["rvec"] == list(f.rvec) and r["visible"]

    driver = MarkerDriver(MarkerSourceConfig(str(out), camera_path=written.camera))
    with driver:
        frames = list(driver.frames())
    assert [f.frame_id for f in frames] == [r["frame_index"] for r in rows]
    assert [f.timestamp_us for f in frames] == [round(r["t_s"] * 1e6) for r in rows]
    assert all(isinstance(f, MarkerFrame) and f.marker(0) is not None for f in frames)
    # Lossless: the video holds exactly the rendered images.
    cap = cv2.VideoCapture(str(out))
    for f in expected:
        ok, img = cap.read()
        assert ok and np.array_equal(img, f.image)
    cap.release()
    # The measured pose is near the truth.
    first = frames[0]
    assert isinstance(first, MarkerFrame)
    obs = first.marker(0)
    assert obs is not None
    np.testing.assert_allclose(obs.tvec_m, rows[0]["tvec_m"], atol=0.01)


def test_mjpg_video_and_png_folder_read_back_with_the_same_times(tmp_path):
    for out, codec in ((tmp_path / "take.avi", "MJPG"), (tmp_path / "frames", "png")):
        written = write_marker_session(out, short_script(), SMALL)
        assert written.codec == codec
        _, rows = read_truth(written.truth)
        with MarkerDriver(MarkerSourceConfig(str(out), camera_path=written.camera)) as driver:
            frames = list(driver.frames())
        assert [f.timestamp_us for f in frames] == [round(r["t_s"] * 1e6) for r in rows]
        assert all(isinstance(f, MarkerFrame) and f.marker(0) is not None for f in frames)
    first = cv2.imread(str(tmp_path / "frames" / "000000.png"))
    assert np.array_equal(first, next(synthesize_markers(short_script(), SMALL)).image)
    assert session_paths(tmp_path / "frames")[1] == tmp_path / "frames_camera.yaml"


def test_bad_outputs_are_input_errors_naming_them(tmp_path):
    with pytest.raises(InputError, match="unknown suffix '.mp4'"):
        write_marker_session(tmp_path / "take.mp4", short_script(), SMALL)
    with pytest.raises(InputError, match="does not exist"):
        write_marker_session(tmp_path / "nope" / "take.mkv", short_script(), SMALL)
    folder = tmp_path / "full"
    folder.mkdir()
    (folder / "old.png").write_bytes(b"")
    with pytest.raises(InputError, match="already holds images"):
        write_marker_session(folder, short_script(), SMALL)
    bad = tmp_path / "bad_truth.jsonl"
    bad.write_text(json.dumps({"format": "other"}) + "\n")
    with pytest.raises(InputError, match="not a contactless-marker-truth"):
        read_truth(bad)
