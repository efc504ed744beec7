"""The paper's transition and control functions (Section 3) and how to spot oversteering.

* eq. (1)  :func:`transition_add` -- the default ``f_ts``: ``S_v(t+1) = S_v(t) + C(t)``;
* eq. (10) :func:`control_law` -- ``C = s J^+ (Q* - Q)`` while ``||Q* - Q|| > eta``;
* Table 2  :func:`overshoot_detected` -- the image error reversed between two cycles.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
import numpy.typing as npt

from vservo.errors import ServoError
from vservo.vs.arrays import FloatArray
from vservo.vs.records import CycleRecord

__all__ = [
    "ControlFn",
    "TransitionFn",
    "control_law",
    "overshoot_detected",
    "transition_add",
]


#: f_ts of eq. (1): (S_v (n,), C (n,)) -> S_v (n,).
TransitionFn = Callable[[FloatArray, FloatArray], FloatArray]

#: f_ct of eq. (2): (S_v, Q (m,), Q* (m,)) -> C (n,).
ControlFn = Callable[[FloatArray, FloatArray, FloatArray], FloatArray]


def transition_add(state: FloatArray, control: FloatArray) -> FloatArray:
    """Default ``f_ts`` of eq. (1): ``S_v(t+1) = S_v(t) + C(t)``; both (n,)."""
    return np.asarray(state + control, dtype=np.float64)


def control_law(
    J_pinv: npt.ArrayLike,
    q: npt.ArrayLike,
    q_star: npt.ArrayLike,
    s: float,
    eta: float,
) -> FloatArray:
    """Eq. (10): ``C = s J^+ (Q* - Q)`` while ``||Q* - Q|| > eta``, else the zero vector.

    Args:
        J_pinv: (n, m) pseudo-inverse Jacobian at the current state.
        q: (m,) current measurement Q(t).
        q_star: (m,) desired measurement Q*.
        s: servoing factor (step size); 0 < s < 2 converges for an exact Jacobian.
        eta: threshold on the Euclidean image error, in the units of Q.

    Returns:
        (n,) control vector C(t).
    """
    Jp = np.asarray(J_pinv, dtype=np.float64)
    qv = np.asarray(q, dtype=np.float64).reshape(-1)
    qs = np.asarray(q_star, dtype=np.float64).reshape(-1)
    if qv.shape != qs.shape:
        raise ServoError(f"Q has shape {qv.shape} but Q* has {qs.shape}")
    if Jp.ndim != 2 or Jp.shape[1] != qv.size:
        raise ServoError(f"J^+ has shape {Jp.shape}; expected (n, {qv.size}) to act on Q")
    e = qs - qv
    if not float(np.linalg.norm(e)) > eta:
        return np.zeros(Jp.shape[0])
    return np.asarray(s * (Jp @ e), dtype=np.float64)


def overshoot_detected(cycles: Sequence[CycleRecord], *, min_error: float = 0.0) -> bool:
    """True if the image error ``Q* - Q`` reversed direction between consecutive cycles.

    That is the controller's oversteering of Table 2: the hand passed the goal, so the
    error vector's dot product with the previous one is negative. Pairs where either error
    norm is <= ``min_error`` are ignored, since near the goal noise flips the sign freely.
    """
    prev: FloatArray | None = None
    for c in cycles:
        e = c.q_star - c.q
        if c.error_norm <= min_error:
            prev = None
            continue
        if prev is not None and e.shape == prev.shape and float(e @ prev) < 0.0:
            return True
        prev = e
    return False
