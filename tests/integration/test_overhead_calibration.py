"""The overhead camera calibrated by the arm over the bus (issue 11): the gripper's marker
shown over the objects area, the DLT's reprojection error, and the table mapping checked
against the true overhead camera (ground truth: this test only)."""

from __future__ import annotations

import json
import os

import numpy as np
import pytest

from tests.conftest import CellHandle
from vservo.calib.overhead import load_overhead
from vservo.cell import OBJECTS_AREA, WORKING_SPACE

pytestmark = pytest.mark.integration

TABLE_TOL_MM = 3.0
"""The mapping is in the arm's *reported* coordinates (what a grasp is commanded in): the
arm's kinematic error (0.5-2 mm) is part of it; the fit itself is ~0.5 mm (unit test)."""


def test_calibrate_overhead_maps_the_table(cell: CellHandle, tmp_path: object) -> None:
    out = os.path.join(str(tmp_path), "overhead_calibration.json")
    reply = cell.client.job("calibrate_overhead", {"output": out}, run_dir=str(tmp_path))
    assert reply.ok, reply.message
    s = reply.summary
    print(f"summary: {s}")
    assert s["samples"] >= 14 and s["missed"] <= 2, s
    assert s["rms_px"] < 0.5, s
    cal = load_overhead(out)
    with open(os.path.join(str(tmp_path), "overhead_calibration.json")) as fh:
        assert json.load(fh)["format"] == "vservo-overhead-calibration"
    truth = cell.truth.latest()
    cams = {c.name: c for c in truth.cameras}
    P = np.array(cams["overhead"].P).reshape(3, 4)
    xy = OBJECTS_AREA.grid_xy(7, 7, 0.9)
    X = np.column_stack([xy, np.full(len(xy), OBJECTS_AREA.table_z_base_m), np.ones(len(xy))])
    uvw = X @ P.T
    back = cal.to_plane(uvw[:, :2] / uvw[:, 2:3])
    err = 1e3 * np.linalg.norm(back - xy, axis=1)
    print(f"table error vs the true camera: median {np.median(err):.2f} max {err.max():.2f} mm")
    assert err.max() <= TABLE_TOL_MM
    # The arm is back where it started, fingers down.
    st = cell.client.arm_state()
    assert WORKING_SPACE.contains(np.array(st.p_tip_base_m), tol_m=0.01), st
