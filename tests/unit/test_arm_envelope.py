"""The arm driver's safety envelope, with a fake driver: every refusal names its reason and
nothing moves; near a singularity the speed drops."""

from __future__ import annotations

import threading
import time
from collections import Counter, deque

import numpy as np
import pytest

import protocol.messages as m
from services.arm_driver.config import ArmConfig
from services.arm_driver.service import ArmService
from vservo.runtime.drivers import ArmDriver


class FakeArm(ArmDriver):
    def __init__(self, q: np.ndarray, cond: float = 5.0) -> None:
        self.q = q
        self.cond = cond
        self.moves: list[tuple[np.ndarray, float]] = []

    def state(self) -> m.ArmState:
        return m.ArmState(joints_rad=tuple(self.q.tolist()), p_tip_base_m=(0.55, 0.0, 0.45),
                          quat_tip_base=(0.0, 1.0, 0.0, 0.0), gripper_width_m=0.04, moving=False)

    def joint_limits(self) -> tuple[np.ndarray, np.ndarray]:
        return -np.full(6, np.pi), np.full(6, np.pi)

    def solve(self, p, quat) -> np.ndarray:  # type: ignore[no-untyped-def]
        return self.q

    def condition(self, q_rad: np.ndarray) -> float:
        return self.cond

    def move_to(self, p, quat, speed_m_s, accel_m_s2, lease_ms=0) -> None:  # type: ignore[no-untyped-def]
        self.moves.append((np.asarray(p), speed_m_s))

    def wait_settled(self, timeout_s: float, cancel: threading.Event) -> int:
        return time.time_ns()

    def stop(self) -> None:
        pass

    def set_gripper(self, width_m: float) -> None:
        pass


class FakeBus:
    def __init__(self) -> None:
        self.counters: Counter[str] = Counter()
        self.seq = 0

    def count(self, what: str, n: int = 1) -> None:
        self.counters[what] += n

    def header(self, stamp_ns: int | None = None, trace=None, stage=None) -> m.Header:  # type: ignore[no-untyped-def]
        self.seq += 1
        return m.Header(sender="fake", seq=self.seq, stamp_ns=stamp_ns or time.time_ns(),
                        trace=list(trace or []))


def service(driver: FakeArm) -> ArmService:
    svc = ArmService.__new__(ArmService)  # no Zenoh session: the logic only
    svc.cfg = ArmConfig()
    svc.bus = FakeBus()  # type: ignore[assignment]
    svc.driver = driver
    svc.busy = threading.Lock()
    svc.cancel = threading.Event()
    svc._lease_lock = threading.Lock()
    svc._lease = None
    svc._owner = ""
    svc._recent = deque()
    return svc


def cmd(p=(0.55, 0.0, 0.45), stamp_ns: int | None = None) -> m.ArmCommand:  # type: ignore[no-untyped-def]
    return m.ArmCommand(header=m.Header(sender="t", seq=1, stamp_ns=stamp_ns or time.time_ns()),
                        command_id=1, action=m.MoveAbsolute(p_tip_base_m=p))


@pytest.mark.parametrize(("q", "cond", "target", "reason"), [
    (np.zeros(6), 5.0, (0.55, 0.9, 0.45), "outside the working space"),
    (np.array([0, 0, 0, 0, np.radians(178), 0]), 5.0, (0.55, 0.0, 0.45), "joint 5"),
    (np.zeros(6), 45.0, (0.55, 0.0, 0.45), "singularity"),
])
def test_refusals_name_the_reason_and_nothing_moves(q, cond, target, reason) -> None:  # type: ignore[no-untyped-def]
    arm = FakeArm(q, cond)
    reply = service(arm).on_command(cmd(target))
    assert reply.status == "rejected" and reason in reply.reason, reply.reason
    assert arm.moves == []


def test_stale_command_is_refused() -> None:
    arm = FakeArm(np.zeros(6))
    reply = service(arm).on_command(cmd(stamp_ns=time.time_ns() - 3_000_000_000))
    assert reply.status == "rejected" and "stale" in reply.reason
    assert arm.moves == []


def test_speed_drops_near_a_singularity() -> None:
    fast, slow = FakeArm(np.zeros(6), 5.0), FakeArm(np.zeros(6), 25.0)
    assert service(fast).on_command(cmd()).status == "done"
    assert service(slow).on_command(cmd()).status == "done"
    assert slow.moves[0][1] < 0.6 * fast.moves[0][1]
    assert fast.moves[0][1] == pytest.approx(ArmConfig().max_speed_m_s)


def test_reply_trace_has_the_arm_stamps() -> None:
    reply = service(FakeArm(np.zeros(6))).on_command(cmd())
    stages = [s.stage for s in reply.header.trace]
    assert stages[:3] == ["arm_rx", "arm_accepted", "arm_done"]
