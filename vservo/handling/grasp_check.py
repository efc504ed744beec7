"""Was the object taken? Two checks without ground truth (Section 6, issue 11).

* **Width.** After the jaws close (commanded to 0), their opening is what they hold: near 0
  they closed on nothing; much wider than the object seen from above, they stopped on
  something else (a neighbour, the object's edge tilted up). The jaws meet the object 40-50
  mm above the table, the overhead silhouette is its widest outline, so the held width may
  be smaller than the seen one (a ball), never much larger.
* **Lift.** With the object lifted by ``lift_m`` the overhead camera sees it nearer: its
  region, found again by its colour near where it stood, grows by the square of the
  distance ratio, (H - h) / (H - h - lift) with H the camera's height and h the object's
  top; for a 60 mm object at a 150 mm lift from 1 m about 1.4 in area. A region
  of its colour still there at the same size means it stayed on the table; none at all
  means it is hidden (the arm above it) or gone: not a proof of either, so reported as such.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np

from vservo.cell.handling import GRASP, GraspSpec
from vservo.handling.grasp_plan import GraspPlan, SeenRegion

__all__ = ["LIFTED_AREA_RATIO", "LiftCheck", "check_lifted", "check_width"]

LIFTED_AREA_RATIO = 1.08
"""A region at least this much larger than before is the lifted object (1.2 expected)."""
SAME_SIZE_RATIO = 1.04
"""Within this ratio of the area before: the object is where it was, on the table."""
_COLOUR_TOL = 0.35
"""Same object when the chroma differs by less than this share of its own chroma, ..."""
_COLOUR_FLOOR = 6.0
"""... or of this many levels (an unsaturated colour)."""
_SEARCH_PX = 80.0
"""How far from its old centre the lifted object's region may appear (the perspective of
the lift moves it outward from the image centre by about its distance x 0.12)."""


def check_width(width_m: float, plan: GraspPlan, spec: GraspSpec = GRASP) -> str:
    """Empty when the closed jaws' opening ``width_m`` means the object is held, else why
    not (for the job's report)."""
    if width_m < spec.min_held_m:
        return (f"the jaws closed to {1e3 * width_m:.1f} mm: nothing between them (the "
                f"object seen {1e3 * plan.width_m:.0f} mm wide)")  # fmt: skip
    if width_m > plan.width_m + 0.010:
        return (f"the jaws stopped at {1e3 * width_m:.1f} mm, wider than the object seen from "
                f"above ({1e3 * plan.width_m:.0f} mm): they hold something else or the "
                f"object askew")  # fmt: skip
    if width_m < 0.6 * plan.width_m - 0.004:
        return (f"the jaws closed to {1e3 * width_m:.1f} mm, far narrower than the object "
                f"seen from above ({1e3 * plan.width_m:.0f} mm): an edge at most")  # fmt: skip
    return ""


@dataclass(frozen=True)
class LiftCheck:
    """What the overhead camera saw after the lift."""

    lifted: bool
    area_ratio: float
    """The region found again / before (0: none of its colour near its place)."""
    reason: str


def _same_colour(a: np.ndarray, b: np.ndarray) -> bool:
    tol = max(_COLOUR_FLOOR, _COLOUR_TOL * float(np.linalg.norm(a)))
    return float(np.linalg.norm(a - b)) < tol


def _area_without(r: SeenRegion, exclude: Sequence[tuple[np.ndarray, float]]) -> float:
    """The region's area less that of every excluded blob (centre (2,), area) inside it."""
    poly = np.asarray(r.polygon_px, np.float32).reshape(-1, 1, 2)
    area = r.area_px
    for centre, blob_area in exclude:
        if cv2.pointPolygonTest(poly, (float(centre[0]), float(centre[1])), False) >= 0:
            area -= blob_area
    return max(area, 0.0)


def check_lifted(before: SeenRegion, after: Sequence[SeenRegion],
                 expected_px: np.ndarray | None = None,
                 exclude: Sequence[tuple[np.ndarray, float]] = ()) -> LiftCheck:  # fmt: skip
    """Whether ``before`` (the object on the table) is among ``after`` (the regions with
    the object lifted) as the lifted object, near ``expected_px`` (2,) (default: where it
    stood). ``exclude``: blobs (centre (2,) px, area px) that are not the object -- the
    gripper's marker ball, which merges with an object of a near hue beside it."""
    at = before.centre_px if expected_px is None else np.asarray(expected_px, float)
    near = [r for r in after if _same_colour(before.mean_uv, r.mean_uv)
            and float(np.linalg.norm(r.centre_px - at)) < _SEARCH_PX]  # fmt: skip
    if not near:
        return LiftCheck(False, 0.0, "no region of the object's colour near its place: hidden "
                                     "or gone, not seen lifted")  # fmt: skip
    ratio = max(_area_without(r, exclude) for r in near) / before.area_px
    if ratio >= LIFTED_AREA_RATIO:
        return LiftCheck(True, ratio, "")
    if ratio <= SAME_SIZE_RATIO:
        return LiftCheck(False, ratio, f"the object is still on the table (its region "
                                       f"{ratio:.2f} x as large as before)")  # fmt: skip
    return LiftCheck(False, ratio, f"its region is {ratio:.2f} x as large as before, not "
                                   f"the >= {LIFTED_AREA_RATIO} of a lifted object")  # fmt: skip
