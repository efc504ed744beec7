"""Arm driver settings: the safety envelope it enforces whatever it is sent."""

from __future__ import annotations

import argparse
from dataclasses import dataclass

from vservo.cell import ARM_BOX_MARGIN_M, ASSEMBLY_BOX, HANDLING_BOX, WORKING_SPACE, WorkingSpace
from vservo.errors import ConfigError
from vservo.runtime.config import config_from_args, config_parser, flag


@dataclass(frozen=True)
class ArmConfig:
    driver: str = flag("sim", help="registered arm driver (default: sim)")
    driver_opt: list[str] = flag(  # noqa: RUF009 - flag() makes a dataclasses.field
        default_factory=list, metavar="KEY=VALUE", help="a driver option (repeatable)"
    )
    """Options for the driver, ``key=value`` each (the driver's loader types them)."""
    max_speed_m_s: float = flag(0.25, help="hand-tip speed limit")
    """Hand-tip speed limit (peak speed of a move); a command's speed_scale only lowers it."""
    max_accel_m_s2: float = flag(1.5, help="hand-tip acceleration limit")
    """Hand-tip acceleration limit (peak of a move)."""
    max_command_age_s: float = flag(
        0.5, help="refuse commands issued longer ago than this (stale after an outage)"
    )
    """Commands older than this (by their header stamp) are refused as stale."""
    box_margin_m: float = flag(ARM_BOX_MARGIN_M, help="allowed margin around the working space")
    """Targets outside the working space grown by this margin are refused (see :attr:`box`)."""
    handling: bool = flag(True, help="also accept targets over the objects area (grasping) "
                          "and over the board (assembly)")
    """Targets in :data:`vservo.cell.HANDLING_BOX` (Sections 6-7) and
    :data:`vservo.cell.ASSEMBLY_BOX` (Section 8) are accepted too."""
    joint_margin_deg: float = 5.0
    """A joint solution this close to a joint limit is refused."""
    slow_condition: float = 17.0
    """Above this condition number of the arm Jacobian, moves slow down ..."""
    halt_condition: float = 30.0
    """... and above this they are refused (MoveIt Servo's defaults)."""
    max_commands_per_s: int = 50
    max_gripper_m: float = 0.08
    state_hz: float = 50.0
    settle_timeout_s: float = 20.0

    @property
    def box(self) -> WorkingSpace:
        """Targets outside this box are refused (the working space plus a small margin)."""
        return WORKING_SPACE.grown(self.box_margin_m)

    @property
    def handling_boxes(self) -> tuple[tuple[str, WorkingSpace], ...]:
        """The volumes (named) beside the working space where targets are accepted too."""
        if not self.handling:
            return ()
        return (("the handling volume over the objects area", HANDLING_BOX),
                ("the assembly volume over the board", ASSEMBLY_BOX))

    @classmethod
    def from_args(cls, args: argparse.Namespace) -> ArmConfig:
        if not 0 < args.max_speed_m_s <= 2.0:
            raise ConfigError(f"--max-speed-m-s must be in (0, 2], got {args.max_speed_m_s}")
        if not 0 <= args.box_margin_m <= 0.5:
            raise ConfigError(f"--box-margin-m must be in [0, 0.5], got {args.box_margin_m}")
        return config_from_args(cls, args)


def build_parser() -> argparse.ArgumentParser:
    return config_parser(
        "arm_driver", "Arm driver: Cartesian hand-tip moves, gripper, arm state.", ArmConfig
    )
