"""Gesture decoding (paper 2.3.2): finger states, palm direction, the gesture table.

Finger state (paper eq. 1): s_i = 1 when the distance from fingertip to the hand root
(the wrist) is at least a threshold. The paper's threshold is absolute; here it is a
fraction of that same finger's skeletal length (wrist to the metacarpal base plus its four
bones) measured in the same frame, so one threshold holds for small and large hands alike
(a straight finger gives a ratio near 1, a curled one about 0.45).

Palm direction (paper eqs. 2-5): the cosine similarity of the palm normal with the six
device axes; the best axis wins if its similarity reaches a minimum, else "none".
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import numpy.typing as npt

from console.commands import Command, Reason
from inputs.frames import Frame, Hand, HandFrame, HandType
from sim.yamlio import YamlDoc, YamlValue


class PalmDirection(enum.StrEnum):
    """Where the palm faces, in the Leap device frame (+x right, +y up, +z toward the operator)."""

    DOWN = "down"
    UP = "up"
    LEFT = "left"
    RIGHT = "right"
    TOWARD = "toward"
    AWAY = "away"
    NONE = "none"


# The six device axes a palm can face, as unit vectors.
PALM_AXES: dict[PalmDirection, tuple[float, float, float]] = {
    PalmDirection.DOWN: (0.0, -1.0, 0.0),
    PalmDirection.UP: (0.0, 1.0, 0.0),
    PalmDirection.LEFT: (-1.0, 0.0, 0.0),
    PalmDirection.RIGHT: (1.0, 0.0, 0.0),
    PalmDirection.TOWARD: (0.0, 0.0, 1.0),
    PalmDirection.AWAY: (0.0, 0.0, -1.0),
}
_AXIS_NAMES = list(PALM_AXES)

# Aliases a table may use for a hand-relative facing; "inward" for the right hand is the
# palm toward the body's midline, i.e. facing -x.
_PALM_ALIASES: dict[tuple[str, str], PalmDirection] = {
    ("right", "inward"): PalmDirection.LEFT,
    ("left", "inward"): PalmDirection.RIGHT,
    ("right", "outward"): PalmDirection.RIGHT,
    ("left", "outward"): PalmDirection.LEFT,
}

FINGER_NAMES = ("index", "middle", "ring", "pinky")


def palm_direction(normal: npt.NDArray[np.float64], min_similarity: float) -> PalmDirection:
    """The device axis the palm normal is most similar to, or NONE below `min_similarity`."""
    # Per-frame hot path: the axes are the signed unit vectors, so the cosine similarities
    # are the normal's components over its length; plain floats beat numpy at this size.
    x, y, z = float(normal[0]), float(normal[1]), float(normal[2])
    norm = math.sqrt(x * x + y * y + z * z)
    if not norm > 0.0:
        return PalmDirection.NONE
    sims = (-y, y, -x, x, z, -z)  # in the order of PALM_AXES
    best = max(range(6), key=sims.__getitem__)
    return _AXIS_NAMES[best] if sims[best] >= min_similarity * norm else PalmDirection.NONE


def extension_ratios(hand: Hand) -> tuple[float, float, float, float]:
    """Tip-to-wrist distance over skeletal length for index, middle, ring, pinky."""
    # Per-frame hot path: on 4 x 4 bones, plain floats and math.dist take a third of the
    # time of the numpy version (6 us against 15 us per hand).
    bones = hand.bones_mm.tolist()
    wrist = hand.wrist_mm.tolist()
    dist = math.dist
    out = []
    for digit in bones[1:]:
        length = dist(digit[0][0], wrist)
        for prev_joint, next_joint in digit:
            length += dist(prev_joint, next_joint)
        out.append(dist(digit[3][1], wrist) / length if length > 0.0 else 0.0)
    return (out[0], out[1], out[2], out[3])


def finger_states(hand: Hand, extended_ratio: float) -> tuple[int, int, int, int]:
    """Paper eq. 1 for (s0, s1, s2, s3) = index, middle, ring, pinky; 1 = extended."""
    r = extension_ratios(hand)
    return (
        int(r[0] >= extended_ratio),
        int(r[1] >= extended_ratio),
        int(r[2] >= extended_ratio),
        int(r[3] >= extended_ratio),
    )


@dataclass(frozen=True, slots=True)
class HandRule:
    """A hand state S = (s0, s1, s2, s3, d) that a rule asks for (paper eqs. 4-5)."""

    hand: HandType
    palm: PalmDirection
    fingers: tuple[int, int, int, int]


@dataclass(frozen=True, slots=True)
class HandState:
    palm: PalmDirection
    fingers: tuple[int, int, int, int]

    def matches(self, rule: HandRule) -> bool:
        return self.palm == rule.palm and self.fingers == rule.fingers


@dataclass(frozen=True, slots=True)
class Candidate:
    """This frame's candidate command, or None with the reason it has none."""

    command: Command | None
    reason: Reason
    left: HandState | None = None
    right: HandState | None = None


