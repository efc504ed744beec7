"""Tests of the Section 3 servo loop with synthetic pinhole cameras (pure numpy).

The stereo head looks at the centre of the paper's 0.2 x 0.4 x 0.2 m working space from
1.4 m (Section 10), f = 1236 px, 640 x 480 images. ``measure`` projects the true hand
position through the *true* cameras; the task's Jacobian is built from the *model* cameras,
which differ from the true ones when a disturbed head is simulated.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from vservo.errors import ConfigError, ServoError
from vservo.vs import geometry as g
from vservo.vs import servo as sv

F_PX = 1236.0
CENTRE = np.array([0.6, 0.0, 0.3])
EXTENT = np.array([0.2, 0.4, 0.2])
HEAD = CENTRE + np.array([1.4, 0.0, 0.05])
BASELINE = 0.3

PROPS = settings(derandomize=True, database=None, deadline=None, max_examples=25)
unit_cube = hnp.arrays(np.float64, 3, elements=st.floats(-0.5, 0.5))


def rot_axis(axis: Sequence[float], deg: float) -> np.ndarray:
    a = np.radians(deg)
    k = np.asarray(axis, float) / np.linalg.norm(axis)
    Kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(a) * Kx + (1 - np.cos(a)) * Kx @ Kx


def look_at(C: np.ndarray, target: np.ndarray) -> np.ndarray:
    z = target - C
    z = z / np.linalg.norm(z)
    x = np.cross(z, [0.0, 0.0, 1.0])
    x = x / np.linalg.norm(x)
    return np.vstack([x, np.cross(z, x), z])


K = np.array([[F_PX, 0.0, 325.0], [0.0, F_PX, 236.0], [0.0, 0.0, 1.0]])


def camera(C: np.ndarray, *, roll_deg: float = 0.0, target: np.ndarray = CENTRE) -> np.ndarray:
    """K [R | -R C] looking at ``target``, optionally rolled about its optical axis."""
    R = rot_axis([0, 0, 1], roll_deg) @ look_at(C, target)
    return K @ np.hstack([R, (-R @ C)[:, None]])


def stereo(roll_deg: float = 0.0) -> list[np.ndarray]:
    side = np.array([0.0, BASELINE / 2, 0.0])
    return [camera(HEAD - side, roll_deg=roll_deg), camera(HEAD + side, roll_deg=roll_deg)]


class Hand:
    """A point 'robot hand' moved exactly by C; measured through the true cameras."""

    def __init__(self, start: np.ndarray, cameras: Sequence[np.ndarray], goal: np.ndarray):
        self.P = np.array(start, float)
        self.cameras = list(cameras)
        self.q_star = self.image(goal)
        self.goal = goal

    def image(self, P: np.ndarray) -> np.ndarray:
        return np.concatenate([g.project(M, P) for M in self.cameras])

    def measure(self, cycle: int) -> sv.Measurement:
        return sv.Measurement(
            q=self.image(self.P), q_star=self.q_star, stamps={"t": 0.1 * cycle}, confidence=1.0
        )

    def actuate(self, C: np.ndarray) -> np.ndarray:
        self.P = self.P + C
        return self.P.copy()


def servo_point(
    start: np.ndarray,
    *,
    model: Sequence[np.ndarray],
    true: Sequence[np.ndarray] | None = None,
    **task_kw: object,
) -> tuple[sv.ServoResult, Hand]:
    hand = Hand(start, model if true is None else true, CENTRE)
    task = sv.stereo_point_task(model[0], model[1], **task_kw)  # type: ignore[arg-type]
    return sv.run_servo(task, hand.measure, hand.actuate, start), hand


def start_at(u: np.ndarray) -> np.ndarray:
    return CENTRE + u * EXTENT


# ----------------------------------------------------------------- eq. (10)


def test_control_law_is_eq10() -> None:
    Jp = np.array([[1.0, 2.0], [0.0, -1.0], [3.0, 0.5]])
    q, q_star = np.array([10.0, 20.0]), np.array([13.0, 16.0])
    np.testing.assert_allclose(sv.control_law(Jp, q, q_star, 0.5, 1.0), 0.5 * Jp @ (q_star - q))
    assert np.array_equal(sv.control_law(Jp, q, q_star, 0.5, 5.0), np.zeros(3))  # ||e|| = 5
    with pytest.raises(ServoError):
        sv.control_law(Jp, q, np.zeros(3), 0.5, 1.0)


def test_transition_add_is_eq1() -> None:
    np.testing.assert_array_equal(sv.transition_add(np.ones(3), np.arange(3.0)), [1, 2, 3])


# ----------------------------------------------------------------- stereo point servo


@PROPS
@given(u=unit_cube)
def test_stereo_converges_from_random_starts(u: np.ndarray) -> None:
    start = start_at(u)
    if np.linalg.norm(start - CENTRE) < 1e-3:
        return
    records: list[sv.CycleRecord] = []
    hand = Hand(start, stereo(), CENTRE)
    task = sv.stereo_point_task(*stereo(), s=0.5, eta=1e-5, max_cycles=60)
    res = sv.run_servo(task, hand.measure, hand.actuate, start, on_cycle=records.append)
    assert res.converged and res.status is sv.ServoOutcome.CONVERGED and res.ok
    assert np.linalg.norm(res.final_state - CENTRE) < 1e-6
    np.testing.assert_allclose(res.final_state, hand.P)
    assert list(res.cycles) == records
    assert res.n_actuations == len(records) - 1
    assert records[-1].applied is False and np.all(records[-1].control == 0)
    assert all(r.applied for r in records[:-1])
    assert records[3].stamps == {"t": pytest.approx(0.3)}
    assert "converged" in res.reason


def test_gain_half_decreases_error_geometrically() -> None:
    res, _ = servo_point(
        start_at(np.array([0.5, -0.5, 0.5])), model=stereo(), s=0.5, eta=1e-5, max_cycles=60
    )
    assert res.converged
    e = res.error_norms
    ratios = e[1:] / e[:-1]
    assert np.all((ratios > 0.4) & (ratios < 0.6))
    np.testing.assert_allclose(ratios[3:], 0.5, atol=0.01)
    assert not sv.overshoot_detected(res.cycles)


def test_gain_one_nearly_done_in_one_step() -> None:
    res, _ = servo_point(
        start_at(np.array([0.5, 0.5, -0.5])), model=stereo(), s=1.0, eta=1e-5, max_cycles=20
    )
    e = res.error_norms
    assert res.converged and res.n_actuations <= 5
    # Gauss-Newton: only the linearisation error of the first step remains, and it shrinks
    # quadratically from there.
    assert e[1] < 0.15 * e[0]
    assert e[2] < 0.05 * e[1]


@pytest.mark.parametrize("s", [2.5, 3.0])
def test_gain_above_two_oversteers_and_diverges(s: float) -> None:
    res, _ = servo_point(
        start_at(np.array([0.3, 0.4, -0.2])),
        model=stereo(),
        s=s,
        eta=1e-3,
        max_cycles=60,
        divergence_ratio=5.0,
    )
    assert not res.converged and res.status is sv.ServoOutcome.DIVERGED
    assert "diverging" in res.reason and "s = " in res.reason
    assert sv.overshoot_detected(res.cycles)
    e = res.error_norms
    assert e[-1] > 5.0 * e[0]


def test_gain_just_above_two_oscillates_without_converging() -> None:
    # Near s = 2 the linear error factor 1 - s = -1.2 is balanced by the projection's
    # curvature: a bounded period-2 oscillation around the goal instead of a run-away.
    res, _ = servo_point(
        start_at(np.array([0.3, 0.4, -0.2])),
        model=stereo(),
        s=2.2,
        eta=1e-3,
        max_cycles=60,
        divergence_ratio=5.0,
    )
    assert res.status is sv.ServoOutcome.MAX_CYCLES and not res.converged
    assert sv.overshoot_detected(res.cycles, min_error=1.0)
    assert res.error_norms.min() > 10.0


def test_gain_between_one_and_two_oversteers_but_converges() -> None:
    res, _ = servo_point(
        start_at(np.array([0.3, 0.4, -0.2])), model=stereo(), s=1.5, eta=1e-4, max_cycles=60
    )
    assert res.converged
    assert sv.overshoot_detected(res.cycles, min_error=1e-3)


def test_stop_when_world_error_per_coordinate() -> None:
    """The paper's Table 2 criterion: stop once |dX|, |dY|, |dZ| < 2 mm."""
    stop = lambda rec: bool(np.all(np.abs(rec.state - CENTRE) < 2e-3))  # noqa: E731
    hand = Hand(start_at(np.array([0.5, 0.5, 0.5])), stereo(), CENTRE)
    task = sv.stereo_point_task(*stereo(), s=0.7, eta=1e-6, max_cycles=50)
    res = sv.run_servo(task, hand.measure, hand.actuate, hand.P, stop_when=stop)
    assert res.status is sv.ServoOutcome.STOPPED and res.ok and not res.converged
    assert np.all(np.abs(res.final_state - CENTRE) < 2e-3)
    assert res.cycles[-1].applied is False
    assert "stop_when" in res.reason


