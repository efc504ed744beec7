"""The overhead calibration's maths and file (issue 11): a known camera's M recovered from
noisy samples at two heights, the table homography against known points, the plane of any
height, the versioned file and its errors."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from tests.unit.calib.overhead_camera import overhead_camera as _camera
from tests.unit.calib.overhead_camera import project as _project
from vservo.calib.overhead import estimate_overhead, load_overhead
from vservo.cell import MARKER, OBJECTS_AREA
from vservo.cell.handling import quat_matrix, yaw_quat
from vservo.errors import CalibrationError


@pytest.mark.parametrize("seed", range(5))
def test_table_mapping_from_noisy_samples(seed: int) -> None:
    rng = np.random.default_rng(seed)
    P = _camera()
    xy = OBJECTS_AREA.grid_xy(3, 3, 0.6)
    X = np.vstack([np.column_stack([xy, np.full(len(xy), z)]) for z in (0.2, 0.32)])
    uv = _project(P, X) + rng.normal(0.0, 0.2, (len(X), 2))
    cal = estimate_overhead(X, uv, 0.0)
    assert cal.n_samples == len(X) and cal.rms_px < 0.4
    probe = OBJECTS_AREA.grid_xy(6, 6, 1.0)
    for z in (0.0, 0.03):
        back = cal.to_plane(_project(P, np.column_stack([probe, np.full(len(probe), z)])), z)
        assert np.abs(back - probe).max() < 1.0e-3, z
    # One point in, one point out; the homography of the table is M's restriction to z = 0.
    assert cal.to_plane(_project(P, np.array([[0.5, 0.45, 0.0]]))[0]).shape == (2,)
    H = cal.plane_homography(0.0)
    Xt = np.array([0.45, 0.5, 1.0])
    assert np.allclose((H @ Xt)[:2] / (H @ Xt)[2], cal.project([[0.45, 0.5, 0.0]])[0])


def test_coplanar_samples_are_refused() -> None:
    P = _camera()
    xy = OBJECTS_AREA.grid_xy(3, 3, 0.6)
    X = np.column_stack([xy, np.full(len(xy), 0.2)])
    with pytest.raises(CalibrationError, match="coplanar|degenerate"):
        estimate_overhead(X, _project(P, X))


def test_file_round_trip_and_errors(tmp_path: object) -> None:
    P = _camera()
    xy = OBJECTS_AREA.grid_xy(3, 3, 0.6)
    X = np.vstack([np.column_stack([xy, np.full(len(xy), z)]) for z in (0.2, 0.32)])
    cal = estimate_overhead(X, _project(P, X))
    path = cal.save(f"{tmp_path}/o.json")
    back = load_overhead(path)
    assert np.allclose(back.matrix, cal.matrix) and back.n_samples == cal.n_samples
    with pytest.raises(CalibrationError, match="calibrate_overhead"):
        load_overhead(f"{tmp_path}/missing.json")
    raw = json.load(open(path))
    for bad, match in ((raw | {"version": 99}, "version"), (raw | {"format": "x"}, "format"),
                       (raw | {"M": [[1, 2], [3, 4]]}, "3 x 4")):  # fmt: skip
        with open(f"{tmp_path}/bad.json", "w") as fh:
            json.dump(bad, fh)
        with pytest.raises(CalibrationError, match=match):
            load_overhead(f"{tmp_path}/bad.json")


def test_marker_poses() -> None:
    q_down = np.array([0.0, 1.0, 0.0, 0.0])  # 180 deg about x: fingers down
    for yaw in np.linspace(-3.0, 3.0, 7):
        R = quat_matrix(yaw_quat(q_down, yaw))
        c, s = math.cos(yaw), math.sin(yaw)
        Rz = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
        assert np.allclose(R, Rz @ quat_matrix(q_down), atol=1e-12)
    # The tip that puts the marker over a place, on either side of the forearm.
    for side in (+1, -1):
        target = np.array([0.5, 0.45])
        tip = MARKER.tip_for(target, side, 0.12)
        a = MARKER.yaw_beside_forearm(tip, side)
        reach = math.hypot(*MARKER.in_tip_frame_m[:2])
        assert np.allclose(tip[:2] + reach * np.array([math.cos(a), math.sin(a)]), target, atol=1e-6)
