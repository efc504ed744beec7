"""The hand-tip detector at the image border, the head disturbed as in issue 10 (realistic
cell, standard cameras, rendered in-process, no cell started): fingers cut by the border with
the tip >= 10 px inside are found within 1 px of the true tip; a finger or the tips outside
the image give "not found" with a reason that names the border and its side; a frame without
the hand gives nothing."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import pytest

from tests.unit.features.envelope_shots import ViewCell, ViewShot, error_px
from vservo.lab.detection_views import HeadView

VIEWS = (HeadView(-10.0, 5.0, 3.0), HeadView(20.0, 6.0, 2.0), HeadView(-20.0, 8.0, -6.0))
"""The issue's disturbance (a pan of the other sign, a tilt, a zoom-in), the pan of the
sign Table 3 has with a zoom-in, and one zoomed out to 11 mm."""


@pytest.fixture(scope="module")
def vc() -> Iterator[ViewCell]:
    c = ViewCell("standard")
    yield c
    c.close()


def _shots(
    vc: ViewCell, views: tuple[HeadView, ...], families: list[list[tuple[float, float]]],
    cls: str,
) -> list[ViewShot]:  # fmt: skip
    """Per view and camera, for each family of candidate tip pixels, the first candidate
    whose image shows the hand in the working space as class ``cls`` (the working space
    meets some of a border only); at least one per view."""
    out: list[ViewShot] = []
    for v in views:
        vc.view(v)
        n = len(out)
        for cam in (0, 1):
            for uvs in families:
                s = vc.aim(cam, uvs, cls)
                if s is not None:
                    out.append(s)
        assert len(out) > n, f"{v.label()}: no {cls} shot"
    return out


def test_fingers_cut_by_the_top_border_are_found(vc: ViewCell) -> None:
    """The top border cuts the fingers (the palm and part of the fingers outside), the tip
    12-45 px inside (at 20 mm the fingers are ~70 px long)."""
    fams = [[(a * 639, v) for a in np.linspace(a0, a0 + 0.3, 4)]
            for a0 in (0.1, 0.6) for v in (12.0, 25.0, 45.0)]  # fmt: skip
    shots = _shots(vc, VIEWS[:2], fams, "cut")  # at 11 mm the top is above the space
    assert len(shots) >= 8
    for s in shots:
        e, reason = error_px(s, vc.detector(s.cam))
        assert e is not None and e <= 1.0, (s.truth, e, reason)


def test_finger_cut_lengthwise_is_found(vc: ViewCell) -> None:
    """The left or right border runs along a finger: more than half of its end in view, the
    tip 20-40 px inside."""
    us = [20.0 + 2.0 * k for k in range(10)]
    fams = [[(u, y) for y in (300.0, 200.0) for u in us],
            [(639 - u, y) for y in (200.0, 300.0) for u in us]]  # fmt: skip
    shots = _shots(vc, VIEWS, fams, "cut")
    assert len(shots) >= 6
    for s in shots:
        assert {"left", "right"} & set(s.truth["sides"]), s.truth  # type: ignore[call-overload]
        e, reason = error_px(s, vc.detector(s.cam))
        assert e is not None and e <= 1.0, (s.truth, e, reason)


def test_a_finger_or_the_tips_outside_name_the_border(vc: ViewCell) -> None:
    """One finger (nearly) wholly outside the left or right border, or the tips beyond the
    bottom one: not found, the reason names "border" and that side (in the first of the
    views whose border meets the working space there)."""
    rows, cols = (240.0, 180.0, 300.0, 120.0, 360.0), (320.0, 220.0, 420.0, 120.0, 520.0)
    cases = [
        (0, "left", "finger_out", [(u, y) for y in rows for u in (12.0, 14.0, 16.0)]),
        (1, "right", "finger_out", [(639 - u, y) for y in rows for u in (12.0, 14.0, 16.0)]),
        (0, "bottom", "tip_border", [(x, 479 + v) for x in cols for v in (4.0, 1.0, 8.0)]),
        (1, "left", "tip_border", [(u, y) for y in rows for u in (3.0, -3.0, 6.0)]),
        (0, "right", "tip_border", [(639 - u, y) for y in rows for u in (3.0, -3.0, 6.0)]),
    ]
    looking_up = (HeadView(10.0, -8.0, 5.0), HeadView(-10.0, -8.0, 5.0))  # bottom in the space
    for cam, side, cls, uvs in cases:
        for v in VIEWS + looking_up:
            vc.view(v)
            s = vc.aim(cam, uvs, cls)
            if s is not None:
                break
        assert s is not None, (cam, side, cls)
        e, reason = error_px(s, vc.detector(cam))
        assert e is None, (s.truth, e, reason)
        assert "border" in reason and side in reason, (s.truth, reason)


def test_no_hand_nothing_found(vc: ViewCell) -> None:
    """The arm parked upright, and the hand outside the images of a turned head (the
    fingers out of view per the truth): nothing is found."""
    checked = 0
    centre = np.asarray(vc.cfg.ws_centre_base_m)
    for v in (HeadView(0.0, 0.0, 0.0), HeadView(25.0, 8.0, 5.0), HeadView(-25.0, -8.0, 5.0)):
        vc.view(v)
        for p in (None, centre) if v.pan_deg else (None,):
            for s in vc.shoot(p):
                if s.truth["class"] != "no_hand":
                    continue
                e, reason = error_px(s, vc.detector(s.cam))
                assert e is None, (v.label(), s.truth, reason)
                checked += 1
    assert checked >= 4
