"""Controller settings."""

from __future__ import annotations

import argparse
from dataclasses import dataclass

from vservo import calib
from vservo.runtime.config import config_from_args, config_parser, flag
from vservo.runtime.env import read_env


def default_calibration() -> str:
    """``$VSERVO_CALIBRATION``, else :data:`vservo.calib.DEFAULT_PATH`."""
    return read_env().calibration or calib.DEFAULT_PATH


@dataclass(frozen=True)
class ControllerConfig:
    runs_dir: str = flag("runs")
    """Where jobs write their artefacts when the request names no run directory."""
    min_confidence: float = flag(0.5)
    """Hand-tip detections below this confidence are not used as samples."""
    calibration: str = flag(
        default_factory=default_calibration,
        help="calibration file loaded at start and written by the calibrate job"
        " (default: $VSERVO_CALIBRATION or runs/calibration.json)",
    )
    """The calibration file: loaded at start, written by the calibrate job."""

    @classmethod
    def from_args(cls, args: argparse.Namespace) -> ControllerConfig:
        return config_from_args(cls, args)


def build_parser() -> argparse.ArgumentParser:
    return config_parser(
        "controller", "Controller: jobs and servo tasks (Sections 3-5, 8, 10).", ControllerConfig
    )
