"""Features service settings."""

from __future__ import annotations

import argparse
from dataclasses import dataclass

from vservo.runtime.config import config_from_args, config_parser, flag


@dataclass(frozen=True)
class FeaturesConfig:
    stream: bool = flag(True, help="measure on request only, not on every streamed frame")
    """Also measure on every streamed frame (for viewers and the recorder); ``--no-stream``."""
    capture_timeout_s: float = 3.0
    stale_frame_ms: float = 100.0
    """A streamed frame older than this on arrival is counted as stale."""
    inject_delay_ms: float = flag(
        0.0, help="fault injection: add this much time to every measurement (tests)"
    )
    """Fault injection for tests and drills: extra time spent per measurement."""

    @classmethod
    def from_args(cls, args: argparse.Namespace) -> FeaturesConfig:
        return config_from_args(cls, args)


def build_parser() -> argparse.ArgumentParser:
    return config_parser(
        "features", "Stereo feature extractor: hand tip (Section 4), light spot.", FeaturesConfig
    )
