"""Arm driver settings: the safety envelope it enforces whatever it is sent."""

from __future__ import annotations

import argparse
from dataclasses import dataclass

from vservo.cell import ARM_BOX, ARM_BOX_MARGIN_M, WORKING_SPACE, WorkingSpace
from vservo.runtime import base_parser


@dataclass(frozen=True)
class ArmConfig:
    driver: str = "sim"
    box: WorkingSpace = ARM_BOX
    """Targets outside this box are refused (the working space plus a small margin)."""
    max_speed_m_s: float = 0.25
    """Hand-tip speed limit; a command's speed_scale only lowers it."""
    max_gripper_m: float = 0.08
    state_hz: float = 50.0
    settle_timeout_s: float = 20.0

    @classmethod
    def from_args(cls, args: argparse.Namespace) -> ArmConfig:
        box = WORKING_SPACE.grown(args.box_margin_m)
        return cls(driver=args.driver, box=box, max_speed_m_s=args.max_speed_m_s)


def build_parser() -> argparse.ArgumentParser:
    p = base_parser("arm_driver", "Arm driver: Cartesian hand-tip moves, gripper, arm state.")
    p.add_argument("--driver", default="sim", help="registered arm driver (default: sim)")
    p.add_argument("--max-speed-m-s", type=float, default=0.25, help="hand-tip speed limit")
    p.add_argument(
        "--box-margin-m",
        type=float,
        default=ARM_BOX_MARGIN_M,
        help="allowed margin around the working space",
    )
    return p
