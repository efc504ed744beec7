"""The issue's tolerances for the hand-tip detector, asserted over a list of cases."""

from __future__ import annotations

import numpy as np

from services.features.handtip import HandTipDetector
from tests.unit.features import conditions as C

MEDIAN_PX = 0.2
MAX_PX = 1.0
DETECTED = 0.99
"""Fraction of the cases with a visible tip that must be found."""


def check(cases: list[C.Case], det: HandTipDetector | None = None) -> tuple[float, float]:
    """Assert the issue's tolerances over ``cases``; (median, max) error in px."""
    det = det or HandTipDetector()
    errs, missed, false = [], [], []
    for i, c in enumerate(cases):
        r = det.detect(c.img)
        if c.tip_px is None:
            if r.found:
                false.append((i, r.reason))
            else:
                assert c.why_not in r.reason, (i, r.reason)
            continue
        if not r.found:
            missed.append((i, r.reason))
            continue
        assert 0.0 < r.confidence < 1.0
        errs.append(float(np.hypot(r.x_px - c.tip_px[0], r.y_px - c.tip_px[1])))
    assert not false, f"found where the tip is not visible: {false}"
    should = sum(c.tip_px is not None for c in cases)
    assert len(errs) >= DETECTED * should, f"missed {len(missed)} of {should}: {missed[:3]}"
    if not errs:
        return float("nan"), float("nan")
    e = np.array(errs)
    assert np.median(e) <= MEDIAN_PX and e.max() <= MAX_PX, (np.median(e), e.max(), np.argmax(e))
    return float(np.median(e)), float(e.max())