@dataclass(frozen=True)
class GestureTable:
    """The enabling-hand rule and one rule per command (the shipped default: paper Fig. 6).

    Attributes:
        extended_ratio: finger extended when tip-to-wrist >= this fraction of its length.
        min_palm_similarity: cosine below which the palm faces "none".
        min_confidence: a hand tracked with lower confidence counts as not tracked.
        enabling: the rule the enabling hand must meet, or None for no enabling hand.
        commands: command -> rule.
    """

    extended_ratio: float
    min_palm_similarity: float
    min_confidence: float
    enabling: HandRule | None
    commands: dict[Command, HandRule]
    path: str = "<table>"

    def rule_for(self, command: Command) -> HandRule:
        return self.commands[command]


DEFAULT_TABLE_PATH = Path(__file__).resolve().parent.parent / "gestures.yaml"


def _parse_rule(v: YamlValue) -> HandRule:
    v.mapping(allowed=("hand", "palm", "fingers"))
    hand = v.key("hand").choice(("left", "right"))
    palm_v = v.key("palm")
    palm_raw = palm_v.string()
    palm = _PALM_ALIASES.get((hand, palm_raw))
    if palm is None:
        choices = [p.value for p in PalmDirection if p != PalmDirection.NONE]
        palm = PalmDirection(palm_v.choice([*choices, "inward", "outward"]))
    fv = v.key("fingers")
    items = fv.sequence()
    if len(items) != 4:
        raise fv.error("expected 4 values (index, middle, ring, pinky)")
    fingers = tuple(item.integer(min_value=0, max_value=1) for item in items)
    return HandRule(hand=hand, palm=palm, fingers=fingers)  # type: ignore[arg-type]


def load_gesture_table(path: str | Path | None = None) -> GestureTable:
    """Read a gesture table YAML (the shipped default when `path` is None).

    Raises:
        ConfigError: naming the file, line and key of the first problem.
    """
    doc = YamlDoc.from_file(path or DEFAULT_TABLE_PATH)
    root = doc.root().mapping(
        allowed=("extended_ratio", "min_palm_similarity", "min_confidence", "enabling", "commands")
    )
    ratio = root.key("extended_ratio").number(min_value=0.05, max_value=1.5)
    sim = root.key("min_palm_similarity").number(min_value=0.0, max_value=1.0)
    conf = root.key("min_confidence", default=0.0).number(min_value=0.0, max_value=1.0)
    en_v = root.key("enabling", default=None)
    enabling = None if en_v.value is None else _parse_rule(en_v)
    cmds_v = root.key("commands").mapping()
    if not cmds_v.value:
        raise cmds_v.error("must map at least one command to its gesture")
    commands: dict[Command, HandRule] = {}
    seen: dict[HandRule, Command] = {}
    for name in cmds_v.value:
        cv = cmds_v.key(str(name))
        try:
            cmd = Command(name)
        except ValueError:
            raise cv.error(
                f"unknown command {name!r}; valid commands: {', '.join(c.value for c in Command)}"
            ) from None
        rule = _parse_rule(cv)
        if rule in seen:
            raise cv.error(f"is the same gesture as '{seen[rule].value}'")
        if enabling is not None and rule == enabling:
            raise cv.error("is the same gesture as the enabling hand")
        seen[rule] = cmd
        commands[cmd] = rule
    return GestureTable(
        extended_ratio=ratio,
        min_palm_similarity=sim,
        min_confidence=conf,
        enabling=enabling,
        commands=commands,
        path=doc.source,
    )


class GestureDecoder:
    """Turns a hand frame into this frame's candidate command."""

    def __init__(self, table: GestureTable) -> None:
        self.table = table
        # Each hand's state is computed once per frame, then matched against every rule.
        self._rules = list(table.commands.items())

    def hand_state(self, hand: Hand) -> HandState:
        t = self.table
        return HandState(
            palm=palm_direction(hand.palm_normal, t.min_palm_similarity),
            fingers=finger_states(hand, t.extended_ratio),
        )

    def _tracked(self, frame: HandFrame, type_: HandType) -> Hand | None:
        h = frame.hand(type_)
        if h is None or h.confidence < self.table.min_confidence:
            return None
        return h

    def decode(self, frame: Frame) -> Candidate:
        if not isinstance(frame, HandFrame):
            return Candidate(None, Reason.REJECTED)
        left_h = self._tracked(frame, "left")
        right_h = self._tracked(frame, "right")
        left = self.hand_state(left_h) if left_h is not None else None
        right = self.hand_state(right_h) if right_h is not None else None
        states = {"left": left, "right": right}
        en = self.table.enabling
        if en is not None:
            s = states[en.hand]
            if s is None:
                return Candidate(None, Reason.HAND_LOST, left, right)
            if not s.matches(en):
                return Candidate(None, Reason.NOT_ENABLED, left, right)
        lost = False
        for cmd, rule in self._rules:
            s = states[rule.hand]
            if s is None:
                lost = True
            elif s.matches(rule):
                return Candidate(cmd, Reason.MATCH, left, right)
        return Candidate(None, Reason.HAND_LOST if lost else Reason.NO_MATCH, left, right)
