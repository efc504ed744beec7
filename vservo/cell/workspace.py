"""The cell's fixed geometry as the services know it (the paper's fixed state S^c).

These are the numbers a robotics engineer writes into a cell's configuration, not
something read from the simulator: the working space (Section 10: 200 x 400 x 200 mm) in
the arm's base frame. ``tests/`` checks that the simulated scene is built to match.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class WorkingSpace:
    """An axis-aligned box in the arm's base frame, metres."""

    centre_base_m: tuple[float, float, float] = (0.55, 0.0, 0.45)
    size_m: tuple[float, float, float] = (0.20, 0.40, 0.20)

    @property
    def lo(self) -> np.ndarray:
        return np.array(self.centre_base_m) - np.array(self.size_m) / 2

    @property
    def hi(self) -> np.ndarray:
        return np.array(self.centre_base_m) + np.array(self.size_m) / 2

    def grown(self, margin_m: float) -> WorkingSpace:
        return WorkingSpace(self.centre_base_m, tuple(float(s + 2 * margin_m) for s in self.size_m))  # type: ignore[arg-type]

    def contains(self, p: np.ndarray, tol_m: float = 1e-9) -> bool:
        p = np.asarray(p)
        return bool(np.all(p >= self.lo - tol_m) and np.all(p <= self.hi + tol_m))

    def corners(self) -> np.ndarray:
        """(8, 3) corners, X slowest."""
        lo, hi = self.lo, self.hi
        return np.array(
            [[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])]
        )

    def grid(self, nx: int, ny: int, nz: int) -> np.ndarray:
        """(nx*ny*nz, 3) equidistant places including the faces (n = 1 gives the centre)."""
        axes = [
            np.linspace(lo, hi, n) if n > 1 else np.array([c])
            for lo, hi, n, c in zip(self.lo, self.hi, (nx, ny, nz), self.centre_base_m, strict=True)
        ]
        return np.array([[x, y, z] for x in axes[0] for y in axes[1] for z in axes[2]])


WORKING_SPACE = WorkingSpace()

ARM_BOX_MARGIN_M = 0.06
"""The arm driver's safety box is the working space grown by this much: room for the
calibration's moves along the optical axes and a little slack around the working space."""
ARM_BOX = WORKING_SPACE.grown(ARM_BOX_MARGIN_M)
