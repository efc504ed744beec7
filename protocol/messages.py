"""Typed messages of the vservo bus.

Every message is a ``msgspec.Struct`` encoded as MessagePack; decoding validates types,
shapes and finiteness, so a malformed payload never reaches service logic (see
:mod:`protocol.codec`). Units and frames are in the field names: ``_m`` metres, ``_rad``
radians, ``_px`` pixels, ``_ns`` nanoseconds since the Unix epoch (``time.time_ns``),
``_base`` the arm's base frame (X towards the head, Z up).

Wire-compatibility rules (for adapters in other languages, see ``docs/protocol.md``):
fields are only ever added with a default; a change that breaks a reader bumps
:data:`SCHEMA_VERSION`, and a receiver refuses any other version.
"""

from __future__ import annotations

import math
from typing import Annotated, Literal

import msgspec
import numpy as np
from msgspec import Meta, Struct

SCHEMA_VERSION = 1
"""Bumped on any change a reader of the previous version could misread."""

MAX_IMAGE_SIDE_PX = 8192
MAX_LIST = 4096

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]
Joints6 = tuple[float, float, float, float, float, float]
Pair = tuple[float, float]
Name = Annotated[str, Meta(min_length=1, max_length=128)]
Text = Annotated[str, Meta(max_length=4096)]
NonNeg = Annotated[int, Meta(ge=0)]


def vec3(v: object) -> Vec3:
    """A (3,) array or sequence as the wire's ``(x, y, z)`` tuple of floats."""
    x, y, z = (float(c) for c in v)  # type: ignore[attr-defined]
    return (x, y, z)


def _check_finite(obj: Struct) -> None:
    # msgspec accepts NaN and inf as floats; a control loop must never see them.
    for name in obj.__struct_fields__:
        value = getattr(obj, name)
        if isinstance(value, float):
            if not math.isfinite(value):
                raise ValueError(f"{name}: non-finite value {value!r}")
        elif isinstance(value, tuple | list) and value and isinstance(value[0], float | int):
            for i, v in enumerate(value):
                if isinstance(v, float) and not math.isfinite(v):
                    raise ValueError(f"{name}[{i}]: non-finite value {v!r}")


class Message(Struct, kw_only=True):
    """Base of every struct on the wire: rejects NaN and infinite numbers on decode."""

    def __post_init__(self) -> None:
        _check_finite(self)


class Stamp(Message, array_like=True):
    """One hop of a message's trace: which stage touched it, and when."""

    stage: Name
    stamp_ns: NonNeg


class Header(Message, kw_only=True):
    """Carried by every top-level message.

    ``stamp_ns`` is when the content was produced (for frames: the capture instant);
    ``trace`` grows by one :class:`Stamp` per stage on the way (capture, publish, receive,
    features, control, ...), so a servo cycle's latency splits by stage without a wire change.
    """

    schema_version: int = SCHEMA_VERSION
    sender: Name
    seq: NonNeg
    stamp_ns: NonNeg
    trace: Annotated[list[Stamp], Meta(max_length=64)] = []

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.schema_version != SCHEMA_VERSION:
            raise ValueError(
                f"schema_version: got {self.schema_version}, this build speaks {SCHEMA_VERSION};"
                " run the same vservo version on both ends"
            )


_DTYPES: dict[str, np.dtype] = {
    "uint8": np.dtype(np.uint8),
    "uint16": np.dtype(np.uint16),
    "float32": np.dtype(np.float32),
}


class Image(Message, kw_only=True):
    """A raw image: row-major, ``height x width x channels``, row 0 at the top."""

    width: Annotated[int, Meta(ge=1, le=MAX_IMAGE_SIDE_PX)]
    height: Annotated[int, Meta(ge=1, le=MAX_IMAGE_SIDE_PX)]
    channels: Annotated[int, Meta(ge=1, le=4)] = 1
    dtype: Literal["uint8", "uint16", "float32"] = "uint8"
    data: bytes

    def __post_init__(self) -> None:
        expected = self.width * self.height * self.channels * _DTYPES[self.dtype].itemsize
        if len(self.data) != expected:
            raise ValueError(
                f"data: {len(self.data)} bytes, expected {expected} for "
                f"{self.height}x{self.width}x{self.channels} {self.dtype}"
            )

    @classmethod
    def from_array(cls, array: np.ndarray) -> Image:
        """``array``: (H, W) or (H, W, C) of uint8, uint16 or float32."""
        if array.ndim not in (2, 3):
            raise ValueError(f"image array must be (H, W) or (H, W, C), got shape {array.shape}")
        if array.dtype.name not in _DTYPES:
            raise ValueError(f"image dtype {array.dtype} not one of {sorted(_DTYPES)}")
        h, w = array.shape[:2]
        c = 1 if array.ndim == 2 else array.shape[2]
        return cls(
            width=w,
            height=h,
            channels=c,
            dtype=array.dtype.name,  # type: ignore[arg-type]
            data=np.ascontiguousarray(array).tobytes(),
        )

    def to_array(self) -> np.ndarray:
        """(H, W) for one channel, else (H, W, C); a read-only view on ``data``."""
        a = np.frombuffer(self.data, dtype=_DTYPES[self.dtype])
        shape = (
            (self.height, self.width)
            if self.channels == 1
            else (self.height, self.width, self.channels)
        )
        return a.reshape(shape)


