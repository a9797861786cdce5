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
