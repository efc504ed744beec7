"""The inspection's poses along the optical axis (vservo.handling.viewing): seeded property
tests of the geometry the viewing servo moves on."""

from __future__ import annotations

import math

import numpy as np
import pytest

from vservo.cell import ARM_BOX, GRASP
from vservo.cell.handling import quat_matrix
from vservo.errors import InspectionError
from vservo.handling.viewing import (
    ViewAxis,
    face_in_tool,
    face_scale_m_per_px,
    rotate_about,
    rotation,
    view_pose,
)


def _axis(rng: np.random.Generator) -> ViewAxis:
    d = np.array([-0.96, 0.1, -0.26]) + 0.05 * rng.standard_normal(3)
    d /= np.linalg.norm(d)
    ref = np.array([0.55, 0.0, 0.45]) + 0.01 * rng.standard_normal(3)
    return ViewAxis(ref, d, -0.12, 0.14, ref - 1.4 * d)


@pytest.mark.parametrize("seed", range(20))
def test_view_pose_puts_the_face_on_the_axis_with_tool_x_along_it(seed: int) -> None:
    rng = np.random.default_rng(seed)
    ax = _axis(rng)
    face_tool = np.array([-GRASP.height_m, 0.004 * rng.standard_normal(), -0.02 - 0.02 * rng.random()])
    t = rng.uniform(-0.1, 0.1)
    roll = rng.uniform(-0.5, 0.5)
    tip, R = view_pose(ax, face_tool, t, roll)
    assert np.allclose(R.T @ R, np.eye(3), atol=1e-12) and np.linalg.det(R) == pytest.approx(1.0)
    assert np.allclose(R[:, 0], ax.direction_base, atol=1e-12)  # tool x along the axis
    face = tip + R @ face_tool
    assert np.allclose(face, ax.at(t), atol=1e-12)
    assert ax.offset_of(face) == pytest.approx(t, abs=1e-12)
    # roll 0: the fingers point as far down as orthogonality allows
    _, R0 = view_pose(ax, face_tool, t, 0.0)
    assert R0[2, 2] < 0 and abs(R0[:, 2] @ np.cross(ax.direction_base, [0, 0, 1.0])) < 1e-12
    # the roll is a turn of the fingers about the axis
    cos = float(R0[:, 2] @ R[:, 2])
    assert math.acos(min(1.0, cos)) == pytest.approx(abs(roll), abs=1e-9)


@pytest.mark.parametrize("seed", range(10))
def test_rotating_about_the_axis_keeps_the_face_and_turns_everything(seed: int) -> None:
    rng = np.random.default_rng(seed)
    ax = _axis(rng)
    face_tool = np.array([-GRASP.height_m, 0.0, -0.03])
    tip, R = view_pose(ax, face_tool, 0.05, 0.0)
    a = rng.uniform(-0.3, 0.3)
    tip2, R2 = rotate_about(tip, R, ax.at(0.05), ax.direction_base, a)
    assert np.allclose(tip2 + R2 @ face_tool, ax.at(0.05), atol=1e-12)
    want_tip, want_R = view_pose(ax, face_tool, 0.05, a)
    assert np.allclose(R2, want_R, atol=1e-12) and np.allclose(tip2, want_tip, atol=1e-12)
    Q = rotation(ax.direction_base, a)
    assert np.allclose(Q @ ax.direction_base, ax.direction_base)


def test_face_in_tool_from_the_grasp() -> None:
    # a side grasp: tool x up, fingers along +y of the base
    R = np.column_stack([[0, 0, 1.0], [1.0, 0, 0], [0, 1.0, 0]])
    assert np.linalg.det(R) == pytest.approx(1.0)
    tip = np.array([0.5, 0.4, GRASP.height_m])
    centre = np.array([0.5, 0.4 - 0.025, GRASP.height_m])  # 25 mm back along the fingers
    f = face_in_tool(tip, R, centre, GRASP.height_m)
    assert np.allclose(f, [-GRASP.height_m, 0.0, -0.025])
    # the face is the table plane under the object's centre
    assert np.allclose(tip + R @ f, [0.5, 0.375, 0.0])
    assert np.allclose(quat_matrix(np.array([1.0, 0, 0, 0])), np.eye(3))


def test_tip_range_is_where_the_tip_stays_in_the_box() -> None:
    ax = _axis(np.random.default_rng(3))
    face_tool = np.array([-GRASP.height_m, 0.0, -0.025])
    _, R = view_pose(ax, face_tool, 0.0)
    lo, hi = ax.tip_range(face_tool, R, ARM_BOX)
    for t in np.linspace(lo, hi, 7):
        tip, _ = view_pose(ax, face_tool, float(t))
        assert ARM_BOX.contains(tip, tol_m=1e-9)
    for t in (lo - 0.005, hi + 0.005):
        tip, _ = view_pose(ax, face_tool, float(t))
        assert not ARM_BOX.contains(tip)
    with pytest.raises(InspectionError, match="cannot put the object"):
        ax.tip_range(face_tool + [0.0, 5.0, 0.0], R, ARM_BOX)


def test_face_scale_is_the_fingers_scale_times_the_depth_ratio() -> None:
    ax = _axis(np.random.default_rng(4))
    tip = ax.at(0.0)
    face = ax.at(-0.045)
    s = face_scale_m_per_px(ax, tip, face, 16.0, 0.010)
    assert s == pytest.approx(0.010 / 16.0 * (1.4 - 0.045) / 1.4, rel=1e-9)
    with pytest.raises(InspectionError):
        face_scale_m_per_px(ax, tip, face, 0.0, 0.010)


def test_fingers_scale_from_their_outer_edges() -> None:
    from vservo.handling.viewing import fingers_m_per_px

    # 25 mm opening and two 10 mm fingers span 45 mm: 72 px across -> 0.625 mm/px, also when
    # the held face hides 2 px of each inner edge (the gap 2 x 2 px wider, each finger 2 less)
    assert fingers_m_per_px(40.0, 16.0, 0.025, 0.010) == pytest.approx(0.045 / 72.0)
    assert fingers_m_per_px(44.0, 14.0, 0.025, 0.010) == pytest.approx(0.045 / 72.0)
    with pytest.raises(InspectionError):
        fingers_m_per_px(0.0, 0.0, 0.025, 0.010)
