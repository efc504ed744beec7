"""The gripper's calibration marker in real overhead renders (issue 11), and the overhead
calibration made from it in-process against the true camera (ground truth: tests only)."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from services.controller.jobs.calibrate_overhead import DEFAULT_HEIGHTS_M, marker_pose, stop_poses
from sim_robot import names as N
from sim_robot.kinematics import R_DOWN
from sim_robot.scene.arm import MARKER_BALL_RADIUS_M, MARKER_IN_TIP_FRAME_M
from sim_robot.truth import camera_matrices
from tests.unit.vision.overhead_scene import OverheadScene
from vservo.calib.overhead import estimate_overhead
from vservo.cell import MARKER, OBJECTS_AREA
from vservo.cell.handling import quat_matrix
from vservo.vision.markers import MarkerError, MarkerParams, find_marker

CENTRE_TOL_PX = 0.8
"""The ball's region centre vs the true centre's image (a lit sphere's image is not
uniformly bright, and the rod enters it on one side)."""


@pytest.fixture(scope="module")
def scene() -> OverheadScene:
    s = OverheadScene()
    yield s
    s.close()


def _quat_of(R: np.ndarray) -> np.ndarray:
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(R, float).ravel())
    return q


def _quat_down() -> np.ndarray:
    return _quat_of(R_DOWN)


def _pose_hand(scene: OverheadScene, p_tip: np.ndarray, side: int) -> np.ndarray | None:
    """Put the hand at ``p_tip`` with the marker on ``side``; the marker's true centre, or
    None when the arm cannot reach the pose."""
    q, _ = marker_pose(p_tip, _quat_down(), side)
    R = quat_matrix(q)
    ph = scene.ph
    res = ph.kinematics.ik(p_tip, R, ph.arm_q(), max_iter=300)
    if not res.converged:
        return None
    ph.set_arm_q(np.asarray(res.q))
    ph.forward()
    return np.array(ph.data.geom_xpos[ph.model.geom(N.MARKER_BALL).id], float)


def test_data_sheet_matches_the_scene(scene: OverheadScene) -> None:
    assert np.allclose(MARKER.in_tip_frame_m, MARKER_IN_TIP_FRAME_M, atol=1e-9)
    assert MARKER.radius_m == pytest.approx(MARKER_BALL_RADIUS_M)
    p = np.array([0.5, 0.45, 0.15])
    true = _pose_hand(scene, p, +1)
    assert true is not None
    tip, R = scene.ph.hand_tip_pose()
    assert np.allclose(quat_matrix(_quat_of(R)), R, atol=1e-9)
    assert np.allclose(MARKER.centre_base_m(tip, _quat_of(R)), true, atol=1e-6)


def _sample(scene: OverheadScene, light: float) -> tuple[list, list, int]:
    """As the job does (its stops and sides): per stop the marker's true centre and the
    centre found, at the first side that shows it; the stops where no side showed it."""
    P, uv, misses = [], [], 0
    for h in DEFAULT_HEIGHTS_M:
        for xy in OBJECTS_AREA.grid_xy(3, 3, 0.6):
            poses = stop_poses(xy, OBJECTS_AREA.table_z_base_m + h, _quat_down())
            if not poses:  # a corner of the grid the arm driver refuses on both sides
                continue
            for side, tip, _, _ in poses:
                true = _pose_hand(scene, tip, side)
                if true is None:
                    continue
                try:
                    m = find_marker(scene.render(light))
                except MarkerError:
                    continue
                P.append(true)
                uv.append(m.centre_px)
                break
            else:
                misses += 1
    return P, uv, misses


_SAMPLES: dict[float, tuple[list, list, int]] = {}


def _cached(scene: OverheadScene, light: float) -> tuple[list, list, int]:
    if light not in _SAMPLES:
        scene.reset_layout()
        _SAMPLES[light] = _sample(scene, light)
    return _SAMPLES[light]


@pytest.mark.parametrize("light", [0.5, 1.0, 1.5])
def test_marker_found_at_its_true_place_over_the_grid(scene: OverheadScene, light: float) -> None:
    P, uv, misses = _cached(scene, light)
    t = camera_matrices(scene.ph.model, scene.ph.data, N.CAM_OVERHEAD)
    err = np.linalg.norm(np.asarray(uv) - t.image_points(np.asarray(P)), axis=1)
    print(f"light {light}: {len(P)} of {len(P) + misses} stops, centre error median "
          f"{np.median(err):.2f} max {err.max():.2f} px")  # fmt: skip
    assert misses == 0, f"marker missed at {misses} stops"
    assert len(P) >= 14
    assert err.max() <= CENTRE_TOL_PX


def test_overhead_calibration_maps_the_table_within_a_millimetre(scene: OverheadScene) -> None:
    P, uv, _ = _cached(scene, 1.0)  # the same renders as the 100 % light test's
    cal = estimate_overhead(np.asarray(P), np.asarray(uv), OBJECTS_AREA.table_z_base_m)
    t = camera_matrices(scene.ph.model, scene.ph.data, N.CAM_OVERHEAD)
    xy = OBJECTS_AREA.grid_xy(7, 7, 0.9)
    table = np.column_stack([xy, np.full(len(xy), OBJECTS_AREA.table_z_base_m)])
    back = cal.to_plane(t.image_points(table))
    err_mm = 1e3 * np.linalg.norm(back - xy, axis=1)
    print(f"{cal.n_samples} samples, RMS {cal.rms_px:.3f} px; table error median "
          f"{np.median(err_mm):.2f} max {err_mm.max():.2f} mm")  # fmt: skip
    assert cal.rms_px < 0.5
    assert err_mm.max() <= 1.0


def test_marker_absent_or_ambiguous_is_refused() -> None:
    grey = np.full((120, 160, 3), 180, np.uint8)
    with pytest.raises(MarkerError, match="not found"):
        find_marker(grey)
    import cv2

    rgb = tuple(int(255 * c) for c in MARKER.rgb)
    two = grey.copy()
    cv2.circle(two, (40, 60), 12, rgb, -1)
    cv2.circle(two, (120, 60), 12, rgb, -1)
    with pytest.raises(MarkerError, match="ambiguous"):
        find_marker(two)
    one = grey.copy()
    cv2.circle(one, (40, 60), 12, rgb, -1)
    cv2.rectangle(one, (100, 40), (140, 80), (140, 38, 178), -1)  # purple: another hue
    m = find_marker(one, MarkerParams())
    assert np.allclose(m.centre_px, (40, 60), atol=0.3)
