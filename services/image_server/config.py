"""Image server settings."""

from __future__ import annotations

import argparse
from dataclasses import dataclass

from vservo.runtime import base_parser


@dataclass(frozen=True)
class ImageConfig:
    driver: str = "sim"
    fps: float = 10.0
    """Stereo stream rate; 0 serves captures on request only."""
    noise_sigma: float = 0.5
    """Simulated sensor noise, grey levels (simulated driver only)."""

    @classmethod
    def from_args(cls, args: argparse.Namespace) -> ImageConfig:
        if args.fps < 0 or args.fps > 120:
            raise SystemExit(f"--fps must be within [0, 120], got {args.fps}")
        if args.noise_sigma < 0:
            raise SystemExit(f"--noise-sigma must be >= 0, got {args.noise_sigma}")
        return cls(driver=args.driver, fps=args.fps, noise_sigma=args.noise_sigma)


def build_parser() -> argparse.ArgumentParser:
    p = base_parser("image_server", "Image server: synchronised stereo frames, overhead colour.")
    p.add_argument("--driver", default="sim", help="registered camera driver (default: sim)")
    p.add_argument("--fps", type=float, default=10.0, help="stereo stream rate (0: on request)")
    p.add_argument(
        "--noise-sigma", type=float, default=0.5, help="simulated sensor noise in grey levels"
    )
    return p
