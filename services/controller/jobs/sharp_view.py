"""The field-of-sharp-view scan on the cell: the hand moves along an estimated optical axis.

At each stop inside the arm's box the features service measures the edge sharpness at the
hand tip (see :mod:`vservo.calib.sharp_view` for what it measures, and for the maths that
turns the profile into the near and far limits and the sharp-view rectangles).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from services.controller.jobs.context import JobContext
from services.controller.jobs.params import Params, float_param, int_param
from services.controller.stepper import ArmStepper
from vservo import calib
from vservo.cell import ARM_BOX

__all__ = ["ScanSettings", "sharp_view_scan"]


@dataclass(frozen=True)
class ScanSettings:
    """``half_range_m`` each side of the reference, ``steps`` stops, ``threshold`` of peak."""

    half_range_m: float = 0.16
    steps: int = 17
    threshold: float = 0.95

    @classmethod
    def from_params(cls, params: Params) -> ScanSettings:
        """``sharp_half_range_m``, ``sharp_steps``, ``sharp_threshold``."""
        return cls(
            half_range_m=float_param(params, "sharp_half_range_m", 0.16, 0.02, 0.5),
            steps=int_param(params, "sharp_steps", 17, 5, 101),
            threshold=float_param(params, "sharp_threshold", 0.95, 0.05, 0.999),
        )


def sharp_view_scan(
    ctx: JobContext,
    M: np.ndarray,
    cam: int,
    axis_pt: np.ndarray,
    axis_dir: np.ndarray,
    image_size: tuple[int, int],
    settings: ScanSettings,
) -> calib.SharpView:
    """Move the hand along the axis through ``axis_pt`` (3,) with unit ``axis_dir`` (3,),
    measure the sharpness at the tip in camera ``cam`` (M (3, 4)) at each stop."""
    arm = ArmStepper(ctx.client, f"sharp_cam{cam}")
    offsets: list[float] = []
    values: list[float] = []
    for t, p in calib.scan_places(
        axis_pt, axis_dir, settings.half_range_m, settings.steps, ARM_BOX
    ):
        arm.move_to(p)
        f = arm.measure(("hand_tip", "sharpness"))
        v = f.scalars.get(f"sharpness_{cam}")
        if v is None:  # the tip was not found at this stop
            continue
        offsets.append(t)
        values.append(float(v))
        ctx.status(
            f"sharp_cam{cam}",
            len(offsets),
            p.tolist(),
            [float(v)],
            message=f"offset {t * 1e3:+.0f} mm sharpness {v:.1f}",
        )
    return calib.field_of_sharp_view(
        M, axis_pt, axis_dir, image_size, offsets, values, settings.threshold, cam
    )
