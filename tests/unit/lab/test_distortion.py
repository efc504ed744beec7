"""The linear projection matrices absorb the cell's lens distortion over the working space
to a fifth of a pixel (the reason the calibration has no distortion term: README)."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

from sim_robot.scene.realism import LENS_K1_17MM
from vservo.lab.distortion import distortion_residuals


def test_the_dlt_absorbs_the_distortion_over_the_working_space() -> None:
    exact = distortion_residuals(0.0)
    assert max(r["predict_max_px"] for r in exact) < 1e-6  # a pinhole fits exactly
    lens = {(r["camera"], r["samples"]): r for r in distortion_residuals(LENS_K1_17MM)}
    for r in lens.values():
        # measurably there (the corner moves 2.9 px) ...
        assert r["predict_rms_px"] > 0.03, r
        # ... but below the detector's own error (median 0.07-0.13 px, max <= 0.45 px)
        assert r["predict_max_px"] < 0.25, r
