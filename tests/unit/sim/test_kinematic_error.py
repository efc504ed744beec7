"""The world's arm is not the arm driver's model: reported vs true hand tip 0.5-2 mm over the
working space, repeatability far below 0.05 mm, and the driver never sees the error."""

from __future__ import annotations

import dataclasses
import math
import os

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np
import pytest

from sim_robot.kinematic_error import KinematicError, kinematic_error
from sim_robot.kinematics import R_DOWN, ArmKinematics
from sim_robot.motion import Trajectory, arm_settled
from sim_robot.physics import CellPhysics
from sim_robot.scene import SceneConfig, load_model, nominal_arm_model


def _grid(cfg: SceneConfig, n: tuple[int, int, int] = (3, 5, 3)) -> np.ndarray:
    c = np.asarray(cfg.ws_centre_base_m)
    s = np.asarray(cfg.ws_size_m)
    steps = [np.linspace(-0.5, 0.5, k) for k in n]
    return np.array([c + np.array([a, b, d]) * s for a in steps[0] for b in steps[1]
                     for d in steps[2]])


def _reported_vs_true_mm(ph: CellPhysics, points: np.ndarray) -> np.ndarray:
    """The control unit plans each place with its nominal IK and reports nominal FK of the
    encoders (= the place); the real tip is where the world's arm puts it."""
    nominal = ph.nominal_kinematics
    q = ph.arm_q()
    out = []
    for p in points:
        res = nominal.ik(p, R_DOWN, q)
        assert res.converged
        q = res.q
        ph.set_arm_q(q)
        reported, _ = nominal.fk(ph.arm_q())
        true, _ = ph.hand_tip_pose()
        out.append(float(np.linalg.norm(true - reported)) * 1e3)
    return np.array(out)


def _cfg(seed: int, scale: float = 1.0) -> SceneConfig:
    return dataclasses.replace(SceneConfig().with_realism("off"), kinematic_error_seed=seed,
                               kinematic_error_scale=scale)


@pytest.mark.parametrize("seed", [0, 1, 2, 3, 4])
def test_reported_tip_is_half_to_two_mm_off_over_the_working_space(seed: int) -> None:
    ph = CellPhysics(_cfg(seed))
    assert ph.arm_error is not None and not ph.arm_error.is_zero
    err = _reported_vs_true_mm(ph, _grid(ph.cfg))
    assert err.size == 45
    assert err.min() >= 0.5 and err.max() <= 2.0, (seed, err.min(), np.median(err), err.max())


def test_the_exact_arm_reports_the_true_tip() -> None:
    ph = CellPhysics(_cfg(0, scale=0.0))
    assert ph.arm_error is None and ph.nominal_kinematics is ph.kinematics
    assert _reported_vs_true_mm(ph, _grid(ph.cfg, (2, 2, 2))).max() < 1e-6


def _repeat_spread_mm(cfg: SceneConfig, n_starts: int = 8) -> tuple[float, float]:
    """Each corner of the working space approached from ``n_starts`` start places along the
    world's minimum-jerk trajectories (the arm driver's durations), measured when the world
    reports the arm settled: (largest spread about the mean, smallest offset from the goal)
    in mm."""
    ph = CellPhysics(cfg)
    nominal = ph.nominal_kinematics
    rng = np.random.default_rng(4)
    size = np.asarray(ph.cfg.ws_size_m)
    starts = np.asarray(ph.cfg.ws_centre_base_m) - 0.5 * size + rng.random((n_starts, 3)) * size
    spreads, offsets = [], []
    for goal in _grid(ph.cfg, (2, 2, 2)):
        reached = []
        for start in starts:
            ph.set_arm_q(nominal.ik(start, R_DOWN, ph.arm_q()).q)
            q0 = ph.arm_q()
            q_goal = nominal.ik(goal, R_DOWN, q0).q  # the driver plans from here
            d = float(np.linalg.norm(goal - start))  # sim_robot.drivers.SimArmDriver.move_to
            duration = max(1.875 * d / 0.25, math.sqrt(5.774 * d / 1.5),
                           1.875 * float(np.abs(q_goal - q0).max()) / 1.5, 0.05)
            t0 = ph.time_s
            traj = Trajectory(q0, q_goal, t0, duration, 1)
            while not arm_settled(ph, traj, ph.time_s):
                ph.set_arm_targets(traj.at(ph.time_s))
                ph.step(5)
                assert ph.time_s - t0 < duration + 2.0
            reached.append(ph.hand_tip_pose()[0])
        r = np.array(reached)
        spreads.append(float(np.linalg.norm(r - r.mean(axis=0), axis=1).max()) * 1e3)
        offsets.append(float(np.linalg.norm(r.mean(axis=0) - goal)) * 1e3)
    return max(spreads), min(offsets)


def test_repeatability_from_different_starts_is_below_five_hundredths() -> None:
    cfg = SceneConfig().with_realism("kinematic")
    assert cfg.in_position_rad > 0
    spread, offset = _repeat_spread_mm(cfg)
    assert spread < 0.05, spread  # measured 0.023 mm
    assert offset > 0.5  # off by the kinematic error, but always the same way


def test_the_arm_driver_model_never_takes_the_error() -> None:
    cfg = SceneConfig.realistic()
    assert cfg.kinematic_error_scale > 0
    q = np.radians([5.0, 20.0, 100.0, 3.0, 60.0, -4.0])
    nominal = ArmKinematics(load_model(SceneConfig().with_realism("off"))).fk(q)[0]
    for model in (nominal_arm_model(cfg), load_model(cfg)):  # a config alone never perturbs
        assert np.allclose(ArmKinematics(model).fk(q)[0], nominal, atol=1e-12)
    err = kinematic_error(cfg.kinematic_error_seed, cfg.kinematic_error_scale)
    assert err is not None
    real = ArmKinematics(load_model(cfg, err)).fk(q)[0]
    assert 0.3e-3 < np.linalg.norm(real - nominal) < 3e-3


def test_draw_is_seeded_and_scales() -> None:
    a, b = KinematicError.draw(3), KinematicError.draw(3)
    assert a == b and a != KinematicError.draw(4)
    half = KinematicError.draw(3, 0.5)
    assert half.joint_zero_rad == pytest.approx([0.5 * v for v in a.joint_zero_rad])
    assert KinematicError.draw(3, 0.0).is_zero and kinematic_error(3, 0.0) is None
    w, x, y, z = a.base_quat_wxyz()
    assert math.isclose(w * w + x * x + y * y + z * z, 1.0)
    with pytest.raises(ValueError, match=">= 0"):
        KinematicError.draw(0, -1.0)
