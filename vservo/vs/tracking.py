"""Following a stereo image point through a servo when a frame does not show it.

A real servo loses its measurement now and then: the arm hides the goal from one camera,
the hand leaves an image at the border, a highlight fools a detector for one frame. The
paper's loop (eqs. 1-3) has no answer; these are the pieces a controller uses to ride it
out instead of giving up:

* :func:`stereo_residual_px` -- whether the two images of a point can be one 3D point at
  all (the triangulation's reprojection error through the calibrated M1, M2). Pan and tilt
  move the head as one rigid body, so the two cameras' relative geometry, which this
  checks, survives the disturbances of Table 3 that make M1, M2 stale as a pair of
  absolute projections. A detection that picked the wrong edge in one image (a hidden
  finger end moves the tip along the fingers, across the nearly horizontal epipolar
  lines) fails it.
* :class:`PointTrack` -- the last measurement of a point, its age in frames, and where the
  projection matrices say the point will be after the hand has moved: the image of the
  reported hand position through M, shifted by the offset between the last measurement and
  the image of where the hand was then. The offset carries what M gets wrong (a disturbed
  head, the arm's kinematic error); the projection carries the motion, without the
  linearisation of the Jacobian (eq. 9), which is what "the stale Jacobian says where it
  will appear" means for a motion of any size.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from vservo.vs.arrays import FloatArray, as_vector
from vservo.vs.lines import triangulate
from vservo.vs.projection import project

__all__ = ["PointTrack", "stereo_residual_px"]


def stereo_residual_px(Ms: Sequence[npt.ArrayLike], q: npt.ArrayLike) -> float:
    """Largest reprojection error (px) of the point triangulated from its stereo images.

    Args:
        Ms: two (3, 4) projection matrices.
        q: (4,) the point in the first image, then the second, px.

    Returns:
        max over both images of ``||project(M_k, X) - q_k||`` with X the DLT triangulation;
        ``inf`` when the rays cannot be triangulated (parallel, non-finite).
    """
    qv = as_vector(q)
    if qv.shape != (4,):
        raise ValueError(f"need a (4,) stereo point, got {qv.shape}")
    pts = qv.reshape(2, 2)
    try:
        X = triangulate(list(Ms), pts)
        rep = np.array([project(M, X) for M in Ms])
    except (ValueError, ArithmeticError):
        return float("inf")
    return float(np.max(np.linalg.norm(rep - pts, axis=1)))


@dataclass
class PointTrack:
    """One stereo image point through a servo run: its last measurement and its age.

    ``Ms`` are the (3, 4) projection matrices of the two cameras (the calibration's: stale
    when the head moved). ``moves_with_hand``: the point is the hand tip (predicted from
    the hand's reported place) rather than a fixed goal (predicted where it was last seen).
    """

    Ms: tuple[FloatArray, FloatArray]
    moves_with_hand: bool = True
    q: FloatArray | None = None
    """(4,) the last measurement, px (None: never measured)."""
    state: FloatArray | None = None
    """(3,) the hand's reported place at the last measurement, base frame, m."""
    age: int = 0
    """Frames since the last measurement (0: measured in the newest frame)."""
    missed: int = 0
    """Frames in which the point was not measured, over the whole run."""
    seen: int = 0
    """Frames in which it was."""
    notes: list[str] = field(default_factory=list)
    """Why each missed frame missed (the detector's or the check's reason)."""

    def update(self, q: npt.ArrayLike, state: npt.ArrayLike) -> None:
        """The point was measured at ``q`` (4,) with the hand at ``state`` (3,)."""
        self.q = as_vector(q).copy()
        self.state = as_vector(state).copy()
        self.age = 0
        self.seen += 1

    def miss(self, why: str) -> None:
        """The newest frame did not give the point."""
        self.age += 1
        self.missed += 1
        self.notes.append(why)

    def model_px(self, state: npt.ArrayLike) -> FloatArray:
        """(4,) the images of the hand place ``state`` (3,) through the two M."""
        p = as_vector(state)
        return np.concatenate([project(self.Ms[0], p), project(self.Ms[1], p)])

    def predict(self, state: npt.ArrayLike) -> FloatArray:
        """(4,) where the point should be in the images with the hand at ``state`` (3,).

        A fixed point: where it was last seen. The hand tip: the image of ``state`` through
        M plus the last measurement's offset from the image of its own state; never
        measured: the image of ``state`` through M alone.
        """
        if not self.moves_with_hand:
            if self.q is None:
                raise ValueError("a fixed point that was never measured cannot be predicted")
            return self.q.copy()
        if self.q is None or self.state is None:
            return self.model_px(state)
        return self.model_px(state) + (self.q - self.model_px(self.state))

    def jump_px(self, q: npt.ArrayLike, state: npt.ArrayLike) -> float:
        """How far (px, the worse image) a new measurement ``q`` (4,) lies from the
        prediction at ``state``; 0 when there is nothing to predict from."""
        if self.q is None:
            return 0.0
        d = (as_vector(q) - self.predict(state)).reshape(2, 2)
        return float(np.max(np.linalg.norm(d, axis=1)))

    def predicted_step_px(self, state: npt.ArrayLike) -> float:
        """How far (px, the worse image) the prediction moved since the last measurement."""
        if self.q is None:
            return 0.0
        d = (self.predict(state) - self.q).reshape(2, 2)
        return float(np.max(np.linalg.norm(d, axis=1)))
