"""The light-spot detector on rendered spots (the arm parked): with and without a spot-off
reference, against highlights, a textured background, a lower light level."""

from __future__ import annotations

import numpy as np
import pytest

from services.features.spot import SpotParams, detect_light_spot
from services.features.types import PointResult
from tests.unit.features import perturb as P
from tests.unit.features import spot_conditions as S
from tests.unit.features.rendered import Shot

Pairs = list[tuple[Shot, Shot]]


def _err(r: PointResult, at: Shot | np.ndarray | None) -> float:
    p = at.spot_px if isinstance(at, Shot) else at
    assert p is not None
    return float(np.hypot(r.x_px - p[0], r.y_px - p[1]))


@pytest.mark.parametrize("with_reference", [False, True])
def test_spot_found_where_projected(spot_pairs: Pairs, with_reference: bool) -> None:
    for on, off in spot_pairs:
        r = detect_light_spot(on.img, off.img if with_reference else None)
        assert r.found, r.reason
        assert _err(r, on) < (0.03 if with_reference else 0.06), (r, on.spot_px)
        assert 0.4 < r.confidence < 0.95, r  # never 1.0 by construction


def test_spot_at_half_light(spot_pairs: Pairs) -> None:
    for on, off in spot_pairs:
        for ref in (None, P.gain(off.img, 0.5)):
            r = detect_light_spot(P.gain(on.img, 0.5), ref)
            assert r.found and _err(r, on) < 0.12, r


def test_a_highlight_like_the_spot_makes_it_ambiguous_without_a_reference(
    spot_pairs: Pairs,
) -> None:
    for (on, _), c in zip(spot_pairs, S.highlight(spot_pairs, like_the_spot=True), strict=True):
        alone = detect_light_spot(on.img)
        r = detect_light_spot(c.img)
        assert not r.found and "ambiguous" in r.reason and "reference" in r.reason, r
        assert r.confidence < SpotParams().min_confidence < alone.confidence
        r = detect_light_spot(c.img, c.reference)  # the highlight is in both frames
        assert r.found and _err(r, on) < 0.03, r


def test_a_streak_highlight_loses_on_shape(spot_pairs: Pairs) -> None:
    for c in S.highlight(spot_pairs, like_the_spot=False):
        r = detect_light_spot(c.img)
        assert r.found and _err(r, c.spot_px) < 0.12 and "rival" not in r.reason, r


def test_textured_background(spot_pairs: Pairs) -> None:
    rng = np.random.default_rng(5)
    for c in S.scene_perturbed(spot_pairs, lambda im, i: P.texture(im, rng)):
        r = detect_light_spot(c.img, c.reference)
        assert r.found and _err(r, c.spot_px) < 0.03, r
        r = detect_light_spot(c.img)  # may be ambiguous on texture, but never wrong
        assert not r.found or _err(r, c.spot_px) < 0.3, r


def test_spot_between_the_finger_tips(spot_pairs: Pairs, grid_shots: list[Shot]) -> None:
    """The end of a servo: the goal a few px above the hand tip, between the fingers (and,
    at one place, on the edge of the arm's silhouette behind them: without a reference the
    background under the spot's rim is not known there, 0.12 px measured)."""
    for c in S.between_the_fingers(spot_pairs, grid_shots[::6]):
        for ref in (None, c.reference):
            r = detect_light_spot(c.img, ref)
            assert r.found and _err(r, c.spot_px) < (0.2 if ref is None else 0.03), r


def test_no_spot_no_goal(spot_pairs: Pairs) -> None:
    _, off = spot_pairs[0]
    for img, ref in ((off.img, None), (off.img, off.img), (np.full((48, 64), 200, np.uint8), None)):
        r = detect_light_spot(img, ref)
        assert not r.found and r.confidence < 0.4, r


def test_refuses_bad_input() -> None:
    assert "uint8" in detect_light_spot(np.zeros((4, 4), np.float32)).reason
    r = detect_light_spot(np.zeros((4, 4), np.uint8), np.zeros((5, 4), np.uint8))
    assert not r.found and "does not match" in r.reason


def test_realistic_cell(realistic_spot_pairs: Pairs) -> None:
    """Textured table, shadows, highlights, sensor noise, lens distortion (the truth
    distorted alike): found, with or without a reference (measured: <= 0.18 px without,
    <= 0.06 px with, confidence >= 0.5)."""
    for on, off in realistic_spot_pairs:
        for ref, tol in ((None, 0.25), (off.img, 0.08)):
            r = detect_light_spot(on.img, ref)
            assert r.found and _err(r, on) < tol, r


def test_a_spot_the_reference_shows_hidden_by_a_finger_is_found_once_uncovered(
    spot_pairs: Pairs,
) -> None:
    """The reference taken with a finger in front of the spot (issue 10: the arm hid the
    goal at a trial's start, then stepped out of its way): the difference merges the spot
    with the uncovered strip; the spot is still found, where it is, and a highlight that
    both frames show still is not."""
    for on, off in spot_pairs:
        assert on.spot_px is not None
        x, y = (int(v) for v in on.spot_px)
        ref = off.img.copy()
        ref[y - 60 : y + 5, x - 9 : x + 5] = 25  # a dark finger over the spot's place
        plain = detect_light_spot(on.img, None)
        r = detect_light_spot(on.img, ref)
        assert r.found and "brighter than in the spot-off reference" in r.reason, r
        assert _err(r, on) < 0.06 and r.x_px == plain.x_px, r
        # The same picture with the spot in the reference too (a highlight): refused.
        assert not detect_light_spot(on.img, np.maximum(ref, on.img)).found