def test_max_cycles_reached() -> None:
    res, hand = servo_point(
        start_at(np.array([0.5, 0.5, 0.5])), model=stereo(), s=0.5, eta=1e-5, max_cycles=3
    )
    assert res.status is sv.ServoOutcome.MAX_CYCLES and not res.converged and not res.ok
    assert res.n_actuations == 3 and len(res.cycles) == 4
    assert "max_cycles = 3" in res.reason
    assert res.final_error == pytest.approx(res.cycles[-1].error_norm)
    np.testing.assert_allclose(res.final_state, hand.P)


def test_zero_max_cycles_only_measures() -> None:
    res, _ = servo_point(start_at(np.array([0.5, 0.5, 0.5])), model=stereo(), max_cycles=0)
    assert res.status is sv.ServoOutcome.MAX_CYCLES and res.n_actuations == 0


def test_already_at_goal() -> None:
    res, _ = servo_point(CENTRE.copy(), model=stereo(), eta=1e-6)
    assert res.converged and res.n_actuations == 0 and len(res.cycles) == 1


# ----------------------------------------------------------------- failures end the task


def test_singular_jacobian_ends_with_reason() -> None:
    M = stereo()[0]
    start = start_at(np.array([0.2, 0.2, 0.2]))
    hand = Hand(start, [M, M], CENTRE)
    task = sv.stereo_point_task(M, M, eta=1e-3)  # both "cameras" identical: depth unobservable
    res = sv.run_servo(task, hand.measure, hand.actuate, start)
    assert res.status is sv.ServoOutcome.SINGULAR_JACOBIAN and not res.converged
    assert "singular Jacobian at cycle 0" in res.reason and "condition number" in res.reason
    assert res.n_actuations == 0
    assert res.error is not None