# ---------------------------------------------------------------- head


class HeadState(Message, kw_only=True):
    """The stereo head's pose and optics; index 0 is the left camera, 1 the right."""

    pan_rad: float
    tilt_rad: float
    vergence_rad: float
    focal_length_m: Pair
    focus_distance_m: Pair
    moving: bool = False


class HeadStateMsg(Message, kw_only=True):
    header: Header
    state: HeadState


class HeadCommand(Message, kw_only=True):
    """Absolute set-points; ``None`` keeps the current value of that axis."""

    header: Header
    command_id: NonNeg
    pan_rad: float | None = None
    tilt_rad: float | None = None
    vergence_rad: float | None = None
    focal_length_m: Pair | None = None
    focus_distance_m: Pair | None = None
    wait: bool = True


# ---------------------------------------------------------------- cameras


class StereoFrame(Message, kw_only=True):
    """Left and right monochrome images taken at the same instant ``header.stamp_ns``."""

    header: Header
    frame_seq: NonNeg
    left: Image
    right: Image
    head: HeadState | None = None


class ColourFrame(Message, kw_only=True):
    header: Header
    frame_seq: NonNeg
    image: Image


class CaptureRequest(Message, kw_only=True):
    """Ask for a frame captured no earlier than ``not_before_ns`` (e.g. a motion's end)."""

    header: Header
    not_before_ns: NonNeg = 0
    timeout_s: Annotated[float, Meta(gt=0, le=60)] = 2.0
    publish: bool = True


# ---------------------------------------------------------------- arm


class ArmState(Message, kw_only=True):
    """What the arm's control unit reports: joints, the hand tip in the base frame, gripper."""

    joints_rad: Joints6
    p_tip_base_m: Vec3
    quat_tip_base: Quat
    """Unit quaternion (w, x, y, z) of the hand frame in the base frame."""
    gripper_width_m: float
    moving: bool
    settled_since_ns: NonNeg = 0
    """When the arm last came to rest (0 while moving)."""


class ArmStateMsg(Message, kw_only=True):
    header: Header
    state: ArmState


class MoveRelative(Message, tag="move_relative", kw_only=True):
    dp_base_m: Vec3


class MoveAbsolute(Message, tag="move_absolute", kw_only=True):
    p_tip_base_m: Vec3
    quat_tip_base: Quat | None = None
    """None keeps the current hand orientation."""


class Gripper(Message, tag="gripper", kw_only=True):
    width_m: float


class Stop(Message, tag="stop", kw_only=True):
    pass


ArmAction = MoveRelative | MoveAbsolute | Gripper | Stop


class ArmCommand(Message, kw_only=True):
    header: Header
    command_id: NonNeg
    action: ArmAction
    wait: bool = True
    """True: reply when the motion is done (settled); False: reply once accepted."""
    speed_scale: Annotated[float, Meta(gt=0, le=1)] = 1.0
    lease_ms: Annotated[int, Meta(ge=0, le=10_000)] = 0
    """If > 0, the sender keeps the motion alive with a :class:`Keepalive` at least this
    often; when they stop (network cut, a hung sender) the arm driver halts the arm."""
    owner: Text = ""
    """Key of the sender's liveliness token: when it disappears (the sender's process
    died) the arm driver halts the motion at once, without waiting for the lease."""


class Keepalive(Message, kw_only=True):
    """"I still want motion ``command_id``": sent while a leased command runs."""

    header: Header
    command_id: NonNeg


CommandStatus = Literal["accepted", "done", "rejected"]


class CommandReply(Message, kw_only=True):
    """Answer to an arm or head command."""

    header: Header
    command_id: NonNeg
    status: CommandStatus
    reason: Text = ""
    arm: ArmState | None = None
    head: HeadState | None = None
    done_ns: NonNeg = 0
    """When the motion was judged settled (0 unless status is "done")."""


# ---------------------------------------------------------------- features


class PointFeature(Message, kw_only=True):
    """One point measured in one image (``camera`` 0 = left, 1 = right)."""

    kind: Name
    """e.g. "hand_tip", "light_spot"; later phases add their own kinds."""
    camera: Annotated[int, Meta(ge=0, le=7)]
    found: bool
    x_px: float = 0.0
    y_px: float = 0.0
    confidence: Annotated[float, Meta(ge=0, le=1)] = 0.0
    reason: Text = ""
    """Why not found, or how the point was obtained."""


