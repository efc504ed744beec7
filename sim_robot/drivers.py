"""Simulated drivers: the arm's and head's control units and the cameras, over the bus.

They implement :mod:`vservo.runtime.drivers`' interfaces by talking to the world process
(``sim/joints`` in, ``sim/actuate`` out, ``sim/scene`` for rendering), exactly where a
real adapter would talk to a robot controller or a frame grabber. The arm driver keeps
the arm's own kinematic model (as a robot controller does) for inverse kinematics and
for reporting the hand tip from the joint encoders. None of them reads ground truth.
"""

from __future__ import annotations

import itertools
import logging
import math
import queue
import threading
import time
from collections.abc import Callable
from concurrent.futures import Future
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

from protocol.messages import (
    ArmGoal,
    ArmState,
    GripperGoal,
    HeadGoal,
    HeadState,
    Keepalive,
    SimActuate,
    SimJoints,
    SimScene,
)
from vservo.errors import DriverError
from vservo.runtime.drivers import (
    ArmDriver,
    CameraDriver,
    DriverContext,
    HeadDriver,
    StereoCapture,
)
from vservo.runtime.env import read_env
from vservo.runtime.feed import FeedError, Latest

log = logging.getLogger(__name__)

STALE_S = 1.0
"""A joint feed older than this means the world is gone."""