def test_jacobian_pinv_hook_and_guard() -> None:
    calls: list[np.ndarray] = []

    def bad_pinv(state: np.ndarray) -> np.ndarray:
        calls.append(state)
        return g.pinv(np.array([[1.0, 0.0], [0.0, 1e-12]]))

    task = sv.ServoTask("bad", dim_q=2, dim_c=2, jacobian_pinv=bad_pinv, q_star=np.zeros(2))
    res = sv.run_servo(task, lambda k: sv.Measurement(q=np.ones(2)), None, np.zeros(2))
    assert res.status is sv.ServoOutcome.SINGULAR_JACOBIAN and "1e+12" in res.reason
    assert len(calls) == 1


def test_principal_plane_state_ends_with_reason() -> None:
    M = stereo()[0]
    cp = g.decompose(M)
    task = sv.stereo_point_task(M, stereo()[1])
    on_plane = cp.C + 0.3 * cp.R[0]
    res = sv.run_servo(
        task, lambda k: sv.Measurement(q=np.zeros(4), q_star=np.ones(4)), None, on_plane
    )
    assert res.status is sv.ServoOutcome.JACOBIAN_FAILED and "principal plane" in res.reason


def test_measurement_exception_ends_with_its_reason() -> None:
    hand = Hand(start_at(np.array([0.5, 0.5, 0.5])), stereo(), CENTRE)

    def measure(cycle: int) -> sv.Measurement:
        if cycle == 3:
            raise TimeoutError("hand tip not found in left image")
        return hand.measure(cycle)

    task = sv.stereo_point_task(*stereo(), eta=1e-5)
    res = sv.run_servo(task, measure, hand.actuate, hand.P)
    assert res.status is sv.ServoOutcome.MEASUREMENT_FAILED and not res.converged
    assert "cycle 3" in res.reason and "TimeoutError: hand tip not found" in res.reason
    assert isinstance(res.error, TimeoutError)
    assert res.n_actuations == 3 and len(res.cycles) == 3


