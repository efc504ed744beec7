"""The table's layouts: the cell's default one gives every object a side grasp the arm
reaches with its hand clear of the others, a seeded random one too; the arm's IK finds
the fingers-horizontal poses that damped least squares from the park pose alone misses."""

from __future__ import annotations

import math

import numpy as np

from sim_robot import names as N
from sim_robot.kinematics import ArmKinematics
from sim_robot.scene import SceneConfig, nominal_arm_model
from vservo.cell import GRASP, OBJECTS_AREA, WORKING_SPACE
from vservo.lab.table_layout import (
    DEFAULT_GROWTH_M,
    default_layout,
    layout_problems,
    random_layout,
)


def test_default_layout_is_graspable() -> None:
    lay = default_layout()
    assert set(lay) == set(N.TABLE_OBJECTS)
    assert layout_problems(lay, growth_m=DEFAULT_GROWTH_M) == {}


def test_a_neighbour_in_the_way_is_named() -> None:
    lay = default_layout()
    x, y, _ = lay[N.PEG_CUBOID_FLAT]
    lay[N.OBJ_BLOCK] = (x - 0.045, y, 0.0)  # touching it
    problems = layout_problems(lay, growth_m=DEFAULT_GROWTH_M)
    assert any("touch" in v and N.OBJ_BLOCK in k + v for k, v in problems.items()), problems


def test_random_layout_is_graspable_and_seeded() -> None:
    names = [N.OBJ_BLOCK, N.PEG_CYLINDER_LARGE, N.PEG_CUBOID_SQUARE, N.OBJ_PRISM]
    a = random_layout(np.random.default_rng(3), names)
    assert a == random_layout(np.random.default_rng(3), names)
    assert layout_problems(a) == {}
    for x, y, _ in a.values():
        assert OBJECTS_AREA.contains_xy(np.array([x, y]))


def test_ik_finds_the_fingers_horizontal_over_the_objects_area() -> None:
    from sim_robot.kinematics import R_DOWN

    kin = ArmKinematics(nominal_arm_model(SceneConfig()))
    q_park = kin.ik(np.array(WORKING_SPACE.centre_base_m), R_DOWN).q
    for x, y in OBJECTS_AREA.grid_xy(3, 3, 0.8):
        radial = math.atan2(y, x)
        for turn in (-60.0, 0.0, 60.0):
            t = radial + math.radians(turn)
            u = np.array([math.cos(t), math.sin(t), 0.0])
            n = np.cross(u, [0.0, 0.0, 1.0])
            R = np.column_stack([np.cross(n, u), n, u])
            p = np.array([x, y, GRASP.height_m])
            r = kin.ik_nearest(p, R, q_park)
            assert r.converged, (x, y, turn)
            p_fk, R_fk = kin.fk(r.q)
            assert np.linalg.norm(p_fk - p) < 1e-6 and np.allclose(R_fk, R, atol=1e-6)
    # From a grasp pose with the fingers turned one way, damped least squares alone gets
    # stuck on the way to the other side (the wrist must turn over); the multi-start not.
    def R_of(x: float, y: float, turn: float) -> np.ndarray:
        t = math.atan2(y, x) + math.radians(turn)
        u = np.array([math.cos(t), math.sin(t), 0.0])
        n = np.cross(u, [0.0, 0.0, 1.0])
        return np.column_stack([np.cross(n, u), n, u])

    x0, y0 = OBJECTS_AREA.grid_xy(2, 2, 0.8)[0]
    q0 = kin.ik_nearest(np.array([x0, y0, 0.22]), R_of(x0, y0, -60.0), q_park).q
    p, R = np.array([x0, y0, 0.22]), R_of(x0, y0, 90.0)
    assert not kin.ik(p, R, q0, max_iter=400).converged
    assert kin.ik_nearest(p, R, q0).converged
