"""The grasp of an overhead region in the base frame (Section 6), on a known camera: the
fingers along the longest edge and horizontal, the jaws centred on the object's extent,
the tips past its far side, a neighbour under the hand's footprint refused; the width and
lift checks."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tests.unit.calib.overhead_camera import overhead_camera as _camera
from tests.unit.calib.overhead_camera import project
from vservo.calib.overhead import OverheadCalibration
from vservo.cell import GRASP
from vservo.cell.handling import quat_matrix
from vservo.errors import GraspError
from vservo.handling import SeenRegion, check_lifted, check_width, grasp_candidates
from vservo.handling.grasp_plan import footprint
from vservo.vision.grasp import grasp_line

P = _camera()
CAL = OverheadCalibration(M=P.tolist(), table_z_base_m=0.0, n_samples=12, rms_px=0.1,
                          max_px=0.2)  # fmt: skip
Z_GRASP = GRASP.height_m


def _px(X: np.ndarray) -> np.ndarray:
    return project(P, X)


def _outline(kind: str, size: tuple[float, float], yaw_deg: float, n: int = 64) -> np.ndarray:
    """(K, 2) footprint corners (or a circle's points) in the object frame, metres."""
    if kind == "rect":
        a, b = size[0] / 2, size[1] / 2
        pts = np.array([[a, b], [-a, b], [-a, -b], [a, -b]])
    elif kind == "tri":
        r = size[0] / math.sqrt(3.0)
        pts = np.array([[r * math.cos(t), r * math.sin(t)] for t in
                        (0.0, 2 * math.pi / 3, 4 * math.pi / 3)])  # fmt: skip
    else:
        t = np.linspace(0, 2 * math.pi, n, endpoint=False)
        pts = size[0] * np.column_stack([np.cos(t), np.sin(t)])
    c, s = math.cos(math.radians(yaw_deg)), math.sin(math.radians(yaw_deg))
    return pts @ np.array([[c, s], [-s, c]])


def _seen(kind: str, size: tuple[float, float], yaw_deg: float, at: tuple[float, float],
          uv: tuple[float, float] = (40.0, -20.0)) -> SeenRegion:  # fmt: skip
    """The region as the overhead camera shows it, drawn on the grasp plane (its polygon,
    centre of gravity and grasp line from the image, as the features service gives them)."""
    pts = _outline(kind, size, yaw_deg) + np.asarray(at)
    poly = _px(np.column_stack([pts, np.full(len(pts), Z_GRASP)]))
    centre = _px(np.array([[*at, Z_GRASP]]))[0] if kind != "tri" else poly.mean(axis=0)
    g = grasp_line(poly, centre) if kind != "circle" else None
    return SeenRegion(centre, poly, g.angle_rad if g else 0.0, kind == "circle", 1000.0,
                      np.array(uv))  # fmt: skip


def _unit(yaw_deg: float) -> np.ndarray:
    return np.array([math.cos(math.radians(yaw_deg)), math.sin(math.radians(yaw_deg)), 0.0])


@pytest.mark.parametrize("yaw_deg", [-80.0, -35.0, 0.0, 20.0, 55.0, 90.0])
def test_fingers_along_the_longest_edge_horizontal_tips_past_the_far_side(yaw_deg: float) -> None:
    at = (0.45, 0.40)
    plan = grasp_candidates(_seen("rect", (0.040, 0.025), yaw_deg, at), [], CAL)[0]
    R = quat_matrix(plan.quat_tip_base)
    edge = _unit(yaw_deg)
    assert abs(abs(R[:, 2] @ edge) - 1.0) < 1e-4  # fingers along the 40 mm edge
    assert R[:, 2] @ np.array(at + (0.0,)) > 0  # ... pointing away from the base
    np.testing.assert_allclose(R[:, 0], [0, 0, 1], atol=1e-6)  # horizontal, tool x up
    np.testing.assert_allclose(R[:, 1], plan.n_base, atol=1e-9)
    assert plan.width_m == pytest.approx(0.025, abs=2e-4)
    assert plan.length_m == pytest.approx(0.040, abs=2e-4)
    assert plan.tip_base_m[2] == pytest.approx(Z_GRASP)
    far_side = np.array(at) + 0.020 * R[:2, 2]
    tip_past = (plan.tip_base_m[:2] - far_side) @ R[:2, 2]
    assert tip_past == pytest.approx(GRASP.tip_beyond_m, abs=2e-4)
    assert plan.opening_m == pytest.approx(0.025 + 2 * GRASP.clearance_m, abs=2e-4)


def test_jaws_centred_on_the_extent_not_the_centre_of_gravity() -> None:
    at = (0.50, 0.45)
    seen = _seen("tri", (0.05, 0.0), 10.0, at)
    plan = grasp_candidates(seen, [], CAL)[0]
    height = 0.05 * math.sqrt(3) / 2
    assert plan.width_m == pytest.approx(height, abs=3e-4)
    # The centroid lies a third of the height from the edge, the jaws' middle at half.
    off = (plan.tip_base_m[:2] - np.array(at)) @ plan.n_base[:2]
    assert abs(off) == pytest.approx(height / 2 - height / 3, abs=4e-4)


def test_an_object_longer_than_the_fingers_keeps_the_palm_off_it() -> None:
    at = (0.50, 0.45)
    plan = grasp_candidates(_seen("rect", (0.064, 0.036), 30.0, at), [], CAL)[0]
    near_side = np.array(at) - 0.032 * plan.u_base[:2]
    palm = plan.tip_base_m[:2] - GRASP.finger_length_m * plan.u_base[:2]
    assert (near_side - palm) @ plan.u_base[:2] == pytest.approx(GRASP.palm_gap_m, abs=3e-4)


def test_a_neighbour_under_the_hand_turns_the_grasp_round_or_refuses_it() -> None:
    at = np.array([0.50, 0.45])
    target = _seen("rect", (0.040, 0.025), 0.0, tuple(at))
    plan0 = grasp_candidates(target, [], CAL)[0]
    behind = at - 0.12 * plan0.u_base[:2]  # under the palm of the first choice
    ahead = at + 0.12 * plan0.u_base[:2]
    block = _seen("rect", (0.03, 0.03), 0.0, tuple(behind))
    plans = grasp_candidates(target, [block], CAL)
    assert [p.turn_deg for p in plans] == [180.0]
    with pytest.raises(GraspError, match="another object"):
        grasp_candidates(target, [block, _seen("rect", (0.03, 0.03), 0.0, tuple(ahead))], CAL)
    # A neighbour beside the jaws but clear of the fingers does not block.
    side = at + (plan0.width_m / 2 + 0.05) * plan0.n_base[:2] * 1.6
    assert grasp_candidates(target, [_seen("circle", (0.015, 0), 0.0, tuple(side))], CAL)


def test_footprint_covers_fingers_palm_and_wrist() -> None:
    plan = grasp_candidates(_seen("rect", (0.040, 0.025), 0.0, (0.5, 0.45)), [], CAL)[0]
    parts = footprint(plan)
    along = np.vstack(parts) - plan.tip_base_m[:2]
    s = along @ plan.u_base[:2]
    assert s.max() > 0 and s.min() <= -GRASP.hand_reach_m + 1e-9


def test_too_wide_for_the_jaws_is_refused() -> None:
    with pytest.raises(GraspError, match="wide across the jaws"):
        grasp_candidates(_seen("rect", (0.090, 0.070), 0.0, (0.5, 0.45)), [], CAL)


def test_a_round_object_is_taken_from_the_base_first() -> None:
    at = np.array([0.42, 0.55])
    plans = grasp_candidates(_seen("circle", (0.03, 0.0), 0.0, tuple(at)), [], CAL)
    radial = at / np.linalg.norm(at)
    assert plans[0].u_base[:2] @ radial == pytest.approx(1.0, abs=1e-3)
    assert plans[0].width_m == pytest.approx(0.06, abs=5e-4)
    assert len(plans) == 7


def test_width_check() -> None:
    plan = grasp_candidates(_seen("rect", (0.040, 0.025), 0.0, (0.5, 0.45)), [], CAL)[0]
    assert check_width(0.0249, plan) == ""
    assert "nothing between" in check_width(0.001, plan)
    assert "wider" in check_width(0.040, plan)
    assert "narrower" in check_width(0.009, plan)


def test_lift_check() -> None:
    before = _seen("rect", (0.040, 0.025), 0.0, (0.5, 0.45))
    def like(area: float, dx: float = 0.0, uv: tuple[float, float] = (40.0, -20.0)) -> SeenRegion:
        return SeenRegion(before.centre_px + [dx, 0.0], before.polygon_px, 0.0, False, area,
                          np.array(uv))  # fmt: skip
    other = like(5000.0, uv=(-30.0, -30.0))  # another colour, larger
    assert check_lifted(before, [like(1240.0, 12.0), other]).lifted
    stayed = check_lifted(before, [like(1010.0), other])
    assert not stayed.lifted and "still on the table" in stayed.reason
    gone = check_lifted(before, [other])
    assert not gone.lifted and gone.area_ratio == 0.0
    far = check_lifted(before, [like(1240.0, 200.0)])
    assert not far.lifted


def test_lift_check_takes_the_marker_out_of_a_merged_region() -> None:
    before = _seen("rect", (0.040, 0.025), 0.0, (0.5, 0.45))
    merged = SeenRegion(before.centre_px, before.polygon_px * 1.0, 0.0, False, 1060.0 + 400.0,
                        before.mean_uv)  # fmt: skip
    ball = (before.centre_px + [2.0, 0.0], 400.0)
    assert check_lifted(before, [merged]).lifted  # the ball's area read as the lift
    stayed = check_lifted(before, [merged], exclude=[ball])
    assert not stayed.lifted and stayed.area_ratio == pytest.approx(1.06)
    far_ball = (before.centre_px + [500.0, 0.0], 400.0)  # elsewhere: not subtracted
    assert check_lifted(before, [merged], exclude=[far_ball]).lifted


def test_a_square_stretched_by_perspective_still_offers_its_other_side() -> None:
    # A 40 x 30 mm outline stands in for a 30 mm square cuboid seen from the side of the
    # image: with neighbours ahead of and behind the long edge's grasps, the fingers turn
    # to the other side.
    at = np.array([0.50, 0.45])
    target = _seen("rect", (0.040, 0.030), 0.0, tuple(at))
    plan0 = grasp_candidates(target, [], CAL)[0]
    blocks = [_seen("rect", (0.03, 0.03), 0.0, tuple(at + s * 0.12 * plan0.u_base[:2]))
              for s in (1.0, -1.0)]  # fmt: skip
    plans = grasp_candidates(target, blocks, CAL)
    assert plans and all(abs(abs(math.remainder(p.turn_deg, 360.0)) - 90.0) < 1.0 for p in plans)
    assert all(abs(p.u_base @ plan0.u_base) < 1e-3 for p in plans)
    assert plans[0].width_m == pytest.approx(0.040, abs=3e-4)