def test_non_finite_measurement_ends() -> None:
    task = sv.stereo_point_task(*stereo())
    res = sv.run_servo(
        task,
        lambda k: sv.Measurement(q=[1.0, np.nan, 2.0, 3.0], q_star=np.zeros(4)),
        None,
        CENTRE,
    )
    assert res.status is sv.ServoOutcome.NON_FINITE and "non-finite Q at cycle 0" in res.reason


def test_wrong_measurement_shape_and_missing_goal() -> None:
    task = sv.stereo_point_task(*stereo())
    res = sv.run_servo(
        task, lambda k: sv.Measurement(q=np.zeros(2), q_star=np.zeros(2)), None, CENTRE
    )
    assert res.status is sv.ServoOutcome.MEASUREMENT_FAILED and "expects (4,)" in res.reason
    res = sv.run_servo(task, lambda k: sv.Measurement(q=np.zeros(4)), None, CENTRE)
    assert res.status is sv.ServoOutcome.MEASUREMENT_FAILED and "no Q*" in res.reason


def test_actuation_failure_ends() -> None:
    hand = Hand(start_at(np.array([0.5, 0.5, 0.5])), stereo(), CENTRE)

    def actuate(C: np.ndarray) -> np.ndarray:
        raise ConnectionError("arm driver did not answer")

    res = sv.run_servo(sv.stereo_point_task(*stereo()), hand.measure, actuate, hand.P)
    assert res.status is sv.ServoOutcome.ACTUATION_FAILED
    assert "arm driver did not answer" in res.reason and res.n_actuations == 0


def test_task_validation() -> None:
    with pytest.raises(ConfigError):
        sv.ServoTask("x", dim_q=2, dim_c=2)  # no Jacobian
    with pytest.raises(ConfigError):
        sv.ServoTask("x", dim_q=2, dim_c=2, s=0.0, jacobian=lambda s: np.eye(2))
    with pytest.raises(ConfigError, match="Broyden"):
        sv.ServoTask(
            "x", dim_q=2, dim_c=2, jacobian_pinv=lambda s: np.eye(2), broyden=sv.BroydenConfig()
        )
    with pytest.raises(ConfigError):
        sv.BroydenConfig(alpha=0.0)
    with pytest.raises(ConfigError):
        sv.AdaptiveGain(gain_at_zero=0.2, gain_at_infinity=0.5, slope_at_zero=1.0)


# ----------------------------------------------------------------- plane servo, Section 5


class PlaneHand:
    """Hand tip restricted to the plane X = plane_x; state (Y, Z)."""

    def __init__(self, M: np.ndarray, plane_x: float, yz: Sequence[float]) -> None:
        self.M, self.plane_x, self.yz = M, plane_x, np.array(yz, float)

    def measure(self, cycle: int) -> sv.Measurement:
        # No Q*: the task's own Q* (the image centre) applies.
        return sv.Measurement(q=g.project(self.M, sv.plane_state_to_point(self.plane_x, self.yz)))

    def actuate(self, C: np.ndarray) -> np.ndarray:
        self.yz = self.yz + C
        return self.yz.copy()


def test_plane_servo_reaches_image_centre_and_estimates_axis() -> None:
    M = stereo()[0]
    centre_px = g.image_center(640, 480)
    reached = []
    for plane_x in (0.7, 0.5):
        hand = PlaneHand(M, plane_x, [0.15, 0.4])
        task = sv.plane_servo_task(M, plane_x, s=0.5, eta=1e-4, max_cycles=60)
        assert task.dim_q == task.dim_c == 2
        assert task.q_star is not None
        np.testing.assert_array_equal(task.q_star, centre_px)
        res = sv.run_servo(task, hand.measure, hand.actuate, hand.yz)
        assert res.converged, res.reason
        P = sv.plane_state_to_point(plane_x, res.final_state)
        assert np.linalg.norm(g.project(M, P) - centre_px) <= 1e-4
        reached.append(P)
    axis = g.optical_axis(*reached)
    truth = g.back_project_ray(M, centre_px)
    assert g.line_angle_deg(axis, truth) < 1e-4
    assert g.line_distance_at(axis, truth, CENTRE) < 1e-6
    # The principal ray goes through (cx, cy), 6.7 px from the centre: ~0.3 degrees.
    assert 0.1 < g.line_angle_deg(axis, g.principal_ray(M)) < 0.5


