"""The navigation plan: where the phantom is and the targets to reach in it."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np
import numpy.typing as npt

from sim.errors import ConfigError
from sim.yamlio import YamlDoc, YamlValue

PhantomShape = Literal["ellipsoid", "box"]
PHANTOM_SHAPES: tuple[str, ...] = ("ellipsoid", "box")

DEFAULT_PLAN_PATH = Path(__file__).with_name("assets") / "default_plan.yaml"

# Entry and target closer than this are "the same point" (no direction).
_MIN_ENTRY_TARGET_M = 1e-3


def _transform_point(
    T: npt.NDArray[np.float64], p: npt.NDArray[np.float64]
) -> npt.NDArray[np.float64]:
    return T[:3, :3] @ p + T[:3, 3]


@dataclass(frozen=True, eq=False)
class Target:
    """One planned needle path, in the phantom frame.

    Attributes:
        name: unique within the plan.
        entry_phantom_m: (3,) skin entry point [m].
        target_phantom_m: (3,) target point inside [m].
        T_base_phantom: (4, 4) pose of the phantom in the robot base frame.
    """

    name: str
    entry_phantom_m: npt.NDArray[np.float64]
    target_phantom_m: npt.NDArray[np.float64]
    T_base_phantom: npt.NDArray[np.float64]

    @property
    def entry_base_m(self) -> npt.NDArray[np.float64]:
        """(3,) entry point in the base frame [m]."""
        return _transform_point(self.T_base_phantom, self.entry_phantom_m)

    @property
    def target_base_m(self) -> npt.NDArray[np.float64]:
        """(3,) target point in the base frame [m]."""
        return _transform_point(self.T_base_phantom, self.target_phantom_m)

    @property
    def direction_base(self) -> npt.NDArray[np.float64]:
        """(3,) unit vector from entry to target, base frame."""
        d = self.target_base_m - self.entry_base_m
        return d / np.linalg.norm(d)

    @property
    def depth_m(self) -> float:
        """Entry-to-target distance [m]."""
        return float(np.linalg.norm(self.target_phantom_m - self.entry_phantom_m))


@dataclass(frozen=True, eq=False)
class NavigationPlan:
    """A phantom placed in the robot base frame and an ordered list of targets.

    Attributes:
        name: plan name.
        T_base_phantom: (4, 4) phantom pose in the base frame (metres).
        phantom_shape: "ellipsoid" or "box".
        phantom_size_m: (3,) semi-axes (ellipsoid) or half sizes (box) [m].
        targets: the targets, in plan order.
        source: file the plan came from ("" if built in code).
    """

    name: str
    T_base_phantom: npt.NDArray[np.float64]
    phantom_shape: PhantomShape
    phantom_size_m: npt.NDArray[np.float64]
    targets: tuple[Target, ...]
    source: str = ""

    @property
    def target_names(self) -> tuple[str, ...]:
        return tuple(t.name for t in self.targets)

    def target(self, name: str) -> Target:
        """The target called `name`.

        Raises:
            ConfigError: if there is none; the message lists the available names.
        """
        for t in self.targets:
            if t.name == name:
                return t
        raise ConfigError(
            f"no target '{name}' in plan '{self.name}'; available targets: "
            + ", ".join(self.target_names),
            path=self.source or None,
        )


def rpy_deg_to_matrix(rpy_deg: npt.ArrayLike) -> npt.NDArray[np.float64]:
    """Rotation from roll, pitch, yaw (fixed axes x, y, z; R = Rz(y) Ry(p) Rx(r)).

    Args:
        rpy_deg: (3,) roll, pitch, yaw [deg].

    Returns:
        (3, 3) rotation matrix.
    """
    r, p, y = np.radians(np.asarray(rpy_deg, dtype=np.float64))
    cr, sr, cp, sp, cy, sy = (
        math.cos(r),
        math.sin(r),
        math.cos(p),
        math.sin(p),
        math.cos(y),
        math.sin(y),
    )
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def _parse_pose(v: YamlValue) -> npt.NDArray[np.float64]:
    v.mapping(allowed=("translation_m", "rpy_deg", "rotation"))
    T = np.eye(4)
    T[:3, 3] = v.key("translation_m").vector(3)
    if v.has("rotation") and v.has("rpy_deg"):
        raise v.key("rotation").error("give either 'rpy_deg' or 'rotation', not both")
    if v.has("rotation"):
        rv = v.key("rotation")
        rows = rv.sequence()
        if len(rows) != 3:
            raise rv.error(f"expected a 3x3 matrix (3 rows), got {len(rows)} rows")
        R = np.array([row.vector(3) for row in rows])
        if not (np.allclose(R @ R.T, np.eye(3), atol=1e-6) and np.linalg.det(R) > 0):
            raise rv.error(
                f"not a proper rotation (R R^T != I or det {np.linalg.det(R):.4f} != +1)"
            )
        T[:3, :3] = R
    else:
        T[:3, :3] = rpy_deg_to_matrix(v.key("rpy_deg", [0.0, 0.0, 0.0]).vector(3))
    return T


def plan_from_doc(doc: YamlDoc) -> NavigationPlan:
    """Validate a loaded plan document (schema, then meaning) and build the plan.

    Raises:
        ConfigError: naming the file, line and field of the first problem.
    """
    root = doc.root().mapping(allowed=("name", "phantom", "targets"))
    name = root.key("name").string()
    ph = root.key("phantom").mapping(allowed=("shape", "size_m", "T_base_phantom"))
    shape = ph.key("shape").choice(PHANTOM_SHAPES)
    size_v = ph.key("size_m")
    size = size_v.vector(3)
    if np.any(size <= 0):
        raise size_v.error(f"sizes must be positive, got {size.tolist()}")
    T = _parse_pose(ph.key("T_base_phantom"))

    targets: list[Target] = []
    seen: dict[str, YamlValue] = {}
    for item in root.key("targets").sequence(min_len=1):
        item.mapping(allowed=("name", "entry_m", "target_m"))
        name_v = item.key("name")
        tname = name_v.string()
        if tname in seen:
            raise name_v.error(
                f"duplicate target name '{tname}' (first at line {seen[tname].line})"
            )
        seen[tname] = name_v
        entry = item.key("entry_m").vector(3)
        target_v = item.key("target_m")
        target = target_v.vector(3)
        if np.linalg.norm(target - entry) < _MIN_ENTRY_TARGET_M:
            raise target_v.error(
                f"target coincides with entry (closer than {_MIN_ENTRY_TARGET_M * 1e3:.0f} mm)"
            )
        targets.append(Target(tname, entry, target, T))
    return NavigationPlan(name, T, shape, size, tuple(targets), source=doc.source)  # type: ignore[arg-type]


def load_plan(path: str | Path) -> NavigationPlan:
    """Load and validate a navigation plan YAML file.

    Args:
        path: the YAML file (layout documented in ``sim/assets/default_plan.yaml``).

    Raises:
        ConfigError: naming the file, line and field of the first problem.
    """
    return plan_from_doc(YamlDoc.from_file(path))


def default_plan() -> NavigationPlan:
    """The shipped plan ``sim/assets/default_plan.yaml``."""
    return load_plan(DEFAULT_PLAN_PATH)
