"""Faults: a killed service, a restarted router, a stale command, a camera that stops.

Each test runs its own cell (they break things). The world's encoder stream (sim/joints)
is the evaluation side's view of when the arm really stopped.
"""

from __future__ import annotations

import json
import math
import os
import signal
import threading
import time
from collections.abc import Iterator

import numpy as np
import pytest

import protocol.messages as m
from protocol.bus import RemoteError, RequestTimeout
from protocol.keys import SERVICES, service_from_key
from tests.conftest import CellHandle, assert_tip_found, start_cell, true_px
from vservo.cell import WORKING_SPACE
from vservo.runtime.client import CellClient

pytestmark = pytest.mark.integration


class Joints:
    """Records (receive time, stamp, max |qd|, q) of every SimJoints message."""

    def __init__(self, cell: CellHandle) -> None:
        self.lock = threading.Lock()
        self.rows: list[tuple[float, int, float, np.ndarray]] = []
        cell.bus.subscribe(cell.keys.sim_joints, m.SimJoints, self._put, depth=1024)

    def _put(self, j: m.SimJoints) -> None:
        with self.lock:
            self.rows.append((time.monotonic(), j.header.stamp_ns,
                              float(np.abs(j.arm_qd_rad_s).max()), np.array(j.arm_q_rad)))

    def moving_now(self, thr: float = 0.05) -> bool:
        with self.lock:
            return bool(self.rows) and self.rows[-1][2] > thr

    def stopped_after(self, t0_ns: int, thr: float = 0.02) -> int | None:
        """Stamp of the first message after ``t0_ns`` from which the arm stays at rest."""
        with self.lock:
            rows = [r for r in self.rows if r[1] >= t0_ns]
        for i, r in enumerate(rows):
            if all(x[2] < thr for x in rows[i:]):
                return r[1]
        return None


@pytest.fixture
def fresh() -> Iterator[CellHandle]:
    h = start_cell("fault", fps=2.0, record=False)
    yield h
    h.close()


def _wait_moving(j: Joints, timeout_s: float = 10.0) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline and not j.moving_now():
        time.sleep(0.005)
    assert j.moving_now(), "the arm never started moving"
    time.sleep(0.2)  # well into the move


def _alive(h: CellHandle) -> set[str]:
    return {service_from_key(k) for k in h.bus.alive(h.keys.alive_all, 1.0)}


def _wait_alive(h: CellHandle, names: set[str], timeout_s: float) -> float:
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout_s:
        if names <= _alive(h):
            return time.monotonic() - t0
        time.sleep(0.05)
    raise AssertionError(f"not alive after {timeout_s} s: {names - _alive(h)}")


def test_killing_the_commanding_controller_halts_the_arm_at_once(fresh: CellHandle) -> None:
    h = fresh
    h.client.move_to(WORKING_SPACE.corners()[0])
    joints = Joints(h)
    result: dict[str, object] = {}

    def run() -> None:
        try:
            result["reply"] = h.client.job("grid", {"nx": 2, "ny": 2, "nz": 2}, timeout_s=20)
        except (RemoteError, RequestTimeout) as exc:
            result["error"] = exc

    t = threading.Thread(target=run, daemon=True)
    t.start()
    _wait_moving(joints)
    t_kill = time.time_ns()
    h.launcher.kill("controller")
    time.sleep(1.0)
    stop_ns = joints.stopped_after(t_kill)
    assert stop_ns is not None, "the arm kept moving after its commander died"
    # The arm driver halts when the controller's liveliness token goes (it died), not when
    # the 500 ms lease runs out: at rest within 0.4 s of the kill (it measures 0.1-0.24 s on
    # a 2-core machine, the deceleration included), and the driver says why.
    assert (stop_ns - t_kill) * 1e-9 < 0.4, f"stopped {(stop_ns - t_kill) * 1e-6:.0f} ms after"
    with open(os.path.join(h.launcher.run_dir, "arm_driver.log")) as f:
        assert "the sender of the running motion is gone" in f.read()
    # The launcher reports and restarts it; the job is on record as interrupted.
    ev = [e for e in h.launcher.events if e.name == "controller"]
    assert ev and ev[0].restarted and ev[0].returncode == -9
    _wait_alive(h, {"controller"}, 20.0)
    t.join(25)
    assert "error" in result, "the caller must learn that its job died"
    jobs = [os.path.join(d, "job.json") for d, _, f in os.walk(h.launcher.run_dir)
            if "job.json" in f]
    assert jobs
    rec = json.load(open(jobs[0]))
    assert rec["status"] == "interrupted", rec
    # The cell works again.
    assert h.client.move_to(WORKING_SPACE.centre_base_m).status == "done"


