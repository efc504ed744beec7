"""Image server settings."""

from __future__ import annotations

import argparse
from dataclasses import dataclass

from vservo.runtime.config import config_from_args, config_parser, flag


@dataclass(frozen=True)
class ImageConfig:
    driver: str = flag("sim", help="registered camera driver (default: sim)")
    driver_opt: list[str] = flag(  # noqa: RUF009 - flag() makes a dataclasses.field
        default_factory=list, metavar="KEY=VALUE", help="a driver option (repeatable)"
    )
    """Options for the driver, ``key=value`` each (the driver's loader types them)."""
    fps: float = flag(10.0, help="stereo stream rate (0: on request)")
    """Stereo stream rate; 0 serves captures on request only."""
    noise_sigma: float = flag(0.5, help="simulated sensor noise in grey levels")
    """Simulated sensor noise, grey levels (simulated driver only)."""

    @classmethod
    def from_args(cls, args: argparse.Namespace) -> ImageConfig:
        if args.fps < 0 or args.fps > 120:
            raise SystemExit(f"--fps must be within [0, 120], got {args.fps}")
        if args.noise_sigma < 0:
            raise SystemExit(f"--noise-sigma must be >= 0, got {args.noise_sigma}")
        return config_from_args(cls, args)


def build_parser() -> argparse.ArgumentParser:
    return config_parser(
        "image_server", "Image server: synchronised stereo frames, overhead colour.", ImageConfig
    )
