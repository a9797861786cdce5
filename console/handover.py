"""Two-stage operation (paper 2.5): which input moves the needle.

Gestures move it fast over large distances; the marker fine-tunes it near its target. When
a session takes both, exactly one of them owns the motion at a time:

* `auto` (the default): the marker owns it once the tip is within `near_mm` of the active
  target, the gestures once it is further than `far_mm` (the band between keeps whichever
  owns it, so the owner does not flap at the boundary);
* `gesture` / `marker`: the operator's explicit choice (the viewer's switch).

A hand-over never makes the needle jump: it happens only when the outgoing input has
nothing engaged, its mapping is at rest (a coarse ramp has run down, a jog has played
out) and the tip has come to rest (below `REST_SPEED_M_S`), and the incoming input starts
from rest, its counters cleared, so its first command
needs its full 30 frames. In `auto` the hand-over waits for the operator to release the
outgoing command; an explicit switch releases it (reason `handover`) and lets its ramp run
down first. The input that does not own the motion is still decoded (the viewer shows it,
the marker's neutral pose is captured) but its frames match nothing (reason `not_owner`).
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass
from pathlib import Path

from mapping.coarse import DEFAULT_MAPPING_PATH
from sim.errors import ConfigError
from sim.yamlio import YamlDoc

# The tip is at rest for a hand-over below this speed [m/s].
REST_SPEED_M_S = 1e-3


class HandoverMode(enum.StrEnum):
    AUTO = "auto"
    GESTURE = "gesture"
    MARKER = "marker"


@dataclass(frozen=True)
class HandoverConfig:
    """YAML section `handover` of the mapping file.

    Attributes:
        mode: who owns the motion at the start: auto (by distance), gesture or marker.
        near_mm: in auto mode the marker takes over within this distance of the target [mm].
        far_mm: ... and the gestures take it back beyond this distance [mm] (>= near_mm).

    Raises:
        ConfigError: naming the field.
    """

    mode: HandoverMode = HandoverMode.AUTO
    near_mm: float = 5.0
    far_mm: float = 10.0

    def __post_init__(self) -> None:
        for name in ("near_mm", "far_mm"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float) or not 0.0 < v < math.inf:
                raise ConfigError(f"expected a number > 0, got {v!r}", field=f"handover.{name}")
        if self.far_mm < self.near_mm:
            raise ConfigError(
                f"far_mm ({self.far_mm:g}) must be at least near_mm ({self.near_mm:g})",
                field="handover.far_mm",
            )
        try:
            object.__setattr__(self, "mode", HandoverMode(self.mode))
        except ValueError:
            raise ConfigError(
                f"expected one of {', '.join(m.value for m in HandoverMode)}, got {self.mode!r}",
                field="handover.mode",
            ) from None


def load_handover_config(path: str | Path | None = None) -> HandoverConfig:
    """The `handover` section of a mapping YAML (defaults when the section is absent).

    Raises:
        ConfigError: naming the file, line and key of the first problem.
    """
    doc = YamlDoc.from_file(path or DEFAULT_MAPPING_PATH)
    root = doc.root().mapping()
    if not root.has("handover"):
        return HandoverConfig()
    sec = root.key("handover").mapping(allowed=("mode", "near_mm", "far_mm"))
    d = HandoverConfig()
    mode = sec.key("mode", default=d.mode.value).choice([m.value for m in HandoverMode])
    near = sec.key("near_mm", default=d.near_mm).number(positive=True)
    far_v = sec.key("far_mm", default=d.far_mm)
    far = far_v.number(positive=True)
    if far < near:
        raise far_v.error(f"must be at least near_mm ({near:g})")
    return HandoverConfig(HandoverMode(mode), near, far)


def wanted_owner(
    mode: HandoverMode, owner: HandoverMode, distance_mm: float, config: HandoverConfig
) -> HandoverMode:
    """The input that should own the motion (`GESTURE` or `MARKER`).

    Args:
        mode: the switch: auto, or an explicit input.
        owner: the input that owns it now.
        distance_mm: tip to active target [mm].
        config: the thresholds.
    """
    if mode is not HandoverMode.AUTO:
        return mode
    if distance_mm <= config.near_mm:
        return HandoverMode.MARKER
    if distance_mm > config.far_mm:
        return HandoverMode.GESTURE
    return owner


@dataclass(frozen=True)
class Handover:
    """One change of the input that moves the needle.

    Attributes:
        t_s: session time [s].
        from_source: "gesture" or "marker".
        to_source: the new owner.
        why: "distance" (auto mode) or "switch" (the operator's choice).
        distance_mm: tip to target at that moment [mm].
        tip_speed_m_s: the tip's speed at that moment [m/s] (the hand-over waits for rest).
    """

    t_s: float
    from_source: str
    to_source: str
    why: str
    distance_mm: float
    tip_speed_m_s: float

    def to_json(self) -> dict[str, object]:
        return {
            "t": round(self.t_s, 6),
            "from": self.from_source,
            "to": self.to_source,
            "why": self.why,
            "distance_mm": round(self.distance_mm, 3),
            "tip_speed_m_s": round(self.tip_speed_m_s, 6),
        }
