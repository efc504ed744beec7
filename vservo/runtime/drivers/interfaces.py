"""The driver interfaces: what a service loop sees of the hardware (or of the simulator).

Drivers report in the arm's base frame, SI units. They are called from several service
threads and must be thread-safe.
"""

from __future__ import annotations

import threading
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from protocol.bus import Bus
from protocol.messages import ArmState, HeadState


@dataclass
class DriverContext:
    """What a driver's constructor receives."""

    bus: Bus
    """The cell's bus: the simulated drivers talk to the simulated world over it; a real
    driver ignores it."""
    options: Any = None
    """An instance of the driver class's ``Options`` dataclass, checked and converted from
    ``--driver-opt`` pairs by :func:`load_driver`; None when the class declares none."""


class ArmDriver(ABC):
    """The arm's control unit: Cartesian moves of the hand tip, gripper, state."""

    Options: ClassVar[type[Any] | None] = None
    """The driver's settings, a dataclass (see :func:`parse_options`); None: it takes none."""

    @abstractmethod
    def state(self) -> ArmState:
        """The latest measured state; raises DriverError if none has arrived yet."""

    @abstractmethod
    def joint_limits(self) -> tuple[np.ndarray, np.ndarray]:
        """(lo (6,), hi (6,)) in radians."""

    @abstractmethod
    def solve(self, p_tip_base_m: np.ndarray, quat_tip_base: np.ndarray) -> np.ndarray:
        """Joint angles (6,) that put the hand tip at ``p_tip_base_m`` (3,) with orientation
        ``quat_tip_base`` (4,) (w, x, y, z), from the current joints; nothing moves.

        Raises DriverError if the pose is unreachable."""

    @abstractmethod
    def condition(self, q_rad: np.ndarray) -> float:
        """Condition number of the arm Jacobian at ``q_rad`` (6,) (singularity measure)."""

    @abstractmethod
    def move_to(self, p_tip_base_m: np.ndarray, quat_tip_base: np.ndarray, speed_m_s: float,
                accel_m_s2: float, lease_ms: int = 0) -> None:
        """Start a motion of the hand tip to ``p_tip_base_m`` with ``quat_tip_base``, whose
        peak speed and acceleration stay within the limits; returns once under way.

        ``lease_ms`` > 0: the motion is halted by the robot controller itself when
        :meth:`keepalive` is not called for that long (the driver process died).
        Raises DriverError if the pose is unreachable."""

    def keepalive(self) -> None:  # noqa: B027 - optional: only leased motions need it
        """The commanding side is alive: pass it on to the robot controller's watchdog."""

    @abstractmethod
    def wait_settled(self, timeout_s: float, cancel: threading.Event) -> int:
        """Block until the current motion has settled; return the settle stamp (ns).

        Raises DriverError on timeout or when ``cancel`` is set (a stop)."""

    @abstractmethod
    def stop(self) -> None:
        """Halt now and hold the current position."""

    @abstractmethod
    def set_gripper(self, width_m: float) -> None:
        """Start moving the fingers to an opening of ``width_m``."""

    def close(self) -> None:  # noqa: B027 - optional hook
        """Release the hardware."""


class HeadDriver(ABC):
    """The stereo head: pan, tilt, vergence, and per camera zoom and focus."""

    Options: ClassVar[type[Any] | None] = None
    """The driver's settings, a dataclass (see :func:`parse_options`); None: it takes none."""

    @abstractmethod
    def state(self) -> HeadState: ...

    @abstractmethod
    def limits(self) -> dict[str, tuple[float, float]]:
        """Ranges per axis: pan_rad, tilt_rad, vergence_rad, focal_length_m,
        focus_distance_m."""

    @abstractmethod
    def command(
        self,
        pan_rad: float,
        tilt_rad: float,
        vergence_rad: float,
        focal_length_m: tuple[float, float],
        focus_distance_m: tuple[float, float],
    ) -> None:
        """Start moving every axis to its set-point."""

    @abstractmethod
    def wait_settled(self, timeout_s: float) -> int:
        """Block until the head has settled; return the settle stamp (ns)."""

    def close(self) -> None:  # noqa: B027 - optional hook
        """Release the hardware."""


@dataclass
class StereoCapture:
    """Two monochrome images taken at one instant ``stamp_ns``; ``head`` is the head state
    at that instant when the camera knows it (else the service fills in the head stream's)."""

    left: np.ndarray
    """(H, W) uint8"""
    right: np.ndarray
    """(H, W) uint8"""
    stamp_ns: int
    head: HeadState | None = None


class CameraDriver(ABC):
    """The stereo pair (synchronised) and the overhead colour camera."""

    Options: ClassVar[type[Any] | None] = None
    """The driver's settings, a dataclass (see :func:`parse_options`); None: it takes none."""

    @abstractmethod
    def grab_stereo(self, not_before_ns: int, timeout_s: float) -> StereoCapture:
        """A stereo pair captured no earlier than ``not_before_ns``; DriverError on time-out."""

    @abstractmethod
    def grab_overhead(self, not_before_ns: int, timeout_s: float) -> tuple[np.ndarray, int]:
        """(image (H, W, 3) uint8 RGB, capture stamp ns)."""

    def close(self) -> None:  # noqa: B027 - optional hook
        """Release the hardware."""
