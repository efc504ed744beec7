"""Finger-tip templates acquired over the bus at set-up (issue 9): taken from a frame after
the hand came to rest, used from then on; refused with the reason when the hand is out of
view, and then nothing changes."""

from __future__ import annotations

import math

import pytest

from tests.conftest import CellHandle, assert_tip_found
from vservo.cell import WORKING_SPACE

pytestmark = pytest.mark.integration

MIN_CONFIDENCE = 0.6
"""The detector's own bar for a template (HandTipParams.min_acquire_confidence)."""


def _tip_at_centre(cell: CellHandle, not_before_ns: int) -> list[float]:
    """Measure after ``not_before_ns``: the tip found within 1 px of the truth in both
    images, with the acquired template; the two confidences."""
    f = cell.client.measure(not_before_ns=not_before_ns)
    assert f.capture_ns >= not_before_ns
    assert_tip_found(f, cell.truth.at(f.capture_ns))
    tips = [f.get("hand_tip", cam) for cam in (0, 1)]
    for cam, p in enumerate(tips):
        assert p is not None and "acquired template" in p.reason, (cam, p)
    return [p.confidence for p in tips if p is not None]


def test_templates_acquired_at_rest_and_refused_out_of_view(cell: CellHandle) -> None:
    done = cell.client.move_to(WORKING_SPACE.centre_base_m).done_ns
    got = cell.client.acquire_templates(not_before_ns=done)
    assert got.ok, got.message
    assert got.header.stamp_ns >= done, "templates taken from a frame before the hand was at rest"
    assert len(got.confidence) == 2 and min(got.confidence) >= MIN_CONFIDENCE, got.confidence
    print(f"acquired: {got.message}; saved to {got.saved_path or '(memory only)'}")
    before = _tip_at_centre(cell, done)
    print(f"measured with them: confidence {before[0]:.3f} / {before[1]:.3f}")

    # The head turned away: the hand is in neither image; refused with the reason.
    pan0 = cell.client.head_state().pan_rad
    try:
        away = cell.client.head(pan_rad=pan0 + math.radians(25.0)).done_ns
        refused = cell.client.acquire_templates(not_before_ns=away)
        assert not refused.ok and "camera 0" in refused.message, refused
        assert refused.saved_path == ""
        print(f"out of view: {refused.message[:200]}")
    finally:
        back = cell.client.head(pan_rad=pan0).done_ns

    # The templates did not change: back at the centre, the same measurement as before.
    after = _tip_at_centre(cell, back)
    print(f"after the refusal: confidence {after[0]:.3f} / {after[1]:.3f}")
    assert after == pytest.approx(before, abs=0.03)
