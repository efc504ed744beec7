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
    finger_end_face_mm: float = flag(
        3.0, help="thickness of the fingers' flat end face towards the cameras (0: knife edges)"
    )
    """The gripper's fingers end in a flat face this thick (the cell's: 3 mm); the hand tip
    is the face's middle, which the image does not show (HandTipParams.end_face_depth_mm).
    The launcher passes 0 for a simulated cell whose ``fingers`` realism element is off."""
    view_elevation_deg: float = flag(
        15.0, help="elevation of the cameras' viewing rays over the working space (deg)"
    )
    """Used with the end face only (HandTipParams.view_elevation_deg)."""
    tip_templates: str | None = flag(
        None, help="finger-tip templates acquired at set-up (.npz): loaded at start, saved"
        " when acquired again", metavar="PATH"
    )

    @classmethod
    def from_args(cls, args: argparse.Namespace) -> FeaturesConfig:
        # "not 0 <= x" also refuses NaN.
        if not 0.0 <= args.finger_end_face_mm <= 10.0:
            raise SystemExit("--finger-end-face-mm must be within [0, 10] (the finger's"
                             f" thickness), got {args.finger_end_face_mm}")
        if not 0.0 <= args.view_elevation_deg < 90.0:
            raise SystemExit(f"--view-elevation-deg must be within [0, 90), got"
                             f" {args.view_elevation_deg}")
        return config_from_args(cls, args)


def build_parser() -> argparse.ArgumentParser:
    return config_parser(
        "features", "Stereo feature extractor: hand tip (Section 4), light spot.", FeaturesConfig
    )
