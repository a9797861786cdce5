"""A master-slave transfer task: where the instruments start, the critical areas, the steps.

Modelled on the ring transfer of the self-adaptive motion scaling paper (its Fig. 4): the
right arm takes the ring A -> B -> C, hands it over to the left arm, which takes it
D -> E -> F. The critical areas are the pegs (the paper's q = 6 areas where the tools meet
the tissue); the adaptive ratio shrinks near them. The shipped layout is
`sim/assets/ring_transfer.yaml`.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np
import numpy.typing as npt

from sim.yamlio import YamlDoc

Arm = Literal["left", "right"]
Action = Literal["grasp", "release", "hold", "transfer"]
ARMS: tuple[Arm, ...] = ("left", "right")
ACTIONS: tuple[str, ...] = ("grasp", "release", "hold", "transfer")
HANDOVER = "handover"

DEFAULT_TASK_PATH = Path(__file__).with_name("assets") / "ring_transfer.yaml"


@dataclass(frozen=True)
class TaskStep:
    """Move one arm to a place and act there.

    Attributes:
        arm: which instrument.
        to: a critical area's name, or "handover".
        action: what it does once there: grasp or release the ring, hold still (waiting
            for the other arm), or take the ring over from the other arm (transfer).
    """

    arm: Arm
    to: str
    action: Action


@dataclass(frozen=True, eq=False)
class TransferTask:
    """The task's geometry and its steps, in the robot base frame [m].

    Attributes:
        name: what to call it.
        start_m: arm -> (3,) where its tip starts.
        critical_areas_m: name -> (3,) centre of each critical area (a peg).
        handover_m: (3,) where the ring changes hands.
        tolerance_m: an instrument within this of a place is at it.
        steps: in order.
    """

    name: str
    start_m: dict[str, npt.NDArray[np.float64]]
    critical_areas_m: dict[str, npt.NDArray[np.float64]]
    handover_m: npt.NDArray[np.float64]
    tolerance_m: float
    steps: tuple[TaskStep, ...]

    def place_m(self, name: str) -> npt.NDArray[np.float64]:
        """(3,) the position of a critical area or of the hand-over point."""
        if name == HANDOVER:
            return self.handover_m
        return self.critical_areas_m[name]

    @property
    def centres_m(self) -> npt.NDArray[np.float64]:
        """(q, 3) the critical areas' centres, in name order of the file."""
        return np.array(list(self.critical_areas_m.values()), dtype=np.float64)

    def nearest_area_mm(self, p_m: npt.ArrayLike) -> float:
        """Distance from `p_m` to the nearest critical area's centre [mm]."""
        d = self.centres_m - np.asarray(p_m, dtype=np.float64)
        return float(np.sqrt((d * d).sum(axis=1)).min() * 1e3)


def load_task(path: str | Path | None = None) -> TransferTask:
    """Read a task YAML (the shipped ring transfer when `path` is None).

    Raises:
        ConfigError: naming the file, line and key of the first problem.
    """
    doc = YamlDoc.from_file(path or DEFAULT_TASK_PATH)
    root = doc.root().mapping(
        allowed=("name", "start", "critical_areas", "handover", "tolerance_m", "steps")
    )
    name = root.key("name").string()
    start_v = root.key("start").mapping(allowed=ARMS)
    start = {arm: start_v.key(arm).vector(3) for arm in ARMS}
    areas_v = root.key("critical_areas").mapping()
    if not areas_v.value:
        raise areas_v.error("needs at least one critical area")
    areas: dict[str, npt.NDArray[np.float64]] = {}
    for key in areas_v.value:
        if str(key) == HANDOVER:
            raise areas_v.key(str(key)).error(f"'{HANDOVER}' is reserved for the hand-over point")
        areas[str(key)] = areas_v.key(str(key)).vector(3)
    handover = root.key("handover").vector(3)
    tol = root.key("tolerance_m").number(positive=True, max_value=0.05)
    steps = []
    for i, sv in enumerate(root.key("steps").sequence(min_len=1)):
        sv.mapping(allowed=("arm", "to", "action"))
        arm = sv.key("arm").choice(ARMS)
        to_v = sv.key("to")
        to = to_v.string()
        if to != HANDOVER and to not in areas:
            raise to_v.error(
                f"step {i + 1}: no place {to!r}; places: {', '.join([*areas, HANDOVER])}"
            )
        action = sv.key("action").choice(ACTIONS)
        steps.append(TaskStep(arm, to, action))  # type: ignore[arg-type]
    return TransferTask(name, start, areas, handover, tol, tuple(steps))


def default_task() -> TransferTask:
    return load_task(DEFAULT_TASK_PATH)
