"""The image points a servo task needs from a :class:`Features` reply, or a clear failure.

A servo cannot go on without its measurement: a hand tip or light spot not found (or a hand
tip below the confidence limit) raises :class:`ServoError` with the detector's reason.
"""

from __future__ import annotations

import numpy as np

from protocol.messages import FINGER_END_KINDS, Features
from vservo.errors import ServoError

__all__ = ["spot_px", "stereo_spot_px", "stereo_tip_px", "tip_px"]


def tip_px(f: Features, cam: int, min_conf: float) -> np.ndarray:
    """(2,) the hand tip in camera ``cam``'s image, px."""
    p = f.get("hand_tip", cam)
    if p is None or not p.found:
        raise ServoError(f"hand tip not found in camera {cam}: {p.reason if p else 'no result'}")
    if p.confidence < min_conf:
        raise ServoError(
            f"hand tip in camera {cam} has confidence {p.confidence:.2f} < {min_conf:.2f}"
        )
    return np.array([p.x_px, p.y_px])


def finger_ends_px(f: Features, cam: int) -> np.ndarray | None:
    """(2, 2) the finger ends [[xa, ya], [xb, yb]] in camera ``cam``'s image, px (the
    features service sends them with a hand tip found), or None when not sent."""
    ends = [f.get(kind, cam) for kind in FINGER_END_KINDS]
    if any(p is None or not p.found for p in ends):
        return None
    return np.array([[p.x_px, p.y_px] for p in ends if p is not None])


def spot_px(f: Features, cam: int) -> np.ndarray:
    """(2,) the light spot in camera ``cam``'s image, px."""
    p = f.get("light_spot", cam)
    if p is None or not p.found:
        raise ServoError(f"light spot not found in camera {cam}: {p.reason if p else 'no result'}")
    return np.array([p.x_px, p.y_px])


def stereo_tip_px(f: Features, min_conf: float) -> np.ndarray:
    """(4,) Q: the hand tip in the left, then the right image."""
    return np.concatenate([tip_px(f, 0, min_conf), tip_px(f, 1, min_conf)])


def stereo_spot_px(f: Features) -> np.ndarray:
    """(4,) the light spot in the left, then the right image."""
    return np.concatenate([spot_px(f, 0), spot_px(f, 1)])
