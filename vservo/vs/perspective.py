"""The hand tip's perspective correction: the image midpoint of the two finger ends is not
the image of their 3D midpoint.

The hand tip is the midpoint between the two finger tips (Section 4). One image measures it
as the midpoint of the two finger ends *in the image*, which is the image of the 3D midpoint
only when both ends are at the same depth. Seen from a camera whose line of sight is not
square to the fingers' opening direction (the stereo cameras' vergence, a panned head),
one finger is nearer than the other: with image points ``u_i = x_i / z_i`` the image of
the 3D midpoint is ``(u_a z_a + u_b z_b) / (z_a + z_b)``, not ``(u_a + u_b) / 2``. The
difference is a tenth of a pixel at the cell's distances (a finger 5-25 mm nearer than the
other at 1.2 m, fingers 40 px apart), of opposite sign in the two cameras near the
nominal head: a disparity error, which the stereo geometry turns into about 1 mm of depth
at the goal (measured: /work/diag, issue 10's note).

One image cannot tell the depths apart (the finger widths would, but a square finger's
apparent width also changes with the viewing angle, by as much); the stereo pair can: each
finger end is triangulated through the calibrated M1, M2, their 3D midpoint projected back
into each image, and each camera's hand tip moved by (projected midpoint - midpoint of the
projected ends).
Errors of the triangulated ends move the correction only by their effect on the depth
difference (a 1 mm error in it: 1 % of the correction's size at the cell's distances), so
the estimated M serves as well as the true one.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

from vservo.vs.arrays import FloatArray
from vservo.vs.exceptions import GeometryError
from vservo.vs.lines import triangulate
from vservo.vs.projection import project

__all__ = ["MAX_CORRECTION_PX", "midpoint_correction_px"]


MAX_CORRECTION_PX = 1.5
"""A correction larger than this is not a perspective effect (two fingers 20 mm apart in
depth at 1 m give 0.2 px): the ends were not matched, and nothing is corrected."""


def midpoint_correction_px(
    Ms: Sequence[npt.ArrayLike], ends_px: Sequence[npt.ArrayLike]
) -> FloatArray | None:
    """Per camera, what to add to the image midpoint of the finger ends to get the image of
    their 3D midpoint.

    Args:
        Ms: k (3, 4) projection matrices (k >= 2).
        ends_px: per camera the (2, 2) finger ends [[xa, ya], [xb, yb]] in px, the fingers
            in the same order in every image.

    Returns:
        (k, 2) corrections in px, or None when the ends cannot be triangulated or the
        correction exceeds :data:`MAX_CORRECTION_PX` (unmatched ends).
    """
    try:
        ends = np.asarray(ends_px, dtype=np.float64)
    except ValueError:  # ragged: not 2 points per camera
        return None
    if ends.shape != (len(Ms), 2, 2) or not np.all(np.isfinite(ends)):
        return None
    try:
        Xa = triangulate(Ms, ends[:, 0, :])
        Xb = triangulate(Ms, ends[:, 1, :])
        mid = 0.5 * (Xa + Xb)
        # Both terms through the same M: the ends' own reprojection residuals (detection
        # error, the calibration's) cancel, and only the depth difference acts. Against the
        # measured ends instead, those residuals (tenths of a px, not on one epipolar
        # geometry) went into Q, and the servo stalled 0.47 px off (issue 10's note).
        out = np.array([project(M, mid) - 0.5 * (project(M, Xa) + project(M, Xb)) for M in Ms])
    except GeometryError:  # degenerate cameras (two identical M): a point on no image
        return None
    if not np.all(np.isfinite(out)) or float(np.abs(out).max()) > MAX_CORRECTION_PX:
        return None
    return out
