"""The servo does not give up on a goal the arm hides at the start (issue 10), on the real
processes in the realistic cell (the default): the start place of the benchmark's seed 2,
trial 3, where the fingers hide the light spot from camera 0. Before issue 10 the trial
ended at once ("goal lost from view: light spot not found in camera 0"); now the hand steps
out of the goal's way, the spot is measured, and the servo reaches it, keeping its last
goal measurement while the arm hides it again on the way."""

from __future__ import annotations

import json
import os

import numpy as np
import pytest
from rich.console import Console

from tests.conftest import CellHandle
from vservo.lab import section10 as s10
from vservo.lab.lab import Lab
from vservo.lab.section10.trials import Bench

pytestmark = pytest.mark.integration

HIDING_START_M = np.array([0.5814866029751186, 0.0249062651121712, 0.3800124526610672])
"""``vservo experiment servo --seed 2``'s fourth start place (standard cameras, nominal head)."""
END_ERROR_MM = 1.0
"""The servo's end against truth per coordinate (issue 10's target for every success)."""


def test_a_goal_hidden_at_the_start_is_uncovered_and_reached(
    cell: CellHandle, calibrated: tuple[str, dict], tmp_path
) -> None:
    lb = Lab(cell.launcher.endpoint, cell.launcher.cell, str(tmp_path))
    try:
        bench = Bench(lb, str(tmp_path), Console(quiet=True))
        cal = calibrated[0]  # the shared cell's 8-sample calibration
        spec = s10.ServoSpec(s=0.5, stop_mm=4.0, max_cycles=40)
        tr = bench.trial(cal, spec, s10.PAPER, HIDING_START_M, "hidden", s10.GOAL_BASE_M)
        bench.show_goal(None)
    finally:
        lb.close()
    rec_path = os.path.join(str(tmp_path), "trials", "hidden", "servo_spot.json")
    rec = json.load(open(rec_path))
    # The start really hides the goal: the hand had to step out of its way first.
    assert rec["escape_moves_m"], rec.get("goal_missed_why")
    assert tr["success"], tr["cause"]
    assert np.all(np.abs(tr["end_error_mm"]) <= END_ERROR_MM), tr["end_error_mm"]
