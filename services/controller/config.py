"""Controller settings."""

from __future__ import annotations

import argparse
from dataclasses import dataclass

from vservo import calib
from vservo.runtime import base_parser


@dataclass(frozen=True)
class ControllerConfig:
    runs_dir: str = "runs"
    """Where jobs write their artefacts when the request names no run directory."""
    min_confidence: float = 0.5
    """Hand-tip detections below this confidence are not used as samples."""
    calibration: str = calib.DEFAULT_PATH
    """The calibration file: loaded at start, written by the calibrate job."""

    @classmethod
    def from_args(cls, args: argparse.Namespace) -> ControllerConfig:
        return cls(
            runs_dir=args.runs_dir, min_confidence=args.min_confidence, calibration=args.calibration
        )


def build_parser() -> argparse.ArgumentParser:
    p = base_parser("controller", "Controller: jobs and servo tasks (Sections 3-5, 8, 10).")
    p.add_argument("--runs-dir", default="runs")
    p.add_argument("--min-confidence", type=float, default=0.5)
    p.add_argument(
        "--calibration",
        default=calib.DEFAULT_PATH,
        help="calibration file loaded at start and written by the calibrate job"
        " (default: $VSERVO_CALIBRATION or runs/calibration.json)",
    )
    return p
