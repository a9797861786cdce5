"""`contactless synth markers` (parser in `console.cli`): render marker videos (or image folders) with known poses.

The scripted marker (`inputs.marker.synth`) is imaged by an ideal synthetic camera; the
session is written with its camera calibration and its ground truth beside it, so it
decodes straight away:

    contactless synth markers --out take.mkv
    contactless decode take.mkv --input marker --camera take_camera.yaml --marker-length-mm 50
"""

from __future__ import annotations

import argparse
import json
import math
import re
import time
from typing import Any

from console.errors import ConsoleError
from inputs.errors import InputError
from inputs.marker.synth import BUILTIN_SCRIPTS, MarkerSynthConfig, write_marker_session

GENERATOR = "contactless synth markers"

# MarkerSynthConfig field -> the option that sets it, for error messages.
_OPTION_OF = {
    "rate_hz": "--rate-hz",
    "width": "--size",
    "height": "--size",
    "hfov_deg": "--hfov-deg",
    "marker_id": "--marker-id",
    "dictionary": "--dictionary",
    "marker_length_m": "--marker-length-mm",
    "blur_sigma_px": "--blur-px",
    "noise_sigma": "--noise",
    "lighting_drift": "--lighting-drift",
    "tremor_mm": "--tremor-mm",
    "tremor_deg": "--tremor-deg",
    "lost_frame_probability": "--lost-frames",
    "background": "--background",
}

_SIZE_RE = re.compile(r"^\s*(\d+)\s*[xX]\s*(\d+)\s*$")


def _size(text: str) -> tuple[int, int]:
    m = _SIZE_RE.match(text)
    if not m:
        raise ConsoleError(f"--size must be WIDTHxHEIGHT in pixels, e.g. 640x480, not {text!r}")
    return int(m.group(1)), int(m.group(2))


def synth_config(args: argparse.Namespace) -> MarkerSynthConfig:
    """The generator's config from the command line; errors name the option."""
    width, height = _size(args.size)
    length_mm = args.marker_length_mm
    if not 0.0 < length_mm < math.inf:
        raise ConsoleError(f"--marker-length-mm must be positive, not {length_mm}")
    try:
        return MarkerSynthConfig(
            rate_hz=args.rate_hz,
            width=width,
            height=height,
            hfov_deg=args.hfov_deg,
            marker_id=args.marker_id,
            dictionary=args.dictionary,
            marker_length_m=length_mm * 1e-3,
            background=args.background,
            blur_sigma_px=args.blur_px,
            noise_sigma=args.noise,
            lighting_drift=args.lighting_drift,
            tremor_mm=args.tremor_mm,
            tremor_deg=args.tremor_deg,
            lost_frame_probability=args.lost_frames,
            seed=args.seed,
        )
    except InputError as e:
        option = _OPTION_OF.get(e.field or "", e.field or "an option")
        raise ConsoleError(f"{option}: {e.reason}") from None


def run(args: argparse.Namespace) -> int:
    """Write the session and print what was written."""
    config = synth_config(args)
    if not 0.0 < args.hold_s < math.inf:
        raise ConsoleError(f"--hold-s must be positive, not {args.hold_s}")
    script = BUILTIN_SCRIPTS[args.script](hold_s=args.hold_s)
    t0 = time.perf_counter()
    written = write_marker_session(
        args.out,
        script,
        config,
        header_extra={"generator": GENERATOR, "hold_s": args.hold_s},
    )
    wall_s = time.perf_counter() - t0
    info: dict[str, Any] = {
        "images": str(written.images),
        "camera": str(written.camera),
        "truth": str(written.truth),
        "frames": written.frames,
        "visible_frames": written.visible_frames,
        "codec": written.codec,
        "bytes": written.bytes,
        "script": script.name,
        "duration_s": round(script.duration_s, 6),
        "render_fps": round(written.frames / wall_s, 1) if wall_s > 0 else None,
    }
    rate = "" if written.codec != "png" or args.rate_hz == 30.0 else f",rate_hz={args.rate_hz:g}"
    source = f"marker:{written.images}{rate}" if rate else None
    decode = (
        f"contactless decode --input {source},camera={written.camera},"
        f"length_m={config.marker_length_m:g}"
        if source
        else f"contactless decode {written.images} --input marker --camera {written.camera} "
        f"--marker-length-mm {args.marker_length_mm:g}"
    )
    info["decode"] = decode
    if args.json:
        print(json.dumps(info))
    else:
        print(
            f"wrote {info['images']} ({written.frames} frames, {written.codec}, "
            f"{written.bytes / 1e6:.1f} MB, {info['render_fps']} frames/s)"
        )
        print(f"wrote {info['camera']}")
        print(f"wrote {info['truth']}")
        print(f"decode with: {decode}")
    return 0


__all__ = ["GENERATOR", "run", "synth_config"]
