"""Simulator internals (only sim_robot speaks these) and ground truth (experiments only)."""

from __future__ import annotations

from typing import Annotated

from msgspec import Meta

from protocol.messages.base import (
    MAX_LIST,
    Header,
    Joints6,
    Message,
    Name,
    NonNeg,
    Pair,
    Quat,
    Vec3,
)


class SimJoints(Message, kw_only=True):
    """The simulated cell's encoders and optics: the simulated drivers' view of the world.

    ``*_goal_id`` echo the last goal the world applied and ``*_moving`` say whether its
    trajectory is still running, so a driver can tell "settled after *my* goal" apart from
    "settled before the world saw it".
    """

    header: Header
    sim_time_s: float
    arm_q_rad: Joints6
    arm_qd_rad_s: Joints6
    arm_goal_id: NonNeg = 0
    arm_moving: bool = False
    gripper_width_m: float
    gripper_goal_id: NonNeg = 0
    gripper_moving: bool = False
    head_q_rad: tuple[float, float, float]
    """(pan, tilt, vergence)"""
    head_qd_rad_s: tuple[float, float, float]
    head_goal_id: NonNeg = 0
    head_moving: bool = False
    focal_length_m: Pair
    focus_distance_m: Pair


class SimScene(Message, kw_only=True):
    """Full ``qpos`` and mocap positions of the simulation, for the simulated cameras."""

    header: Header
    sim_time_s: float
    qpos: Annotated[list[float], Meta(max_length=MAX_LIST)]
    mocap_pos: Annotated[list[float], Meta(max_length=MAX_LIST)] = []
    focal_length_m: Pair
    focus_distance_m: Pair


class ArmGoal(Message, kw_only=True):
    q_rad: Joints6
    duration_s: Annotated[float, Meta(ge=0, le=60)]
    goal_id: NonNeg
    lease_ms: Annotated[int, Meta(ge=0, le=10_000)] = 0
    """If > 0 the world (the robot controller) halts the arm when the driver's
    :class:`Keepalive` for this goal stops for longer than this."""


class GripperGoal(Message, kw_only=True):
    width_m: float
    duration_s: Annotated[float, Meta(ge=0, le=60)]
    goal_id: NonNeg


class HeadGoal(Message, kw_only=True):
    q_rad: tuple[float, float, float]
    """(pan, tilt, vergence)"""
    focal_length_m: Pair
    focus_distance_m: Pair
    duration_s: Annotated[float, Meta(ge=0, le=60)]
    goal_id: NonNeg


class SimActuate(Message, kw_only=True):
    """Goals for the simulated actuators; the world interpolates each over its duration
    (in simulated time) and holds it. A part left None is not changed."""

    header: Header
    arm: ArmGoal | None = None
    gripper: GripperGoal | None = None
    head: HeadGoal | None = None


class BodyPose(Message, kw_only=True):
    """A free body of the scene (an object on the table, the board) and its pose."""

    name: Name
    p_base_m: Vec3
    quat_base: Quat
    """Unit quaternion (w, x, y, z) of the body frame in the base frame."""


class SimControl(Message, kw_only=True):
    """Experiment-side scene changes (the light spot, the lamps); never sent by a service."""

    header: Header
    light_spot_base_m: Vec3 | None = None
    hide_light_spot: bool = False
    reset_home: bool = False
    light_scale: Annotated[float, Meta(ge=0, le=10)] | None = None
    """Dim or brighten the lamps: their brightness relative to nominal (1.0); None: keep."""
    light_drift: Annotated[float, Meta(ge=0, lt=1)] | None = None
    """Amplitude (fraction) of a slow sinusoidal drift of the lamps around ``light_scale``
    (period: the world's ``light_drift_period_s``, 120 s simulated); 0 stops it; None: keep."""
    place_bodies: Annotated[list[BodyPose], Meta(max_length=64)] = []
    """Free bodies put at these poses, at rest (an experiment's scene layout)."""


class TruthCamera(Message, kw_only=True):
    name: Name
    P: Annotated[list[float], Meta(min_length=12, max_length=12)]
    """3x4 row-major projection to pixels (OpenCV pixel centres)."""
    K: Annotated[list[float], Meta(min_length=9, max_length=9)]
    centre_base_m: Vec3
    axis_base: Vec3
    dist_coeffs: tuple[float, float, float, float, float] = (0.0, 0.0, 0.0, 0.0, 0.0)
    """The lens's distortion, OpenCV's (k1, k2, p1, p2, k3); P and K stay the linear
    (pinhole) camera. Zeros: no distortion."""


class TruthState(Message, kw_only=True):
    """Ground truth, for experiments and tests only (its own key space)."""

    header: Header
    sim_time_s: float
    p_tip_base_m: Vec3
    arm_q_rad: Joints6
    cameras: list[TruthCamera] = []
    light_spot_base_m: Vec3 | None = None
    ws_centre_base_m: Vec3 = (0.0, 0.0, 0.0)
    ws_size_m: Vec3 = (0.0, 0.0, 0.0)
    light_scale: float = 1.0
    """The lamps' brightness relative to nominal at this instant (drift included)."""
    bodies: Annotated[list[BodyPose], Meta(max_length=64)] = []
    """The objects on the table (wherever they are now: held, dropped, put back)."""
