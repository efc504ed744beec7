"""The paper's servo tasks as :class:`ServoTask` factories.

* Section 5 :func:`plane_servo_task` -- hand tip to the image centre on a plane X = const
  (2x2 Jacobian, inverted);
* Section 7 :func:`scalar_task` -- distance along the axis, rotation about it (J = 1);
* Sections 8/10 :func:`stereo_point_task` -- the hand point seen by both cameras (4x3
  Jacobian of eq. 11, pseudo-inverse of eq. 12); :func:`point_task` for k cameras.

The 4-DOF cuboid servo of Section 9 is a ServoTask with a 6x4 ``jacobian`` supplied by
the caller.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

from vservo.errors import ConfigError, ServoError
from vservo.vs.arrays import FloatArray, as_vector
from vservo.vs.broyden import BroydenConfig
from vservo.vs.gains import AdaptiveGain
from vservo.vs.linalg import DEFAULT_MAX_CONDITION, restrict_columns
from vservo.vs.projection import image_center, jacobian, stacked_jacobian
from vservo.vs.task import ServoTask

__all__ = [
    "plane_servo_task",
    "plane_state_to_point",
    "point_task",
    "scalar_task",
    "stereo_point_task",
]


def _frozen_matrix(M: npt.ArrayLike) -> FloatArray:
    arr = np.array(M, dtype=np.float64)
    if arr.shape != (3, 4) or not np.all(np.isfinite(arr)):
        raise ConfigError(f"projection matrix must be a finite 3x4 array, got {arr.shape}")
    arr.flags.writeable = False
    return arr


def plane_state_to_point(plane_x_m: float, state: npt.ArrayLike) -> FloatArray:
    """(3,) point (X_plane, Y, Z) of the plane servo's state (Y, Z) (2,)."""
    yz = as_vector(state)
    if yz.shape != (2,):
        raise ServoError(f"plane servo state must be (Y, Z), got shape {yz.shape}")
    return np.array([plane_x_m, yz[0], yz[1]], dtype=np.float64)


def plane_servo_task(
    M: npt.ArrayLike,
    plane_x_m: float,
    *,
    image_size: tuple[int, int] | None = (640, 480),
    q_star: npt.ArrayLike | None = None,
    s: float = 0.5,
    eta: float = 0.5,
    max_cycles: int = 50,
    name: str = "plane_servo",
    max_condition: float = DEFAULT_MAX_CONDITION,
    adaptive_gain: AdaptiveGain | None = None,
    broyden: BroydenConfig | None = None,
    divergence_ratio: float | None = None,
) -> ServoTask:
    """Section 5: servo the hand tip to the image centre on the plane X = ``plane_x_m``.

    State S_v = (Y, Z) [m]; Q = hand-tip pixel (2,); Q* = ``q_star`` or the centre of
    ``image_size`` (width, height). J = columns Y, Z of eq. (9) at (X_plane, Y, Z): a square
    2x2 matrix, inverted (``J^+ = J^-1``).
    """
    Mx = _frozen_matrix(M)
    x = float(plane_x_m)
    if not math.isfinite(x):
        raise ConfigError(f"plane_x_m must be finite, got {plane_x_m}")
    goal: FloatArray | None
    if q_star is not None:
        goal = as_vector(q_star)
    elif image_size is not None:
        goal = image_center(*image_size)
    else:
        goal = None

    def jac(state: FloatArray) -> FloatArray:
        return restrict_columns(jacobian(Mx, plane_state_to_point(x, state)), (1, 2))

    return ServoTask(
        name=name,
        dim_q=2,
        dim_c=2,
        s=s,
        eta=eta,
        max_cycles=max_cycles,
        jacobian=jac,
        q_star=goal,
        max_condition=max_condition,
        adaptive_gain=adaptive_gain,
        broyden=broyden,
        divergence_ratio=divergence_ratio,
    )


