"""Head driver settings."""

from __future__ import annotations

import argparse
from dataclasses import dataclass

from vservo.runtime import base_parser


@dataclass(frozen=True)
class HeadConfig:
    driver: str = "sim"
    state_hz: float = 20.0
    settle_timeout_s: float = 20.0

    @classmethod
    def from_args(cls, args: argparse.Namespace) -> HeadConfig:
        return cls(driver=args.driver)


def build_parser() -> argparse.ArgumentParser:
    p = base_parser("head_driver", "Head driver: pan, tilt, vergence, zoom, focus.")
    p.add_argument("--driver", default="sim", help="registered head driver (default: sim)")
    return p
