"""The "marker" driver: image folders, videos, cameras, calibration; its registration."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

import inputs
from inputs.errors import InputError
from inputs.frames import MarkerFrame, RejectedFrame
from inputs.marker.camera import save_camera
from inputs.marker.driver import MarkerDriver, MarkerSourceConfig
from inputs.marker.pose import rotation_angle_deg
from inputs.marker.render import RenderConfig, render_marker
from tests.inputs.test_marker_pose import CAMERA, MARKER_LENGTH_M, marker_pose

TILT_DEG = 25.0


def _image(k: int) -> np.ndarray:
    rv, tv = marker_pose(0.4, TILT_DEG, (0, 1, 0), spin_deg=2.0 * k)
    return render_marker(CAMERA, 3, MARKER_LENGTH_M, rv, tv, RenderConfig(seed=k, noise_sigma=1.0))


@pytest.fixture
def calib(tmp_path: Path) -> Path:
    return save_camera(tmp_path / "camera.yaml", CAMERA)


@pytest.fixture
def folder(tmp_path: Path) -> Path:
    d = tmp_path / "images"
    d.mkdir()
    for k in range(3):
        cv2.imwrite(str(d / f"f{k:03d}.png"), _image(k))
    (d / "f001b.jpg").write_bytes(b"this is not a jpeg")  # sorts between f001 and f002
    (d / "notes.txt").write_text("ignored")
    return d


def test_folder_gives_frames_in_name_order_and_rejects_an_unreadable_image(folder, calib):
    cfg = MarkerSourceConfig(str(folder), camera_path=calib, marker_length_m=MARKER_LENGTH_M)
    with MarkerDriver(cfg) as d:
        frames = list(d.frames())
    assert [type(f) for f in frames] == [MarkerFrame, MarkerFrame, RejectedFrame, MarkerFrame]
    bad = frames[2]
    assert isinstance(bad, RejectedFrame)
    assert bad.path.endswith("f001b.jpg") and "f001b.jpg" in bad.message
    assert bad.timestamp_us == frames[1].timestamp_us  # the last good time
    good = [f for f in frames if isinstance(f, MarkerFrame)]
    assert [f.timestamp_us for f in good] == [0, 33_333, 100_000]  # index / 30 Hz
    assert [f.frame_id for f in good] == [0, 1, 3]
    for k, f in zip((0, 1, 2), good, strict=True):
        (m,) = f.markers
        assert m.id == 3 and m.corners_px.shape == (4, 2) and not m.ambiguous
        rv, tv = marker_pose(0.4, TILT_DEG, (0, 1, 0), spin_deg=2.0 * k)
        assert np.linalg.norm(m.tvec_m - tv) < 0.005
        assert rotation_angle_deg(m.rvec, rv) < 3.0
        assert m.reprojection_error_px <= m.reprojection_error_alt_px
        assert (f.image_width_px, f.image_height_px) == (640, 480)


def test_marker_id_filter_and_folder_rate(folder, calib):
    cfg = MarkerSourceConfig(str(folder), camera_path=calib, marker_id=5, folder_rate_hz=10.0)
    frames = [f for f in MarkerDriver(cfg).frames() if isinstance(f, MarkerFrame)]
    assert all(f.markers == () for f in frames)
    assert [f.timestamp_us for f in frames] == [0, 100_000, 300_000]


def test_video_timestamps_come_from_its_frame_rate(tmp_path, calib):
    path = tmp_path / "clip.avi"
    w = cv2.VideoWriter(str(path), cv2.VideoWriter.fourcc(*"MJPG"), 25.0, (640, 480))
    if not w.isOpened():
        pytest.skip("this OpenCV build cannot write MJPG video")
    for k in range(3):
        w.write(_image(k))
    w.release()
    frames = list(MarkerDriver(MarkerSourceConfig(str(path), camera_path=calib)).frames())
    assert [f.timestamp_us for f in frames] == [0, 40_000, 80_000]
    assert all(isinstance(f, MarkerFrame) and [m.id for m in f.markers] == [3] for f in frames)


def test_an_unreadable_video_is_an_input_error_naming_it(tmp_path, calib):
    path = tmp_path / "broken.mp4"
    path.write_bytes(b"not a video at all" * 20)
    d = MarkerDriver(MarkerSourceConfig(str(path), camera_path=calib))
    with pytest.raises(InputError, match="broken.mp4") as e:
        d.open()
    assert "cannot" in str(e.value)


def test_a_missing_source_is_an_input_error(tmp_path, calib):
    with pytest.raises(InputError, match="nothere.mp4"):
        MarkerDriver(MarkerSourceConfig(str(tmp_path / "nothere.mp4"), camera_path=calib)).open()


def test_a_camera_that_cannot_be_opened_is_an_input_error_naming_it(calib):
    d = MarkerDriver(MarkerSourceConfig("97", camera_path=calib))
    with pytest.raises(InputError, match="camera:97.*cannot open camera"):
        d.open()


def test_a_camera_is_timed_by_the_injected_clock(calib, monkeypatch):
    images = [_image(0), _image(1)]

    class FakeCapture:
        def __init__(self, index):
            self.index = index

        def isOpened(self):
            return True

        def get(self, prop):
            return 0.0

        def read(self):
            return (True, images.pop(0)) if images else (False, None)

        def release(self):
            pass

    times = iter([100.0, 100.25, 100.5])
    monkeypatch.setattr(cv2, "VideoCapture", FakeCapture)
    d = MarkerDriver(MarkerSourceConfig("0", camera_path=calib), clock=lambda: next(times))
    frames = list(d.frames())
    assert [f.timestamp_us for f in frames] == [250_000, 500_000]
    assert d.description == "marker:0"


def test_missing_calibration_is_an_input_error(folder, tmp_path):
    with pytest.raises(InputError, match="camera calibration") as e:
        MarkerDriver(MarkerSourceConfig(str(folder))).open()
    assert e.value.field == "camera_path"
    with pytest.raises(InputError, match="nocal.yaml"):
        MarkerDriver(MarkerSourceConfig(str(folder), camera_path=tmp_path / "nocal.yaml")).open()


def test_config_is_checked():
    with pytest.raises(InputError, match="DICT_4X4_50"):
        MarkerSourceConfig("0", dictionary="DICT_9X9_1")
    with pytest.raises(InputError) as e:
        MarkerSourceConfig("0", marker_length_m=0.0)
    assert e.value.field == "marker_length_m"
    with pytest.raises(InputError):
        MarkerSourceConfig("0", marker_id=-1)


def test_registered_and_built_from_its_spec(folder, calib):
    assert "marker" in inputs.kinds()
    d = inputs.create(f"marker:{folder},camera={calib},length_m=0.05,id=3,dictionary=DICT_4X4_50")
    assert isinstance(d, MarkerDriver)
    c = d.config
    assert (c.source, c.camera_path, c.marker_length_m, c.marker_id) == (
        str(folder),
        calib,
        0.05,
        3,
    )
    assert sum(isinstance(f, MarkerFrame) for f in d.frames()) == 3


def test_spec_errors_say_how_to_write_it():
    with pytest.raises(InputError, match="marker:SOURCE"):
        inputs.create("marker")
    with pytest.raises(InputError, match="camera"):
        inputs.create("marker:0,colour=red")
    with pytest.raises(InputError, match="not a number"):
        inputs.create("marker:0,length_m=big")