def test_plane_servo_jacobian_is_inverted_2x2() -> None:
    M = stereo()[0]
    task = sv.plane_servo_task(M, 0.6)
    yz = np.array([0.05, 0.3])
    J = task.model_jacobian(yz)
    np.testing.assert_array_equal(J, g.jacobian(M, np.array([0.6, 0.05, 0.3]))[:, 1:])
    np.testing.assert_allclose(task.pinv_at(yz), np.linalg.inv(J), rtol=1e-12)


# ----------------------------------------------------------------- scalar servo, Section 7


def test_scalar_task_finger_thickness() -> None:
    """Approach along the axis until the finger is 30 px thick; J = 1, s sets the step."""
    finger_m, d0 = 0.02, 1.4
    state = {"x": np.array([0.0])}  # distance travelled towards the camera [m]

    def thickness(x: float) -> float:
        return F_PX * finger_m / (d0 - x)

    def measure(cycle: int) -> sv.Measurement:
        return sv.Measurement(q=[thickness(float(state["x"][0]))])

    def actuate(C: np.ndarray) -> np.ndarray:
        state["x"] = state["x"] + C
        return state["x"]

    task = sv.scalar_task("approach", s=0.02, eta=0.01, q_star=30.0, max_cycles=100)
    res = sv.run_servo(task, measure, actuate, state["x"])
    assert res.converged, res.reason
    assert thickness(float(res.final_state[0])) == pytest.approx(30.0, abs=0.01)


# ----------------------------------------------------------------- adaptive gain


def test_adaptive_gain_law() -> None:
    lam = sv.AdaptiveGain(gain_at_zero=0.9, gain_at_infinity=0.3, slope_at_zero=0.05)
    assert lam(0.0) == pytest.approx(0.9)
    assert lam(1e6) == pytest.approx(0.3)
    h = 1e-6
    assert (lam(h) - lam(0.0)) / h == pytest.approx(-0.05, rel=1e-4)
    clipped = sv.AdaptiveGain(
        gain_at_zero=4.0, gain_at_infinity=0.5, slope_at_zero=1.0, max_gain=1.2
    )
    assert clipped(0.0) == 1.2 and clipped(1e3) == pytest.approx(0.5)
    const = sv.AdaptiveGain(gain_at_zero=0.5, gain_at_infinity=0.5, slope_at_zero=3.0)
    assert const(10.0) == 0.5


def test_adaptive_gain_in_loop() -> None:
    lam = sv.AdaptiveGain(gain_at_zero=1.0, gain_at_infinity=0.4, slope_at_zero=0.02)
    res, _ = servo_point(
        start_at(np.array([0.5, 0.5, 0.5])),
        model=stereo(),
        eta=1e-5,
        max_cycles=60,
        adaptive_gain=lam,
    )
    assert res.converged
    gains = [c.gain for c in res.cycles if c.applied]
    assert gains[0] < 0.6 and gains[-1] > 0.99  # small far away, large near the goal
    fixed, _ = servo_point(
        start_at(np.array([0.5, 0.5, 0.5])), model=stereo(), eta=1e-5, max_cycles=60, s=0.5
    )
    assert res.n_actuations < fixed.n_actuations


# ----------------------------------------------------------------- Broyden


STARTS = [
    np.array(u)
    for u in (
        [0.5, 0.5, 0.5],
        [-0.5, 0.3, -0.4],
        [0.2, -0.5, 0.5],
        [-0.4, -0.4, -0.5],
        [0.5, -0.1, 0.0],
    )
]


