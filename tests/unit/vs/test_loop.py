"""The perception-action loop: convergence, stop rules, and failures ending the task."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given

from tests.unit.vs.stereo_head import PROPS, Hand, servo_point, start_at, stereo
from tests.unit.vs.synthetic import CENTRE, unit_cube
from vservo.vs.decompose import decompose
from vservo.vs.linalg import pinv
from vservo.vs.loop import run_servo
from vservo.vs.records import CycleRecord, Measurement, ServoOutcome
from vservo.vs.task import ServoTask
from vservo.vs.tasks import stereo_point_task


@PROPS
@given(u=unit_cube)
def test_stereo_converges_from_random_starts(u: np.ndarray) -> None:
    start = start_at(u)
    if np.linalg.norm(start - CENTRE) < 1e-3:
        return
    records: list[CycleRecord] = []
    hand = Hand(start, stereo(), CENTRE)
    task = stereo_point_task(*stereo(), s=0.5, eta=1e-5, max_cycles=60)
    res = run_servo(task, hand.measure, hand.actuate, start, on_cycle=records.append)
    assert res.converged and res.status is ServoOutcome.CONVERGED and res.ok
    assert np.linalg.norm(res.final_state - CENTRE) < 1e-6
    np.testing.assert_allclose(res.final_state, hand.P)
    assert list(res.cycles) == records
    assert res.n_actuations == len(records) - 1
    assert records[-1].applied is False and np.all(records[-1].control == 0)
    assert all(r.applied for r in records[:-1])
    assert records[3].stamps == {"t": pytest.approx(0.3)}
    assert "converged" in res.reason


def test_stop_when_world_error_per_coordinate() -> None:
    """The paper's Table 2 criterion: stop once |dX|, |dY|, |dZ| < 2 mm."""
    stop = lambda rec: bool(np.all(np.abs(rec.state - CENTRE) < 2e-3))  # noqa: E731
    hand = Hand(start_at(np.array([0.5, 0.5, 0.5])), stereo(), CENTRE)
    task = stereo_point_task(*stereo(), s=0.7, eta=1e-6, max_cycles=50)
    res = run_servo(task, hand.measure, hand.actuate, hand.P, stop_when=stop)
    assert res.status is ServoOutcome.STOPPED and res.ok and not res.converged
    assert np.all(np.abs(res.final_state - CENTRE) < 2e-3)
    assert res.cycles[-1].applied is False
    assert "stop_when" in res.reason


def test_max_cycles_reached() -> None:
    res, hand = servo_point(
        start_at(np.array([0.5, 0.5, 0.5])), model=stereo(), s=0.5, eta=1e-5, max_cycles=3
    )
    assert res.status is ServoOutcome.MAX_CYCLES and not res.converged and not res.ok
    assert res.n_actuations == 3 and len(res.cycles) == 4
    assert "max_cycles = 3" in res.reason
    assert res.final_error == pytest.approx(res.cycles[-1].error_norm)
    np.testing.assert_allclose(res.final_state, hand.P)


def test_zero_max_cycles_only_measures() -> None:
    res, _ = servo_point(start_at(np.array([0.5, 0.5, 0.5])), model=stereo(), max_cycles=0)
    assert res.status is ServoOutcome.MAX_CYCLES and res.n_actuations == 0


def test_already_at_goal() -> None:
    res, _ = servo_point(CENTRE.copy(), model=stereo(), eta=1e-6)
    assert res.converged and res.n_actuations == 0 and len(res.cycles) == 1


def test_singular_jacobian_ends_with_reason() -> None:
    M = stereo()[0]
    start = start_at(np.array([0.2, 0.2, 0.2]))
    hand = Hand(start, [M, M], CENTRE)
    task = stereo_point_task(M, M, eta=1e-3)  # both "cameras" identical: depth unobservable
    res = run_servo(task, hand.measure, hand.actuate, start)
    assert res.status is ServoOutcome.SINGULAR_JACOBIAN and not res.converged
    assert "singular Jacobian at cycle 0" in res.reason and "condition number" in res.reason
    assert res.n_actuations == 0
    assert res.error is not None


def test_jacobian_pinv_hook_and_guard() -> None:
    calls: list[np.ndarray] = []

    def bad_pinv(state: np.ndarray) -> np.ndarray:
        calls.append(state)
        return pinv(np.array([[1.0, 0.0], [0.0, 1e-12]]))

    task = ServoTask("bad", dim_q=2, dim_c=2, jacobian_pinv=bad_pinv, q_star=np.zeros(2))
    res = run_servo(task, lambda k: Measurement(q=np.ones(2)), None, np.zeros(2))
    assert res.status is ServoOutcome.SINGULAR_JACOBIAN and "1e+12" in res.reason
    assert len(calls) == 1


