"""A typed client of one cell's services, for the controller, the CLI, experiments, tests.

Every call is a request over the bus with a time-out; a refusal comes back as
:class:`CommandRejected` with the service's reason, a dead peer as
:class:`protocol.bus.RequestTimeout`.
"""

from __future__ import annotations

import itertools
import os
import threading
import time
from collections.abc import Sequence

import numpy as np

from protocol.bus import Bus, TypedPublisher
from protocol.messages import (
    AcquireTemplatesReply,
    AcquireTemplatesRequest,
    ArmCommand,
    ArmState,
    ArmStateMsg,
    AssemblyReply,
    AssemblyRequest,
    CaptureRequest,
    ColourFrame,
    CommandReply,
    Features,
    Gripper,
    HalfEllipseSeen,
    HeadCommand,
    HeadState,
    InspectReply,
    InspectRequest,
    JobReply,
    JobRequest,
    Keepalive,
    MeasureRequest,
    MoveAbsolute,
    MoveRelative,
    OverheadFeatures,
    OverheadRequest,
    PlateSeen,
    SpotReferenceReply,
    SpotReferenceRequest,
    StereoFrame,
    Stop,
)
from vservo.errors import VservoError
from vservo.runtime.feed import Latest


class CommandRejected(VservoError):
    """A driver refused a command; ``reply.reason`` says why."""

    def __init__(self, what: str, reply: CommandReply) -> None:
        self.reply = reply
        super().__init__(f"{what} rejected: {reply.reason}")


