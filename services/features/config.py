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
    stale_frame_ms: float = 100.0
    """A streamed frame older than this on arrival is counted as stale."""
    inject_delay_ms: float = 0.0
    """Fault injection for tests and drills: extra time spent per measurement."""

    @classmethod
    def from_args(cls, args: argparse.Namespace) -> FeaturesConfig:
        return cls(stream=not args.no_stream, inject_delay_ms=args.inject_delay_ms)


def build_parser() -> argparse.ArgumentParser:
    p = base_parser("features", "Stereo feature extractor: hand tip (Section 4), light spot.")
    p.add_argument(
        "--no-stream",
        action="store_true",
        help="measure on request only, not on every streamed frame",
    )
    p.add_argument("--inject-delay-ms", type=float, default=0.0,
                   help="fault injection: add this much time to every measurement (tests)")
    return p
