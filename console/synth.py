"""`contactless synth hands`: make recorded hand sessions.

Two kinds:
- scripted (`--script all-commands`): every command of the gesture table in turn, held for
  `--hold-s`, with the hands at rest between; no robot involved;
- closed loop (`--plan PLAN --target NAME`): the simulated operator (`console.operator`)
  watches the needle tip through the whole pipeline and gestures it to the target. Each
  frame it makes is round-tripped through the file format before the session sees it, so
  replaying the written file reproduces the run exactly.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from console.errors import ConsoleError
from console.operator import (
    LEFT_PALM_MM,
    RIGHT_PALM_MM,
    OperatorConfig,
    SimulatedOperator,
    pose_for_rule,
)
from console.session import Loaded, Session, SessionConfig
from inputs.errors import InputError
from inputs.hands.driver import HandSessionWriter, frame_from_json, frame_to_json
from inputs.hands.model import HandPose, HandShape
from inputs.hands.synth import HandStream, SynthConfig, synthesize, write_session

GENERATOR = "contactless synth hands"


# SynthConfig / HandShape field -> the option that sets it, for error messages.
_OPTION_OF = {
    "rate_hz": "--rate-hz",
    "size": "--hand-size",
    "hand_size": "--hand-size",
    "noise_mm": "--noise-mm",
    "tremor_amplitude_mm": "--tremor-mm",
    "lost_frame_probability": "--lost-frames",
    "lost_hand_probability": "--lost-hands",
    "transition_frames": "--transition-frames",
}


def _synth_config(args: argparse.Namespace) -> SynthConfig:
    try:
        config = SynthConfig(
            rate_hz=args.rate_hz,
            hand_size=args.hand_size,
            noise_mm=args.noise_mm,
            tremor_amplitude_mm=args.tremor_mm,
            lost_frame_probability=args.lost_frames,
            lost_hand_probability=args.lost_hands,
            transition_frames=args.transition_frames,
            seed=args.seed,
        )
        HandShape(config.hand_size)
    except InputError as e:
        option = _OPTION_OF.get(e.field or "", e.field or "an option")
        raise ConsoleError(f"{option}: {e.reason}") from None
    return config


def scripted_all_commands(args: argparse.Namespace) -> dict[str, Any]:
    loaded = Loaded.from_config(SessionConfig())
    table = loaded.table
    left = pose_for_rule(table.enabling, LEFT_PALM_MM) if table.enabling else None
    rest = HandPose(type="right", palm_position_mm=RIGHT_PALM_MM, flexion=(0.6, 1, 1, 1, 1))
    script: list[tuple[float, HandPose | None, HandPose | None]] = [(0.5, left, rest)]
    for cmd in table.commands:
        script.append((args.hold_s, left, pose_for_rule(table.rule_for(cmd), RIGHT_PALM_MM)))
        script.append((0.5, left, rest))
    n = write_session(
        args.out,
        synthesize(script, _synth_config(args)),
        source="synthetic",
        header_extra={
            "generator": GENERATOR,
            "script": "all-commands",
            "rate_hz": args.rate_hz,
            "seed": args.seed,
        },
    )
    return {"out": str(args.out), "frames": n, "script": "all-commands"}


def closed_loop(
    out: Path,
    synth: SynthConfig,
    operator: OperatorConfig,
    config: SessionConfig,
    name: str | None = None,
) -> dict[str, Any]:
    """Run the simulated operator through the pipeline and record its hands.

    Returns:
        The session's summary (identical to what replaying `out` gives), plus `moves`.
    """
    session = Session(config, name=name or out.stem)
    stream = HandStream(synth)
    op = SimulatedOperator(
        session.loaded.table,
        session.loaded.coarse,
        operator,
        synth.rate_hz,
        config.required_frames,
        synth.transition_frames / synth.rate_hz,
    )
    target_m = session.target.target_base_m
    extra = {
        "generator": GENERATOR,
        "rate_hz": synth.rate_hz,
        "seed": synth.seed,
        "target": session.target.name,
        "plan": session.plan.name,
        "hand_size": synth.hand_size,
        "reaction_delay_s": operator.reaction_delay_s,
    }
    with HandSessionWriter(out, source="synthetic operator", header_extra=extra) as writer:
        idle_until: float | None = None
        while True:
            t_s = (stream.timestamp_us - synth.start_timestamp_us) * 1e-6
            bar = session.progress
            op.observe(session.t_s, session.robot.state().tip_pos_base_m, bar.command, bar.count)
            left, right = op.poses(t_s, target_m)
            frame = stream.next_frame(left, right)
            if frame is not None:
                # Exactly what a replay of the file will see.
                frame = frame_from_json(json.loads(json.dumps(frame_to_json(frame))))
                writer.write(frame)
                session.process(frame)
            if op.finished and idle_until is None:
                idle_until = t_s + operator.idle_end_s
            if idle_until is not None and t_s >= idle_until:
                break
    summary = session.finish()
    summary["moves"] = op.moves
    return summary


def run(args: argparse.Namespace) -> int:
    if args.synth_kind != "hands":  # pragma: no cover - argparse restricts it
        raise ConsoleError(f"unknown synth kind {args.synth_kind}")
    if args.out.parent and not args.out.parent.exists():
        raise ConsoleError(f"{args.out}: folder {args.out.parent} does not exist")
    if args.target or args.plan:
        if args.script:
            raise ConsoleError("--script and --plan/--target are exclusive")
        config = SessionConfig(plan_path=args.plan, target=args.target)
        op = OperatorConfig(
            reaction_delay_s=args.reaction_delay_s, tolerance_mm=args.tolerance_mm, seed=args.seed
        )
        result = closed_loop(args.out, _synth_config(args), op, config)
        info = {
            "out": str(args.out),
            "frames": result["frames"],
            "target": result["target"],
            "tip_error_mm": result["tip_error_mm"],
            "axis_error_deg": result["axis_error_deg"],
            "duration_s": result["duration_s"],
            "moves": result["moves"],
        }
    else:
        info = scripted_all_commands(args)
    if args.json:
        print(json.dumps(info))
    else:
        print(", ".join(f"{k}={v}" for k, v in info.items()), file=sys.stdout)
    return 0


__all__ = ["closed_loop", "run", "scripted_all_commands"]