class CellClient:
    def __init__(self, bus: Bus, move_timeout_s: float = 30.0, lease_ms: int = 500) -> None:
        """Waiting moves are owned by this client: the arm halts at once when this client's
        process dies (its liveliness token goes), and after ``lease_ms`` without a
        keepalive (network cut, hung client). ``lease_ms`` 0 disables both."""
        self.bus = bus
        self.keys = bus.keys
        self.ids = itertools.count(int(time.time() * 1000) % 1_000_000_000)
        self.move_timeout_s = move_timeout_s
        self.lease_ms = lease_ms
        self._arm: Latest[ArmStateMsg] | None = None
        self._keepalive: TypedPublisher | None = None
        self.owner = ""
        if lease_ms > 0:
            self.owner = self.keys.client_alive(f"{bus.sender}-{os.getpid()}-{id(self):x}")
            bus.declare_token(self.owner)

    # ------------------------------------------------------------ arm

    def arm(
        self,
        action: MoveAbsolute | MoveRelative | Gripper | Stop,
        *,
        wait: bool = True,
        speed_scale: float = 1.0,
        timeout_s: float | None = None,
    ) -> CommandReply:
        leased = wait and self.lease_ms > 0 and not isinstance(action, Stop)
        cmd = ArmCommand(
            header=self.bus.header(stage="command"),
            command_id=next(self.ids),
            action=action,
            wait=wait,
            speed_scale=speed_scale,
            lease_ms=self.lease_ms if leased else 0,
            owner=self.owner if leased else "",
        )
        done = threading.Event()
        if leased:
            threading.Thread(target=self._keep_alive, args=(cmd.command_id, done),
                             name="keepalive", daemon=True).start()
        try:
            reply = self.bus.request(
                self.keys.arm_command, cmd, CommandReply,
                timeout_s=timeout_s or self.move_timeout_s)
        finally:
            done.set()
        if reply.status == "rejected":
            raise CommandRejected(type(action).__name__, reply)
        return reply

    def _keep_alive(self, command_id: int, done: threading.Event) -> None:
        if self._keepalive is None:
            self._keepalive = self.bus.publisher(self.keys.arm_keepalive, "command")
        period = self.lease_ms / 5000.0  # five chances per lease (scheduling jitter)
        while not done.wait(period):
            self._keepalive.put(Keepalive(header=self.bus.header(), command_id=command_id))

    def move_to(
        self,
        p_tip_base_m: Sequence[float] | np.ndarray,
        quat_tip_base: Sequence[float] | None = None,
        **kw: object,
    ) -> CommandReply:
        """Move the hand tip to ``p_tip_base_m`` (3,) and (by default) wait until settled."""
        p = tuple(float(v) for v in p_tip_base_m)
        q = None if quat_tip_base is None else tuple(float(v) for v in quat_tip_base)
        return self.arm(MoveAbsolute(p_tip_base_m=p, quat_tip_base=q), **kw)  # type: ignore[arg-type]

    def move_by(self, dp_base_m: Sequence[float] | np.ndarray, **kw: object) -> CommandReply:
        dp = tuple(float(v) for v in dp_base_m)
        return self.arm(MoveRelative(dp_base_m=dp), **kw)  # type: ignore[arg-type]

    def gripper(self, width_m: float, **kw: object) -> CommandReply:
        return self.arm(Gripper(width_m=width_m), **kw)  # type: ignore[arg-type]

    def stop(self) -> CommandReply:
        return self.arm(Stop(), timeout_s=2.0)

    def arm_state(self, timeout_s: float = 2.0) -> ArmState:
        """The newest streamed arm state (subscribes on first use)."""
        if self._arm is None:
            self._arm = Latest("arm state")
            self.bus.subscribe(self.keys.arm_state, ArmStateMsg, self._arm.put, latest_only=True)
        return self._arm.wait_for(lambda m: True, timeout_s).state

    # ------------------------------------------------------------ head

    def head(
        self,
        *,
        pan_rad: float | None = None,
        tilt_rad: float | None = None,
        vergence_rad: float | None = None,
        focal_length_m: tuple[float, float] | None = None,
        focus_distance_m: tuple[float, float] | None = None,
        timeout_s: float = 30.0,
    ) -> CommandReply:
        cmd = HeadCommand(
            header=self.bus.header(stage="command"),
            command_id=next(self.ids),
            pan_rad=pan_rad,
            tilt_rad=tilt_rad,
            vergence_rad=vergence_rad,
            focal_length_m=focal_length_m,
            focus_distance_m=focus_distance_m,
        )
        reply = self.bus.request(self.keys.head_command, cmd, CommandReply, timeout_s=timeout_s)
        if reply.status == "rejected":
            raise CommandRejected("head command", reply)
        return reply

    def head_state(self) -> HeadState:
        reply = self.head()
        assert reply.head is not None
        return reply.head

    # ------------------------------------------------------------ perception

    def capture(self, not_before_ns: int = 0, timeout_s: float = 3.0) -> StereoFrame:
        req = CaptureRequest(
            header=self.bus.header(), not_before_ns=not_before_ns, timeout_s=timeout_s
        )
        return self.bus.request(
            self.keys.stereo_capture, req, StereoFrame, timeout_s=timeout_s + 2.0, kind="state"
        )

    def capture_overhead(self, timeout_s: float = 3.0) -> ColourFrame:
        req = CaptureRequest(header=self.bus.header(), timeout_s=timeout_s)
        return self.bus.request(
            self.keys.overhead_capture, req, ColourFrame, timeout_s=timeout_s + 2.0, kind="state"
        )

    def measure(
        self, not_before_ns: int = 0, kinds: Sequence[str] = ("hand_tip",), timeout_s: float = 3.0
    ) -> Features:
        req = MeasureRequest(
            header=self.bus.header(stage="measure"),
            not_before_ns=not_before_ns,
            kinds=list(kinds),
            timeout_s=timeout_s,
        )
        return self.bus.request(
            self.keys.features_measure, req, Features, timeout_s=timeout_s + 3.0, kind="state"
        )

    def overhead(self, not_before_ns: int = 0, kinds: Sequence[str] = ("objects",),
                 timeout_s: float = 3.0) -> OverheadFeatures:  # fmt: skip
        """The calibration marker and/or the object regions (with their grasp lines) in an
        overhead frame captured after ``not_before_ns``, from the features service."""
        req = OverheadRequest(
            header=self.bus.header(stage="overhead"),
            not_before_ns=not_before_ns,
            kinds=list(kinds),  # type: ignore[arg-type]
            timeout_s=timeout_s,
        )
        return self.bus.request(
            self.keys.features_overhead, req, OverheadFeatures, timeout_s=timeout_s + 3.0,
            kind="state",
        )  # fmt: skip

    def acquire_templates(self, not_before_ns: int = 0, timeout_s: float = 5.0
                          ) -> AcquireTemplatesReply:  # fmt: skip
        """Have the features service take both cameras' finger-tip templates from a frame
        captured after ``not_before_ns`` (the hand at rest, both finger tips in view). A
        refusal the detector explains comes back as ``ok=False`` with its ``message`` (the
        templates unchanged); no frame as :class:`protocol.bus.RemoteError`."""
        req = AcquireTemplatesRequest(
            header=self.bus.header(stage="acquire_templates"),
            not_before_ns=not_before_ns,
            timeout_s=timeout_s,
        )
        return self.bus.request(
            self.keys.features_acquire_templates, req, AcquireTemplatesReply,
            timeout_s=timeout_s + 5.0, kind="state",
        )  # fmt: skip

    def spot_reference(self, not_before_ns: int = 0, clear: bool = False, timeout_s: float = 5.0
                       ) -> SpotReferenceReply:  # fmt: skip
        """Tell the features service the light spot is off now: it takes both cameras' next
        frame captured after ``not_before_ns`` as the spot-off reference at that frame's
        head pose (``clear``: forget it). No frame as :class:`protocol.bus.RemoteError`."""
        req = SpotReferenceRequest(
            header=self.bus.header(stage="spot_reference"),
            not_before_ns=not_before_ns,
            clear=clear,
            timeout_s=timeout_s,
        )
        return self.bus.request(
            self.keys.features_spot_reference, req, SpotReferenceReply,
            timeout_s=timeout_s + 5.0, kind="state",
        )  # fmt: skip

    def inspect(self, action: str, not_before_ns: int = 0, setup_path: str = "",
                opening_m: float = 0.0, camera: int = 0, record_dir: str = "",
                timeout_s: float = 5.0) -> InspectReply:  # fmt: skip
        """One step of the shape inspection on the features service (``action``: one of
        :data:`protocol.messages.INSPECT_ACTIONS`); a refusal comes back as ``ok=False``."""
        req = InspectRequest(
            header=self.bus.header(stage="inspect"),
            action=action,  # type: ignore[arg-type]
            not_before_ns=not_before_ns,
            camera=camera,
            setup_path=setup_path,
            opening_m=opening_m,
            record_dir=record_dir,
            timeout_s=timeout_s,
        )
        return self.bus.request(
            self.keys.features_inspect, req, InspectReply, timeout_s=timeout_s + 5.0,
            kind="state",
        )  # fmt: skip

    def assembly(self, action: str, not_before_ns: int = 0, *,
                 plates: Sequence[PlateSeen] = (),
                 hole_centre_plate_m: tuple[float, float] = (0.0, 0.0),
                 hole_radius_m: float = 0.0,
                 peg_outline_px: Sequence[Sequence[tuple[float, float]]] = (),
                 hole_seen: Sequence[HalfEllipseSeen] = (),
                 rule: str = "vanishing", record_dir: str = "",
                 timeout_s: float = 5.0) -> AssemblyReply:  # fmt: skip
        """One assembly measurement on both stereo images (``action``: one of
        :data:`protocol.messages.ASSEMBLY_ACTIONS`); a refusal comes back as ``ok=False``."""
        req = AssemblyRequest(
            header=self.bus.header(stage="assembly"),
            action=action,  # type: ignore[arg-type]
            not_before_ns=not_before_ns,
            plates=list(plates),
            hole_centre_plate_m=hole_centre_plate_m,
            hole_radius_m=hole_radius_m,
            peg_outline_px=[list(o) for o in peg_outline_px],
            hole_seen=list(hole_seen),
            rule=rule,  # type: ignore[arg-type]
            record_dir=record_dir,
            timeout_s=timeout_s,
        )
        return self.bus.request(
            self.keys.features_assembly, req, AssemblyReply, timeout_s=timeout_s + 5.0,
            kind="state",
        )  # fmt: skip

    # ------------------------------------------------------------ jobs

    def job(
        self,
        name: str,
        params: dict[str, float | int | str | bool] | None = None,
        run_dir: str = "",
        timeout_s: float = 900.0,
    ) -> JobReply:
        req = JobRequest(header=self.bus.header(), job=name, params=params or {}, run_dir=run_dir)
        return self.bus.request(self.keys.controller_job, req, JobReply, timeout_s=timeout_s)
