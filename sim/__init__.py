"""Simulation layer: the Panda needle holder in MuJoCo, its scene, the plan, metrics.

Imports nothing else of the project.
"""

from sim.command import HOLD, RobotState, RobotStatus, TipTwist, TwistFrame
from sim.errors import ConfigError, SimError
from sim.ik import DlsIk, DlsParams, compare_ik_backends
from sim.metrics import axis_error_deg, tip_error_mm
from sim.panda import (
    CART_ANG_ACC_MAX_RAD_S2,
    CART_ANG_VEL_MAX_RAD_S,
    CART_LIN_ACC_MAX_M_S2,
    CART_LIN_VEL_MAX_M_S,
    DDQ_MAX_RAD_S2,
    DH_A_D_ALPHA,
    DQ_MAX_RAD_S,
    HOME_FLANGE_POS_BASE_M,
    HOME_Q_RAD,
    Q_MAX_RAD,
    Q_MIN_RAD,
    fk_dh,
)
from sim.plan import NavigationPlan, Target, default_plan, load_plan
from sim.robot import NeedleHolder, RobotConfig
from sim.scene import FLANGE_TO_TIP_M, JOINT_NAMES, build_scene_xml, export_mjcf
from sim.yamlio import YamlDoc, YamlValue, load_yaml, parse_yaml

__all__ = [
    "CART_ANG_ACC_MAX_RAD_S2",
    "CART_ANG_VEL_MAX_RAD_S",
    "CART_LIN_ACC_MAX_M_S2",
    "CART_LIN_VEL_MAX_M_S",
    "DDQ_MAX_RAD_S2",
    "DH_A_D_ALPHA",
    "DQ_MAX_RAD_S",
    "FLANGE_TO_TIP_M",
    "HOLD",
    "HOME_FLANGE_POS_BASE_M",
    "HOME_Q_RAD",
    "JOINT_NAMES",
    "Q_MAX_RAD",
    "Q_MIN_RAD",
    "ConfigError",
    "DlsIk",
    "DlsParams",
    "NavigationPlan",
    "NeedleHolder",
    "RobotConfig",
    "RobotState",
    "RobotStatus",
    "SimError",
    "Target",
    "TipTwist",
    "TwistFrame",
    "YamlDoc",
    "YamlValue",
    "axis_error_deg",
    "build_scene_xml",
    "compare_ik_backends",
    "default_plan",
    "export_mjcf",
    "fk_dh",
    "load_plan",
    "load_yaml",
    "parse_yaml",
    "tip_error_mm",
]
