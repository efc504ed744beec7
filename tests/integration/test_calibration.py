"""The calibration phase on the running cell, checked against ground truth, and its failures."""

from __future__ import annotations

import hashlib
import json
import os
import re

import numpy as np
import pytest

from tests.conftest import CellHandle
from vservo import calib
from vservo.cell import WORKING_SPACE
from vservo.lab.calibration_exp import evaluate_calibration, servo_to_spot
from vservo.lab.lab import Lab

pytestmark = pytest.mark.integration


CENTRE_TOLERANCE_MM = 12.0
"""The camera centre decomposed from M against the true one: README measured 5-7 mm (the
centre lies ~0.8 m away along the viewing direction, where 8 samples constrain it least)."""
SHARP_VIEW_TOLERANCE_MM = 30.0
"""The sharp-view limits against the thin-lens depth of field: the scan stops every 40 mm
(9 stops over +-160 mm, sharp_steps below) and a limit is interpolated between the two
stops around it, so it is good to a fraction of a step (measured: far 5-11 mm off, near
20-23 mm inside the thin lens's); 30 mm is three quarters of a step."""


def test_calibration_matches_the_true_cameras(cell: CellHandle, calibrated) -> None:
    path, _summary = calibrated
    cal = calib.load(path)
    assert cal.samples == 8 and cal.samples_used == 8
    ev = evaluate_calibration(cal, cell.truth.latest())
    for cam in ("left", "right"):
        row = ev[cam]
        print(cam, {k: row[k] for k in ("reprojection_rms_px", "M_vs_true_projection_max_px",
                                        "M_vs_true_image_max_px",
                                        "centre_error_mm", "axis_angle_deg",
                                        "axis_offset_at_centre_mm",
                                        "axis_true_tip_offset_mm", "sharp_view_mm",
                                        "sharp_view_true_mm", "sharp_view_bounded")})
        assert row["reprojection_rms_px"] < 0.3, row
        # The DLT from 8 corners predicts, over the whole working space, where the hand tip
        # appears when the arm is sent to a place: the true tip (the arm's kinematic error)
        # through the true lens; with an exact arm and lens, the true projection itself.
        assert row["M_vs_true_image_max_px"] < 1.0, row
        if not {"kinematic", "distortion"} & set(cell.realism):
            assert row["M_vs_true_projection_max_px"] < 1.0, row
        assert abs(row["fx_px"][0] - row["fx_px"][1]) / row["fx_px"][1] < 0.02, row
        assert row["centre_error_mm"] < CENTRE_TOLERANCE_MM, row
        assert row["axis_angle_deg"] < 0.5, row
        # The arm sent onto the estimated axis near the centre has its true tip on the true
        # axis; with an exact arm the two axes themselves agree there.
        assert row["axis_true_tip_offset_mm"] < 1.0, row
        if "kinematic" not in cell.realism:
            assert row["axis_offset_at_centre_mm"] < 1.0, row
        # Both limits found inside the scan (the true ones are: README -130 .. +125 mm) and
        # where the thin lens puts a one-pixel blur circle.
        assert row["sharp_view_bounded"] == [True, True], row["sharp_view_bounded"]
        for found, true in zip(row["sharp_view_mm"], row["sharp_view_true_mm"], strict=True):
            assert abs(found - true) < SHARP_VIEW_TOLERANCE_MM, (cam, found, true)


def test_light_spot_servo_with_8_samples(cell: CellHandle, calibrated) -> None:
    path, _ = calibrated
    lab = Lab(cell.launcher.endpoint, cell.launcher.cell, os.path.dirname(path))
    try:
        res = servo_to_spot(lab, path, s=0.5)
    finally:
        lab.close()
    assert res["ok"], res["message"]
    assert max(res["abs_error_mm"]) <= 1.0, res["error_mm"]
    errs = [c["error_norm"] for c in res["cycles"]]
    assert errs[-1] < 0.1 * errs[0]


def _digest(path: str) -> str:
    with open(path, "rb") as fh:
        return hashlib.sha256(fh.read()).hexdigest()


@pytest.mark.parametrize(
    ("params", "match"),
    [
        (
            {"nx": 1, "ny": 2, "nz": 2},
            r"only 4 of 4 places gave the hand tip in both images; need at least 6",
        ),
        # A coplanar set (e.g. nx=1) is refused by the DLT the same way: tests/unit/vs/test_dlt.py
        # (16 s of arm motion here for the same path as the case above).
        ({"samples": 7}, r"parameter samples must be one of \[8, 45, 225\].*got 7"),
        (
            {"samples": 8, "x1": 0.55, "x2": 0.56},
            r"planes X1 = 0\.55 and X2 = 0\.56 must be at least 50 mm apart",
        ),
        # An optical-axis servo that fails after the 8 samples ("axis_max_cycles": 1,
        # "axis_eta": 0.01) ends the same way, through the same path as the cases above,
        # after 30 s of arm motion: left out of make test for its budget (issue 11's note).
    ],
)
def test_failed_calibration_keeps_the_previous_file_and_stops(
    cell: CellHandle, calibrated, params: dict, match: str
) -> None:
    path, _ = calibrated
    before = _digest(path)
    reply = cell.client.job("calibrate", {**params, "output": path, "sharp_view": False})
    assert not reply.ok
    print(params, "->", reply.message)
    assert re.search(match, reply.message), reply.message
    assert _digest(path) == before
    st = cell.client.arm_state()
    assert not st.moving


def test_servo_without_or_with_bad_calibration_is_refused(
    cell: CellHandle, calibrated, tmp_path
) -> None:
    reply = cell.client.job("servo_spot", {"calibration": str(tmp_path / "missing.json")})
    assert not reply.ok and "no calibration file" in reply.message
    assert "vservo run calibrate" in reply.message
    bad = tmp_path / "corrupt.json"
    bad.write_text("{")
    reply = cell.client.job("servo_spot", {"calibration": str(bad)})
    assert not reply.ok and "corrupt" in reply.message
    # Two identical cameras: the stacked Jacobian has rank 2 and cannot be inverted.
    path, _ = calibrated
    d = json.load(open(path))
    d["cameras"][1]["M"] = d["cameras"][0]["M"]
    twin = tmp_path / "twin.json"
    twin.write_text(json.dumps(d))
    lab = Lab(cell.launcher.endpoint, cell.launcher.cell, str(tmp_path))
    try:
        lab.light_spot(np.array(WORKING_SPACE.centre_base_m))
        reply = cell.client.job("servo_spot", {"calibration": str(twin), "max_cycles": 3})
    finally:
        lab.light_spot(None)
        lab.close()
    assert not reply.ok and "singular" in reply.message.lower(), reply.message
