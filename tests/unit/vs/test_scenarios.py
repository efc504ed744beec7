"""Section 10 scenarios: servoing with a DLT-estimated M, and with a disturbed head."""

from __future__ import annotations

import numpy as np

from tests.unit.vs.stereo_head import HEAD, Hand, K, servo_point, start_at, stereo
from tests.unit.vs.synthetic import CENTRE, EXTENT, rot_axis
from vservo.vs.dlt import estimate_projection
from vservo.vs.lines import triangulate
from vservo.vs.loop import run_servo
from vservo.vs.projection import project
from vservo.vs.records import ServoOutcome
from vservo.vs.tasks import stereo_point_task


def disturbed_head(pan_deg: float, tilt_deg: float, focal_scale: float = 1.0) -> list[np.ndarray]:
    """The stereo head turned rigidly about its pivot (pan: Z axis, tilt: Y axis), zoomed."""
    Rw = rot_axis([0, 1, 0], tilt_deg) @ rot_axis([0, 0, 1], pan_deg)
    T = np.eye(4)  # world point -> where it sits relative to the un-turned head
    T[:3, :3] = Rw.T
    T[:3, 3] = HEAD - Rw.T @ HEAD
    Z = np.diag([focal_scale, focal_scale, 1.0])
    Z[:2, 2] = (1.0 - focal_scale) * K[:2, 2]  # zoom about the principal point
    return [Z @ M @ T for M in stereo()]


def test_servo_with_dlt_from_eight_corners() -> None:
    """Table 1: M from the 8 corner samples (0.1 px noise), s = 0.5, 11 cycles."""
    rng = np.random.default_rng(11)
    axes = [CENTRE[i] + np.array([-0.5, 0.5]) * EXTENT[i] for i in range(3)]
    corners = np.array([[x, y, z] for x in axes[0] for y in axes[1] for z in axes[2]])
    model = []
    for M in stereo():
        p = project(M, corners) + rng.normal(0.0, 0.1, (8, 2))
        model.append(estimate_projection(corners, p).M)
    start = start_at(np.array([0.5, -0.5, 0.5]))
    res, hand = servo_point(start, model=model, true=stereo(), s=0.5, eta=1e-9, max_cycles=11)
    assert res.status is ServoOutcome.MAX_CYCLES and res.n_actuations == 11
    assert np.all(np.abs(hand.P - CENTRE) < 1e-3)


def test_servo_balances_out_disturbed_head_unlike_look_and_move() -> None:
    """Table 3: pan 10 deg, tilt 5 deg, focal length -5.75/17; stop at 4 mm per coordinate."""
    model, true = stereo(), disturbed_head(10.0, 5.0, focal_scale=1.0 - 5.75 / 17.0)
    start = start_at(np.array([0.5, -0.5, 0.5]))
    hand = Hand(start, true, CENTRE)
    # Look-and-move: triangulate the goal once with the stale matrices, then go there.
    goal_seen = np.split(hand.q_star, 2)
    look_and_move_err = np.abs(triangulate(model, goal_seen) - CENTRE)
    assert look_and_move_err.max() > 0.05
    task = stereo_point_task(*model, s=0.5, eta=1e-6, max_cycles=40)
    res = run_servo(
        task,
        hand.measure,
        hand.actuate,
        start,
        stop_when=lambda rec: bool(np.all(np.abs(rec.state - CENTRE) < 4e-3)),
    )
    assert res.status is ServoOutcome.STOPPED, res.reason
    assert np.all(np.abs(res.final_state - CENTRE) < 4e-3)
