"""`contactless bench`: replay speed and the pipeline's cost against bare physics.

Figures, from one run on one machine (best of `--repeat` runs each, to keep other load out):
- replay speed factor: simulated seconds per wall second of the whole headless replay
  (driver, decoder, debounced machine, mapper, robot with IK and 1 kHz physics), start-up
  (reading the YAML files, compiling the MuJoCo model) included;
- cost ratio: the pipeline's wall time per simulated second, start-up excluded (it is a
  fixed cost, reported on its own), divided by that of a bare Python loop of
  `mujoco.mj_step` on the same model (1000 steps per simulated second);
- the same ratio against `mj_step(model, data, nstep=N)` (no Python per step), stricter;
- the parts: reading the file alone, reading and decoding alone.
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path
from typing import Any

import mujoco

import inputs
import recordings
from console.decode.gestures import GestureDecoder, load_gesture_table
from console.session import Session, SessionConfig
from sim.robot import NeedleHolder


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
        "machine": f"{platform.machine()} {platform.processor() or ''}".strip(),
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
    r = measure(Path(path), max(1, args.repeat))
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
