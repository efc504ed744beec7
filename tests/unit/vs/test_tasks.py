"""Servo task validation and the paper's tasks: plane servo (Section 5), scalar (Section 7)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pytest

from tests.unit.vs.stereo_head import stereo
from tests.unit.vs.synthetic import CENTRE, F_PX
from vservo.errors import (
    ConfigError,
)
from vservo.vs.broyden import BroydenConfig
from vservo.vs.gains import AdaptiveGain
from vservo.vs.lines import (
    back_project_ray,
    line_angle_deg,
    line_distance_at,
    optical_axis,
    principal_ray,
)
from vservo.vs.loop import run_servo
from vservo.vs.projection import image_center, jacobian, project
from vservo.vs.records import Measurement
from vservo.vs.task import ServoTask
from vservo.vs.tasks import plane_servo_task, plane_state_to_point, scalar_task


def test_task_validation() -> None:
    with pytest.raises(ConfigError):
        ServoTask("x", dim_q=2, dim_c=2)  # no Jacobian
    with pytest.raises(ConfigError):
        ServoTask("x", dim_q=2, dim_c=2, s=0.0, jacobian=lambda s: np.eye(2))
    with pytest.raises(ConfigError, match="Broyden"):
        ServoTask("x", dim_q=2, dim_c=2, jacobian_pinv=lambda s: np.eye(2), broyden=BroydenConfig())
    with pytest.raises(ConfigError):
        BroydenConfig(alpha=0.0)
    with pytest.raises(ConfigError):
        AdaptiveGain(gain_at_zero=0.2, gain_at_infinity=0.5, slope_at_zero=1.0)


class PlaneHand:
    """Hand tip restricted to the plane X = plane_x; state (Y, Z)."""

    def __init__(self, M: np.ndarray, plane_x: float, yz: Sequence[float]) -> None:
        self.M, self.plane_x, self.yz = M, plane_x, np.array(yz, float)

    def measure(self, cycle: int) -> Measurement:
        # No Q*: the task's own Q* (the image centre) applies.
        return Measurement(q=project(self.M, plane_state_to_point(self.plane_x, self.yz)))

    def actuate(self, C: np.ndarray) -> np.ndarray:
        self.yz = self.yz + C
        return self.yz.copy()


def test_plane_servo_reaches_image_centre_and_estimates_axis() -> None:
    M = stereo()[0]
    centre_px = image_center(640, 480)
    reached = []
    for plane_x in (0.7, 0.5):
        hand = PlaneHand(M, plane_x, [0.15, 0.4])
        task = plane_servo_task(M, plane_x, s=0.5, eta=1e-4, max_cycles=60)
        assert task.dim_q == task.dim_c == 2
        assert task.q_star is not None
        np.testing.assert_array_equal(task.q_star, centre_px)
        res = run_servo(task, hand.measure, hand.actuate, hand.yz)
        assert res.converged, res.reason
        P = plane_state_to_point(plane_x, res.final_state)
        assert np.linalg.norm(project(M, P) - centre_px) <= 1e-4
        reached.append(P)
    axis = optical_axis(*reached)
    truth = back_project_ray(M, centre_px)
    assert line_angle_deg(axis, truth) < 1e-4
    assert line_distance_at(axis, truth, CENTRE) < 1e-6
    # The principal ray goes through (cx, cy), 6.7 px from the centre: ~0.3 degrees.
    assert 0.1 < line_angle_deg(axis, principal_ray(M)) < 0.5


def test_plane_servo_jacobian_is_inverted_2x2() -> None:
    M = stereo()[0]
    task = plane_servo_task(M, 0.6)
    yz = np.array([0.05, 0.3])
    J = task.model_jacobian(yz)
    np.testing.assert_array_equal(J, jacobian(M, np.array([0.6, 0.05, 0.3]))[:, 1:])
    np.testing.assert_allclose(task.pinv_at(yz), np.linalg.inv(J), rtol=1e-12)


def test_scalar_task_finger_thickness() -> None:
    """Approach along the axis until the finger is 30 px thick; J = 1, s sets the step."""
    finger_m, d0 = 0.02, 1.4
    state = {"x": np.array([0.0])}  # distance travelled towards the camera [m]

    def thickness(x: float) -> float:
        return F_PX * finger_m / (d0 - x)

    def measure(cycle: int) -> Measurement:
        return Measurement(q=[thickness(float(state["x"][0]))])

    def actuate(C: np.ndarray) -> np.ndarray:
        state["x"] = state["x"] + C
        return state["x"]

    task = scalar_task("approach", s=0.02, eta=0.01, q_star=30.0, max_cycles=100)
    res = run_servo(task, measure, actuate, state["x"])
    assert res.converged, res.reason
    assert thickness(float(res.final_state[0])) == pytest.approx(30.0, abs=0.01)
