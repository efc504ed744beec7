"""Key expressions of the bus: the only place that spells a key.

Everything of one robot cell lives under ``vservo/<cell>/``; several cells share one
router without seeing each other. Ground truth has its own subtree (``truth/``) that no
service which controls the robot may subscribe to (``tests/`` enforces it).
"""

from __future__ import annotations

import re
from dataclasses import dataclass

ROOT = "vservo"
_CELL = re.compile(r"^[A-Za-z0-9_\-]{1,64}$")

SERVICES = ("image_server", "features", "controller", "arm_driver", "head_driver")
"""The five services of a cell (the simulated world is a sixth process, not a service)."""


@dataclass(frozen=True)
class CellKeys:
    """All key expressions of one cell."""

    cell: str = "sim"

    def __post_init__(self) -> None:
        if not _CELL.match(self.cell):
            raise ValueError(
                f"cell name {self.cell!r} is invalid: use 1-64 letters, digits, '_' or '-'"
            )

    @property
    def prefix(self) -> str:
        return f"{ROOT}/{self.cell}"

    def _k(self, suffix: str) -> str:
        return f"{self.prefix}/{suffix}"

    # cameras (image_server)
    @property
    def stereo_frames(self) -> str:
        return self._k("camera/stereo")

    @property
    def stereo_capture(self) -> str:
        return self._k("camera/stereo/capture")

    @property
    def overhead_frames(self) -> str:
        return self._k("camera/overhead")

    @property
    def overhead_capture(self) -> str:
        return self._k("camera/overhead/capture")

    # arm (arm_driver)
    @property
    def arm_state(self) -> str:
        return self._k("arm/state")

    @property
    def arm_command(self) -> str:
        return self._k("arm/command")

    @property
    def arm_keepalive(self) -> str:
        return self._k("arm/keepalive")

    @property
    def arm_stop(self) -> str:
        return self._k("arm/stop")

    # head (head_driver)
    @property
    def head_state(self) -> str:
        return self._k("head/state")

    @property
    def head_command(self) -> str:
        return self._k("head/command")

    # features
    @property
    def features(self) -> str:
        return self._k("features/stream")

    @property
    def features_measure(self) -> str:
        return self._k("features/measure")

    @property
    def features_acquire_templates(self) -> str:
        return self._k("features/acquire_templates")

    @property
    def features_spot_reference(self) -> str:
        return self._k("features/spot_reference")

    @property
    def features_overhead(self) -> str:
        return self._k("features/overhead")

    @property
    def features_inspect(self) -> str:
        return self._k("features/inspect")

    @property
    def features_assembly(self) -> str:
        return self._k("features/assembly")

    # controller
    @property
    def servo_status(self) -> str:
        return self._k("controller/status")

    @property
    def calibration(self) -> str:
        return self._k("controller/calibration")

    @property
    def controller_job(self) -> str:
        return self._k("controller/job")

    # health and liveliness
    def health(self, service: str) -> str:
        return self._k(f"health/{service}")

    @property
    def health_all(self) -> str:
        return self._k("health/*")

    def alive(self, service: str) -> str:
        return self._k(f"alive/{service}")

    def client_alive(self, name: str) -> str:
        """Liveliness token of a commanding client (not a service: not under alive/*)."""
        return self._k(f"alive/client/{name}")

    @property
    def alive_any(self) -> str:
        return self._k("alive/**")

    @property
    def alive_all(self) -> str:
        return self._k("alive/*")

    # simulator internals (only sim_robot talks here)
    @property
    def sim_joints(self) -> str:
        return self._k("sim/joints")

    @property
    def sim_scene(self) -> str:
        return self._k("sim/scene")

    @property
    def sim_actuate(self) -> str:
        return self._k("sim/actuate")

    @property
    def sim_keepalive(self) -> str:
        return self._k("sim/keepalive")

    @property
    def sim_control(self) -> str:
        return self._k("sim/control")

    # ground truth: experiments and tests only
    @property
    def truth(self) -> str:
        return self._k("truth/state")

    @property
    def truth_all(self) -> str:
        return self._k("truth/**")

    @property
    def everything(self) -> str:
        return self._k("**")


def service_from_key(key: str) -> str:
    """The last path segment of a health/alive key: the service's name."""
    return key.rsplit("/", 1)[-1]
