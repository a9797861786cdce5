"""What the robot is asked to do: a needle-tip twist, and what it reports back.

This is the one type that crosses from `mapping/` to `sim/`; a robot on another machine
later takes the same type over a link.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass
from typing import Literal

import numpy as np
import numpy.typing as npt

TwistFrame = Literal["base", "tool"]


@dataclass(frozen=True, slots=True)
class TipTwist:
    """Needle-tip velocity command, held until the next one.

    Attributes:
        linear_m_s: (3,) tip linear velocity [m/s].
        angular_rad_s: (3,) angular velocity about the tip [rad/s].
        frame: "base" (robot base axes) or "tool" (needle frame, z along the needle
            toward its tip).
    """

    linear_m_s: tuple[float, float, float] = (0.0, 0.0, 0.0)
    angular_rad_s: tuple[float, float, float] = (0.0, 0.0, 0.0)
    frame: TwistFrame = "base"

    @property
    def is_zero(self) -> bool:
        return not any(self.linear_m_s) and not any(self.angular_rad_s)


HOLD = TipTwist()


class RobotStatus(enum.Enum):
    OK = "ok"
    NOT_REACHABLE = "not_reachable"
    ESTOP = "estop"


@dataclass(frozen=True, eq=False, slots=True)
class RobotState:
    """A snapshot of the robot after a step, for observers and the mapper.

    Attributes:
        t_s: simulated time [s].
        q_rad: (7,) joint positions.
        dq_rad_s: (7,) joint velocities.
        tip_pos_base_m: (3,) needle tip in the base frame.
        tip_axis_base: (3,) unit vector along the needle toward its tip.
        tip_vel_base_m_s: (3,) tip linear velocity.
        status: ok / not_reachable / estop.
        message: why, when status is not ok.
    """

    t_s: float
    q_rad: npt.NDArray[np.float64]
    dq_rad_s: npt.NDArray[np.float64]
    tip_pos_base_m: npt.NDArray[np.float64]
    tip_axis_base: npt.NDArray[np.float64]
    tip_vel_base_m_s: npt.NDArray[np.float64]
    status: RobotStatus
    message: str = ""
