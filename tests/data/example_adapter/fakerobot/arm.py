"""A fake arm behind vservo's :class:`~vservo.runtime.drivers.ArmDriver`, held in memory.

It stands where a real adapter talks to a robot controller at ``host``: the same
interface, honest timing (a move lasts as long as its speed and acceleration limits
allow, ``moving`` is true meanwhile, a stop freezes the hand where it is, a lapsed lease
halts it), but the "controller" is this object's memory. A real adapter would import its
vendor SDK inside ``__init__``, never at module level.

The arm is a Cartesian gantry with a spherical wrist: axes 1-3 are linear (metres, carried
in the joint vector where a jointed arm has radians), axes 4-6 the wrist's roll, pitch and
yaw (Z-Y-X Euler angles, radians).
"""

from __future__ import annotations

import logging
import math
import threading
import time
from dataclasses import dataclass

import numpy as np

from protocol.messages import ArmState
from vservo.errors import DriverError
from vservo.runtime.drivers import ArmDriver, DriverContext

log = logging.getLogger("fakerobot.arm")

TRAVEL_M = (np.array([-1.5, -1.5, -0.5]), np.array([1.5, 1.5, 1.5]))
"""(lo (3,), hi (3,)) of the gantry's linear axes, metres."""
WRIST_RAD = 2 * math.pi
"""The wrist axes turn freely: limits +-2 pi, so Euler angles in [-pi, pi] are inside."""


@dataclass(frozen=True)
class FakeArmOptions:
    """``--driver-opt`` settings of the fake arm."""

    host: str
    """The robot controller's address (required; a real adapter connects to it)."""
    home_m: tuple[float, float, float] = (0.55, 0.0, 0.45)
    """Where the hand tip starts, base frame (``--driver-opt home_m=0.5,0.1,0.4``)."""

    def __post_init__(self) -> None:
        if not self.host.strip():
            raise ValueError("host must not be empty: pass --driver-opt host=ADDRESS")


def rpy_from_quat(quat: np.ndarray) -> np.ndarray:
    """Z-Y-X Euler angles (roll, pitch, yaw) (3,) of the unit quaternion (w, x, y, z) (4,)."""
    w, x, y, z = quat
    roll = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x))))
    yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return np.array([roll, pitch, yaw])


def motion_time_s(distance_m: float, speed_m_s: float, accel_m_s2: float) -> float:
    """Duration of a trapezoidal (or, when short, triangular) speed profile over a distance."""
    if distance_m <= speed_m_s**2 / accel_m_s2:
        return 2 * math.sqrt(distance_m / accel_m_s2)
    return distance_m / speed_m_s + speed_m_s / accel_m_s2


