"""Features service settings."""

from __future__ import annotations

import argparse
from dataclasses import dataclass

from vservo.runtime import base_parser


@dataclass(frozen=True)
class FeaturesConfig:
    stream: bool = True
    """Also measure on every streamed frame (for viewers and the recorder)."""
    capture_timeout_s: float = 3.0

    @classmethod
    def from_args(cls, args: argparse.Namespace) -> FeaturesConfig:
        return cls(stream=not args.no_stream)


def build_parser() -> argparse.ArgumentParser:
    p = base_parser("features", "Stereo feature extractor: hand tip (Section 4), light spot.")
    p.add_argument(
        "--no-stream",
        action="store_true",
        help="measure on request only, not on every streamed frame",
    )
    return p
