"""The image points a servo task needs from a :class:`Features` reply, or a clear failure.

A servo cannot go on without its measurement: a hand tip or light spot not found (or a hand
tip below the confidence limit) raises :class:`ServoError` with the detector's reason.
"""

from __future__ import annotations

import numpy as np

from protocol.messages import Features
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