def test_principal_plane_state_ends_with_reason() -> None:
    M = stereo()[0]
    cp = decompose(M)
    task = stereo_point_task(M, stereo()[1])
    on_plane = cp.C + 0.3 * cp.R[0]
    res = run_servo(task, lambda k: Measurement(q=np.zeros(4), q_star=np.ones(4)), None, on_plane)
    assert res.status is ServoOutcome.JACOBIAN_FAILED and "principal plane" in res.reason


def test_measurement_exception_ends_with_its_reason() -> None:
    hand = Hand(start_at(np.array([0.5, 0.5, 0.5])), stereo(), CENTRE)

    def measure(cycle: int) -> Measurement:
        if cycle == 3:
            raise TimeoutError("hand tip not found in left image")
        return hand.measure(cycle)

    task = stereo_point_task(*stereo(), eta=1e-5)
    res = run_servo(task, measure, hand.actuate, hand.P)
    assert res.status is ServoOutcome.MEASUREMENT_FAILED and not res.converged
    assert "cycle 3" in res.reason and "TimeoutError: hand tip not found" in res.reason
    assert isinstance(res.error, TimeoutError)
    assert res.n_actuations == 3 and len(res.cycles) == 3


def test_non_finite_measurement_ends() -> None:
    task = stereo_point_task(*stereo())
    res = run_servo(
        task,
        lambda k: Measurement(q=[1.0, np.nan, 2.0, 3.0], q_star=np.zeros(4)),
        None,
        CENTRE,
    )
    assert res.status is ServoOutcome.NON_FINITE and "non-finite Q at cycle 0" in res.reason


def test_wrong_measurement_shape_and_missing_goal() -> None:
    task = stereo_point_task(*stereo())
    res = run_servo(task, lambda k: Measurement(q=np.zeros(2), q_star=np.zeros(2)), None, CENTRE)
    assert res.status is ServoOutcome.MEASUREMENT_FAILED and "expects (4,)" in res.reason
    res = run_servo(task, lambda k: Measurement(q=np.zeros(4)), None, CENTRE)
    assert res.status is ServoOutcome.MEASUREMENT_FAILED and "no Q*" in res.reason


def test_actuation_failure_ends() -> None:
    hand = Hand(start_at(np.array([0.5, 0.5, 0.5])), stereo(), CENTRE)

    def actuate(C: np.ndarray) -> np.ndarray:
        raise ConnectionError("arm driver did not answer")

    res = run_servo(stereo_point_task(*stereo()), hand.measure, actuate, hand.P)
    assert res.status is ServoOutcome.ACTUATION_FAILED
    assert "arm driver did not answer" in res.reason and res.n_actuations == 0


def test_a_predicted_q_drives_but_never_converges_stops_or_updates_broyden() -> None:
    """A cycle whose Q is a prediction (the frame did not show the hand) is controlled on,
    but Q* = Q there must not count as convergence, nor feed the stop rule or Broyden."""
    from vservo.vs.broyden import BroydenConfig

    hand = Hand(start_at(np.array([0.5, 0.5, 0.5])), stereo(), CENTRE)
    stops: list[int] = []

    def measure(cycle: int) -> Measurement:
        m = hand.measure(cycle)
        if cycle in (1, 2):
            # A prediction that happens to say "at the goal": the loop must not stop on it.
            return Measurement(q=m.q_star, q_star=m.q_star, predicted=True)
        return m

    def stop(rec: CycleRecord) -> bool:
        stops.append(rec.cycle)
        return False

    task = stereo_point_task(*stereo(), s=0.5, eta=1e-5, max_cycles=60, broyden=BroydenConfig())
    res = run_servo(task, measure, hand.actuate, hand.P, stop_when=stop)
    assert res.converged and np.linalg.norm(res.final_state - CENTRE) < 1e-6
    assert [c.predicted for c in res.cycles[:4]] == [False, True, True, False]
    assert 1 not in stops and 2 not in stops and 3 in stops
    assert all("broyden waits" in c.jacobian_note for c in res.cycles[1:3])
    # Q = Q* predicted: zero control, the hand stays for those two cycles.
    np.testing.assert_allclose(res.cycles[1].control, 0.0, atol=1e-12)
