"""Head driver settings."""

from __future__ import annotations

import argparse
from dataclasses import dataclass

from vservo.runtime.config import config_from_args, config_parser, flag


@dataclass(frozen=True)
class HeadConfig:
    driver: str = flag("sim", help="registered head driver (default: sim)")
    driver_opt: list[str] = flag(  # noqa: RUF009 - flag() makes a dataclasses.field
        default_factory=list, metavar="KEY=VALUE", help="a driver option (repeatable)"
    )
    """Options for the driver, ``key=value`` each (the driver's loader types them)."""
    state_hz: float = 20.0
    settle_timeout_s: float = 20.0

    @classmethod
    def from_args(cls, args: argparse.Namespace) -> HeadConfig:
        return config_from_args(cls, args)


def build_parser() -> argparse.ArgumentParser:
    return config_parser(
        "head_driver", "Head driver: pan, tilt, vergence, zoom, focus.", HeadConfig
    )
