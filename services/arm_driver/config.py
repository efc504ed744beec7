"""Arm driver settings: the safety envelope it enforces whatever it is sent."""

from __future__ import annotations

import argparse
from dataclasses import dataclass

from vservo.cell import ARM_BOX, ARM_BOX_MARGIN_M, WORKING_SPACE, WorkingSpace
from vservo.errors import ConfigError
from vservo.runtime import base_parser


@dataclass(frozen=True)
class ArmConfig:
    driver: str = "sim"
    box: WorkingSpace = ARM_BOX
    """Targets outside this box are refused (the working space plus a small margin)."""
    max_speed_m_s: float = 0.25
    """Hand-tip speed limit (peak speed of a move); a command's speed_scale only lowers it."""
    max_accel_m_s2: float = 1.5
    """Hand-tip acceleration limit (peak of a move)."""
    joint_margin_deg: float = 5.0
    """A joint solution this close to a joint limit is refused."""
    slow_condition: float = 17.0
    """Above this condition number of the arm Jacobian, moves slow down ..."""
    halt_condition: float = 30.0
    """... and above this they are refused (MoveIt Servo's defaults)."""
    max_command_age_s: float = 0.5
    """Commands older than this (by their header stamp) are refused as stale."""
    max_commands_per_s: int = 50
    max_gripper_m: float = 0.08
    state_hz: float = 50.0
    settle_timeout_s: float = 20.0

    @classmethod
    def from_args(cls, args: argparse.Namespace) -> ArmConfig:
        if not 0 < args.max_speed_m_s <= 2.0:
            raise ConfigError(f"--max-speed-m-s must be in (0, 2], got {args.max_speed_m_s}")
        if not 0 <= args.box_margin_m <= 0.5:
            raise ConfigError(f"--box-margin-m must be in [0, 0.5], got {args.box_margin_m}")
        box = WORKING_SPACE.grown(args.box_margin_m)
        return cls(driver=args.driver, box=box, max_speed_m_s=args.max_speed_m_s,
                   max_accel_m_s2=args.max_accel_m_s2,
                   max_command_age_s=args.max_command_age_s)


def build_parser() -> argparse.ArgumentParser:
    p = base_parser("arm_driver", "Arm driver: Cartesian hand-tip moves, gripper, arm state.")
    p.add_argument("--driver", default="sim", help="registered arm driver (default: sim)")
    p.add_argument("--max-speed-m-s", type=float, default=0.25, help="hand-tip speed limit")
    p.add_argument("--max-accel-m-s2", type=float, default=1.5,
                   help="hand-tip acceleration limit")
    p.add_argument("--max-command-age-s", type=float, default=0.5,
                   help="refuse commands issued longer ago than this (stale after an outage)")
    p.add_argument("--box-margin-m", type=float, default=ARM_BOX_MARGIN_M,
                   help="allowed margin around the working space")
    return p
