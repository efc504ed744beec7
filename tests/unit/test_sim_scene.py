"""Scene geometry of the simulated cell: names, head pointing, gripper, finger knife edges."""

from __future__ import annotations

import math
import os
import time

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco
import numpy as np
import pytest

from sim_robot import names as N
from sim_robot.physics import CellPhysics
from sim_robot.scene import (
    FINGER_LENGTH_M,
    TOOL_LENGTH_M,
    SceneConfig,
    build_scene_xml,
    head_position,
    load_model,
    nominal_head,
    ws_corners,
)
from sim_robot.truth import camera_matrices


@pytest.fixture(scope="module")
def ph() -> CellPhysics:
    return CellPhysics(SceneConfig().with_realism("off"))  # knife edges, no kinematic error


def _id(m: mujoco.MjModel, kind: mujoco.mjtObj, name: str) -> int:
    return mujoco.mj_name2id(m, kind, name)


def test_model_loads_fast_and_all_names_resolve() -> None:
    t0 = time.perf_counter()
    m = load_model(SceneConfig().with_realism("off"))
    assert time.perf_counter() - t0 < 0.5
    assert "<mujoco" in build_scene_xml(SceneConfig())
    J, B, C = mujoco.mjtObj.mjOBJ_JOINT, mujoco.mjtObj.mjOBJ_BODY, mujoco.mjtObj.mjOBJ_CAMERA
    A, S, G = mujoco.mjtObj.mjOBJ_ACTUATOR, mujoco.mjtObj.mjOBJ_SITE, mujoco.mjtObj.mjOBJ_GEOM
    for n in (*N.ARM_JOINTS, *N.GRIPPER_JOINTS, *N.HEAD_JOINTS):
        assert _id(m, J, n) >= 0, n
    for n in (*N.ARM_ACTUATORS, N.GRIPPER_ACTUATOR, *N.HEAD_ACTUATORS):
        assert _id(m, A, n) >= 0, n
    for n in (N.CAM_LEFT, N.CAM_RIGHT, N.CAM_OVERHEAD):
        assert _id(m, C, n) >= 0, n
    for n in (
        *N.ARM_BODIES,
        N.PALM_BODY,
        *N.FINGER_BODIES,
        N.LIGHT_SPOT,
        N.BOARD,
        *N.TABLE_OBJECTS,
    ):
        assert _id(m, B, n) >= 0, n
    for n in (*N.FINGER_GEOMS, N.TABLE, N.LIGHT_SPOT_GEOM, *N.BOARD_HOLES):
        assert _id(m, G, n) >= 0, n
    assert _id(m, S, N.SITE_HAND_TIP) >= 0
    for n in N.BOARD_HOLES:
        assert _id(m, S, n) >= 0, n
    assert m.body_mocapid[_id(m, B, N.LIGHT_SPOT)] >= 0
    assert m.opt.timestep == pytest.approx(0.002)
    assert tuple(m.cam_resolution[_id(m, C, N.CAM_LEFT)]) == (640, 480)
    assert m.vis.quality.shadowsize == 0 and m.vis.quality.offsamples == 0


def test_nominal_head_points_both_axes_at_ws_centre(ph: CellPhysics) -> None:
    cfg = ph.cfg
    centre = np.asarray(cfg.ws_centre_base_m)
    h = head_position(cfg)
    assert np.linalg.norm(h - centre) == pytest.approx(1.40, abs=1e-12)
    e = math.radians(15.0)
    assert h == pytest.approx(centre + 1.4 * np.array([math.cos(e), 0.0, math.sin(e)]))
    pan, tilt, verg = nominal_head(cfg)
    assert pan == pytest.approx(0.0, abs=1e-12)
    assert tilt == pytest.approx(e)  # tilt > 0 looks down
    assert verg == pytest.approx(math.atan2(0.15, 1.40))  # vergence > 0 is inward
    assert ph.head_q() == pytest.approx((pan, tilt, verg), abs=1e-9)
    for cam in N.STEREO_CAMERAS:
        t = camera_matrices(ph.model, ph.data, cam)
        assert t.axis_distance(centre)[0] < 1e-6
        assert t.depth(centre)[0] == pytest.approx(math.hypot(1.40, 0.15), abs=1e-6)
        assert t.axis_base[2] < 0.0  # looking down
    left = camera_matrices(ph.model, ph.data, N.CAM_LEFT)
    right = camera_matrices(ph.model, ph.data, N.CAM_RIGHT)
    assert left.C_base_m[1] == pytest.approx(-0.15) and right.C_base_m[1] == pytest.approx(0.15)
    assert np.linalg.norm(left.C_base_m - right.C_base_m) == pytest.approx(0.30)
    assert left.axis_base[1] > 0.0 > right.axis_base[1]  # toe-in


