"""A cell without processes for the controller's jobs: two pinhole cameras, an ideal arm.

The arm goes exactly where it is told (inside the arm's box) and reports it; a measurement
projects the hand tip (and the light spot) through the true cameras; the edge sharpness in
each camera is a tent of the tip's depth along that camera's optical axis, 1 at
``focus_depth_m``, falling to ``THRESHOLD`` at ``near_depth_m`` and ``far_depth_m``. What
the jobs compute from it (M, axes, limits, the servo's end) can then be checked exactly.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from types import SimpleNamespace
from typing import Any

import numpy as np

from protocol.messages import (
    AcquireTemplatesReply,
    ArmState,
    CommandReply,
    Features,
    Header,
    HeadState,
    PointFeature,
    ServoStatus,
)
from services.controller.jobs import JobContext
from vservo.cell import ARM_BOX, WORKING_SPACE
from vservo.runtime.client import CommandRejected

SIZE = (640, 480)
F_PX = 1236.0
THRESHOLD = 0.95


def look_at(centre: np.ndarray, target: np.ndarray) -> np.ndarray:
    """(3, 4) a pinhole at ``centre`` whose optical axis passes through ``target``."""
    z = target - centre
    z = z / np.linalg.norm(z)
    x = np.cross(z, [0.0, 0.0, 1.0])
    x = x / np.linalg.norm(x)
    y = np.cross(z, x)
    R = np.vstack([x, y, z])
    K = np.array([[F_PX, 0.0, (SIZE[0] - 1) / 2], [0.0, F_PX, (SIZE[1] - 1) / 2], [0, 0, 1]])
    return K @ np.hstack([R, (-R @ centre)[:, None]])


def _header(**_kw: Any) -> Header:
    return Header(sender="test", seq=0, stamp_ns=1)


@dataclass
class FakeCell:
    """The fake's truth: cameras, their centres and axes, the spot, the sharpness curve."""

    centres: list[np.ndarray] = field(
        default_factory=lambda: [np.array([1.95, 0.15, 0.60]), np.array([1.95, -0.15, 0.60])]
    )
    target: np.ndarray = field(default_factory=lambda: np.array(WORKING_SPACE.centre_base_m))
    spot_base_m: np.ndarray | None = None
    near_before_focus_m: float = 0.116
    """The near limit this far in front of the focus (along the camera's axis)."""
    far_after_focus_m: float = 0.104
    p_tip_base_m: np.ndarray = field(default_factory=lambda: np.array([0.5, 0.0, 0.5]))
    now_ns: int = 1000
    moves: list[np.ndarray] = field(default_factory=list)
    keys: Any = field(default_factory=lambda: SimpleNamespace(cell="fake"))

    @property
    def cameras(self) -> list[np.ndarray]:
        return [look_at(c, self.target) for c in self.centres]

    def axis(self, cam: int) -> np.ndarray:
        d = self.target - self.centres[cam]
        return d / np.linalg.norm(d)

    def focus_depth_m(self, cam: int) -> float:
        """In focus at the target: the scan's reference, where one of its stops is."""
        return float(np.linalg.norm(self.target - self.centres[cam]))

    def sharpness(self, cam: int, p: np.ndarray) -> float:
        depth = float(np.dot(p - self.centres[cam], self.axis(cam)))
        f = self.focus_depth_m(cam)
        if depth <= f:
            return 1.0 - (1.0 - THRESHOLD) * (f - depth) / self.near_before_focus_m
        return 1.0 - (1.0 - THRESHOLD) * (depth - f) / self.far_after_focus_m

    # --------------------------------------------------------------- the client's API
    def _state(self) -> ArmState:
        return ArmState(
            joints_rad=(0.0,) * 6,
            p_tip_base_m=tuple(float(v) for v in self.p_tip_base_m),  # type: ignore[arg-type]
            quat_tip_base=(1.0, 0.0, 0.0, 0.0),
            gripper_width_m=0.02,
            moving=False,
        )

    def _reply(self, status: str = "done", reason: str = "") -> CommandReply:
        self.now_ns += 1000
        return CommandReply(
            header=_header(),
            command_id=len(self.moves),
            status=status,  # type: ignore[arg-type]
            reason=reason,
            arm=self._state(),
            done_ns=self.now_ns if status == "done" else 0,
        )

    def move_to(self, p: Any, **_kw: Any) -> CommandReply:
        p = np.asarray(p, dtype=float)
        if not ARM_BOX.contains(p):
            raise CommandRejected("arm command", self._reply("rejected", "outside the box"))
        self.moves.append(p.copy())
        self.p_tip_base_m = p.copy()
        return self._reply()

    def move_by(self, dp: Any, **kw: Any) -> CommandReply:
        return self.move_to(self.p_tip_base_m + np.asarray(dp, dtype=float), **kw)

    def arm_state(self, timeout_s: float = 2.0) -> ArmState:
        return self._state()

    def head_state(self) -> HeadState:
        return HeadState(
            pan_rad=0.0,
            tilt_rad=0.0,
            vergence_rad=0.2,
            focal_length_m=(0.017, 0.017),
            focus_distance_m=(1.4, 1.4),
        )

    def capture(self, not_before_ns: int = 0, timeout_s: float = 3.0) -> Any:
        img = SimpleNamespace(width=SIZE[0], height=SIZE[1])
        return SimpleNamespace(left=img, right=img, capture_ns=self.now_ns + 1)

    def acquire_templates(self, not_before_ns: int = 0, timeout_s: float = 5.0
                          ) -> AcquireTemplatesReply:  # fmt: skip
        self.now_ns += 10
        return AcquireTemplatesReply(header=_header(), ok=True, message="fake",
                                     confidence=[0.9, 0.9])  # fmt: skip

    def measure(
        self, not_before_ns: int = 0, kinds: Any = ("hand_tip",), timeout_s: float = 3.0
    ) -> Features:
        self.now_ns += 10
        points, scalars = [], {}
        for cam, M in enumerate(self.cameras):
            if "hand_tip" in kinds:
                x, y, w = M @ np.append(self.p_tip_base_m, 1.0)
                points.append(
                    PointFeature(
                        kind="hand_tip",
                        camera=cam,
                        found=True,
                        x_px=x / w,
                        y_px=y / w,
                        confidence=0.9,
                        reason="fake",
                    )
                )
            if "light_spot" in kinds:
                if self.spot_base_m is None:
                    points.append(
                        PointFeature(
                            kind="light_spot", camera=cam, found=False, reason="no spot in the fake"
                        )
                    )
                else:
                    x, y, w = M @ np.append(self.spot_base_m, 1.0)
                    points.append(
                        PointFeature(
                            kind="light_spot",
                            camera=cam,
                            found=True,
                            x_px=x / w,
                            y_px=y / w,
                            confidence=1.0,
                        )
                    )
            if "sharpness" in kinds:
                scalars[f"sharpness_{cam}"] = self.sharpness(cam, self.p_tip_base_m)
        return Features(
            header=_header(),
            frame_seq=self.now_ns,
            capture_ns=self.now_ns,
            points=points,
            scalars=scalars,
        )


def context(
    cell: FakeCell,
    run_dir: str,
    statuses: list[ServoStatus] | None = None,
    announced: list[Any] | None = None,
    calibration_path: str = "",
) -> JobContext:
    return JobContext(
        client=cell,  # type: ignore[arg-type]
        run_dir=run_dir,
        publish=(statuses if statuses is not None else []).append,
        header=_header,
        announce=(announced if announced is not None else []).append,
        calibration_path=calibration_path,
    )