def test_perturbed_camera_still_converges_without_broyden() -> None:
    """Section 10's claim: servoing balances out an inaccurate calibration."""
    for u in STARTS:
        res, hand = servo_point(
            start_at(u), model=stereo(), true=stereo(roll_deg=10.0), s=0.5, eta=1e-4, max_cycles=100
        )
        assert res.converged
        assert np.linalg.norm(hand.P - CENTRE) < 1e-5


def test_broyden_recovers_from_rotated_camera_faster() -> None:
    model, true = stereo(), stereo(roll_deg=10.0)
    for u in STARTS:
        plain, _ = servo_point(start_at(u), model=model, true=true, s=1.0, eta=1e-4, max_cycles=100)
        broyden, hand = servo_point(
            start_at(u),
            model=model,
            true=true,
            s=1.0,
            eta=1e-4,
            max_cycles=100,
            broyden=sv.BroydenConfig(),
        )
        assert plain.converged and broyden.converged
        assert broyden.n_actuations < plain.n_actuations
        assert np.linalg.norm(hand.P - CENTRE) < 1e-5
        notes = [c.jacobian_note for c in broyden.cycles]
        assert notes[0] == "" and all(n.startswith("broyden") for n in notes[1:])
        assert broyden.jacobian is not None and broyden.jacobian.shape == (4, 3)
    # The learned Jacobian moved towards the true one along the directions travelled.
    assert broyden.jacobian is not None
    J_model = g.stacked_jacobian(model, CENTRE)
    J_true = g.stacked_jacobian(true, CENTRE)
    assert np.linalg.norm(broyden.jacobian - J_true) < np.linalg.norm(J_model - J_true)


def test_broyden_skip_and_rollback_rules() -> None:
    model, true = stereo(), stereo(roll_deg=10.0)
    start = start_at(np.array([0.5, 0.5, 0.5]))
    skipped, _ = servo_point(
        start,
        model=model,
        true=true,
        s=1.0,
        eta=1e-4,
        max_cycles=100,
        broyden=sv.BroydenConfig(min_step=10.0),
    )
    assert all("skipped" in c.jacobian_note for c in skipped.cycles[1:])
    # With growth limit 1 every update that raises cond(J) is refused.
    strict, _ = servo_point(
        start,
        model=model,
        true=true,
        s=1.0,
        eta=1e-4,
        max_cycles=100,
        broyden=sv.BroydenConfig(max_condition_growth=1.0),
    )
    notes = [c.jacobian_note for c in strict.cycles[1:]]
    assert all("rolled back" in n or "updated" in n for n in notes)
    assert any("rolled back" in n for n in notes)
    assert strict.converged


# ----------------------------------------------------------------- Section 10 scenarios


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
        p = g.project(M, corners) + rng.normal(0.0, 0.1, (8, 2))
        model.append(g.estimate_projection(corners, p).M)
    start = start_at(np.array([0.5, -0.5, 0.5]))
    res, hand = servo_point(start, model=model, true=stereo(), s=0.5, eta=1e-9, max_cycles=11)
    assert res.status is sv.ServoOutcome.MAX_CYCLES and res.n_actuations == 11
    assert np.all(np.abs(hand.P - CENTRE) < 1e-3)


def test_servo_balances_out_disturbed_head_unlike_look_and_move() -> None:
    """Table 3: pan 10 deg, tilt 5 deg, focal length -5.75/17; stop at 4 mm per coordinate."""
    model, true = stereo(), disturbed_head(10.0, 5.0, focal_scale=1.0 - 5.75 / 17.0)
    start = start_at(np.array([0.5, -0.5, 0.5]))
    hand = Hand(start, true, CENTRE)
    # Look-and-move: triangulate the goal once with the stale matrices, then go there.
    goal_seen = np.split(hand.q_star, 2)
    look_and_move_err = np.abs(g.triangulate(model, goal_seen) - CENTRE)
    assert look_and_move_err.max() > 0.05
    task = sv.stereo_point_task(*model, s=0.5, eta=1e-6, max_cycles=40)
    res = sv.run_servo(
        task,
        hand.measure,
        hand.actuate,
        start,
        stop_when=lambda rec: bool(np.all(np.abs(rec.state - CENTRE) < 4e-3)),
    )
    assert res.status is sv.ServoOutcome.STOPPED, res.reason
    assert np.all(np.abs(res.final_state - CENTRE) < 4e-3)
