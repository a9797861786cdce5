"""The `contactless` command."""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from console.errors import USER_ERRORS, ConsoleError

PROG = "contactless"


def _session_options(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("configuration (a replay is a function of its recording and these)")
    g.add_argument("--plan", type=Path, help="navigation plan YAML (default: the shipped plan)")
    g.add_argument("--target", help="plan target to measure against (default: the session's own)")
    g.add_argument("--gestures", type=Path, help="gesture table YAML (default: shipped)")
    g.add_argument("--mapping", type=Path, help="mapping YAML (default: shipped)")
    g.add_argument("--robot-config", type=Path, help="robot YAML (default: built-in)")
    g.add_argument(
        "--debounce-frames", type=int, default=30, help="consecutive frames to engage (default 30)"
    )
    g.add_argument(
        "--timeout-s", type=float, default=0.25, help="release after this long without frames"
    )
    g.add_argument(
        "--scaling",
        choices=["fixed", "adaptive"],
        help="master-tool sessions: fixed ratio or adaptive motion scaling (default: the "
        "recording's own, else adaptive)",
    )
    g.add_argument(
        "--fixed-ratio", type=float, default=0.2, help="the ratio of --scaling fixed (0.2)"
    )
    g.add_argument("--scaling-config", type=Path, help="adaptive scaling YAML (default: shipped)")
    g.add_argument("--task", type=Path, help="master-slave task YAML (default: ring transfer)")
    g.add_argument(
        "--operator-history",
        type=Path,
        help="adaptive scaling: the operator's previous trials (JSON) for the baseline skill",
    )
    g.add_argument(
        "--command-scaling",
        choices=["off", "adaptive"],
        help="gesture and marker sessions: the factors of the adaptive ratio scale the "
        "commands' speed (slower near the targets), or off (default: the recording's own, "
        "else off)",
    )
    g.add_argument(
        "--command-scaling-config",
        type=Path,
        help="command scaling YAML (default: mapping/command_scaling.yaml)",
    )
    g.add_argument(
        "--handover",
        choices=["auto", "gesture", "marker"],
        help="with hands and marker attached: who moves the needle (default: the mapping "
        "YAML's, auto: the marker near the target)",
    )


def _marker_options(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("marker input (--input marker, the positional argument its source)")
    g.add_argument("--camera", type=Path, help="camera calibration (OpenCV FileStorage YAML)")
    g.add_argument(
        "--marker-length-mm",
        type=float,
        help="side of the marker's black square [mm] (default 50)",
    )
    g.add_argument(
        "--marker-id", type=int, help="follow only this marker (default: the lowest id in view)"
    )
    g.add_argument("--marker-config", type=Path, help="marker decoder YAML (default: shipped)")


def _input_options(p: argparse.ArgumentParser, required: bool) -> None:
    p.add_argument(
        "session",
        nargs=None if required else "?",
        type=Path,
        help="a recorded session file (its header picks the driver)",
    )
    p.add_argument(
        "--input",
        metavar="KIND[:ARG]",
        action="append",
        help="input driver instead of a session file; give it twice to attach hands and "
        "marker together (--input hands:FILE --input marker:0,camera=C.yaml)",
    )


def _add_synth_hands_parser(sub: Any) -> None:
    p = sub.add_parser("hands", help="recorded hand sessions from a kinematic hand model")
    p.add_argument("--out", type=Path, required=True, help="session file to write (.jsonl)")
    p.add_argument("--plan", type=Path, help="close the loop: navigation plan YAML")
    p.add_argument("--target", help="close the loop: the plan target to reach")
    p.add_argument(
        "--script",
        choices=["all-commands"],
        help="open loop: a fixed script (default when no --target is given)",
    )
    p.add_argument("--hold-s", type=float, default=1.0, help="script: seconds each command is held")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--rate-hz", type=float, default=60.0, help="tracker frame rate")
    p.add_argument(
        "--hand-size", type=float, default=1.0, help="hand scale, 0.8 (small) .. 1.2 (large)"
    )
    p.add_argument("--noise-mm", type=float, default=0.7, help="tracking noise sd")
    p.add_argument("--tremor-mm", type=float, default=0.4, help="physiological tremor amplitude")
    p.add_argument("--lost-frames", type=float, default=0.0, help="probability a frame is lost")
    p.add_argument("--lost-hands", type=float, default=0.0, help="probability a hand is lost")
    p.add_argument("--transition-frames", type=int, default=6, help="frames a gesture change takes")
    p.add_argument("--reaction-delay-s", type=float, default=0.25, help="operator's reaction delay")
    p.add_argument("--tolerance-mm", type=float, default=2.0, help="operator stops within this")
    p.add_argument(
        "--command-scaling",
        choices=["off", "adaptive"],
        default="off",
        help="adaptive command speed (the operator then perceives the speed it sees); default off",
    )
    p.add_argument("--json", action="store_true", help="print what was made as JSON")


def _add_synth_markers_parser(sub: Any) -> None:
    p = sub.add_parser(
        "markers",
        help="ArUco marker videos or image folders with known poses",
        description="Render a scripted ArUco marker through a synthetic camera. Writes OUT "
        "(.mkv: FFV1 lossless, .avi: MJPG, no suffix: a folder of PNGs), OUT_camera.yaml "
        "and OUT_truth.jsonl (the true pose of every frame).",
    )
    p.add_argument("--out", type=Path, required=True, help="video (.mkv, .avi) or folder to write")
    p.add_argument(
        "--script",
        choices=["all-commands"],
        default="all-commands",
        help="the marker's motion (default all-commands: each of the 12 fine commands)",
    )
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--rate-hz", type=float, default=30.0, help="frame rate (default 30)")
    p.add_argument("--size", default="640x480", metavar="WxH", help="image size (default 640x480)")
    p.add_argument("--hfov-deg", type=float, default=60.0, help="horizontal field of view [deg]")
    p.add_argument("--marker-id", type=int, default=0, help="marker id (default 0)")
    p.add_argument("--dictionary", default="DICT_4X4_50", help="ArUco dictionary")
    p.add_argument(
        "--marker-length-mm", type=float, default=50.0, help="side of the black square [mm]"
    )
    p.add_argument(
        "--background", choices=["textured", "plain"], default="textured", help="behind the marker"
    )
    p.add_argument("--noise", type=float, default=2.0, help="sensor noise sd [grey levels]")
    p.add_argument("--blur-px", type=float, default=0.6, help="Gaussian blur sigma [px]")
    p.add_argument(
        "--lighting-drift", type=float, default=0.08, help="slow gain drift amplitude (0.08: 8 %%)"
    )
    p.add_argument("--tremor-mm", type=float, default=0.3, help="hand tremor amplitude [mm]")
    p.add_argument("--tremor-deg", type=float, default=0.2, help="rotational tremor [deg]")
    p.add_argument(
        "--lost-frames", type=float, default=0.0, help="probability the marker is occluded"
    )
    p.add_argument(
        "--hold-s", type=float, default=1.5, help="all-commands: seconds each move is held"
    )
    p.add_argument("--json", action="store_true", help="print what was written as JSON")


def _add_synth_two_stage_parser(sub: Any) -> None:
    p = sub.add_parser(
        "two-stage",
        help="gestures to approach, the marker to fine-tune: a closed-loop two-stage session",
        description="The simulated operator gestures the needle near its target, then "
        "fine-tunes it with a hand-held ArUco marker in front of a simulated camera. Writes "
        "one contactless-session file with both streams (hand frames; the marker's image "
        "corners); replay, measure and serve read it like any session.",
    )
    p.add_argument("--out", type=Path, required=True, help="session file to write (.jsonl)")
    p.add_argument("--plan", type=Path, help="navigation plan YAML (default: shipped)")
    p.add_argument("--target", help="the plan target to reach (default: the plan's first)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument(
        "--hand-size", type=float, default=1.0, help="hand scale, 0.8 (small) .. 1.2 (large)"
    )
    p.add_argument("--reaction-delay-s", type=float, default=0.25, help="operator's reaction delay")
    p.add_argument(
        "--tremor-mm", type=float, default=0.5, help="hand tremor holding the marker [mm]"
    )
    p.add_argument("--tremor-deg", type=float, default=0.3, help="its rotational tremor [deg]")
    p.add_argument("--camera-rate-hz", type=float, default=30.0, help="camera frame rate")
    p.add_argument(
        "--corner-noise-px", type=float, default=0.08, help="detector corner noise sd [px]"
    )
    p.add_argument(
        "--command-scaling",
        choices=["off", "adaptive"],
        default="off",
        help="adaptive command speed (the operator then perceives the speed it sees); default off",
    )
    p.add_argument(
        "--video",
        type=Path,
        help="also render what the camera saw to this video (.mkv FFV1 lossless, .avi MJPG) "
        "or image folder, with its calibration and ground truth beside it (~0.5 MB a "
        "frame lossless at 640x480)",
    )
    p.add_argument("--json", action="store_true", help="print what was made as JSON")


def _add_synth_master_parser(sub: Any) -> None:
    p = sub.add_parser(
        "master",
        help="master-tool sessions: a simulated operator does the ring-transfer task",
        description="A simulated operator of the given skill does the ring-transfer task at "
        "a master console, closing the loop through the simulation (fixed or adaptive "
        "motion scaling); writes a master-tool session labelled with its surgemes.",
    )
    p.add_argument("--out", type=Path, required=True, help="session file to write (.jsonl)")
    p.add_argument(
        "--skill",
        default="intermediate",
        help="novice, intermediate, expert, or a level from 0 (novice) to 1 (expert)",
    )
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--scaling", choices=["fixed", "adaptive"], default="adaptive")
    p.add_argument("--task", type=Path, help="task YAML (default: the shipped ring transfer)")
    p.add_argument("--json", action="store_true", help="print what was made as JSON")


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog=PROG,
        description="Contactless console: gestures drive a simulated Franka needle holder.",
    )
    sub = ap.add_subparsers(dest="cmd", required=True, metavar="COMMAND")

    p = sub.add_parser("serve", help="open the web viewer on a session")
    _input_options(p, required=False)
    p.add_argument("--host", default="127.0.0.1", help="address to bind (default 127.0.0.1)")
    p.add_argument("--port", type=int, default=8080, help="port (default 8080; next free if busy)")
    p.add_argument("--speed", type=float, default=1.0, help="replay speed factor (default 1)")
    p.add_argument("--paused", action="store_true", help="start paused")
    _marker_options(p)
    _session_options(p)

    p = sub.add_parser("replay", help="run a session through the whole pipeline")
    _input_options(p, required=False)
    p.add_argument("--headless", action="store_true", help="no viewer; as fast as possible")
    p.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    p.add_argument("--rrd", type=Path, help="also write a rerun recording to this .rrd file")
    p.add_argument("--host", default="127.0.0.1", help="viewer address (without --headless)")
    p.add_argument("--port", type=int, default=8080, help="viewer port (without --headless)")
    _marker_options(p)
    _session_options(p)

    p = sub.add_parser(
        "decode",
        help="print the engage/release events of a session",
        description="Print the engage/release events of a recorded session, an input "
        "driver (--input KIND:ARG), or an ArUco marker in a video, an image folder or a "
        "camera: decode VIDEO_OR_DIR --input marker --camera CALIB.yaml.",
    )
    _input_options(p, required=False)
    p.add_argument("--json", action="store_true", help="one JSON object per event per line")
    _marker_options(p)
    _session_options(p)

    p = sub.add_parser("synth", help="make synthetic recorded sessions")
    ssub = p.add_subparsers(dest="synth_kind", required=True, metavar="KIND")
    _add_synth_hands_parser(ssub)
    _add_synth_markers_parser(ssub)
    _add_synth_two_stage_parser(ssub)
    _add_synth_master_parser(ssub)

    p = sub.add_parser("import", help="turn other data sets into recorded sessions")
    isub = p.add_subparsers(dest="import_kind", required=True, metavar="FORMAT")
    i = isub.add_parser(
        "jigsaws",
        help="JIGSAWS kinematics (76 columns, 30 Hz) -> a master-tool session",
        description="Convert a JIGSAWS kinematics file (kinematics/AllGestures/*.txt) into "
        "a master-tool session of both master tools; --transcription labels each sample "
        "with its gesture (see inputs/master/FORMAT.md).",
    )
    i.add_argument("file", type=Path, help="the kinematics .txt file")
    i.add_argument("--out", type=Path, required=True, help="session file to write (.jsonl)")
    i.add_argument("--transcription", type=Path, help="its transcription (START END G# lines)")
    i.add_argument("--json", action="store_true", help="print what was written as JSON")

    p = sub.add_parser("train", help="train the models the console ships")
    tsub = p.add_subparsers(dest="train_kind", required=True, metavar="MODEL")
    t = tsub.add_parser(
        "surgemes",
        help="the surgeme recognizer of adaptive motion scaling (a random forest)",
        description="Simulate ring-transfer trials of operators of mixed skill at fixed "
        "scaling, train the surgeme recognizer on their labelled kinematic windows, measure "
        "it on held-out trials (other seeds and skill levels) and write it as JSON.",
    )
    t.add_argument("--trials", type=int, default=16, help="training trials (default 16)")
    t.add_argument("--test-trials", type=int, default=6, help="held-out trials (default 6)")
    t.add_argument("--seed", type=int, default=0, help="first training seed, the forest's seed")
    t.add_argument(
        "--out", type=Path, help="model file to write (default: mapping/assets/surgemes.json)"
    )
    t.add_argument("--json", action="store_true", help="print the evaluation as JSON")

    p = sub.add_parser("sim", help="simulation utilities")
    simsub = p.add_subparsers(dest="sim_cmd", required=True, metavar="COMMAND")
    e = simsub.add_parser("export-mjcf", help="write the full scene as one MJCF file")
    e.add_argument("path", type=Path)
    e.add_argument("--plan", type=Path, help="navigation plan YAML (default: shipped)")

    p = sub.add_parser(
        "marker", help="write a printable ArUco marker (.png with its DPI, or A4 .pdf)"
    )
    p.add_argument("--id", type=int, required=True, help="marker id in the dictionary")
    p.add_argument(
        "--dictionary",
        default="DICT_4X4_50",
        help="predefined ArUco dictionary (default DICT_4X4_50)",
    )
    p.add_argument(
        "--size-mm", type=float, required=True, help="printed side of the black square [mm]"
    )
    p.add_argument("--out", type=Path, required=True, help="marker.png or marker.pdf")
    p.add_argument("--dpi", type=float, default=300.0, help="image resolution (default 300)")

    p = sub.add_parser("calibrate", help="calibrate a camera from photos of a ChArUco board")
    p.add_argument("images", nargs="+", type=Path, help="photos of the board")
    p.add_argument(
        "--charuco",
        nargs=4,
        required=True,
        metavar=("SQUARES_X", "SQUARES_Y", "SQUARE_MM", "MARKER_MM"),
        help="the board",
    )
    p.add_argument(
        "--dictionary", default="DICT_4X4_50", help="the board's dictionary (default DICT_4X4_50)"
    )
    p.add_argument("--out", type=Path, required=True, help="calibration to write (OpenCV YAML)")
    p.add_argument("--json", action="store_true", help="print the result as JSON")

    p = sub.add_parser("aruco-pose", help="pose of each ArUco marker in one image")
    p.add_argument("image", type=Path, help="the photo")
    p.add_argument(
        "--camera", type=Path, required=True, help="calibration YAML (contactless calibrate)"
    )
    p.add_argument(
        "--marker-length-mm", type=float, required=True, help="side of the black square [mm]"
    )
    p.add_argument(
        "--dictionary",
        default="DICT_4X4_50",
        help="predefined ArUco dictionary (default DICT_4X4_50)",
    )
    p.add_argument("--json", action="store_true", help="print a JSON list")

    p = sub.add_parser("measure", help="replay sessions and tabulate their errors per target")
    p.add_argument(
        "paths",
        nargs="+",
        type=Path,
        metavar="PATH",
        help="session files, or folders (every session found under them)",
    )
    p.add_argument(
        "--format", choices=["md", "csv", "json"], default="md", help="table format (default: md)"
    )
    p.add_argument(
        "--progress", action="store_true", help="progress bar on stderr even when not a terminal"
    )
    _session_options(p)

    p = sub.add_parser(
        "bench",
        help="measure replay speed and pipeline cost",
        description="Replay a session headless against bare mj_step (bench [SESSION]), "
        "time the marker pipeline against bare ArUco detection on rendered frames "
        "(bench marker), compare fixed and adaptive motion scaling on simulated "
        "operators (bench scaling), or the contactless commands with their speed scaling "
        "off and on (bench commands). A session file named 'marker', 'scaling' or "
        "'commands' is given as ./marker.",
    )
    p.add_argument(
        "session",
        nargs="?",
        type=_bench_target,
        metavar="SESSION|marker|scaling|commands",
        help="session to replay (default: shipped), or the word marker, scaling or commands",
    )
    p.add_argument(
        "--trials",
        type=int,
        default=None,
        help="scaling: simulated operators (default 20); commands: seeds per target (default 5)",
    )
    p.add_argument("--seed", type=int, default=0, help="scaling, commands: the operators' seed")
    p.add_argument(
        "--kind",
        choices=["hands", "two-stage", "both"],
        default="both",
        help="commands: gestures alone, the two-stage run, or both (default)",
    )
    p.add_argument(
        "--targets",
        help="commands: comma-separated plan targets (default: every target of the plan)",
    )
    p.add_argument(
        "--plot", type=Path, help="scaling: also draw the box plots of the metrics (.png)"
    )
    p.add_argument(
        "--repeat",
        type=int,
        default=None,
        help="runs per figure; the best is kept (default 3; marker: 5)",
    )
    p.add_argument(
        "--frames",
        type=int,
        default=None,
        help="marker: rendered frames per resolution (default 120)",
    )
    p.add_argument("--json", action="store_true")
    return ap


# `bench marker` is the marker benchmark, not a file; a session file named "marker" is
# given as ./marker (compared as typed: pathlib would turn "./marker" into "marker").
_BENCH_MARKER = "marker"
_BENCH_SCALING = "scaling"
_BENCH_COMMANDS = "commands"


def _bench_target(text: str) -> str | Path:
    return text if text in (_BENCH_MARKER, _BENCH_SCALING, _BENCH_COMMANDS) else Path(text)


def _session_config(args: argparse.Namespace):
    from console.session import SessionConfig

    if args.debounce_frames < 1:
        raise ConsoleError(f"--debounce-frames must be at least 1, not {args.debounce_frames}")
    if not args.timeout_s > 0:
        raise ConsoleError(f"--timeout-s must be positive, not {args.timeout_s}")
    return SessionConfig(
        required_frames=args.debounce_frames,
        timeout_s=args.timeout_s,
        gestures_path=args.gestures,
        mapping_path=args.mapping,
        plan_path=args.plan,
        robot_config_path=args.robot_config,
        target=args.target,
        marker_config_path=getattr(args, "marker_config", None),
        marker_id=getattr(args, "marker_id", None),
        handover_mode=getattr(args, "handover", None),
        scaling=getattr(args, "scaling", None),
        fixed_ratio=_fixed_ratio(args),
        scaling_config_path=getattr(args, "scaling_config", None),
        task_path=getattr(args, "task", None),
        operator_history_path=getattr(args, "operator_history", None),
        command_scaling=getattr(args, "command_scaling", None),
        command_scaling_path=getattr(args, "command_scaling_config", None),
    )


def _fixed_ratio(args: argparse.Namespace) -> float:
    r = getattr(args, "fixed_ratio", 0.2)
    if not 0.0 < r <= 1.0:
        raise ConsoleError(f"--fixed-ratio must be in (0, 1], not {r}")
    return float(r)


_MARKER_USAGE = "decode VIDEO_OR_DIR_OR_CAMERA --input marker --camera CALIB.yaml"


def _marker_overrides(args: argparse.Namespace) -> dict[str, Any]:
    """The marker driver's config fields set by --camera, --marker-length-mm, --marker-id."""
    out: dict[str, Any] = {}
    if getattr(args, "camera", None) is not None:
        out["camera_path"] = args.camera
    length_mm = getattr(args, "marker_length_mm", None)
    if length_mm is not None:
        if not 0.0 < length_mm < float("inf"):
            raise ConsoleError(f"--marker-length-mm must be positive, not {length_mm}")
        out["marker_length_m"] = length_mm * 1e-3
    marker_id = getattr(args, "marker_id", None)
    if marker_id is not None:
        if marker_id < 0:
            raise ConsoleError(f"--marker-id must be >= 0, not {marker_id}")
        out["marker_id"] = marker_id
    return out


def _driver(args: argparse.Namespace):
    driver, name = _open_driver(args)
    # The decoder's options need a marker stream; the camera's need a marker driver.
    streams = getattr(driver, "streams", ("hands",))
    camera_opts = [
        o
        for o, v in (("--camera", "camera"), ("--marker-length-mm", "marker_length_mm"))
        if getattr(args, v, None) is not None
    ]
    decoder_opts = [
        o
        for o, v in (("--marker-id", "marker_id"), ("--marker-config", "marker_config"))
        if getattr(args, v, None) is not None
    ]
    has_camera = driver.kind == "marker" or any(
        getattr(d, "kind", None) == "marker" for d in getattr(driver, "drivers", ())
    )
    if camera_opts and not has_camera:
        raise ConsoleError(
            f"{' and '.join(camera_opts)} {'is' if len(camera_opts) == 1 else 'are'} for a "
            "marker camera, video or image folder "
            f"(a recorded session has its own): {PROG} {_MARKER_USAGE}"
        )
    if decoder_opts and "marker" not in streams:
        raise ConsoleError(
            f"{' and '.join(decoder_opts)} {'needs' if len(decoder_opts) == 1 else 'need'} "
            "marker input (--input marker, or a session "
            f"with a marker stream): {PROG} {_MARKER_USAGE}"
        )
    return driver, name


def _open_driver(args: argparse.Namespace):
    import inputs
    import recordings

    overrides = _marker_overrides(args)
    specs: list[str] = list(args.input or [])
    if len(specs) > 1:
        return _merged_driver(args, specs, overrides)
    spec = specs[0] if specs else None
    if spec and spec.strip() == "marker":
        # `--input marker`: the positional argument is the source (video, folder, camera).
        from inputs.marker.driver import MarkerDriver, MarkerSourceConfig

        if args.session is None:
            raise ConsoleError(f"--input marker needs a source: {PROG} {_MARKER_USAGE}")
        if "camera_path" not in overrides:
            raise ConsoleError(
                f"--input marker needs --camera CALIB.yaml (see `{PROG} calibrate`): "
                f"{PROG} {_MARKER_USAGE}"
            )
        source = str(args.session)
        return MarkerDriver(MarkerSourceConfig(source, **overrides)), f"marker:{source}"
    if spec and args.session:
        raise ConsoleError("give either a session file or --input, not both")
    if spec:
        driver = inputs.create(spec)
        if overrides and driver.kind == "marker":
            driver = inputs.create(spec, **overrides)
        return driver, spec
    path = args.session or recordings.DEFAULT_SESSION
    return inputs.for_file(path), Path(path).stem


def _merged_driver(args: argparse.Namespace, specs: list[str], overrides: dict[str, Any]):
    """Several `--input`s attached together (hands and marker: two-stage operation)."""
    import inputs
    from inputs.registry import parse_spec
    from inputs.streams import MergedDriver

    if args.session is not None:
        raise ConsoleError("give either a session file or --input, not both")
    drivers = []
    for spec in specs:
        kind, _ = parse_spec(spec)
        if kind == "marker" and ":" not in spec:
            raise ConsoleError(
                "with several --input, give the marker as --input marker:SOURCE,camera=C.yaml"
            )
        driver = inputs.create(spec)
        if overrides and driver.kind == "marker":
            driver = inputs.create(spec, **overrides)
        drivers.append(driver)
    streams = [s for d in drivers for s in getattr(d, "streams", ("hands",))]
    if len(set(streams)) != len(streams):
        raise ConsoleError(
            f"--input: two inputs give the same stream ({', '.join(streams)}); attach at "
            "most one hand input and one marker input"
        )
    return MergedDriver(drivers), " + ".join(specs)


def _make_session(args: argparse.Namespace, observers=()):
    from console.session import Session

    driver, name = _driver(args)
    return Session(_session_config(args), driver=driver, observers=observers, name=name)


def cmd_replay(args: argparse.Namespace) -> int:
    if not args.headless:
        return cmd_serve(args)
    observers = []
    if args.rrd:
        from console.record import RerunRecorder

        observers.append(RerunRecorder(args.rrd))
    session = _make_session(args, observers)
    summary = session.run()
    _report_messages(summary)
    if args.json:
        print(json.dumps(summary))
    else:
        _print_summary(summary)
    return 0


def _report_messages(summary: dict[str, Any]) -> None:
    msgs = summary.get("messages", [])
    for m in msgs[:20]:
        print(f"{PROG}: {m['level']}: t={m['t']:.3f} s: {m['text']}", file=sys.stderr)
    if len(msgs) > 20:
        print(f"{PROG}: ... and {len(msgs) - 20} more messages", file=sys.stderr)


def _print_summary(s: dict[str, Any]) -> None:
    print(f"session            {s['session']}")
    print(f"frames             {s['frames']} ({s['rejected_frames']} rejected)")
    print(f"duration           {s['duration_s']:.3f} s (replayed in {s['wall_s']:.3f} s)")
    print(f"events             {len(s['events'])}")
    for e in s["events"]:
        print(
            f"  t={e['t']:8.3f} s  frame {e['frame_id']:6d}  {e['event']:7s} {e['command']} ({e['reason']})"
        )
    print(f"target             {s['target']}")
    print(f"tip error          {s['tip_error_mm']:.2f} mm")
    print(f"axis error         {s['axis_error_deg']:.2f} deg")
    print(f"max tip speed      {s['max_tip_speed_m_s']:.3f} m/s")
    print(f"max joint speed    {100 * s['max_joint_speed_ratio']:.1f} % of limit")
    print(f"robot status       {s['robot_status']}")
    for h in s.get("handovers", []):
        print(
            f"hand-over          t={h['t']:.3f} s  {h['from']} -> {h['to']} ({h['why']}, "
            f"tip {h['distance_mm']:.1f} mm from target)"
        )


def cmd_decode(args: argparse.Namespace) -> int:
    from console.decode_only import decode_events

    driver, _ = _driver(args)
    config = _session_config(args)
    for event in decode_events(driver, config):
        if args.json:
            print(json.dumps(event.to_json()), flush=False)
        else:
            print(
                f"t={event.t_s:8.3f} s  frame {event.frame_id:6d}  "
                f"{event.kind.value:7s} {event.command.value} ({event.reason.value})"
            )
    return 0


def cmd_serve(args: argparse.Namespace) -> int:
    from console.viewer import serve

    if not getattr(args, "speed", 1.0) > 0:
        raise ConsoleError(f"--speed must be positive, not {args.speed}")
    return serve(
        lambda: _make_session(args),
        host=args.host,
        port=args.port,
        speed=getattr(args, "speed", 1.0),
        paused=getattr(args, "paused", False),
    )


def cmd_sim(args: argparse.Namespace) -> int:
    from sim.plan import default_plan, load_plan
    from sim.scene import export_mjcf

    plan = load_plan(args.plan) if args.plan else default_plan()
    export_mjcf(args.path, plan)
    print(f"wrote {args.path}")
    return 0


def cmd_bench(args: argparse.Namespace) -> int:
    if args.session == _BENCH_COMMANDS:
        from console.bench_commands import run as run_bench_commands

        return run_bench_commands(args)
    if args.session == _BENCH_SCALING:
        from console.bench_scaling import run as run_bench_scaling

        if args.trials is None:
            args.trials = 20
        return run_bench_scaling(args)
    if args.session == _BENCH_MARKER:
        from console.bench import run_bench_marker

        if args.frames is not None and args.frames < 1:
            raise ConsoleError(f"--frames must be at least 1, not {args.frames}")
        if args.repeat is not None and args.repeat < 1:
            raise ConsoleError(f"--repeat must be at least 1, not {args.repeat}")
        return run_bench_marker(args)
    if args.frames is not None:
        raise ConsoleError(f"--frames is for the marker benchmark: {PROG} bench marker --frames N")
    from console.bench import run_bench

    return run_bench(args)


def cmd_synth(args: argparse.Namespace) -> int:
    if args.synth_kind == "markers":
        from console import synth_markers

        return synth_markers.run(args)
    if args.synth_kind == "two-stage":
        from console import synth_two_stage

        return synth_two_stage.run(args)
    if args.synth_kind == "master":
        from console import synth_master

        return synth_master.run(args)
    from console import synth

    return synth.run(args)


def cmd_import(args: argparse.Namespace) -> int:
    from console import import_cmd

    return import_cmd.run(args)


def cmd_train(args: argparse.Namespace) -> int:
    from console import train_cmd

    return train_cmd.run(args)


def cmd_measure(args: argparse.Namespace) -> int:
    from console.measure import run_measure

    return run_measure(args)


def cmd_marker_tool(args: argparse.Namespace) -> int:
    from console import marker_tools

    return {
        "marker": marker_tools.cmd_marker,
        "calibrate": marker_tools.cmd_calibrate,
        "aruco-pose": marker_tools.cmd_aruco_pose,
    }[args.cmd](args)


COMMANDS = {
    "serve": cmd_serve,
    "replay": cmd_replay,
    "decode": cmd_decode,
    "sim": cmd_sim,
    "bench": cmd_bench,
    "synth": cmd_synth,
    "import": cmd_import,
    "train": cmd_train,
    "measure": cmd_measure,
    "marker": cmd_marker_tool,
    "calibrate": cmd_marker_tool,
    "aruco-pose": cmd_marker_tool,
}


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return COMMANDS[args.cmd](args)
    except USER_ERRORS as e:
        print(f"{PROG}: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:
        return 0


if __name__ == "__main__":
    sys.exit(main())
