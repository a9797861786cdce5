#!/usr/bin/env bash
# Regenerates the shipped sessions (see README.md here). Deterministic: same seeds, same files.
set -euo pipefail
cd "$(dirname "$0")"
C=${CONTACTLESS:-contactless}
$C synth hands --target T1 --seed 1 --out default.jsonl
$C synth hands --target T2 --seed 2 --hand-size 0.85 --out to_T2_small_hand.jsonl
$C synth hands --target T3 --seed 3 --hand-size 1.15 --out to_T3_large_hand.jsonl
$C synth hands --target T4 --seed 4 --out to_T4.jsonl
$C synth hands --target T2 --seed 5 --lost-frames 0.02 --lost-hands 0.01 --noise-mm 1.2 --out to_T2_noisy.jsonl
$C synth hands --script all-commands --seed 6 --out all_commands.jsonl
# Two-stage (gestures, then the hand-held marker in front of a 30 Hz camera): contactless-session files.
$C synth two-stage --target T1 --seed 7 --out two_stage_T1.jsonl
$C synth two-stage --target T2 --seed 8 --hand-size 0.85 --out two_stage_T2.jsonl
$C synth two-stage --target T3 --seed 9 --hand-size 1.15 --tremor-mm 1.0 --tremor-deg 0.6 --out two_stage_T3.jsonl
$C synth two-stage --target T4 --seed 10 --corner-noise-px 0.15 --out two_stage_T4.jsonl
