"""The simulated world: one process that steps MuJoCo and publishes the cell's state.

It plays the part of the physical cell and of the motors' own servo loops: the simulated
drivers send it joint goals (``sim/actuate``), it moves each axis along a minimum-jerk
trajectory in *simulated* time and holds it with stiff position actuators, so a motion
takes time and "done" means settled. It publishes

* ``sim/joints``: encoders and optics (for the simulated arm and head drivers),
* ``sim/scene``: the full ``qpos`` (for the simulated cameras to render from),
* ``truth/state``: ground truth, for experiments and tests only.

``--time-scale 1`` runs in real time (default); ``--time-scale 0`` runs as fast as the
machine allows (experiments), idling while nothing moves.

The world is the real cell: ``VSERVO_REALISM=on`` (or element names, for every simulated process,
``--light-drift``) gives its arm a kinematic error the arm driver's nominal model does not
know, and lamps whose level changes (``SimControl.light_scale``, ``light_drift``); the level
reaches the cameras through ``mocap_pos`` (:mod:`sim_robot.scene.objects`).

Run: ``python -m sim_robot.world --connect tcp/127.0.0.1:7447 --cell sim``.
"""

from __future__ import annotations

import argparse
import dataclasses
import logging
import math
import queue
import signal
import threading
import time
from collections.abc import Sequence
from typing import Any

import mujoco
import numpy as np

from protocol.bus import Bus
from protocol.keys import CellKeys
from protocol.messages import (
    BodyPose,
    Keepalive,
    SimActuate,
    SimControl,
    SimJoints,
    SimScene,
    TruthCamera,
    TruthState,
    vec3,
)
from sim_robot import names
from sim_robot.motion import SETTLE_QD, Trajectory, arm_settled
from sim_robot.physics import CellPhysics
from sim_robot.scene import RealismError, SceneConfig
from sim_robot.truth import camera_matrices
from vservo.runtime import base_parser, setup_logging
from vservo.runtime.env import read_env

log = logging.getLogger("vservo.world")