def _goal_ids() -> itertools.count[int]:
    # Unique across driver restarts: the world remembers the last goal id it applied.
    return itertools.count(time.time_ns() // 1_000_000)


def _joints_feed(ctx: DriverContext) -> Latest[SimJoints]:
    feed: Latest[SimJoints] = Latest("simulated joint state", stale_s=STALE_S)
    ctx.bus.subscribe(ctx.bus.keys.sim_joints, SimJoints, feed.put, latest_only=True)
    return feed


class SimArmDriver(ArmDriver):
    """The simulated arm's control unit: IK on the arm model, joint goals to the world."""

    MAX_JOINT_SPEED_RAD_S = 1.5
    MAX_GRIPPER_SPEED_M_S = 0.1
    MIN_DURATION_S = 0.05
    SHORT_OF_GOAL_RAD = 1e-3
    """A settled arm this far (any joint) from its goal was halted, not done: a completed
    motion ends within the in-position window (3e-5 rad) or, idealised, < 1e-4 rad."""
    SETTLE_TIMEOUT_S = 20.0

    def __init__(self, ctx: DriverContext) -> None:
        import mujoco

        from sim_robot.kinematics import ArmKinematics
        from sim_robot.scene import SceneConfig, nominal_arm_model

        self._mujoco = mujoco
        # The control unit knows the nominal arm only, never the world's kinematic error.
        self.kin = ArmKinematics(nominal_arm_model(SceneConfig()))
        self.feed = _joints_feed(ctx)
        self.pub = ctx.bus.publisher(ctx.bus.keys.sim_actuate, "command")
        self.keep_pub = ctx.bus.publisher(ctx.bus.keys.sim_keepalive, "command")
        self.header = ctx.bus.header
        self.ids = _goal_ids()
        self.goal_id = 0
        self.gripper_goal_id = 0
        self._goal_q: np.ndarray | None = None
        """Joint goal of the running motion (6,) rad, None after a stop."""
        self._lease_ms = 0
        self._settled_since = 0
        self._lock = threading.Lock()

    def _joints(self) -> SimJoints:
        try:
            return self.feed.get()
        except FeedError as exc:
            raise DriverError(f"{exc}: is the world process running?") from None

    def state(self) -> ArmState:
        j = self._joints()
        q = np.array(j.arm_q_rad)
        p, R = self.kin.fk(q)
        quat = np.zeros(4)
        self._mujoco.mju_mat2Quat(quat, np.ascontiguousarray(R).ravel())
        moving = j.arm_moving or j.gripper_moving
        if moving:
            self._settled_since = 0
        elif self._settled_since == 0:
            self._settled_since = j.header.stamp_ns
        return ArmState(
            joints_rad=tuple(q.tolist()),  # type: ignore[arg-type]
            p_tip_base_m=tuple(p.tolist()),  # type: ignore[arg-type]
            quat_tip_base=tuple(quat.tolist()),  # type: ignore[arg-type]
            gripper_width_m=j.gripper_width_m,
            moving=moving,
            settled_since_ns=self._settled_since,
        )

    def joint_limits(self) -> tuple[np.ndarray, np.ndarray]:
        return self.kin.joint_limits()

    def solve(self, p_tip_base_m: np.ndarray, quat_tip_base: np.ndarray) -> np.ndarray:
        q0 = np.array(self._joints().arm_q_rad)
        R = np.zeros(9)
        self._mujoco.mju_quat2Mat(R, np.asarray(quat_tip_base, dtype=float))
        # A turn of the hand about the vertical (the overhead calibration's poses) takes
        # the damped least squares more than the default 100 iterations from afar; the
        # fingers turned horizontal (a grasp) may need another wrist configuration.
        res = self.kin.ik_nearest(np.asarray(p_tip_base_m, dtype=float), R.reshape(3, 3), q0)
        if not res.converged:
            raise DriverError(
                f"no joint solution for hand tip {np.round(p_tip_base_m, 4).tolist()} m"
                f" (IK residual {res.pos_err_m * 1e3:.2f} mm,"
                f" {math.degrees(res.rot_err_rad):.2f} deg): target unreachable"
            )
        return np.asarray(res.q)

    def condition(self, q_rad: np.ndarray) -> float:
        return float(np.linalg.cond(self.kin.jacobian(np.asarray(q_rad))))

    def move_to(self, p_tip_base_m: np.ndarray, quat_tip_base: np.ndarray, speed_m_s: float,
                accel_m_s2: float, lease_ms: int = 0) -> None:
        q0 = np.array(self._joints().arm_q_rad)
        q = self.solve(p_tip_base_m, quat_tip_base)
        p0, _ = self.kin.fk(q0)
        dist = float(np.linalg.norm(np.asarray(p_tip_base_m) - p0))
        dq = float(np.abs(q - q0).max())
        # The world moves on a minimum-jerk profile: peak speed 1.875 d/T, peak acceleration
        # 5.77 d/T^2 (and the same factors in joint space); T keeps all within the limits.
        duration = max(1.875 * dist / speed_m_s, np.sqrt(5.774 * dist / accel_m_s2),
                       1.875 * dq / self.MAX_JOINT_SPEED_RAD_S, self.MIN_DURATION_S)
        with self._lock:
            self.goal_id = next(self.ids)
            self._goal_q = q
            self._settled_since = 0
            self._lease_ms = lease_ms
            self.pub.put(SimActuate(header=self.header(), arm=ArmGoal(
                q_rad=tuple(q.tolist()), duration_s=float(duration),  # type: ignore[arg-type]
                goal_id=self.goal_id, lease_ms=lease_ms)))

    def keepalive(self) -> None:
        if self._lease_ms > 0:
            self.keep_pub.put(Keepalive(header=self.header(), command_id=self.goal_id))

    def wait_settled(self, timeout_s: float, cancel: threading.Event) -> int:
        gid, ggid = self.goal_id, self.gripper_goal_id
        try:
            j = self.feed.wait_for(
                lambda m: (
                    m.arm_goal_id >= gid
                    and m.gripper_goal_id >= ggid
                    and not m.arm_moving
                    and not m.gripper_moving
                ),
                timeout_s,
                cancel,
            )
        except FeedError as exc:
            raise DriverError(f"arm did not settle: {exc}") from None
        goal_q = self._goal_q
        if goal_q is not None and j.arm_goal_id == gid:
            short = float(np.abs(np.asarray(j.arm_q_rad) - goal_q).max())
            if short > self.SHORT_OF_GOAL_RAD:
                # The controller halted the motion itself (its lease ran out): not "done".
                raise DriverError(f"the arm stopped {short:.4f} rad short of its goal: the"
                                  " arm controller halted it (no keepalive within its lease)")
        return int(j.header.stamp_ns)

    def stop(self) -> None:
        j = self._joints()
        with self._lock:
            self.goal_id = next(self.ids)
            self._goal_q = None
            self.pub.put(
                SimActuate(
                    header=self.header(),
                    arm=ArmGoal(q_rad=j.arm_q_rad, duration_s=0.0, goal_id=self.goal_id),
                )
            )

    def set_gripper(self, width_m: float) -> None:
        j = self._joints()
        duration = max(
            abs(width_m - j.gripper_width_m) / self.MAX_GRIPPER_SPEED_M_S, self.MIN_DURATION_S
        )
        with self._lock:
            self.gripper_goal_id = next(self.ids)
            self.pub.put(
                SimActuate(
                    header=self.header(),
                    gripper=GripperGoal(
                        width_m=width_m, duration_s=duration, goal_id=self.gripper_goal_id
                    ),
                )
            )


class SimHeadDriver(HeadDriver):
    """The simulated stereo head: pan, tilt, vergence joints; zoom and focus motors."""

    SPEEDS: ClassVar[dict[str, float]] = {
        "pan_rad": 1.0,
        "tilt_rad": 1.0,
        "vergence_rad": 0.5,
        "focal_length_m": 0.01,
        "focus_distance_m": 2.0,
    }
    """Per-axis top speeds (rad/s, m/s): a move lasts as long as its slowest axis needs."""
    LIMITS: ClassVar[dict[str, tuple[float, float]]] = {
        "pan_rad": (-1.2, 1.2),
        "tilt_rad": (-0.9, 0.6),
        "vergence_rad": (0.0, 0.35),
        "focal_length_m": (0.008, 0.030),
        "focus_distance_m": (0.3, 20.0),
    }

    def __init__(self, ctx: DriverContext) -> None:
        self.feed = _joints_feed(ctx)
        self.pub = ctx.bus.publisher(ctx.bus.keys.sim_actuate, "command")
        self.header = ctx.bus.header
        self.ids = _goal_ids()
        self.goal_id = 0

    def state(self) -> HeadState:
        try:
            j = self.feed.get()
        except FeedError as exc:
            raise DriverError(f"{exc}: is the world process running?") from None
        pan, tilt, verg = j.head_q_rad
        return HeadState(
            pan_rad=pan,
            tilt_rad=tilt,
            vergence_rad=verg,
            focal_length_m=j.focal_length_m,
            focus_distance_m=j.focus_distance_m,
            moving=j.head_moving,
        )

    def limits(self) -> dict[str, tuple[float, float]]:
        return dict(self.LIMITS)

    def command(
        self,
        pan_rad: float,
        tilt_rad: float,
        vergence_rad: float,
        focal_length_m: tuple[float, float],
        focus_distance_m: tuple[float, float],
    ) -> None:
        s = self.state()
        deltas = {
            "pan_rad": abs(pan_rad - s.pan_rad),
            "tilt_rad": abs(tilt_rad - s.tilt_rad),
            "vergence_rad": abs(vergence_rad - s.vergence_rad),
            "focal_length_m": max(
                abs(a - b) for a, b in zip(focal_length_m, s.focal_length_m, strict=True)
            ),
            "focus_distance_m": max(
                abs(a - b) for a, b in zip(focus_distance_m, s.focus_distance_m, strict=True)
            ),
        }
        duration = max([0.05] + [d / self.SPEEDS[k] for k, d in deltas.items()])
        self.goal_id = next(self.ids)
        self.pub.put(
            SimActuate(
                header=self.header(),
                head=HeadGoal(
                    q_rad=(pan_rad, tilt_rad, vergence_rad),
                    focal_length_m=focal_length_m,
                    focus_distance_m=focus_distance_m,
                    duration_s=duration,
                    goal_id=self.goal_id,
                ),
            )
        )

    def wait_settled(self, timeout_s: float) -> int:
        gid = self.goal_id
        try:
            j = self.feed.wait_for(lambda m: m.head_goal_id >= gid and not m.head_moving, timeout_s)
        except FeedError as exc:
            raise DriverError(f"head did not settle: {exc}") from None
        return int(j.header.stamp_ns)


def _env_noise_sigma() -> float:
    return read_env().noise_sigma


@dataclass(frozen=True)
class SimCameraOptions:
    """``--driver-opt`` settings of the simulated cameras."""

    noise_sigma: float = field(default_factory=_env_noise_sigma)
    """Additive Gaussian sensor noise, grey levels (default ``$VSERVO_NOISE_SIGMA`` or 0.5;
    the image server passes its ``--noise-sigma``)."""
    seed: int = 0
    """Seed of the noise generator."""

    def __post_init__(self) -> None:
        if not self.noise_sigma >= 0:
            raise ValueError(f"noise_sigma must be >= 0 grey levels, got {self.noise_sigma}")


class SimCameraDriver(CameraDriver):
    """Renders the world's state with MuJoCo on a thread of its own.

    The GL context belongs to the thread that made it, so every render runs on one worker
    thread fed by a queue. Options: :class:`SimCameraOptions`.
    """

    Options = SimCameraOptions

    def __init__(self, ctx: DriverContext) -> None:
        self.feed: Latest[SimScene] = Latest("simulated scene state", stale_s=STALE_S)
        ctx.bus.subscribe(ctx.bus.keys.sim_scene, SimScene, self.feed.put, latest_only=True)
        opts: SimCameraOptions = ctx.options or SimCameraOptions()
        self.noise_sigma = opts.noise_sigma
        self.rng = np.random.default_rng(opts.seed)
        self.jobs: queue.Queue[tuple[Callable[[], Any], Future[Any]] | None] = queue.Queue()
        self.ready: Future[None] = Future()
        self.thread = threading.Thread(target=self._worker, name="render", daemon=True)
        self.thread.start()
        self.ready.result(timeout=60)

    def _worker(self) -> None:
        try:
            import mujoco

            from sim_robot.physics import CellPhysics
            from sim_robot.render import StereoRenderer
            from sim_robot.scene import SceneConfig

            self._mujoco = mujoco
            self.ph = CellPhysics(SceneConfig())
            self.renderer = StereoRenderer(self.ph.model, self.ph.cfg)
            self.ready.set_result(None)
        except Exception as exc:
            self.ready.set_exception(exc)
            return
        while True:
            job = self.jobs.get()
            if job is None:
                return
            fn, fut = job
            if not fut.set_running_or_notify_cancel():
                continue
            try:
                fut.set_result(fn())
            except Exception as exc:
                fut.set_exception(exc)

    def _run(self, fn: Callable[[], Any], timeout_s: float) -> Any:
        fut: Future[Any] = Future()
        self.jobs.put((fn, fut))
        return fut.result(timeout=timeout_s + 5.0)

    def _scene(self, not_before_ns: int, timeout_s: float) -> SimScene:
        try:
            return self.feed.wait_for(lambda s: s.header.stamp_ns >= not_before_ns, timeout_s)
        except FeedError as exc:
            raise DriverError(f"no world state newer than the request: {exc}") from None

    def _mirror(self, s: SimScene) -> None:
        d = self.ph.data
        d.qpos[:] = s.qpos
        if s.mocap_pos:
            d.mocap_pos[:] = np.asarray(s.mocap_pos).reshape(d.mocap_pos.shape)
        self.ph.set_optics(*s.focal_length_m)
        self._mujoco.mj_forward(self.ph.model, d)

    def grab_stereo(self, not_before_ns: int, timeout_s: float) -> StereoCapture:
        s = self._scene(not_before_ns, timeout_s)

        def render() -> StereoCapture:
            self._mirror(s)
            left, right = self.renderer.render_stereo(
                self.ph.data, s.focus_distance_m, noise_sigma=self.noise_sigma, rng=self.rng
            )
            pan, tilt, verg = self.ph.head_q()
            head = HeadState(
                pan_rad=float(pan),
                tilt_rad=float(tilt),
                vergence_rad=float(verg),
                focal_length_m=s.focal_length_m,
                focus_distance_m=s.focus_distance_m,
            )
            return StereoCapture(left=left, right=right, stamp_ns=s.header.stamp_ns, head=head)

        return self._run(render, timeout_s)  # type: ignore[no-any-return]

    def grab_overhead(self, not_before_ns: int, timeout_s: float) -> tuple[np.ndarray, int]:
        s = self._scene(not_before_ns, timeout_s)

        def render() -> tuple[np.ndarray, int]:
            self._mirror(s)
            return self.renderer.render_overhead(self.ph.data), s.header.stamp_ns

        return self._run(render, timeout_s)  # type: ignore[no-any-return]

    def close(self) -> None:
        self.jobs.put(None)
        self.thread.join(timeout=2.0)