class Features(Message, kw_only=True):
    header: Header
    frame_seq: NonNeg
    capture_ns: NonNeg
    points: Annotated[list[PointFeature], Meta(max_length=256)] = []
    scalars: dict[Name, float] = {}
    """Named scalar measurements (finger thickness, tilt, ...), for later phases."""

    def get(self, kind: str, camera: int) -> PointFeature | None:
        for p in self.points:
            if p.kind == kind and p.camera == camera:
                return p
        return None


class MeasureRequest(Message, kw_only=True):
    """Ask the features service to measure on a frame captured after ``not_before_ns``."""

    header: Header
    not_before_ns: NonNeg = 0
    kinds: Annotated[list[Name], Meta(max_length=32)] = msgspec.field(
        default_factory=lambda: ["hand_tip"]
    )
    timeout_s: Annotated[float, Meta(gt=0, le=60)] = 3.0


# ---------------------------------------------------------------- controller


class ServoStatus(Message, kw_only=True):
    """One cycle of a servo task or job: Q, Q*, the control vector and the state."""

    header: Header
    task: Name
    cycle: NonNeg
    q: Annotated[list[float], Meta(max_length=64)] = []
    q_star: Annotated[list[float], Meta(max_length=64)] = []
    control: Annotated[list[float], Meta(max_length=64)] = []
    state: Annotated[list[float], Meta(max_length=64)] = []
    error_norm: float = 0.0
    done: bool = False
    message: Text = ""


class CalibratedCamera(Message, kw_only=True):
    name: Name
    M: Annotated[list[float], Meta(min_length=12, max_length=12)]
    """3x4 projection matrix, row-major."""
    rms_px: float
    axis_p1_base_m: Vec3 | None = None
    axis_p2_base_m: Vec3 | None = None


class Calibrated(Message, kw_only=True):
    """Published by the controller when a calibration has been computed and saved."""

    header: Header
    cameras: Annotated[list[CalibratedCamera], Meta(max_length=8)]
    samples_base_m: Annotated[list[Vec3], Meta(max_length=4096)] = []
    residuals_px: Annotated[list[Pair], Meta(max_length=4096)] = []
    """Per sample, the reprojection error (px) in camera 0 and camera 1."""
    path: Text = ""


class JobRequest(Message, kw_only=True):
    header: Header
    job: Name
    params: dict[Name, float | int | str | bool] = {}
    run_dir: Text = ""
    """Where the controller writes the job's artefacts (samples, results)."""


class JobReply(Message, kw_only=True):
    header: Header
    job: Name
    ok: bool
    message: Text = ""
    result_path: Text = ""
    summary: dict[Name, float | int | str | bool] = {}


# ---------------------------------------------------------------- health


class Health(Message, kw_only=True):
    header: Header
    service: Name
    pid: NonNeg
    version: Name
    status: Literal["ok", "degraded", "error"]
    uptime_s: float
    driver: Text = ""
    counters: dict[Name, int] = {}
    message: Text = ""


class Ping(Message, kw_only=True):
    """A request with no content (health probes)."""

    header: Header


class ErrorReply(Message, kw_only=True):
    """The payload of every ``reply_err``: a short code and a human-readable reason."""

    header: Header
    code: Literal["bad_request", "rejected", "timeout", "unavailable", "internal"]
    message: Text


# ---------------------------------------------------------------- simulator internals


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


class SimControl(Message, kw_only=True):
    """Experiment-side scene changes (the light spot); never sent by a service."""

    header: Header
    light_spot_base_m: Vec3 | None = None
    hide_light_spot: bool = False
    reset_home: bool = False


class TruthCamera(Message, kw_only=True):
    name: Name
    P: Annotated[list[float], Meta(min_length=12, max_length=12)]
    """3x4 row-major projection to pixels (OpenCV pixel centres)."""
    K: Annotated[list[float], Meta(min_length=9, max_length=9)]
    centre_base_m: Vec3
    axis_base: Vec3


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


ALL_MESSAGES: tuple[type[Message], ...] = (
    HeadStateMsg,
    HeadCommand,
    StereoFrame,
    ColourFrame,
    CaptureRequest,
    ArmStateMsg,
    ArmCommand,
    Keepalive,
    CommandReply,
    Features,
    MeasureRequest,
    ServoStatus,
    Calibrated,
    JobRequest,
    JobReply,
    Health,
    Ping,
    ErrorReply,
    SimJoints,
    SimScene,
    SimActuate,
    SimControl,
    TruthState,
)
"""Every top-level message, for the schema document and the codec tests."""
