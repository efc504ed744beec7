"""Controller settings."""

from __future__ import annotations

import argparse
from dataclasses import dataclass

from vservo.runtime import base_parser


@dataclass(frozen=True)
class ControllerConfig:
    runs_dir: str = "runs"
    """Where jobs write their artefacts when the request names no run directory."""
    min_confidence: float = 0.5
    """Hand-tip detections below this confidence are not used as samples."""

    @classmethod
    def from_args(cls, args: argparse.Namespace) -> ControllerConfig:
        return cls(runs_dir=args.runs_dir, min_confidence=args.min_confidence)


def build_parser() -> argparse.ArgumentParser:
    p = base_parser("controller", "Controller: jobs and servo tasks (Sections 3-5, 8, 10).")
    p.add_argument("--runs-dir", default="runs")
    p.add_argument("--min-confidence", type=float, default=0.5)
    return p
