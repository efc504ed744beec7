"""The arm: state, motion commands (relative, absolute, gripper, stop), keepalive, replies."""

from __future__ import annotations

from typing import Annotated, Literal

from msgspec import Meta

from protocol.messages.base import (
    Header,
    Joints6,
    Message,
    NonNeg,
    Quat,
    Text,
    Vec3,
)
from protocol.messages.head import HeadState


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
