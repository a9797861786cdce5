"""`contactless bench`: replay speed and the pipeline's cost against bare physics;
`contactless bench marker`: the marker pipeline's cost against bare ArUco detection.

Replay figures, from one run on one machine (best of `--repeat` runs each, to keep other load out):
- replay speed factor: simulated seconds per wall second of the whole headless replay
  (driver, decoder, debounced machine, mapper, robot with IK and 1 kHz physics), start-up
  (reading the YAML files, compiling the MuJoCo model) included;
- cost ratio: the pipeline's wall time per simulated second, start-up excluded (it is a
  fixed cost, reported on its own), divided by that of a bare Python loop of
  `mujoco.mj_step` on the same model (1000 steps per simulated second);
- the same ratio against `mj_step(model, data, nstep=N)` (no Python per step), stricter;
- the parts: reading the file alone, reading and decoding alone.

Marker figures, per resolution (640x480 and 1280x720), on frames rendered once by the
synthetic camera (`inputs.marker.render`) and turned grey outside the timing, best of
`--repeat` runs each:
- bare: `cv2.aruco.ArucoDetector(dictionary, parameters).detectMarkers` on every frame,
  with the pipeline's own dictionary and `DetectorParameters` (sub-pixel corner refinement
  on, as the driver uses it);
- pipeline: per frame, what `contactless decode --input marker` does after reading the
  image: `MarkerDetector.detect`, both IPPE poses and the `PoseTracker`'s choice, the
  `MarkerFrame`, the front end's frame clock and timeout check, the `MarkerDecoder`'s
  status byte and the debounced machine (`MarkerFrontEnd`);
- ratio: pipeline time / bare time (target <= 1.15), with both frame rates.
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import time
from pathlib import Path
from typing import Any

import cv2
import mujoco
import numpy as np
import numpy.typing as npt

import inputs
import recordings
from console.decode.gestures import GestureDecoder, load_gesture_table
from console.decode.marker import load_marker_config
from console.errors import ConsoleError
from console.frontend import MarkerFrontEnd
from console.session import Session, SessionConfig
from inputs.marker.camera import CameraModel
from inputs.marker.driver import MarkerDriver, MarkerSourceConfig
from inputs.marker.pose import PoseTracker
from inputs.marker.render import RenderConfig, render_marker
from sim.robot import NeedleHolder

DEFAULT_REPEAT = 3


def _machine() -> str:
    return f"{platform.machine()} {platform.processor() or ''}".strip()


def _best(fn, repeat: int) -> float:
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def measure(session_path: Path, repeat: int = 3) -> dict[str, Any]:
    config = SessionConfig()
    summary: dict[str, Any] = {}
    startup_wall = run_wall = replay_wall = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        s = Session(config, driver=inputs.for_file(session_path), name=session_path.stem)
        t1 = time.perf_counter()
        summary = s.run()
        t2 = time.perf_counter()
        startup_wall = min(startup_wall, t1 - t0)
        run_wall = min(run_wall, t2 - t1)
        replay_wall = min(replay_wall, t2 - t0)
    sim_s = float(summary["duration_s"])
    frames = int(summary["frames"])

    def read_only() -> None:
        with inputs.for_file(session_path) as d:
            for _ in d.frames():
                pass

    decoder = GestureDecoder(load_gesture_table())

    def read_decode() -> None:
        with inputs.for_file(session_path) as d:
            for f in d.frames():
                decoder.decode(f)

    read_wall = _best(read_only, repeat)
    decode_wall = _best(read_decode, repeat)

    robot = NeedleHolder()
    model = robot.model
    bare_steps = max(1000, int(round(sim_s / model.opt.timestep)))

    def bare() -> None:
        data = mujoco.MjData(model)
        data.qpos[:7] = robot.data.qpos[:7]
        mujoco.mj_forward(model, data)
        step = mujoco.mj_step
        for _ in range(bare_steps):
            step(model, data)

    def bare_nstep() -> None:
        data = mujoco.MjData(model)
        data.qpos[:7] = robot.data.qpos[:7]
        mujoco.mj_forward(model, data)
        mujoco.mj_step(model, data, nstep=bare_steps)

    bare_wall = _best(bare, repeat)
    bare_nstep_wall = _best(bare_nstep, repeat)
    bare_sim_s = bare_steps * model.opt.timestep
    per_sim_s_pipeline = run_wall / sim_s
    per_sim_s_bare = bare_wall / bare_sim_s
    return {
        "session": str(session_path),
        "machine": _machine(),
        "python": platform.python_version(),
        "mujoco": mujoco.__version__,
        "simulated_s": round(sim_s, 3),
        "frames": frames,
        "replay_wall_s": round(replay_wall, 4),
        "replay_speed_factor": round(sim_s / replay_wall, 2),
        "startup_ms": round(1e3 * startup_wall, 2),
        "pipeline_ms_per_sim_s": round(1e3 * per_sim_s_pipeline, 3),
        "bare_mj_step_ms_per_sim_s": round(1e3 * per_sim_s_bare, 3),
        "cost_ratio_vs_bare_mj_step": round(per_sim_s_pipeline / per_sim_s_bare, 3),
        # The same against mj_step(nstep=N), which has no Python per step (the robot uses
        # it while holding still): the stricter figure.
        "bare_mj_step_nstep_ms_per_sim_s": round(1e3 * bare_nstep_wall / bare_sim_s, 3),
        "cost_ratio_vs_bare_mj_step_nstep": round(
            per_sim_s_pipeline / (bare_nstep_wall / bare_sim_s), 3
        ),
        "read_us_per_frame": round(1e6 * read_wall / frames, 2),
        "read_decode_us_per_frame": round(1e6 * decode_wall / frames, 2),
        "physics_steps_per_sim_s": int(round(1 / model.opt.timestep)),
        "control_rate_hz": robot.config.control_rate_hz,
        "repeat": repeat,
    }


def run_bench(args: argparse.Namespace) -> int:
    path = args.session or recordings.DEFAULT_SESSION
    repeat = DEFAULT_REPEAT if args.repeat is None else args.repeat
    r = measure(Path(path), max(1, repeat))
    if args.json:
        print(json.dumps(r))
        return 0
    print(
        f"session                       {r['session']} ({r['simulated_s']} s, {r['frames']} frames)"
    )
    print(
        f"machine                       {r['machine']}, Python {r['python']}, MuJoCo {r['mujoco']}"
    )
    print(
        f"replay speed factor           {r['replay_speed_factor']:.1f}x real time "
        f"({r['replay_wall_s']:.3f} s wall, {r['startup_ms']:.1f} ms of it start-up)   target >= 10x"
    )
    print(
        f"cost ratio vs bare mj_step    {r['cost_ratio_vs_bare_mj_step']:.2f} "
        f"({r['pipeline_ms_per_sim_s']:.2f} ms vs {r['bare_mj_step_ms_per_sim_s']:.2f} ms "
        f"per simulated second, start-up excluded)   target <= 3"
    )
    print(
        f"  ... vs mj_step(nstep=N)       {r['cost_ratio_vs_bare_mj_step_nstep']:.2f} "
        f"({r['bare_mj_step_nstep_ms_per_sim_s']:.2f} ms per simulated second)"
    )
    print(f"read                          {r['read_us_per_frame']:.1f} us/frame")
    print(f"read + decode                 {r['read_decode_us_per_frame']:.1f} us/frame")
    print(
        f"physics / IK                  {r['physics_steps_per_sim_s']} Hz / {r['control_rate_hz']} Hz"
    )
    return 0


# --- `contactless bench marker`: the marker pipeline against bare ArUco detection -------

MARKER_RESOLUTIONS: tuple[tuple[int, int], ...] = ((640, 480), (1280, 720))
MARKER_DEFAULT_FRAMES = 120
MARKER_DEFAULT_REPEAT = 5
MARKER_TARGET_RATIO = 1.15  # the bound on pipeline / bare detectMarkers
_MARKER_ID = 7
_MARKER_LENGTH_M = 0.05
_MARKER_HFOV_DEG = 60.0
_MARKER_RATE_HZ = 30.0
# The rendered path: still (the decoder captures its neutral), then two excursions, each
# ramped in and out smoothly and held long enough (at the default 120 frames) for the
# debounced machine to engage: a translation along camera x, then a tilt about the
# marker's own x axis (pitch); both well past the shipped 20 mm / 20 deg thresholds.
_STILL_FRACTION = 0.15
_RAMP_FRACTION = 0.12  # of an excursion, each way
_EXCURSION_X_M = 0.04
_EXCURSION_PITCH_RAD = math.radians(30.0)
_NEUTRAL_DISTANCE_M = 0.40
_NEUTRAL_OFFSET_M = (0.02, -0.015)
# Tilted off face-on: a marker facing the camera squarely is where IPPE's two solutions
# are hardest to tell apart, and the run should measure commands, not ambiguous frames.
_NEUTRAL_TILT_RAD = math.radians(20.0)
_NEUTRAL_TILT_AXIS = (math.sqrt(0.5), math.sqrt(0.5), 0.0)
# A modest webcam: a little blur and sensor noise [grey levels]. 2x supersampling (not
# the renderer's 4x) keeps the rendering, which is outside the timing, short.
_RENDER = {"noise_sigma": 2.0, "blur_sigma_px": 0.5, "supersample": 2}


def _smooth_plateau(v: float) -> float:
    """0 -> 1 -> 0 over v in [0, 1]: raised-cosine ramps of `_RAMP_FRACTION` each way."""
    if v <= 0.0 or v >= 1.0:
        return 0.0
    r = _RAMP_FRACTION
    if v < r:
        return 0.5 - 0.5 * math.cos(math.pi * v / r)
    if v > 1.0 - r:
        return 0.5 - 0.5 * math.cos(math.pi * (1.0 - v) / r)
    return 1.0


def marker_path(n_frames: int) -> list[tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]]:
    """(rvec, tvec_m) of the rendered marker for each of `n_frames` frames (see above).

    The path is a function of the fraction of the run, so any frame count follows it (a
    handful of frames just samples it coarsely).
    """
    facing = cv2.Rodrigues(np.array([math.pi, 0.0, 0.0]))[0]  # marker +z toward the camera
    tilt = cv2.Rodrigues(np.asarray(_NEUTRAL_TILT_AXIS) * _NEUTRAL_TILT_RAD)[0]
    r_neutral = tilt @ facing
    t_neutral = np.array([*_NEUTRAL_OFFSET_M, _NEUTRAL_DISTANCE_M])
    half = (1.0 - _STILL_FRACTION) / 2.0
    poses = []
    for i in range(n_frames):
        u = i / max(1, n_frames - 1)
        a_x = _smooth_plateau((u - _STILL_FRACTION) / half)
        a_pitch = _smooth_plateau((u - _STILL_FRACTION - half) / half)
        pitch = cv2.Rodrigues(np.array([_EXCURSION_PITCH_RAD * a_pitch, 0.0, 0.0]))[0]
        rvec = cv2.Rodrigues(r_neutral @ pitch)[0].reshape(3)
        tvec = t_neutral + np.array([_EXCURSION_X_M * a_x, 0.0, 0.0])
        poses.append((rvec, tvec))
    return poses


def render_marker_frames(
    width_px: int, height_px: int, n_frames: int
) -> tuple[CameraModel, list[npt.NDArray[np.uint8]]]:
    """The synthetic camera and its grey (H, W) images of the marker along `marker_path`."""
    camera = CameraModel.synthetic(width_px, height_px, _MARKER_HFOV_DEG)
    images = []
    for i, (rvec, tvec) in enumerate(marker_path(n_frames)):
        bgr = render_marker(
            camera, _MARKER_ID, _MARKER_LENGTH_M, rvec, tvec, RenderConfig(seed=i, **_RENDER)
        )
        images.append(np.ascontiguousarray(cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY)))
    return camera, images


def _timestamp_us(i: int) -> int:
    return round(i * 1e6 / _MARKER_RATE_HZ)


def _measure_resolution(
    width_px: int, height_px: int, n_frames: int, repeat: int
) -> dict[str, Any]:
    camera, images = render_marker_frames(width_px, height_px, n_frames)
    session = SessionConfig()
    marker_config = load_marker_config()
    driver = MarkerDriver(
        MarkerSourceConfig("bench", marker_length_m=_MARKER_LENGTH_M), camera=camera
    )
    # (a) the bare detector, with the pipeline's own dictionary and parameters.
    detect = cv2.aruco.ArucoDetector(
        driver.detector.dictionary, driver.detector.parameters
    ).detectMarkers
    observe = driver.observe
    clock = time.perf_counter
    bare_s = pipeline_s = math.inf
    command_frames = events = 0
    for _ in range(repeat):
        tracker = PoseTracker()
        front = MarkerFrontEnd(marker_config, session.required_frames, session.timeout_s)
        run_bare = run_pipeline = 0.0
        command_frames = events = 0
        # Frame by frame, (a) and (b) back to back, so a slow spell of a shared machine
        # hits both alike; which goes first alternates, so neither always finds the image
        # in cache.
        for i, img in enumerate(images):
            bare_first = i % 2 == 0
            if bare_first:
                t0 = clock()
                detect(img)
                run_bare += clock() - t0
            # (b) the whole marker pipeline, as `contactless decode --input marker` runs
            # it: the driver's observe (detect, both IPPE poses, the tracker's choice, the
            # MarkerFrame), then the front end's frame clock, timeout check, decoder
            # (status byte) and debounced machine.
            t0 = clock()
            frame = observe(img, i, _timestamp_us(i), "bench", tracker)
            t_s = front.clock(frame)
            late = front.timeout_before(t_s) is not None
            released = front.release_on_timeout(t_s) if late else []
            cand, evs = front.feed(frame)
            run_pipeline += clock() - t0
            command_frames += cand.command is not None
            events += len(released) + len(evs)
            if not bare_first:
                t0 = clock()
                detect(img)
                run_bare += clock() - t0
        bare_s = min(bare_s, run_bare)
        pipeline_s = min(pipeline_s, run_pipeline)
    return {
        "bare_fps": round(n_frames / bare_s, 1),
        "pipeline_fps": round(n_frames / pipeline_s, 1),
        "ratio": round(pipeline_s / bare_s, 3),
        "bare_ms_per_frame": round(1e3 * bare_s / n_frames, 3),
        "pipeline_ms_per_frame": round(1e3 * pipeline_s / n_frames, 3),
        "command_frames": command_frames,
        "events": events,
    }


def measure_marker(
    n_frames: int = MARKER_DEFAULT_FRAMES,
    repeat: int = MARKER_DEFAULT_REPEAT,
    resolutions: tuple[tuple[int, int], ...] = MARKER_RESOLUTIONS,
) -> dict[str, Any]:
    """Frame rates of bare `ArucoDetector.detectMarkers` and of the marker pipeline.

    Args:
        n_frames: rendered frames per resolution (>= 1).
        repeat: timed runs of each; the best is kept (>= 1).
        resolutions: (width, height) [px] of the synthetic camera.

    Returns:
        One entry per resolution ("640x480": {"bare_fps", "pipeline_fps", "ratio", ...}),
        and the machine, versions, frame count and settings.
    """
    if n_frames < 1 or repeat < 1:
        raise ConsoleError(f"need at least 1 frame and 1 repeat, not {n_frames} and {repeat}")
    out: dict[str, Any] = {
        "machine": _machine(),
        "python": platform.python_version(),
        "opencv": cv2.__version__,
        "opencv_threads": cv2.getNumThreads(),
        "corner_refinement": "subpix",
        "frames": n_frames,
        "repeat": repeat,
    }
    for w, h in resolutions:
        out[f"{w}x{h}"] = _measure_resolution(w, h, n_frames, repeat)
    return out


def run_bench_marker(args: argparse.Namespace) -> int:
    frames = MARKER_DEFAULT_FRAMES if args.frames is None else args.frames
    repeat = MARKER_DEFAULT_REPEAT if args.repeat is None else args.repeat
    r = measure_marker(frames, repeat)
    if args.json:
        print(json.dumps(r))
        return 0
    print(
        f"machine      {r['machine']}, Python {r['python']}, OpenCV {r['opencv']} "
        f"({r['opencv_threads']} threads)"
    )
    print(
        f"frames       {r['frames']} per resolution, grey, best of {r['repeat']}; "
        f"DetectorParameters with sub-pixel corner refinement on (both)"
    )
    print(
        f"{'resolution':<12} {'bare detectMarkers':>20} {'marker pipeline':>18} "
        f"{'ratio':>7}   {'frames with a command / events':>30}"
    )
    for w, h in MARKER_RESOLUTIONS:
        e = r[f"{w}x{h}"]
        print(
            f"{f'{w}x{h}':<12} {e['bare_fps']:>14.1f} fps  {e['pipeline_fps']:>12.1f} fps  "
            f"{e['ratio']:>7.3f}   {e['command_frames']:>21d} / {e['events']}"
        )
    print(f"target       ratio <= {MARKER_TARGET_RATIO}")
    return 0
