"""The peer measures (Hu moments, matchShapes) and the confusion of all three methods."""

from __future__ import annotations

import numpy as np
import pytest

from vservo.vision import (
    SHAPES,
    ShapeError,
    hu_distance,
    hu_features,
    match_shapes_distance,
    render_mask,
)
from vservo.vision.confusion import METHODS, confusion, format_confusion, main


def test_hu_features_are_invariant_and_see_mirrors() -> None:
    a = render_mask("ell", 120.0, 0.0)[0]
    b = render_mask("ell", 80.0, 1.3, (0.3, 0.1))[0]
    ha, hb = hu_features(a), hu_features(b)
    assert ha.shape == (7,)
    np.testing.assert_allclose(ha[:4], hb[:4], atol=0.05)  # log10 units
    mirrored = hu_features(a[:, ::-1])
    np.testing.assert_allclose(mirrored[:6], ha[:6], atol=1e-6)
    assert np.sign(mirrored[6]) == -np.sign(ha[6])  # the skew invariant
    assert hu_distance(a, a) == 0.0


def test_match_shapes_on_masks() -> None:
    sq = render_mask("square", 100.0)[0]
    assert match_shapes_distance(sq, sq) == 0.0
    same = match_shapes_distance(sq, render_mask("square", 70.0, 0.5)[0])
    other = match_shapes_distance(sq, render_mask("triangle", 100.0)[0])
    assert same < 0.1 * other


def test_empty_masks_are_refused() -> None:
    with pytest.raises(ShapeError, match="empty"):
        hu_features(np.zeros((9, 9), np.uint8))
    with pytest.raises(ShapeError, match="empty"):
        match_shapes_distance(np.zeros((9, 9), np.uint8), render_mask("square", 20.0)[0])


def test_confusion_over_the_synthetic_set() -> None:
    """The AR descriptor classifies every query of the set; its table and the peers' are
    printed (``-s``; the full run: ``python -m vservo.vision.confusion``)."""
    res = confusion(trials=8, seed=11)
    assert tuple(res) == METHODS
    for c in res.values():
        assert c.counts.shape == (len(SHAPES), len(SHAPES))
        assert c.counts.sum() == 8 * len(SHAPES)
        assert (c.counts.sum(axis=1) == 8).all()
        print("\n" + format_confusion(c))
    ar = res["ar"]
    assert ar.accuracy == 1.0
    assert (ar.worst_relative_margin > 0.0).all()
    assert ar.accuracy >= max(c.accuracy for c in res.values())


def test_confusion_entry_point(capsys: pytest.CaptureFixture[str]) -> None:
    main(["--trials", "1", "--seed", "3"])
    out = capsys.readouterr().out
    for m in METHODS:
        assert f"{m}: accuracy" in out
