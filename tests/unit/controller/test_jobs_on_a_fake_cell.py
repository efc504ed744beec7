"""The controller's jobs end to end on a fake cell (ideal arm, two pinhole cameras).

What the jobs compute can be checked exactly against the fake's truth: the DLT's M against
the true projection, the servoed axes against the true optical axes, the sharp-view limits
against the sharpness curve the fake was built with, the servo's end against the spot.
"""

from __future__ import annotations

import json
import os

import numpy as np
import pytest

from protocol.messages import Calibrated, ServoStatus
from services.controller.jobs import get_job
from services.controller.stepper import ArmStepper
from tests.unit.controller.fake_cell import FakeCell, context
from vservo import calib
from vservo.cell import WORKING_SPACE
from vservo.errors import CalibrationError, ServoError
from vservo.vs import project


def test_tour_visits_the_corners_then_the_centre(tmp_path) -> None:
    cell = FakeCell()
    statuses: list[ServoStatus] = []
    path, summary = get_job("tour").fn(context(cell, str(tmp_path), statuses), {})
    assert np.allclose(cell.moves, calib.tour_places(WORKING_SPACE))
    assert summary["samples"] == 9 and summary["usable"] == 9
    doc = json.load(open(path))
    assert doc["task"] == "tour" and len(doc["samples"]) == 9
    assert all(s["capture_ns"] >= s["done_ns"] for s in doc["samples"])
    assert statuses[-1].done and not any(s.done for s in statuses[:-1])


def test_grid_defaults_to_45_and_refuses_a_bad_axis(tmp_path) -> None:
    cell = FakeCell()
    _path, summary = get_job("grid").fn(context(cell, str(tmp_path)), {})
    assert summary["samples"] == 45 and len(cell.moves) == 45
    with pytest.raises(ServoError, match=r"parameter ny must be an integer in \[1, 25\], got 0"):
        get_job("grid").fn(context(FakeCell(), str(tmp_path)), {"ny": 0})


@pytest.fixture(scope="module")
def calibrated(tmp_path_factory) -> tuple[FakeCell, str, dict, list]:
    d = tmp_path_factory.mktemp("fake-cal")
    cell = FakeCell()
    announced: list[object] = []
    ctx = context(cell, str(d), announced=announced)
    path, summary = get_job("calibrate").fn(ctx, {"samples": 8, "output": str(d / "cal.json")})
    return cell, path, dict(summary), announced


def test_calibration_recovers_the_true_cameras_axes_and_sharp_view(calibrated) -> None:
    cell, path, summary, announced = calibrated
    cal = calib.load(path)
    assert summary["samples"] == summary["used"] == 8
    assert len(announced) == 1 and isinstance(announced[0], Calibrated)
    assert announced[0].path == os.path.abspath(path)
    probe = calib.grid_places(WORKING_SPACE.grown(0.05), 3, 3, 3)
    for cam, cc in enumerate(cal.cameras):
        # Noise-free samples: the DLT's M projects like the true camera.
        assert np.abs(project(cc.matrix, probe) - project(cell.cameras[cam], probe)).max() < 1e-6
        assert cc.axis is not None and cc.sharp_view is not None
        # The axis servo stops within 0.3 px of the image centre: a fraction of a degree.
        cos = abs(float(np.dot(cc.axis.direction_base, cell.axis(cam))))
        assert np.degrees(np.arccos(min(cos, 1.0))) < 0.2
        # The limits are the fake's, within 0.2 mm (the scan's reference is within a
        # fraction of a millimetre of the in-focus place; linear interpolation is exact).
        sv = cc.sharp_view
        assert sv.near_bounded and sv.far_bounded
        assert sv.near_offset_m == pytest.approx(-cell.near_before_focus_m, abs=2e-4)
        assert sv.far_offset_m == pytest.approx(cell.far_after_focus_m, abs=2e-4)
        assert len(sv.profile_offset_m) == 17