class World:
    """Steps the physics, applies goals, publishes state. Thread-safe goal intake."""

    SETTLE_QD = SETTLE_QD  # the gripper and head use it too

    def __init__(
        self,
        bus: Bus,
        physics: CellPhysics,
        time_scale: float = 1.0,
        publish_hz: float = 100.0,
        truth_hz: float = 20.0,
        rest_publish_hz: float = 20.0,
    ) -> None:
        self.bus = bus
        self.keys = bus.keys
        self.ph = physics
        self.time_scale = time_scale
        self.publish_period = 1.0 / publish_hz
        self.truth_period = 1.0 / truth_hz
        # A cell at rest changes nothing between messages: a slower stream there saves the
        # world, the drivers, the router and the cameras decoding ~1/3 core on 2 cores.
        self.rest_publish_period = max(self.publish_period, 1.0 / rest_publish_hz)
        self.rest_truth_period = max(self.truth_period, self.rest_publish_period)
        self.lock = threading.Lock()
        t = float(self.ph.data.time)
        self.arm = Trajectory(self.ph.arm_q(), self.ph.arm_q(), t, 0.0, 0)
        self.grip = Trajectory(
            np.array([self.ph.gripper_width_m()]), np.array([self.ph.gripper_width_m()]), t, 0.0, 0
        )
        head = np.array(self.ph.head_q())
        self.head = Trajectory(head, head, t, 0.0, 0)
        f = self.ph.cfg.stereo.focal_length_m
        self.optics = Trajectory(np.array([f, f, 1.4, 1.4]), np.array([f, f, 1.4, 1.4]), t, 0.0, 0)
        self.wake = threading.Event()
        self.inbox: queue.SimpleQueue[tuple[str, Any]] = queue.SimpleQueue()
        self.pub_joints = bus.publisher(self.keys.sim_joints, "state")
        self.pub_scene = bus.publisher(self.keys.sim_scene, "state")
        self.pub_truth = bus.publisher(self.keys.truth, "state")
        bus.subscribe(self.keys.sim_actuate, SimActuate, self.on_actuate)
        bus.subscribe(self.keys.sim_control, SimControl, self.on_control)
        bus.subscribe(self.keys.sim_keepalive, Keepalive, self.on_keepalive, depth=256)
        bus.watch_liveliness(self.keys.alive("arm_driver"), self.on_driver_liveliness)
        self._arm_lease_s = 0.0
        self._arm_keepalive = 0.0
        self._driver_gone = False
        self.halts = 0
        self._light: np.ndarray | None = None
        self.light_scale = 1.0
        """The lamps' brightness relative to nominal, before the drift."""
        self.light_drift = self.ph.cfg.light_drift
        m = self.ph.model
        J = mujoco.mjtObj.mjOBJ_JOINT
        self._grip_dof = np.array(
            [m.jnt_dofadr[mujoco.mj_name2id(m, J, n)] for n in names.GRIPPER_JOINTS]
        )
        self._head_dof = np.array(
            [m.jnt_dofadr[mujoco.mj_name2id(m, J, n)] for n in names.HEAD_JOINTS]
        )

    # -------------------------------------------------------------- intake

    def on_actuate(self, msg: SimActuate) -> None:
        # Queued, not applied here: the stepping loop holds the lock most of the time on a
        # loaded machine, and a halt must not wait for it (the loop drains each 5 ms chunk).
        self.inbox.put(("actuate", msg))
        self.wake.set()

    def _apply_actuate(self, msg: SimActuate) -> None:
        t = float(self.ph.data.time)
        if msg.arm is not None:
            # A leased goal: the robot controller's own watchdog halts it when the
            # driver's keepalives stop (driver killed, link cut).
            self._arm_lease_s = msg.arm.lease_ms * 1e-3
            self._arm_keepalive = time.monotonic()
            self.arm = Trajectory(
                self.arm.at(t), np.array(msg.arm.q_rad), t, msg.arm.duration_s, msg.arm.goal_id
            )
        if msg.gripper is not None:
            self.grip = Trajectory(
                self.grip.at(t),
                np.array([msg.gripper.width_m]),
                t,
                msg.gripper.duration_s,
                msg.gripper.goal_id,
            )
        if msg.head is not None:
            h = msg.head
            self.head = Trajectory(
                self.head.at(t), np.array(h.q_rad), t, h.duration_s, h.goal_id
            )
            self.optics = Trajectory(
                self.optics.at(t),
                np.array([*h.focal_length_m, *h.focus_distance_m]),
                t,
                h.duration_s,
                h.goal_id,
            )

    def on_keepalive(self, msg: Keepalive) -> None:
        # No lock: the stepping loop holds it most of the time when the machine is loaded,
        # and a keepalive stamped late would trip the watchdog falsely.
        if msg.command_id == self.arm.goal_id:
            self._arm_keepalive = time.monotonic()

    def on_driver_liveliness(self, _key: str, alive: bool) -> None:
        # The arm driver's process died: a robot controller halts at once when its
        # connection to the commanding computer drops.
        if not alive:
            self._driver_gone = True

    def _watchdog(self, t: float) -> None:
        """Halt a leased arm motion whose keepalives stopped (call with the lock held)."""
        gone, self._driver_gone = self._driver_gone, False
        if self._arm_lease_s <= 0 or not self.arm.running(t):
            return
        silent = time.monotonic() - self._arm_keepalive
        if silent > self._arm_lease_s or gone:
            q = self.ph.arm_q()
            self.arm = Trajectory(q, q, t, 0.0, self.arm.goal_id)
            self._arm_lease_s = 0.0
            self.halts += 1
            log.error("watchdog: %s: arm halted", "arm driver gone" if gone else
                      f"no keepalive from the arm driver for {silent * 1e3:.0f} ms")

    def on_control(self, msg: SimControl) -> None:
        self.inbox.put(("control", msg))
        self.wake.set()

    def _apply_control(self, msg: SimControl) -> None:
        if msg.reset_home:
            self.ph.reset_home()
            t = float(self.ph.data.time)
            q = self.ph.arm_q()
            self.arm = Trajectory(q, q, t, 0.0, self.arm.goal_id)
            head = np.array(self.ph.head_q())
            self.head = Trajectory(head, head, t, 0.0, self.head.goal_id)
        if msg.hide_light_spot:
            self._light = None
            self.ph.set_light_spot(None)
        elif msg.light_spot_base_m is not None:
            self._light = np.array(msg.light_spot_base_m)
            self.ph.set_light_spot(self._light)
        if msg.light_scale is not None:
            self.light_scale = float(msg.light_scale)
        if msg.light_drift is not None:
            self.light_drift = float(msg.light_drift)
        for b in msg.place_bodies:
            try:
                self.ph.place_body(b.name, np.array(b.p_base_m), np.array(b.quat_base))
            except (KeyError, ValueError) as exc:
                log.error("cannot place %r: %s; free bodies: %s", b.name, exc,
                          ", ".join(names.TABLE_OBJECTS))  # fmt: skip

    # -------------------------------------------------------------- loop

    def light_level(self, t: float) -> float:
        """The lamps' level at simulated time ``t``: the set scale times the slow drift."""
        period = self.ph.cfg.light_drift_period_s
        return self.light_scale * (1.0 + self.light_drift * math.sin(2 * math.pi * t / period))

    def _apply(self, t: float) -> None:
        self.ph.set_light_level(self.light_level(t))
        self.ph.set_arm_targets(self.arm.at(t))
        self.ph.set_gripper_target(float(self.grip.at(t)[0]))
        pan, tilt, verg = self.head.at(t)
        self.ph.set_head_targets(float(pan), float(tilt), float(verg))
        o = self.optics.at(t)
        self.ph.set_optics(float(o[0]), float(o[1]))

    def _gripper_qd(self) -> float:
        """Opening speed (m/s): both fingers' slide speeds add up."""
        return float(np.abs(self.ph.data.qvel[self._grip_dof]).sum())

    def _head_qd(self) -> np.ndarray:
        """(pan, tilt, vergence) speeds; vergence is the faster of its two joints."""
        qd = np.abs(self.ph.data.qvel[self._head_dof])
        return np.array([qd[0], qd[1], qd[2:].max()]) if qd.size > 3 else qd

    def _moving(self, t: float) -> tuple[bool, bool, bool]:
        arm = not arm_settled(self.ph, self.arm, t)
        grip = self.grip.running(t) or abs(self._gripper_qd()) > self.SETTLE_QD
        head = self.head.running(t) or float(np.abs(self._head_qd()).max()) > self.SETTLE_QD
        return arm, grip, head

    def _publish(self, truth: bool) -> None:
        t = float(self.ph.data.time)
        arm_m, grip_m, head_m = self._moving(t)
        o = self.optics.at(t)
        focal = (float(o[0]), float(o[1]))
        focus = (float(o[2]), float(o[3]))
        stamp = time.time_ns()
        hdr = self.bus.header(stamp_ns=stamp)
        self.pub_joints.put(
            SimJoints(
                header=hdr,
                sim_time_s=t,
                arm_q_rad=tuple(self.ph.arm_q().tolist()),  # type: ignore[arg-type]
                arm_qd_rad_s=tuple(self.ph.arm_qd().tolist()),  # type: ignore[arg-type]
                arm_goal_id=self.arm.goal_id,
                arm_moving=arm_m,
                gripper_width_m=self.ph.gripper_width_m(),
                gripper_goal_id=self.grip.goal_id,
                gripper_moving=grip_m,
                head_q_rad=tuple(float(v) for v in self.ph.head_q()),  # type: ignore[arg-type]
                head_qd_rad_s=tuple(float(v) for v in self._head_qd()),  # type: ignore[arg-type]
                head_goal_id=self.head.goal_id,
                head_moving=head_m,
                focal_length_m=focal,
                focus_distance_m=focus,
            )
        )
        self.pub_scene.put(
            SimScene(
                header=hdr,
                sim_time_s=t,
                qpos=self.ph.data.qpos.tolist(),
                mocap_pos=self.ph.data.mocap_pos.ravel().tolist(),
                focal_length_m=focal,
                focus_distance_m=focus,
            )
        )
        if truth:
            self.pub_truth.put(self.truth(hdr.stamp_ns))

    def truth(self, stamp_ns: int) -> TruthState:
        cams = []
        for name in (names.CAM_LEFT, names.CAM_RIGHT, names.CAM_OVERHEAD):
            k1 = self.ph.cfg.distortion_k1 if name in names.STEREO_CAMERAS else 0.0
            ct = camera_matrices(self.ph.model, self.ph.data, name, k1)
            cams.append(
                TruthCamera(
                    name=name,
                    P=ct.P.ravel().tolist(),
                    K=ct.K.ravel().tolist(),
                    centre_base_m=tuple(ct.C_base_m.tolist()),  # type: ignore[arg-type]
                    axis_base=tuple(ct.axis_base.tolist()),
                    dist_coeffs=ct.dist_coeffs,
                )
            )  # type: ignore[arg-type]
        p, _ = self.ph.hand_tip_pose()
        cfg = self.ph.cfg
        return TruthState(
            header=self.bus.header(stamp_ns=stamp_ns),
            sim_time_s=float(self.ph.data.time),
            p_tip_base_m=tuple(p.tolist()),  # type: ignore[arg-type]
            arm_q_rad=tuple(self.ph.arm_q().tolist()),  # type: ignore[arg-type]
            cameras=cams,
            light_spot_base_m=None if self._light is None else tuple(self._light.tolist()),  # type: ignore[arg-type]
            ws_centre_base_m=tuple(cfg.ws_centre_base_m),  # type: ignore[arg-type]
            ws_size_m=vec3(cfg.ws_size_m),
            light_scale=self.ph.light_level(),
            bodies=[self._body(b) for b in (*names.TABLE_OBJECTS, names.BOARD)],
        )

    def _body(self, name: str) -> BodyPose:
        p, R = self.ph.body_pose(name)
        q = np.zeros(4)
        mujoco.mju_mat2Quat(q, R.ravel())
        return BodyPose(name=name, p_base_m=vec3(p), quat_base=tuple(q.tolist()))  # type: ignore[arg-type]

    def run(self, stop: threading.Event) -> None:
        dt = float(self.ph.model.opt.timestep)
        chunk = max(1, round(0.005 / dt))  # 5 ms of simulated time per lock hold
        wall0 = time.monotonic()
        sim0 = float(self.ph.data.time)
        last_pub = last_truth = 0.0
        was_moving = False
        while not stop.is_set():
            with self.lock:
                changed = not self.inbox.empty()
                while not self.inbox.empty():
                    kind, msg = self.inbox.get_nowait()
                    if kind == "actuate":
                        self._apply_actuate(msg)
                    else:
                        self._apply_control(msg)
                t = float(self.ph.data.time)
                self._watchdog(t)
                self._apply(t)
                self.ph.step(chunk)
                moving = any(self._moving(float(self.ph.data.time)))
                now = time.monotonic()
                # Publish on a fixed period (slower at rest), at once when motion starts or
                # ends, so that a driver waiting for "settled" is not held back by the
                # period, and at once after a goal or control (a light switched).
                period, truth_period = ((self.publish_period, self.truth_period) if moving
                                        else (self.rest_publish_period, self.rest_truth_period))
                if now - last_pub >= period or moving != was_moving or changed:
                    # Ground truth too when motion starts or ends: an experiment then finds
                    # the settled state at the very stamp the arm reports as "done", even
                    # at full speed, where the next motion may begin within a truth period.
                    truth = (now - last_truth >= truth_period or moving != was_moving
                             or changed)
                    self._publish(truth)
                    last_pub = now
                    if truth:
                        last_truth = now
                was_moving = moving
            if self.time_scale > 0:
                # Real time (or scaled): sleep until the wall clock catches up with the sim.
                ahead = (float(self.ph.data.time) - sim0) / self.time_scale - (
                    time.monotonic() - wall0
                )
                if ahead > 0:
                    time.sleep(ahead)
                elif ahead < -0.25:  # fell behind (loaded machine): do not try to catch up
                    wall0 = time.monotonic()
                    sim0 = float(self.ph.data.time)
            elif not moving:
                # As fast as possible, but a resting cell need not burn a core.
                self.wake.wait(0.005)
                self.wake.clear()


