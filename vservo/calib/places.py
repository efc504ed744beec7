"""Where the hand stops to take calibration samples (Section 4): places in the working space.

Pure functions of a :class:`~vservo.cell.WorkingSpace`: the 8 corners of the cuboid (the
paper's smallest set), equidistant ``nx x ny x nz`` grids including the faces (45 =
3 x 5 x 3, 225 = 5 x 9 x 5, or any grid), and the tour (corners, then the centre). Every
result is an (N, 3) array of hand-tip places in the arm's base frame, metres, inside the
working space.
"""

from __future__ import annotations

import numpy as np

from vservo.cell import WorkingSpace
from vservo.errors import CalibrationError

__all__ = [
    "GRID_MAX",
    "SAMPLE_GRIDS",
    "corner_places",
    "grid_places",
    "sample_places",
    "tour_places",
]

SAMPLE_GRIDS: dict[int, tuple[int, int, int] | None] = {8: None, 45: (3, 5, 3), 225: (5, 9, 5)}
"""Sample count -> grid; 8 = the cuboid's corners (as in the paper), 45 and 225 grids."""

GRID_MAX = 25
"""Places per grid axis at most (25^3 stops would take hours already)."""


def corner_places(ws: WorkingSpace) -> np.ndarray:
    """(8, 3) the working space's corners, X slowest, then Y, then Z."""
    return ws.corners()


def grid_places(ws: WorkingSpace, nx: int, ny: int, nz: int) -> np.ndarray:
    """(nx*ny*nz, 3) equidistant places including the faces; n = 1 on an axis is the centre.

    X varies slowest, Z fastest.
    """
    for axis, n in (("nx", nx), ("ny", ny), ("nz", nz)):
        if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= GRID_MAX:
            raise CalibrationError(f"grid {axis} must be an integer in [1, {GRID_MAX}], got {n!r}")
    return ws.grid(nx, ny, nz)


def sample_places(ws: WorkingSpace, samples: int) -> np.ndarray:
    """(samples, 3) the stopping places of a calibration with 8, 45 or 225 samples."""
    if isinstance(samples, bool) or samples not in SAMPLE_GRIDS:
        raise CalibrationError(
            f"samples must be one of {sorted(SAMPLE_GRIDS)} (or give a grid), got {samples!r}"
        )
    grid = SAMPLE_GRIDS[int(samples)]
    return corner_places(ws) if grid is None else grid_places(ws, *grid)


def tour_places(ws: WorkingSpace) -> np.ndarray:
    """(9, 3) the 8 corners, then the centre."""
    return np.vstack([corner_places(ws), np.asarray(ws.centre_base_m, dtype=float)])