def point_task(
    Ms: Sequence[npt.ArrayLike],
    *,
    q_star: npt.ArrayLike | None = None,
    s: float = 0.5,
    eta: float = 0.5,
    max_cycles: int = 50,
    name: str = "point_servo",
    max_condition: float = DEFAULT_MAX_CONDITION,
    adaptive_gain: AdaptiveGain | None = None,
    broyden: BroydenConfig | None = None,
    divergence_ratio: float | None = None,
) -> ServoTask:
    """Point servo seen by k cameras: S_v = P (3,), Q = (p_1, ..., p_k) (2k,), J = eq. (11).

    Its pseudo-inverse is eq. (12); k = 1 gives a 2x3 J, for which J^T J is singular, so at
    least two cameras are needed for a 3D point.
    """
    mats = [_frozen_matrix(M) for M in Ms]
    if not mats:
        raise ConfigError("point_task needs at least one projection matrix")

    def jac(state: FloatArray) -> FloatArray:
        return stacked_jacobian(mats, state)

    return ServoTask(
        name=name,
        dim_q=2 * len(mats),
        dim_c=3,
        s=s,
        eta=eta,
        max_cycles=max_cycles,
        jacobian=jac,
        q_star=None if q_star is None else as_vector(q_star),
        max_condition=max_condition,
        adaptive_gain=adaptive_gain,
        broyden=broyden,
        divergence_ratio=divergence_ratio,
    )


def stereo_point_task(
    M1: npt.ArrayLike,
    M2: npt.ArrayLike,
    *,
    q_star: npt.ArrayLike | None = None,
    s: float = 0.5,
    eta: float = 0.5,
    max_cycles: int = 50,
    name: str = "stereo_point",
    max_condition: float = DEFAULT_MAX_CONDITION,
    adaptive_gain: AdaptiveGain | None = None,
    broyden: BroydenConfig | None = None,
    divergence_ratio: float | None = None,
) -> ServoTask:
    """Sections 8/10: servo the hand point P (3,) so Q = (p1, p2) reaches Q* = (p1*, p2*).

    J = eq. (11), the 4x3 stack of both cameras' eq. (9); J^+ = eq. (12). Q* usually comes
    with each measurement (the goal detected in both images, eq. 13).
    """
    return point_task(
        [M1, M2],
        q_star=q_star,
        s=s,
        eta=eta,
        max_cycles=max_cycles,
        name=name,
        max_condition=max_condition,
        adaptive_gain=adaptive_gain,
        broyden=broyden,
        divergence_ratio=divergence_ratio,
    )


def scalar_task(
    name: str,
    *,
    s: float = 0.5,
    eta: float = 0.5,
    max_cycles: int = 50,
    jacobian_value: float = 1.0,
    q_star: float | None = None,
    adaptive_gain: AdaptiveGain | None = None,
    broyden: BroydenConfig | None = None,
    divergence_ratio: float | None = None,
) -> ServoTask:
    """Section 7: a scalar servo (finger thickness -> distance along the axis; finger tilt ->
    rotation about it) with the constant Jacobian J = ``jacobian_value`` (paper: 1).

    The paper notes s sets the step size anyway; ``jacobian_value`` only fixes sign and
    units when the caller's C must move opposite to the measured quantity.
    """
    jv = float(jacobian_value)
    if not (math.isfinite(jv) and jv != 0.0):
        raise ConfigError(f"scalar task {name!r}: jacobian_value must be finite and non-zero")
    J = np.array([[jv]])

    def jac(_state: FloatArray) -> FloatArray:
        return J

    return ServoTask(
        name=name,
        dim_q=1,
        dim_c=1,
        s=s,
        eta=eta,
        max_cycles=max_cycles,
        jacobian=jac,
        q_star=None if q_star is None else np.array([float(q_star)]),
        adaptive_gain=adaptive_gain,
        broyden=broyden,
        divergence_ratio=divergence_ratio,
    )
