"""Arm kinematics (FK/IK/Jacobian) and position servoing of the simulated arm."""

from __future__ import annotations

import os
import time

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np
import pytest

from sim_robot.kinematics import R_DOWN, ArmKinematics, rotation_error
from sim_robot.physics import CellPhysics
from sim_robot.scene import SceneConfig, load_model, ws_corners


@pytest.fixture(scope="module")
def kin() -> ArmKinematics:
    return ArmKinematics(load_model())


def _ws_points(n_random: int, seed: int = 0) -> np.ndarray:
    cfg = SceneConfig()
    c = np.asarray(cfg.ws_centre_base_m)
    s = np.asarray(cfg.ws_size_m)
    rng = np.random.default_rng(seed)
    return np.vstack([ws_corners(cfg), c, c + (rng.random((n_random, 3)) - 0.5) * s])


def test_r_down() -> None:
    assert np.allclose(R_DOWN @ R_DOWN.T, np.eye(3))
    assert np.linalg.det(R_DOWN) == pytest.approx(1.0)
    assert R_DOWN[:, 2] == pytest.approx([0, 0, -1]) and R_DOWN[:, 1] == pytest.approx([0, 1, 0])


def test_ik_reaches_whole_working_space_fingers_down(kin: ArmKinematics) -> None:
    lo, hi = kin.joint_limits()
    margin = np.radians(10.0)
    times = []
    for p in _ws_points(50):
        t0 = time.perf_counter()
        res = kin.ik(p)
        times.append(time.perf_counter() - t0)
        assert res.converged, (p, res)
        assert res.pos_err_m < 1e-6 and res.rot_err_rad < 1e-6
        assert np.all(res.q >= lo + margin) and np.all(res.q <= hi - margin)
        pf, Rf = kin.fk(res.q)
        assert np.linalg.norm(pf - p) < 1e-6
        assert np.linalg.norm(rotation_error(R_DOWN, Rf)) < 1e-6
        # well away from singularities: wrist bend and elbow bend clear of 0
        assert abs(res.q[4]) > np.radians(25.0) and abs(res.q[2]) > np.radians(45.0)
        assert np.linalg.cond(kin.jacobian(res.q)) < 50.0
    assert float(np.median(times)) < 0.005  # "a few ms" (typically ~0.2 ms)


def test_ik_position_only_and_unreachable(kin: ArmKinematics) -> None:
    res = kin.ik(np.array([0.5, 0.1, 0.5]), None)
    assert res.converged and res.pos_err_m < 1e-6
    far = kin.ik(np.array([2.0, 0.0, 0.5]))
    assert not far.converged and far.pos_err_m > 0.5


def test_jacobian_matches_finite_differences(kin: ArmKinematics) -> None:
    q = kin.ik(np.array([0.6, -0.1, 0.5])).q
    J = kin.jacobian(q)
    p0, R0 = kin.fk(q)
    eps = 1e-6
    for i in range(6):
        dq = np.zeros(6)
        dq[i] = eps
        p1, R1 = kin.fk(q + dq)
        assert (p1 - p0) / eps == pytest.approx(J[:3, i], abs=1e-5)
        assert rotation_error(R1, R0) / eps == pytest.approx(J[3:, i], abs=1e-5)


def test_physics_settles_on_ik_targets() -> None:
    ph = CellPhysics()
    kin = ph.kinematics
    q = ph.arm_q()
    steps = round(1.5 / ph.cfg.timestep_s)
    for p in _ws_points(6, seed=1):
        q = kin.ik(p, q_init=q).q
        ph.set_arm_targets(q)
        ph.step(steps)
        tip, R = ph.hand_tip_pose()
        assert np.linalg.norm(tip - p) < 1e-4, p  # 0.1 mm
        assert np.linalg.norm(rotation_error(R_DOWN, R)) < 1e-4
        assert float(np.abs(ph.arm_qd()).max()) < 1e-3
    assert ph.arm_q() == pytest.approx(q, abs=1e-6)


def test_ik_nearest_takes_a_wrist_roll_near_its_limit_a_turn_round(kin: ArmKinematics) -> None:
    """A lift from a grasp whose forearm roll (joint 4, +-270 deg) sits near its limit: the
    nearest solution is the same turn of the wrist one revolution round, clear of the
    limit (the arm driver refuses within 5 deg; measured: -265.3 deg after a grasp)."""
    q = np.array([0.6, 0.5, 1.0, np.radians(-263.0), 0.8, 0.3])
    p, R = kin.fk(q)
    res = kin.ik_nearest(p + np.array([0.0, 0.0, 0.02]), R, q)
    assert res.converged
    lo, hi = kin.joint_limits()
    assert lo[3] + 0.15 <= res.q[3] <= hi[3] - 0.15, np.degrees(res.q[3])
    p1, _ = kin.fk(res.q)
    np.testing.assert_allclose(p1, p + [0.0, 0.0, 0.02], atol=1e-6)