def test_servo_spot_reaches_the_spot_from_a_settled_start(calibrated, tmp_path) -> None:
    _cell, path, _summary, _ann = calibrated
    spot = np.array([0.58, -0.05, 0.47])
    cell = FakeCell(spot_base_m=spot, p_tip_base_m=np.array([0.52, 0.06, 0.42]))
    statuses: list[ServoStatus] = []
    out, summary = get_job("servo_spot").fn(
        context(cell, str(tmp_path), statuses), {"calibration": path, "eta": 0.05}
    )
    assert np.allclose(cell.moves[0], [0.52, 0.06, 0.42])  # the settling zero move
    assert np.linalg.norm(cell.p_tip_base_m - spot) < 1e-4
    rec = json.load(open(out))
    assert rec["ok"] and rec["final_error_px"] <= 0.05 and summary["cycles"] == len(rec["cycles"])
    assert any(s.task == "servo_spot" and s.done for s in statuses)


def test_servo_spot_without_a_spot_fails_with_the_reason(calibrated, tmp_path) -> None:
    _cell, path, _summary, _ann = calibrated
    with pytest.raises(ServoError, match="light spot not found in camera 0: no spot"):
        get_job("servo_spot").fn(context(FakeCell(), str(tmp_path)), {"calibration": path})


def test_look_and_move_goes_to_the_triangulated_spot(calibrated, tmp_path) -> None:
    _cell, path, _summary, _ann = calibrated
    spot = np.array([0.6, 0.1, 0.4])
    cell = FakeCell(spot_base_m=spot)
    out, summary = get_job("look_and_move").fn(context(cell, str(tmp_path)), {"calibration": path})
    assert np.allclose(cell.p_tip_base_m, spot, atol=1e-6)
    assert summary["goal_x_m"] == pytest.approx(0.6, abs=1e-6)
    assert json.load(open(out))["ok"]
    # Outside the arm's box: refused, the goal still on record, and the cause in the error.
    far = FakeCell(spot_base_m=np.array([0.9, 0.1, 0.4]))
    with pytest.raises(ServoError, match="move to the triangulated goal refused"):
        get_job("look_and_move").fn(context(far, str(tmp_path)), {"calibration": path})
    assert not json.load(open(out))["ok"]


@pytest.mark.parametrize(
    ("params", "match"),
    [
        ({"samples": 7}, r"parameter samples must be one of \[8, 45, 225\] \(or give nx, ny, nz\)"),
        ({"nx": 0}, r"parameter nx must be an integer in \[1, 25\]"),
        ({"x1": 0.55, "x2": 0.56}, "must be at least 50 mm apart"),
        ({"axis_s": 3.0}, r"parameter axis_s must be a number in \[0.05, 1.5\], got 3.0"),
        ({"axes": 1}, "parameter axes must be true or false, got 1"),
        ({"sharp_steps": 4}, r"parameter sharp_steps must be an integer in \[5, 101\]"),
    ],
)
def test_bad_calibration_parameters_are_refused_before_the_arm_moves(
    tmp_path, params: dict, match: str
) -> None:
    cell = FakeCell()
    with pytest.raises(ServoError, match=match):
        get_job("calibrate").fn(context(cell, str(tmp_path)), {**params, "output": "x.json"})
    assert cell.moves == []


def test_a_calibration_without_the_tip_writes_nothing(tmp_path) -> None:
    class Blind(FakeCell):
        def measure(self, *a, **kw):  # type: ignore[no-untyped-def]
            f = super().measure(*a, **kw)
            for p in f.points:
                if p.camera == 1:
                    p.found = False
                    p.reason = "occluded in the fake"
            return f

    out = tmp_path / "cal.json"
    with pytest.raises(CalibrationError, match="only 0 of 8 places gave the hand tip"):
        get_job("calibrate").fn(context(Blind(), str(tmp_path)), {"samples": 8, "output": str(out)})
    assert not out.exists()


def test_a_settling_stepper_starts_from_the_reply_not_the_stream() -> None:
    class Stale(FakeCell):
        def arm_state(self, timeout_s: float = 2.0):  # type: ignore[no-untyped-def]
            raise AssertionError("a settling stepper must not read the streamed state")

    cell = Stale(p_tip_base_m=np.array([0.5, 0.1, 0.4]))
    arm = ArmStepper(cell, "t", settle=True)  # type: ignore[arg-type]
    assert arm.done_ns == cell.now_ns > 0 and np.allclose(arm.p_base_m, [0.5, 0.1, 0.4])
    f = arm.measure()
    assert f.capture_ns >= arm.done_ns