def test_head_sign_conventions(ph: CellPhysics) -> None:
    pan0, tilt0, verg0 = ph.head_q()
    try:
        ph.set_head_q(0.0, 0.0, 0.0)  # home: straight along -X, horizontal
        for cam in N.STEREO_CAMERAS:
            assert camera_matrices(ph.model, ph.data, cam).axis_base == pytest.approx(
                [-1.0, 0.0, 0.0], abs=1e-12
            )
        ph.set_head_q(0.1, 0.0, 0.0)  # pan > 0: towards -Y
        assert camera_matrices(ph.model, ph.data, N.CAM_LEFT).axis_base[1] < 0.0
        ph.set_head_q(0.0, 0.1, 0.0)  # tilt > 0: down
        assert camera_matrices(ph.model, ph.data, N.CAM_LEFT).axis_base[2] < 0.0
    finally:
        ph.set_head_q(pan0, tilt0, verg0)


def _knife_edge_midpoint(m: mujoco.MjModel, d: mujoco.MjData, geom: str) -> np.ndarray:
    """World midpoint of the two lowest (in the tool frame) vertices of a wedge mesh."""
    g = _id(m, mujoco.mjtObj.mjOBJ_GEOM, geom)
    mid = m.geom_dataid[g]
    v = m.mesh_vert[m.mesh_vertadr[mid] : m.mesh_vertadr[mid] + m.mesh_vertnum[mid]]
    w = d.geom_xpos[g] + v @ d.geom_xmat[g].reshape(3, 3).T
    site = _id(m, mujoco.mjtObj.mjOBJ_SITE, N.SITE_HAND_TIP)
    z_tool = d.site_xmat[site].reshape(3, 3)[:, 2]
    along = w @ z_tool
    edge = w[np.argsort(along)[-2:]]  # farthest out along the fingers
    return edge.mean(axis=0)


@pytest.mark.parametrize("width_m", [0.0, 0.02, 0.08])
def test_hand_tip_is_midpoint_of_knife_edges(ph: CellPhysics, width_m: float) -> None:
    ph.set_gripper_target(width_m)
    ph.step(400)
    assert ph.gripper_width_m() == pytest.approx(width_m, abs=1e-4)
    ql, qr = ph.data.qpos[ph._grip_qadr]
    assert ql == pytest.approx(qr, abs=1e-6)  # coupled: symmetric
    left = _knife_edge_midpoint(ph.model, ph.data, "finger_left_wedge")
    right = _knife_edge_midpoint(ph.model, ph.data, "finger_right_wedge")
    p, R = ph.hand_tip_pose()
    assert np.linalg.norm(0.5 * (left + right) - p) < 1e-5
    # the edges lie in the fingers' centre plane (tool x = 0) at the tip height
    for e in (left, right):
        rel = R.T @ (e - p)
        assert abs(rel[0]) < 1e-8 and abs(rel[2]) < 1e-8  # mesh vertices are float32
    # inner faces are width apart: edge centres are width + finger width apart along tool y
    assert (R.T @ (right - left))[1] == pytest.approx(width_m + 0.010, abs=2e-4)
    ph.set_gripper_target(0.04)
    ph.step(300)


def test_home_pose_and_tool_geometry(ph: CellPhysics) -> None:
    p, R = ph.hand_tip_pose()
    assert np.linalg.norm(p - np.asarray(ph.cfg.ws_centre_base_m)) < 1e-6
    assert R[:, 2] == pytest.approx([0.0, 0.0, -1.0], abs=1e-9)  # fingers down
    assert R[:, 1] == pytest.approx([0.0, 1.0, 0.0], abs=1e-9)  # opening along Y
    assert abs(TOOL_LENGTH_M - 0.185) < 1e-12
    assert 0.060 <= FINGER_LENGTH_M <= 0.070
    # the working space lies outside the stereo head and above the board
    assert ws_corners(ph.cfg)[:, 2].min() > 0.22


def test_objects_rest_on_the_table(ph: CellPhysics) -> None:
    start = {n: ph.body_pose(n)[0] for n in (*N.TABLE_OBJECTS, N.BOARD)}
    ph.step(250)
    for n, p0 in start.items():
        p1 = ph.body_pose(n)[0]
        assert np.linalg.norm(p1 - p0) < 1e-4, n
        assert p1[2] > 0.0
