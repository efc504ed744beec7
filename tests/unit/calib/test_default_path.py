"""The calibration model reads no environment: its default path is a constant."""

from __future__ import annotations

import os
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))))


def test_default_path_ignores_the_environment() -> None:
    env = {**os.environ, "VSERVO_CALIBRATION": "/elsewhere/cal.json", "PYTHONPATH": ROOT}
    out = subprocess.run(
        [sys.executable, "-c", "from vservo import calib; print(calib.DEFAULT_PATH)"],
        env=env,
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=True,
        timeout=60,
    )
    assert out.stdout.strip() == os.path.join("runs", "calibration.json")