def test_killing_the_arm_driver_halts_the_arm(fresh: CellHandle) -> None:
    h = fresh
    h.client.move_to(WORKING_SPACE.corners()[0])
    joints = Joints(h)
    far = WORKING_SPACE.corners()[7]
    client = CellClient(h.bus, move_timeout_s=10)
    box: dict[str, object] = {}
    t = threading.Thread(target=lambda: box.setdefault("r", _try(client.move_to, far)),
                         daemon=True)
    t.start()
    _wait_moving(joints)
    t_kill = time.time_ns()
    h.launcher.kill("arm_driver")
    time.sleep(1.0)
    stop_ns = joints.stopped_after(t_kill)
    assert stop_ns is not None and (stop_ns - t_kill) * 1e-9 < 0.2
    tip = np.array(h.truth.latest().p_tip_base_m)
    assert np.linalg.norm(tip - far) > 0.05, "the halted arm must not have finished the move"
    _wait_alive(h, {"arm_driver"}, 20.0)
    time.sleep(0.5)
    assert h.client.move_to(far).status == "done"


def _try(fn, *a):  # type: ignore[no-untyped-def]
    try:
        return fn(*a)
    except Exception as exc:
        return exc


ROUTER_DOWN_S = 3.0
"""How long the launcher keeps a killed router down: the commands issued into the outage
(1 s in, 1 s timeout) time out while it lasts, however loaded the machine is."""
AT_REST_MM = 0.05
"""A hand at rest moves less than this between two truth states seconds apart (measured
over an outage: 0.000-0.008 mm, the arm settling; a move the test issues is 70 mm)."""


def _router_outage(h: CellHandle, during: np.ndarray) -> tuple[object, float]:
    """Kill the router, keep it down for ROUTER_DOWN_S and, 1 s into the outage, command a
    move to ``during``; wait until the router is back and every process with it. Returns
    the command's outcome and how long the others took to come back after the router."""
    old = h.launcher.procs["router"].pid
    h.launcher.kill("router", hold_down_s=ROUTER_DOWN_S)
    time.sleep(1.0)
    t0 = time.monotonic()
    out = _try(CellClient(h.bus, move_timeout_s=1.0).move_to, during)
    issued_in_outage_s = time.monotonic() - t0
    deadline = time.monotonic() + ROUTER_DOWN_S + 15
    while time.monotonic() < deadline and not (
            h.launcher.procs["router"].pid != old and h.launcher.procs["router"].poll() is None):
        time.sleep(0.02)
    t_router = time.monotonic()
    assert h.launcher.procs["router"].pid != old, "the launcher never restarted the router"
    # The command was issued and timed out while the router was still down.
    assert t_router - t0 > issued_in_outage_s + 0.5, (t_router - t0, issued_in_outage_s)
    print(f"outage command answered {issued_in_outage_s:.2f} s after it was issued, the router"
          f" back {t_router - t0:.2f} s after it")
    back = _wait_alive(h, set(SERVICES) | {"world"}, 15.0)
    return out, back


