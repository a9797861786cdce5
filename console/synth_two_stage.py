"""`contactless synth two-stage`: record a two-stage session made by the simulated operator.

Stage 1, the gesture operator (`console.operator`) brings the needle near its target with
the hands over the tracker; stage 2, once the viewer shows the marker owning the motion,
the marker operator (`console.marker_operator`) fine-tunes it with the hand-held marker in
front of a camera. Both streams are recorded on one clock in one "contactless-session"
file (`inputs/STREAMS.md`): the hand frames as the tracker gives them, the marker as the
detector sees it (its four image corners, projected from the marker's pose through the
camera model, with the detector's sub-pixel noise). Each frame is round-tripped through
the file format before the session sees it, so replaying the file reproduces the run.

With the adaptive command speed (`SessionConfig.command_scaling`, `--command-scaling
adaptive`) the header says so, and the gesture operator perceives the speed it sees
(`OperatorConfig.perceive_speed`); the marker operator needs nothing: a jog keeps its
step, and it waits to see the needle at rest before each decision anyway.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from console.commands import FineCommand, Source
from console.errors import ConsoleError
from console.frontend import MarkerFrontEnd
from console.handover import HandoverMode
from console.marker_operator import MarkerOperator, MarkerOperatorConfig
from console.operator import OperatorConfig, SimulatedOperator
from console.session import Observer, Session, SessionConfig
from inputs.hands.driver import FORMAT as HANDS_FORMAT
from inputs.hands.driver import UNITS as HANDS_UNITS
from inputs.hands.driver import VERSION as HANDS_VERSION
from inputs.hands.driver import frame_from_json, frame_to_json
from inputs.hands.synth import HandStream, SynthConfig
from inputs.marker.camera import CameraModel
from inputs.marker.corners import DECIMALS, CornersObserver, corners_header_json
from inputs.marker.render import project_corners_px
from inputs.marker.synth import MarkerSynthConfig, RecordedPoses, write_marker_session
from inputs.streams import SessionStreamsWriter

GENERATOR = "contactless synth two-stage"


@dataclass(frozen=True)
class CameraSynthConfig:
    """The simulated camera the marker is held in front of.

    Attributes:
        width: image width [px].
        height: image height [px].
        hfov_deg: horizontal field of view [deg].
        rate_hz: frame rate [Hz].
        marker_length_m: side of the marker's black square [m].
        marker_id: the marker's id.
        dictionary: its ArUco dictionary.
        corner_noise_px: sd of the detector's corner noise [px] (sub-pixel refinement on
            a sharp marker at 0.45 m: about 0.05-0.1 px).
        seed: random seed of the noise.
    """

    width: int = 640
    height: int = 480
    hfov_deg: float = 60.0
    rate_hz: float = 30.0
    marker_length_m: float = 0.05
    marker_id: int = 0
    dictionary: str = "DICT_4X4_50"
    corner_noise_px: float = 0.08
    seed: int = 0

    def camera(self) -> CameraModel:
        return CameraModel.synthetic(self.width, self.height, self.hfov_deg)


def _in_view(corners: npt.NDArray[np.float64], width: int, height: int) -> bool:
    margin = 2.0
    return bool(
        (corners[:, 0] >= margin).all()
        and (corners[:, 0] <= width - 1 - margin).all()
        and (corners[:, 1] >= margin).all()
        and (corners[:, 1] <= height - 1 - margin).all()
    )


def two_stage(
    out: Path,
    hands: SynthConfig,
    gestures: OperatorConfig,
    marker: MarkerOperatorConfig,
    camera_config: CameraSynthConfig,
    config: SessionConfig,
    name: str | None = None,
    video: Path | None = None,
    observers: Sequence[Observer] = (),
) -> dict[str, Any]:
    """Run both stages of the simulated operator through the pipeline and record them.

    Args:
        video: also render what the camera saw (the marker at the poses the operator held,
            through `inputs.marker.synth`: perspective warp onto a background, blur,
            noise, lighting drift) to this video (.mkv lossless, .avi MJPG) or image
            folder, with its calibration and ground truth beside it.

    Returns:
        The session's summary (what replaying `out` gives), plus `moves` (gestures),
        `jogs` (marker commands engaged) and `missed` (marker commands that never engaged).
    """
    session = Session(
        config, name=name or out.stem, streams=("hands", "marker"), observers=observers
    )
    if session.handover_mode is not HandoverMode.AUTO:
        session.set_handover_mode(HandoverMode.AUTO)
    stream = HandStream(hands)
    gop = SimulatedOperator(
        session.loaded.table,
        session.loaded.coarse,
        gestures,
        hands.rate_hz,
        config.required_frames,
        hands.transition_frames / hands.rate_hz,
    )
    mop = MarkerOperator(session.loaded.fine, marker)
    camera = camera_config.camera()
    observer = CornersObserver(camera, camera_config.marker_length_m)
    rng = np.random.default_rng(camera_config.seed)
    marker_front = session.channels[Source.MARKER].front
    assert isinstance(marker_front, MarkerFrontEnd)
    target = session.target
    target_m, direction = target.target_base_m, target.direction_base

    t0_us = hands.start_timestamp_us
    marker_index = 0
    held: list[tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]] | None] = []
    switched = False
    stage2_s: float | None = None  # when it put its hands down and took the marker
    marker_owns_since: float | None = None
    idle_until: float | None = None
    extra = {
        "generator": GENERATOR,
        "target": target.name,
        "plan": session.plan.name,
        "seed": hands.seed,
        "hand_size": hands.hand_size,
        "reaction_delay_s": gestures.reaction_delay_s,
    }
    if session.command_scaling_mode not in (None, "off"):
        extra["command_scaling"] = session.command_scaling_mode
    streams = {
        "hands": {
            "format": HANDS_FORMAT,
            "version": HANDS_VERSION,
            "units": HANDS_UNITS,
            "source": "synthetic operator",
            "rate_hz": hands.rate_hz,
        },
        "marker": corners_header_json(
            camera,
            camera_config.marker_length_m,
            camera_config.dictionary,
            source="synthetic camera",
            rate_hz=camera_config.rate_hz,
        ),
    }

    def observe_all() -> None:
        bar = session.progress
        building = bar.command if session.owner is Source.GESTURE else None
        gop.observe(session.t_s, session.robot.tip_pos_base_m, building, bar.count)
        engaged = session.channels[Source.MARKER].machine.engaged
        mop.observe(
            session.t_s,
            session.robot.tip_pos_base_m,
            session.robot.tip_rot_base,
            session.owner,
            marker_front.decoder.has_neutral,
            FineCommand(engaged.value) if engaged is not None else None,
        )

    with SessionStreamsWriter(
        out, source="synthetic operator", streams=streams, header_extra=extra
    ) as writer:
        while True:
            marker_us = t0_us + round(marker_index * 1e6 / camera_config.rate_hz)
            if stream.timestamp_us <= marker_us:
                t_s = (stream.timestamp_us - t0_us) * 1e-6
                observe_all()
                if session.owner is Source.MARKER:
                    marker_owns_since = t_s if marker_owns_since is None else marker_owns_since
                else:
                    marker_owns_since = None
                if stage2_s is None and (
                    gop.finished
                    or (
                        marker_owns_since is not None
                        and t_s - marker_owns_since >= gestures.reaction_delay_s
                    )
                ):
                    # Done with the gestures, or it sees the viewer hand over to the marker.
                    stage2_s = t_s
                    mop.start(t_s)
                if stage2_s is not None:
                    left = right = None  # its hands have left the tracker
                else:
                    left, right = gop.poses(t_s, target_m)
                hand_frame = stream.next_frame(left, right)
                if hand_frame is not None:
                    hand_frame = frame_from_json(json.loads(json.dumps(frame_to_json(hand_frame))))
                    writer.write_hands(hand_frame)
                    session.process(hand_frame)
            else:
                t_s = (marker_us - t0_us) * 1e-6
                observe_all()
                if (
                    not switched
                    and stage2_s is not None
                    and mop.phase.value == "present"
                    and t_s - stage2_s > 2.0
                    and session.owner is not Source.MARKER
                ):
                    # Still gestures after a while: it picks the marker in the viewer.
                    session.set_handover_mode(HandoverMode.MARKER)
                    switched = True
                pose = mop.pose(t_s, target_m, direction)
                detections: list[tuple[int, npt.NDArray[np.float64]]] = []
                held.append(None)
                if pose is not None:
                    corners = project_corners_px(
                        camera, camera_config.marker_length_m, pose[0], pose[1]
                    )
                    corners = corners + rng.normal(0.0, camera_config.corner_noise_px, (4, 2))
                    if _in_view(corners, camera.image_width, camera.image_height):
                        # Rounded as the file keeps them: what a replay will see.
                        detections.append((camera_config.marker_id, np.round(corners, DECIMALS)))
                        held[-1] = pose
                marker_frame = observer.observe(
                    marker_index,
                    marker_us,
                    detections,
                    source="synthetic camera",
                    image_size=(camera.image_width, camera.image_height),
                )
                writer.write_marker(marker_frame)
                session.process(marker_frame)
                marker_index += 1
            if mop.finished and idle_until is None:
                idle_until = t_s + gestures.idle_end_s
            if idle_until is not None and t_s >= idle_until:
                break
            if t_s > gestures.max_duration_s + marker.max_duration_s + 10.0:
                break
    summary = session.finish()
    if video is not None:
        written = write_marker_session(
            video,
            RecordedPoses(camera_config.rate_hz, tuple(held), name=f"two-stage {target.name}"),
            MarkerSynthConfig(
                rate_hz=camera_config.rate_hz,
                width=camera_config.width,
                height=camera_config.height,
                hfov_deg=camera_config.hfov_deg,
                marker_id=camera_config.marker_id,
                dictionary=camera_config.dictionary,
                marker_length_m=camera_config.marker_length_m,
                tremor_mm=0.0,  # the operator's own tremor is in the poses
                tremor_deg=0.0,
                seed=camera_config.seed,
            ),
            header_extra={"generator": GENERATOR, "session": out.name},
        )
        summary["video"] = {
            "images": str(written.images),
            "camera": str(written.camera),
            "frames": written.frames,
            "bytes": written.bytes,
        }
    summary["moves"] = gop.moves
    summary["jogs"] = mop.jogs
    summary["missed"] = mop.missed
    return summary


def run(args: Any) -> int:
    """`contactless synth two-stage`: write one session and print what it reached."""
    if args.out.parent and not args.out.parent.exists():
        raise ConsoleError(f"{args.out}: folder {args.out.parent} does not exist")
    for name, value in (
        ("--reaction-delay-s", args.reaction_delay_s),
        ("--camera-rate-hz", args.camera_rate_hz),
    ):
        if not 0.0 < value < math.inf:
            raise ConsoleError(f"{name} must be positive, not {value}")
    for name, value in (
        ("--tremor-mm", args.tremor_mm),
        ("--tremor-deg", args.tremor_deg),
        ("--corner-noise-px", args.corner_noise_px),
    ):
        if not 0.0 <= value < math.inf:
            raise ConsoleError(f"{name} must be >= 0, not {value}")
    if not 0.5 <= args.hand_size <= 1.5:
        raise ConsoleError(f"--hand-size must be between 0.5 and 1.5, not {args.hand_size}")
    mode = getattr(args, "command_scaling", None)
    config = SessionConfig(plan_path=args.plan, target=args.target, command_scaling=mode)
    result = two_stage(
        args.out,
        SynthConfig(seed=args.seed, hand_size=args.hand_size),
        OperatorConfig(
            seed=args.seed,
            reaction_delay_s=args.reaction_delay_s,
            perceive_speed=mode == "adaptive",
        ),
        MarkerOperatorConfig(
            seed=args.seed,
            reaction_delay_s=args.reaction_delay_s,
            tremor_mm=args.tremor_mm,
            tremor_deg=args.tremor_deg,
        ),
        CameraSynthConfig(
            seed=args.seed, rate_hz=args.camera_rate_hz, corner_noise_px=args.corner_noise_px
        ),
        config,
        video=args.video,
    )
    info = {
        "out": str(args.out),
        "frames": result["frames"],
        "target": result["target"],
        "tip_error_mm": result["tip_error_mm"],
        "axis_error_deg": result["axis_error_deg"],
        "duration_s": result["duration_s"],
        "handover_t_s": result["handovers"][0]["t"] if result["handovers"] else None,
        "moves": result["moves"],
        "jogs": result["jogs"],
        "bytes": args.out.stat().st_size,
    }
    if "video" in result:
        v = result["video"]
        info["video"] = v["images"]
        info["decode"] = (
            f"contactless decode {v['images']} --input marker --camera {v['camera']} "
            f"--marker-length-mm {1e3 * CameraSynthConfig().marker_length_m:g}"
        )
    if args.json:
        print(json.dumps(info))
    else:
        print(", ".join(f"{k}={v}" for k, v in info.items()))
    return 0


def run_targets(
    out_dir: Path, targets: Sequence[str], seed: int = 0, config: SessionConfig | None = None
) -> list[dict[str, Any]]:
    """One two-stage session per target, written as `out_dir/two_stage_<target>.jsonl`."""
    results = []
    for i, name in enumerate(targets):
        cfg = SessionConfig(
            **{**(config or SessionConfig()).__dict__, "target": name}  # type: ignore[arg-type]
        )
        results.append(
            two_stage(
                out_dir / f"two_stage_{name}.jsonl",
                SynthConfig(seed=seed + i),
                OperatorConfig(seed=seed + i),
                MarkerOperatorConfig(seed=seed + i),
                CameraSynthConfig(seed=seed + i),
                cfg,
            )
        )
    return results


__all__ = ["CameraSynthConfig", "GENERATOR", "run_targets", "two_stage"]
