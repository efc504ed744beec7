"""Faults: a killed service, a restarted router, a stale command, a camera that stops.

Each test runs its own cell (they break things). The world's encoder stream (sim/joints)
is the evaluation side's view of when the arm really stopped.
"""

from __future__ import annotations

import json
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
from tests.conftest import CellHandle, start_cell
from vservo.cell import WORKING_SPACE
from vservo.runtime.client import CellClient, CommandRejected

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
    # The arm driver halts when the controller's liveliness token goes (it died).
    assert (stop_ns - t_kill) * 1e-9 < 0.2, f"stopped {(stop_ns - t_kill) * 1e-6:.0f} ms after"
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


def test_router_restart_everyone_reconnects_and_nothing_runs_late(fresh: CellHandle) -> None:
    h = fresh
    h.client.move_to(WORKING_SPACE.centre_base_m)
    before = np.array(h.truth.latest().p_tip_base_m)
    h.launcher.kill("router")
    time.sleep(0.3)
    # A command issued during the outage fails now and must never be executed later.
    target = np.array(WORKING_SPACE.centre_base_m) + [0.05, 0.05, 0.0]
    out = _try(CellClient(h.bus, move_timeout_s=1.0).move_to, target)
    assert isinstance(out, RequestTimeout | RemoteError | CommandRejected), out
    # The launcher restarts the router on the same port; everyone is back within 2 s.
    deadline = time.monotonic() + 15
    while time.monotonic() < deadline and not any(
            e.name == "router" and e.restarted for e in h.launcher.events):
        time.sleep(0.05)
    back = _wait_alive(h, set(SERVICES) | {"world"}, 15.0)
    assert back < 4.0, f"services back {back:.1f} s after the router restart"
    time.sleep(2.0)
    h.truth.latest()
    after = np.array(h.truth.at(time.time_ns()).p_tip_base_m)
    assert np.linalg.norm(after - before) < 1e-3, "a command from before the outage ran late"
    assert h.client.move_to(target).status == "done"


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


def test_a_camera_that_stops_ends_the_servo_task_with_a_clear_error(fresh: CellHandle,
                                                                    tmp_path) -> None:
    h = fresh
    cal = str(tmp_path / "cal.json")
    reply = h.client.job("calibrate", {"samples": 8, "output": cal, "axes": False})
    assert reply.ok, reply.message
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
        finally:
            os.kill(pid, signal.SIGCONT)
        assert not reply.ok
        assert "image server" in reply.message or "measure" in reply.message, reply.message
        assert time.monotonic() - t0 < 30
        assert not h.client.arm_state().moving
    finally:
        lab.light_spot(None)
        lab.close()
    # Once it delivers again, measuring works.
    time.sleep(1.0)
    assert h.client.measure().get("hand_tip", 0) is not None


def test_latency_bench_reports_a_slowed_stage_over_budget(tmp_path) -> None:
    """End to end: features slowed on purpose by 60 ms; the checker flags that stage."""
    from vservo.cell.latency import check, get_budget
    from vservo.lab.bench.latency import collect_cycles
    from vservo.lab.lab import Lab

    h = start_cell("slow", fps=2.0, record=False,
                   service_args={"features": ["--inject-delay-ms", "60"]})
    try:
        lab = Lab(h.launcher.endpoint, h.launcher.cell, str(tmp_path))
        try:
            samples = collect_cycles(lab, str(tmp_path), 4)
        finally:
            lab.close()
    finally:
        h.close()
    rows = {r.stage: r for r in check(samples, get_budget("paper"))}
    assert rows["feature_extraction"].within is False, rows["feature_extraction"]
    assert rows["feature_extraction"].p50 >= 60.0


def test_killing_any_other_service_during_a_servo_task(fresh: CellHandle, tmp_path) -> None:
    """image_server, features, head_driver killed mid-task: the task ends with a clear error
    (or completes), the arm is left at rest, and the launcher brings the service back."""
    from vservo.lab.lab import Lab

    h = fresh
    cal = str(tmp_path / "cal.json")
    assert h.client.job("calibrate", {"samples": 8, "output": cal, "axes": False}).ok
    lab = Lab(h.launcher.endpoint, h.launcher.cell, str(tmp_path))
    seen = threading.Event()
    h.bus.subscribe(h.keys.servo_status, m.ServoStatus,
                    lambda s: seen.set() if s.task == "servo_spot" else None)
    try:
        for victim in ("features", "image_server", "head_driver"):
            lab.light_spot(None)
            h.client.move_to(np.array(WORKING_SPACE.centre_base_m) + [0.06, -0.12, 0.05])
            lab.light_spot(np.array(WORKING_SPACE.centre_base_m))
            seen.clear()
            box: dict[str, object] = {}

            def run(box: dict[str, object] = box) -> None:
                box["r"] = _try(h.client.job, "servo_spot", {"calibration": cal, "max_cycles": 40})

            t = threading.Thread(target=run, daemon=True)
            t.start()
            assert seen.wait(30), "the servo task never started"
            h.launcher.kill(victim)
            t.join(60)
            r = box["r"]
            if isinstance(r, m.JobReply) and not r.ok:
                assert r.message and ("servo" in r.message or "measure" in r.message
                                      or "image server" in r.message), r.message
            time.sleep(0.5)
            assert not h.client.arm_state().moving
            _wait_alive(h, {victim}, 20.0)
            time.sleep(1.0)
            assert any(e.name == victim and e.restarted for e in h.launcher.events)
    finally:
        lab.light_spot(None)
        lab.close()
    # Everything works again after the restarts.
    assert h.client.measure().get("hand_tip", 0) is not None
    assert h.client.head_state().focal_length_m[0] > 0