def test_router_restart_everyone_reconnects_and_nothing_runs_late(fresh: CellHandle) -> None:
    """Two real outages (the router kept down 3 s): a move in flight when it dies, and one
    commanded during it. Neither runs when the router is back, which the hand's true place
    shows after everyone has reconnected; a command after that works."""
    h = fresh
    corners = WORKING_SPACE.corners()
    centre = np.array(WORKING_SPACE.centre_base_m)
    during = centre + [0.05, 0.05, 0.0]
    joints = Joints(h)
    # 1. A leased move in flight (issued before the outage): the world halts it when the
    # keepalives stop; it must not resume or finish once the router is back.
    h.client.move_to(corners[0])
    far = np.array(corners[7])
    box: dict[str, object] = {}
    t = threading.Thread(target=lambda: box.setdefault(
        "r", _try(CellClient(h.bus, move_timeout_s=8.0).move_to, far)), daemon=True)
    t.start()
    _wait_moving(joints)
    out, back = _router_outage(h, during)
    assert isinstance(out, RequestTimeout), out
    assert back < 4.0, f"services back {back:.1f} s after the router restart"
    t.join(15)
    assert isinstance(box["r"], RequestTimeout), box["r"]
    p_back = np.array(h.truth.at(time.time_ns()).p_tip_base_m)
    time.sleep(2.0)
    p_late = np.array(h.truth.at(time.time_ns()).p_tip_base_m)
    print(f"in flight: halted {np.linalg.norm(p_late - far) * 1e3:.1f} mm before its goal,"
          f" moved {np.linalg.norm(p_late - p_back) * 1e3:.4f} mm after the outage")
    assert np.linalg.norm(p_late - p_back) * 1e3 < AT_REST_MM, "the arm moved after the outage"
    # (without the lease the world would finish it on its own, outage or not)
    assert np.linalg.norm(p_late - far) > 0.05, "the move in flight went on through the outage"
    assert np.linalg.norm(p_late - during) > 0.05, "the outage's command ran late"
    # 2. The hand at rest at a known place; a command issued during the outage never runs.
    h.client.move_to(centre)
    before = np.array(h.truth.at(time.time_ns()).p_tip_base_m)
    out, back = _router_outage(h, during)
    assert isinstance(out, RequestTimeout), out
    assert back < 4.0, f"services back {back:.1f} s after the router restart"
    time.sleep(2.0)
    after = np.array(h.truth.at(time.time_ns()).p_tip_base_m)
    print(f"at rest: moved {np.linalg.norm(after - before) * 1e3:.4f} mm over the outage")
    assert np.linalg.norm(after - before) * 1e3 < AT_REST_MM, "a command of the outage ran late"
    # 3. After recovery a command runs: the hand goes where it was sent (within the arm's
    # own accuracy: issue 9 sizes its kinematic error at 0.5-2 mm; 2.5 mm with margin).
    assert h.client.move_to(during).status == "done"
    reached = np.array(h.truth.at(time.time_ns()).p_tip_base_m)
    print(f"after recovery: {np.linalg.norm(reached - during) * 1e3:.3f} mm from its target")
    assert np.linalg.norm(reached - during) * 1e3 < 2.5


def test_stale_and_too_frequent_commands_are_refused(fresh: CellHandle) -> None:
    h = fresh
    hdr = h.bus.header()
    old = m.Header(sender="test", seq=hdr.seq, stamp_ns=time.time_ns() - 2_000_000_000)
    cmd = m.ArmCommand(header=old, command_id=1,
                       action=m.MoveAbsolute(p_tip_base_m=WORKING_SPACE.centre_base_m))
    reply = h.bus.request(h.keys.arm_command, cmd, m.CommandReply, timeout_s=5)
    assert reply.status == "rejected" and "stale" in reply.reason
    reasons = []
    for i in range(70):
        c = m.ArmCommand(header=h.bus.header(), command_id=100 + i, wait=False,
                         action=m.MoveRelative(dp_base_m=(0.0, 0.0, 0.0)))
        reasons.append(h.bus.request(h.keys.arm_command, c, m.CommandReply, timeout_s=5).reason)
    assert any("rate limit" in r for r in reasons), reasons[-5:]


