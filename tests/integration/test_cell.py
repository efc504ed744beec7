"""The running cell: arm accuracy, hand-tip detection against truth, frame ordering."""

from __future__ import annotations

import numpy as np
import pytest

from services.controller.jobs import TipSample  # noqa: F401  (job output schema)
from tests.conftest import CellHandle, assert_arm_error
from vservo.cell import WORKING_SPACE
from vservo.lab.truth import evaluate_samples
from vservo.runtime.client import CommandRejected

pytestmark = pytest.mark.integration


def test_arm_reaches_commanded_positions(cell: CellHandle) -> None:
    rng = np.random.default_rng(7)
    targets = [
        *WORKING_SPACE.corners()[[0, 7]],
        WORKING_SPACE.centre_base_m,
        *rng.uniform(WORKING_SPACE.lo, WORKING_SPACE.hi, (3, 3)),
    ]
    for p in targets:
        reply = cell.client.move_to(p)
        assert reply.status == "done" and reply.done_ns > 0
        # The control unit reaches its own goal (repeatability, issue 9: < 0.05 mm) ...
        reported = np.array(reply.arm.p_tip_base_m)
        assert np.linalg.norm(reported - p) * 1e3 < 0.05, (reported, p)
        # ... and the true tip is where its model puts it, up to the arm's kinematic error.
        true_tip = np.array(cell.truth.at(reply.done_ns).p_tip_base_m)
        assert_arm_error(cell, float(np.linalg.norm(true_tip - p) * 1e3))


def test_target_outside_working_space_is_refused(cell: CellHandle) -> None:
    before = np.array(cell.client.arm_state().p_tip_base_m)
    outside = np.array(WORKING_SPACE.centre_base_m) + np.array([0.0, 0.5, 0.0])
    with pytest.raises(CommandRejected, match="outside the working space"):
        cell.client.move_to(outside)
    after = np.array(cell.client.arm_state().p_tip_base_m)
    assert np.linalg.norm(after - before) < 1e-4, "a refused command must not move the arm"


def test_hand_tip_detection_over_the_grid(cell: CellHandle, tmp_path) -> None:
    import json

    # The corners of the working space, where the views are most oblique (the full 3 x 5 x 3
    # grid per realism condition: `vservo experiment detection`, in-process).
    reply = cell.client.job("grid", {"nx": 2, "ny": 2, "nz": 2}, run_dir=str(tmp_path))
    assert reply.ok, reply.message
    with open(reply.result_path) as fh:
        samples = json.load(fh)["samples"]
    assert len(samples) == 8
    ev = evaluate_samples(samples, cell.truth)
    assert ev["detections"] == 16, [
        (s["index"], s["left"]["reason"], s["right"]["reason"])
        for s in samples
        if not (s["left"]["found"] and s["right"]["found"])
    ]
    worst = max(ev["per_sample"], key=lambda r: max(r["left_error_px"], r["right_error_px"]))
    assert ev["detection_error_px"]["max"] <= 1.0, worst
    # Frames used at a stop were captured after that motion was done ...
    assert ev["frames_after_motion"]
    for s in samples:
        assert s["capture_ns"] >= s["done_ns"] > 0
    # ... and show the arm at rest at the place it was sent to (up to its kinematic error).
    assert_arm_error(cell, ev["arm_error_mm"]["max"])