class FakeArm(ArmDriver):
    """The fake arm; options :class:`FakeArmOptions`. Times are wall-clock ns (the stamps
    vservo carries), motion is linear in space."""

    Options = FakeArmOptions

    def __init__(self, ctx: DriverContext) -> None:
        opts: FakeArmOptions = ctx.options
        self.host = opts.host
        self._lock = threading.Lock()
        home = np.array(opts.home_m, dtype=float)
        self._start_m, self._goal_m = home, home
        self._t0_ns = self._t1_ns = time.time_ns()
        self._quat = np.array([0.0, 1.0, 0.0, 0.0])  # hand pointing down
        self._goal_quat = self._quat
        self._gripper_m = 0.04
        self._lease_ns = 0
        self._keepalive_ns = 0
        log.info("fake arm: controller at %s, hand tip at %s m", self.host, home.tolist())

    # ------------------------------------------------------------ the "controller"

    def _at(self, t_ns: int) -> np.ndarray:
        span = self._t1_ns - self._t0_ns
        s = 1.0 if span <= 0 else min(1.0, max(0.0, (t_ns - self._t0_ns) / span))
        return self._start_m + s * (self._goal_m - self._start_m)

    def _halt_at(self, t_ns: int) -> None:
        self._start_m = self._goal_m = self._at(t_ns)
        self._t0_ns = self._t1_ns = t_ns
        self._goal_quat = self._quat
        self._lease_ns = 0

    def _advance(self, now_ns: int) -> None:
        """Apply the controller's own watchdog, then land a finished motion."""
        if self._lease_ns and now_ns < self._t1_ns:
            expired_ns = self._keepalive_ns + self._lease_ns
            if now_ns > expired_ns:
                log.warning("fake arm: lease lapsed, halting")
                self._halt_at(expired_ns)
        if now_ns >= self._t1_ns:
            self._quat = self._goal_quat
            self._lease_ns = 0

    # ------------------------------------------------------------ ArmDriver

    def state(self) -> ArmState:
        with self._lock:
            now = time.time_ns()
            self._advance(now)
            p = self._at(now)
            moving = now < self._t1_ns
            q = np.concatenate([p, rpy_from_quat(self._quat)])
            return ArmState(
                joints_rad=tuple(float(v) for v in q),  # type: ignore[arg-type]
                p_tip_base_m=tuple(float(v) for v in p),  # type: ignore[arg-type]
                quat_tip_base=tuple(float(v) for v in self._quat),  # type: ignore[arg-type]
                gripper_width_m=self._gripper_m,
                moving=moving,
                settled_since_ns=0 if moving else self._t1_ns,
            )

    def joint_limits(self) -> tuple[np.ndarray, np.ndarray]:
        return (
            np.concatenate([TRAVEL_M[0], np.full(3, -WRIST_RAD)]),
            np.concatenate([TRAVEL_M[1], np.full(3, WRIST_RAD)]),
        )

    def solve(self, p_tip_base_m: np.ndarray, quat_tip_base: np.ndarray) -> np.ndarray:
        p = np.asarray(p_tip_base_m, dtype=float)
        if np.any(p < TRAVEL_M[0]) or np.any(p > TRAVEL_M[1]):
            raise DriverError(f"{np.round(p, 4).tolist()} m is beyond the gantry's travel")
        return np.concatenate([p, rpy_from_quat(np.asarray(quat_tip_base, dtype=float))])

    def condition(self, q_rad: np.ndarray) -> float:
        # Linear axes: identity. Wrist: the map from Euler rates to angular velocity, which
        # is singular at pitch +-90 deg (gimbal lock).
        roll, pitch = float(q_rad[3]), float(q_rad[4])
        wrist = np.array([
            [1.0, 0.0, -math.sin(pitch)],
            [0.0, math.cos(roll), math.sin(roll) * math.cos(pitch)],
            [0.0, -math.sin(roll), math.cos(roll) * math.cos(pitch)],
        ])
        jac = np.eye(6)
        jac[3:, 3:] = wrist
        return float(np.linalg.cond(jac))

    def move_to(self, p_tip_base_m: np.ndarray, quat_tip_base: np.ndarray, speed_m_s: float,
                accel_m_s2: float, lease_ms: int = 0) -> None:
        self.solve(p_tip_base_m, quat_tip_base)
        goal = np.asarray(p_tip_base_m, dtype=float)
        with self._lock:
            now = time.time_ns()
            self._advance(now)
            start = self._at(now)
            duration_s = motion_time_s(float(np.linalg.norm(goal - start)), speed_m_s,
                                       accel_m_s2)
            self._start_m, self._goal_m = start, goal
            self._goal_quat = np.asarray(quat_tip_base, dtype=float)
            self._t0_ns, self._t1_ns = now, now + max(1, int(duration_s * 1e9))
            self._lease_ns = int(lease_ms * 1e6)
            self._keepalive_ns = now

    def keepalive(self) -> None:
        with self._lock:
            self._keepalive_ns = time.time_ns()

    def wait_settled(self, timeout_s: float, cancel: threading.Event) -> int:
        deadline_ns = time.time_ns() + int(timeout_s * 1e9)
        while True:
            if cancel.is_set():
                raise DriverError("motion cancelled by a stop")
            with self._lock:
                now = time.time_ns()
                self._advance(now)
                if now >= self._t1_ns:
                    return self._t1_ns
            if now > deadline_ns:
                raise DriverError(f"the arm did not settle within {timeout_s:.1f} s")
            cancel.wait(0.005)

    def stop(self) -> None:
        with self._lock:
            self._halt_at(time.time_ns())

    def set_gripper(self, width_m: float) -> None:
        with self._lock:
            self._gripper_m = float(width_m)