def test_a_camera_that_stops_ends_the_servo_task_with_a_clear_error(
    fresh: CellHandle, tmp_path, calibrated
) -> None:
    # The shared cell's calibration: every cell of these tests is the same cell (scene,
    # arm, head at nominal), so its matrices hold here; the test spends its time on its
    # fault rather than on calibrating.
    h = fresh
    cal, _ = calibrated
    from vservo.lab.lab import Lab

    lab = Lab(h.launcher.endpoint, h.launcher.cell, str(tmp_path))
    try:
        h.client.move_to(np.array(WORKING_SPACE.centre_base_m) + [0.05, -0.1, 0.05])
        lab.light_spot(np.array(WORKING_SPACE.centre_base_m))
        pid = h.launcher.procs["image_server"].pid
        os.kill(pid, signal.SIGSTOP)
        try:
            t0 = time.monotonic()
            reply = h.client.job("servo_spot", {"calibration": cal}, timeout_s=60)
            took_s = time.monotonic() - t0
            # Never answered from an older frame: a measurement now has no frame to use.
            with pytest.raises(RemoteError, match="no frame from the image server"):
                h.client.measure(not_before_ns=time.time_ns())
        finally:
            os.kill(pid, signal.SIGCONT)
        assert not reply.ok
        # The first measurement (before the servo's first cycle) waits for its capture and
        # gets none: the features service says so, naming the capture it waited for.
        assert "features/measure: unavailable: no frame from the image server" in reply.message
        assert "camera/stereo/capture" in reply.message, reply.message
        assert took_s < 30
        assert not h.client.arm_state().moving
    finally:
        lab.light_spot(None)
        lab.close()
    # Once it delivers again, measuring works: the tip where it truly is.
    time.sleep(1.0)
    f = h.client.measure(not_before_ns=time.time_ns())
    assert_tip_found(f, h.truth.at(f.capture_ns))
    _out_of_view_is_not_found(h)


def _out_of_view_is_not_found(h: CellHandle) -> None:
    """Pan the head until the hand is out of both images: "not found", with a reason (never
    a point from something else in view); then back."""
    pan0 = h.client.head_state().pan_rad
    h.client.move_to(WORKING_SPACE.centre_base_m)
    try:
        done = h.client.head(pan_rad=pan0 + math.radians(25.0)).done_ns
        f = h.client.measure(not_before_ns=done)
        t = h.truth.at(f.capture_ns)
        for cam in (0, 1):
            K = np.array(t.cameras[cam].K).reshape(3, 3)
            u, _ = true_px(t, cam, t.p_tip_base_m)
            assert not -50 < u < 2 * K[0, 2] + 50, f"camera {cam}: the tip is in view at {u:.0f} px"
            p = f.get("hand_tip", cam)
            assert p is not None and not p.found and p.reason, (cam, p)
            print(f"camera {cam}, tip out of view: {p.reason[:200]}")
    finally:
        h.client.head(pan_rad=pan0)


def test_latency_bench_reports_a_slowed_stage_over_budget(tmp_path, calibrated) -> None:
    """End to end: features slowed on purpose by 60 ms; the checker flags that stage."""
    from vservo.cell.latency import check, get_budget
    from vservo.lab.bench.latency import collect_cycles
    from vservo.lab.lab import Lab

    h = start_cell("slow", fps=2.0, record=False,
                   service_args={"features": ["--inject-delay-ms", "60"]})
    try:
        lab = Lab(h.launcher.endpoint, h.launcher.cell, str(tmp_path))
        try:
            cal, _ = calibrated
            samples = collect_cycles(lab, str(tmp_path), 4, calibration=cal)
        finally:
            lab.close()
    finally:
        h.close()
    rows = {r.stage: r for r in check(samples, get_budget("paper"))}
    assert rows["feature_extraction"].within is False, rows["feature_extraction"]
    assert rows["feature_extraction"].p50 >= 60.0