def build_parser() -> argparse.ArgumentParser:
    p = base_parser("world", "The simulated robot cell (MuJoCo).")
    p.prog = "python -m sim_robot.world"
    p.add_argument(
        "--time-scale",
        type=float,
        default=1.0,
        help="1 = real time, 0 = as fast as possible, 0.5 = half speed",
    )
    p.add_argument("--publish-hz", type=float, default=100.0,
                   help="joint and scene state while anything moves")
    p.add_argument("--rest-publish-hz", type=float, default=20.0,
                   help="joint and scene state (and ground truth) while nothing moves")
    p.add_argument(
        "--light-scale",
        type=float,
        default=1.0,
        help="the lamps' brightness relative to nominal at start",
    )
    p.add_argument(
        "--light-drift",
        type=float,
        default=None,
        help="amplitude (fraction) of the lamps' slow drift over 120 s (default: 0.05 with the "
        "drift element on, else 0)",
    )
    return p


def scene_config(args: argparse.Namespace) -> SceneConfig:
    """The world's cell: the realism of every simulated process (``$VSERVO_REALISM``, the
    same for the cameras, which render the arm with the same kinematic error and end
    faces), then the light flags, which reach the cameras through the simulation itself."""
    cfg = SceneConfig()
    if args.light_drift is not None:
        cfg = dataclasses.replace(cfg, light_drift=args.light_drift)
    if not 0.0 <= args.light_scale <= 10.0:
        raise RealismError(f"--light-scale must be within 0..10, got {args.light_scale}")
    return cfg


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    setup_logging("world", args.log_level)
    if args.time_scale < 0:
        log.error("--time-scale must be >= 0 (0 = as fast as possible), got %s", args.time_scale)
        return 2
    if not (0 < args.publish_hz <= 1000 and 0 < args.rest_publish_hz <= 1000):
        log.error("--publish-hz and --rest-publish-hz must be within (0, 1000], got %s and %s",
                  args.publish_hz, args.rest_publish_hz)
        return 2
    stop = threading.Event()
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    try:
        cfg = scene_config(args)
    except RealismError as exc:
        log.error("%s", exc)
        return 2
    physics = CellPhysics(cfg)
    physics.reset_home()
    if physics.arm_error is not None:
        log.info("arm kinematic error (seed %d, scale %g): %s", cfg.kinematic_error_seed,
                 cfg.kinematic_error_scale, physics.arm_error.summary())
    bus = Bus(read_env().bus_config(args.connect, args.zenoh_config), CellKeys(args.cell), "world")
    try:
        world = World(bus, physics, time_scale=args.time_scale, publish_hz=args.publish_hz,
                      rest_publish_hz=args.rest_publish_hz)
        world.light_scale = args.light_scale
        bus.declare_token(bus.keys.alive("world"))
        log.info("world up on cell %r (time scale %s)", args.cell, args.time_scale)
        world.run(stop)
    finally:
        bus.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
