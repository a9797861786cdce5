"""`contactless import` (parser in `console.cli`): turn other data sets into sessions.

    contactless import jigsaws Suturing_B001.txt --out suturing_b001.jsonl \\
        --transcription transcriptions/Suturing_B001.txt

writes a master-tool session (`inputs/master/FORMAT.md`) from a JIGSAWS kinematics file,
each sample labelled with its gesture when a transcription is given.
"""

from __future__ import annotations

import argparse
import json

from console.errors import ConsoleError


def run(args: argparse.Namespace) -> int:
    """Import the file `args.file` as `args.import_kind`; print what was written."""
    if args.import_kind != "jigsaws":  # pragma: no cover - argparse offers only these
        raise ConsoleError(f"unknown import format {args.import_kind!r}; known: jigsaws")
    from inputs.master.jigsaws import import_jigsaws

    done = import_jigsaws(args.file, args.out, transcription=args.transcription)
    if args.json:
        print(json.dumps(done.to_json()))
        return 0
    print(f"wrote {done.out}")
    print(f"frames             {done.frames} at {done.rate_hz:g} Hz ({done.source})")
    print(f"duration           {done.duration_s:.3f} s")
    labels = ", ".join(f"{k} {v}" for k, v in done.surgemes.items())
    print(f"labelled frames    {done.labelled_frames}" + (f" ({labels})" if labels else ""))
    return 0