KILLED_MID_SERVO: dict[str, str | None] = {
    # The controller's next measurement finds no features service to ask.
    "features": "features/measure",
    # The features service asks the image server for the frame and gets none.
    "image_server": "no frame from the image server",
    # The servo never commands the head: it goes on and converges.
    "head_driver": None,
}
"""What a servo task must end with when the service is killed during it (None: success)."""
OUTAGE_S = 6.0
"""How long a killed service stays down before the launcher restarts it."""
SERVO_END_MM = 2.0
"""A light-spot servo in this cell ends within this of the goal per coordinate (centre,
8 samples, no axes: measured up to 1.07 mm in the idealised cell); one that stopped early
would be tens of mm off (it starts 70 mm away)."""


def test_killing_any_other_service_during_a_servo_task(
    fresh: CellHandle, tmp_path, calibrated
) -> None:
    """image_server, features, head_driver killed mid-task: the task ends with the error
    that names what is missing (or, for the head, converges), the arm is left at rest, and
    the launcher brings the service back."""
    from vservo.lab.lab import Lab

    h = fresh
    cal, _ = calibrated
    lab = Lab(h.launcher.endpoint, h.launcher.cell, str(tmp_path))
    seen = threading.Event()
    h.bus.subscribe(h.keys.servo_status, m.ServoStatus,
                    lambda s: seen.set() if s.task == "servo_spot" else None)
    goal = np.array(WORKING_SPACE.centre_base_m)
    try:
        for victim, expect in KILLED_MID_SERVO.items():
            lab.light_spot(None)
            h.client.move_to(goal + [0.03, -0.06, 0.025])
            lab.light_spot(goal)
            seen.clear()
            box: dict[str, object] = {}

            def run(box: dict[str, object] = box) -> None:
                box["r"] = _try(h.client.job, "servo_spot", {"calibration": cal, "max_cycles": 40})

            t = threading.Thread(target=run, daemon=True)
            t.start()
            assert seen.wait(30), "the servo task never started"
            # Down for longer than a measurement waits (3 s): a quick restart could answer
            # the controller's next request, and the servo would ride the fault out.
            h.launcher.kill(victim, hold_down_s=0.0 if expect is None else OUTAGE_S)
            t.join(60)
            r = box["r"]
            assert isinstance(r, m.JobReply), (victim, r)
            print(f"{victim} killed: ok={r.ok} {r.message[:300]}")
            if expect is None:
                assert r.ok, (victim, r.message)
                err_mm = (np.array(h.truth.at(time.time_ns()).p_tip_base_m) - goal) * 1e3
                print(f"{victim} killed: final error {np.round(err_mm, 3).tolist()} mm")
                assert np.abs(err_mm).max() <= SERVO_END_MM, (victim, err_mm)
            else:
                assert not r.ok, victim
                assert "light-spot servo did not converge" in r.message, r.message
                assert "measurement failed at cycle" in r.message, r.message
                assert expect in r.message, (victim, r.message)
            time.sleep(0.5)
            assert not h.client.arm_state().moving
            _wait_alive(h, {victim}, 20.0)
            time.sleep(1.0)
            assert any(e.name == victim and e.restarted for e in h.launcher.events)
    finally:
        lab.light_spot(None)
        lab.close()
    # Everything works again after the restarts: the tip where it truly is, the head.
    moved = h.client.move_by((0.0, 0.0, 0.0))
    f = h.client.measure(not_before_ns=moved.done_ns)
    assert_tip_found(f, h.truth.at(f.capture_ns))
    assert h.client.head_state().focal_length_m[0] == pytest.approx(0.017, abs=1e-5)
