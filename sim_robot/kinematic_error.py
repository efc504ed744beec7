"""How the real arm differs from the model its control unit knows (the world's arm only).

A real industrial arm repeats to a few hundredths of a millimetre but, without kinematic
calibration, is accurate only to about 0.5-2 mm over its working space: its link lengths,
joint zero positions and base mounting differ from the nominal model by fractions of a
millimetre and hundredths of a degree. The world builds its arm with such a
:class:`KinematicError`; the arm driver builds its kinematics from the nominal scene
(:func:`sim_robot.scene.nominal_arm_model`, which never takes one), so the hand tip it
reports (nominal forward kinematics of the encoder readings) and the places it plans for
are off by that much, while ground truth (the world's truth state) reports the real tip.

The error is drawn from a seed; ``scale`` multiplies the standard deviations below (1 = a
typical uncalibrated arm; 0 = the exact arm). Measured over the 3 x 5 x 3 grid of the
working space with the fingers down (``tests/unit/sim/test_kinematic_error.py``): for
seed 0 at scale 1 the reported tip is 0.97-1.15 mm from the true one (median 1.07 mm);
over seeds 0-9 the medians are 0.57-1.56 mm and nine seeds stay within 0.5-2 mm everywhere
(seed 6 comes down to 0.38 mm at one place). Most of it is a nearly constant offset over
a working space this size, as with a real arm. Repeating a place from 8 different starts
lands within 0.023 mm with the world's in-position window (0.058 mm without it: see
``sim_robot.scene.realism.IN_POSITION_RAD``): the error is systematic, a function of the
joint angles only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

LINK_SIGMA_M = 0.25e-3
"""Standard deviation of each link length (shoulder height, upper arm, forearm, wrist to
flange, tool) at scale 1."""
JOINT_ZERO_SIGMA_RAD = math.radians(0.025)
"""Standard deviation of each joint's zero offset at scale 1 (0.44 mrad: 0.4 mm at the
hand for the shoulder, ~0.9 m away)."""
BASE_OFFSET_SIGMA_M = 0.25e-3
"""Standard deviation of the base's position error per axis at scale 1."""
BASE_TILT_SIGMA_RAD = math.radians(0.01)
"""Standard deviation of the base's orientation error per axis at scale 1."""

LINKS: tuple[str, ...] = ("shoulder_height", "upper_arm", "forearm", "wrist_flange", "tool")
"""The perturbed lengths, in the order of :attr:`KinematicError.link_delta_m`."""


@dataclass(frozen=True)
class KinematicError:
    """The real arm minus the nominal one (metres, radians).

    ``joint_zero_rad[i]``: the real joint angle is the encoder reading plus this (MJCF
    joint ``ref`` = minus it); ``base_offset_m`` / ``base_tilt_rad``: the arm base's real
    position and orientation (rotation vector) in the cell frame, whose origin is the
    nominal base.
    """

    link_delta_m: tuple[float, float, float, float, float] = (0.0, 0.0, 0.0, 0.0, 0.0)
    joint_zero_rad: tuple[float, float, float, float, float, float] = (0.0,) * 6
    base_offset_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    base_tilt_rad: tuple[float, float, float] = (0.0, 0.0, 0.0)

    @classmethod
    def draw(cls, seed: int, scale: float = 1.0) -> KinematicError:
        """A seeded error; ``scale`` multiplies the standard deviations (0: exact arm)."""
        if not scale >= 0.0:
            raise ValueError(f"kinematic error scale must be >= 0, got {scale}")
        rng = np.random.default_rng([int(seed), 0x6B696E])  # own stream per seed
        links = rng.normal(0.0, LINK_SIGMA_M * scale, 5)
        zeros = rng.normal(0.0, JOINT_ZERO_SIGMA_RAD * scale, 6)
        offset = rng.normal(0.0, BASE_OFFSET_SIGMA_M * scale, 3)
        tilt = rng.normal(0.0, BASE_TILT_SIGMA_RAD * scale, 3)
        return cls(
            link_delta_m=tuple(float(v) for v in links),  # type: ignore[arg-type]
            joint_zero_rad=tuple(float(v) for v in zeros),  # type: ignore[arg-type]
            base_offset_m=tuple(float(v) for v in offset),  # type: ignore[arg-type]
            base_tilt_rad=tuple(float(v) for v in tilt),  # type: ignore[arg-type]
        )

    @property
    def is_zero(self) -> bool:
        return not any(
            (*self.link_delta_m, *self.joint_zero_rad, *self.base_offset_m, *self.base_tilt_rad)
        )

    def link(self, name: str) -> float:
        """The length error of link ``name`` (one of :data:`LINKS`)."""
        return self.link_delta_m[LINKS.index(name)]

    def base_quat_wxyz(self) -> tuple[float, float, float, float]:
        """The base's orientation error as a unit quaternion (w, x, y, z)."""
        v = np.asarray(self.base_tilt_rad, dtype=float)
        angle = float(np.linalg.norm(v))
        if angle == 0.0:
            return (1.0, 0.0, 0.0, 0.0)
        axis = v / angle
        s = math.sin(angle / 2)
        return (math.cos(angle / 2), float(axis[0] * s), float(axis[1] * s), float(axis[2] * s))

    def summary(self) -> dict[str, list[float]]:
        """Millimetres and degrees, for logs and reports."""
        return {
            "link_delta_mm": [round(v * 1e3, 4) for v in self.link_delta_m],
            "joint_zero_deg": [round(math.degrees(v), 5) for v in self.joint_zero_rad],
            "base_offset_mm": [round(v * 1e3, 4) for v in self.base_offset_m],
            "base_tilt_deg": [round(math.degrees(v), 5) for v in self.base_tilt_rad],
        }


def kinematic_error(seed: int, scale: float) -> KinematicError | None:
    """The world's arm error for ``seed`` and ``scale``; None for scale 0 (exact arm)."""
    return None if scale == 0.0 else KinematicError.draw(seed, scale)
