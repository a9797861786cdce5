"""The shipped recorded sessions (see README.md in this folder)."""

from __future__ import annotations

from pathlib import Path

FOLDER = Path(__file__).resolve().parent
DEFAULT_SESSION = FOLDER / "default.jsonl"


def sessions() -> list[Path]:
    """Every shipped session file, sorted by name."""
    return sorted(FOLDER.glob("*.jsonl"))


__all__ = ["DEFAULT_SESSION", "FOLDER", "sessions"]
