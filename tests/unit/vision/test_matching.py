"""The nearest hole for a peg, its margin and the refusal, on masks of the cell's shapes."""

from __future__ import annotations

import math

import numpy as np
import pytest

from vservo.errors import VservoError
from vservo.vision import (
    SIZE_WEIGHT,
    NoMatchError,
    VisionError,
    ar_descriptor,
    hu_distance,
    hu_features,
    nearest_hole,
    render_mask,
    sized_features,
)
from vservo.vision.errors import VisionError as VisionErrorRoot
from vservo.vision.matching import choose_hole

HOLES = {  # the board's holes as outlines of the shape set, at a stereo view's ~1.1 mm/px
    "hole_circle_large": ("circle", 45.0 / 1.1),
    "hole_circle_small": ("circle", 37.0 / 1.1),
    "hole_square": ("square", 38.0 * 2 / math.sqrt(math.pi) / 1.1),
    "hole_rectangle": ("hole_rectangle", 2 * math.sqrt(33 * 48 / math.pi) / 1.1),
    "hole_triangle": ("triangle", 2 * math.sqrt(50.0**2 * math.sqrt(3) / 4 / math.pi) / 1.1),
}


@pytest.fixture(scope="module")
def holes() -> dict:
    return {
        name: ar_descriptor(render_mask(shape, d, 0.3)[0]) for name, (shape, d) in HOLES.items()
    }


@pytest.mark.parametrize(
    ("peg", "hole"),
    [("square", "hole_square"), ("peg_cuboid_flat", "hole_rectangle"),
     ("triangle", "hole_triangle")],
)  # fmt: skip
def test_pegs_find_their_holes(holes: dict, peg: str, hole: str) -> None:
    """The peg seen large in the inspection view (120 px), turned, against the holes seen
    small (33-50 px): the right hole, the others farther by a clear margin."""
    p = ar_descriptor(render_mask(peg, 120.0, 1.1, (0.3, 0.2))[0])
    m = nearest_hole(p, holes, min_margin=0.02)
    assert m.hole == hole
    assert m.candidates[0].name == hole
    assert m.candidates[1].name == m.runner_up
    assert m.margin == pytest.approx(m.runner_up_distance - m.distance)
    assert m.relative_margin == pytest.approx(m.margin / m.runner_up_distance)
    assert 0.0 < m.relative_margin <= 1.0
    assert [c.distance for c in m.candidates] == sorted(c.distance for c in m.candidates)


def test_two_circles_differ_in_size_only(holes: dict) -> None:
    """Scale-free, a cylinder cannot choose between the two circles: refused, naming both
    (their descriptors differ by the pixel noise of 34-41 px circles, ~0.05; the nearest
    other hole is 1.4 away, so a margin of 0.15 is asked). With the metric size (the image
    scale known) it chooses the nearer size."""
    peg = ar_descriptor(render_mask("circle", 160.0)[0])
    with pytest.raises(NoMatchError) as e:
        nearest_hole(peg, holes, min_margin=0.15)
    err = e.value
    assert {err.nearest, err.runner_up} == {"hole_circle_large", "hole_circle_small"}
    assert err.margin < 0.15
    assert "hole_circle_large" in str(err) and "hole_circle_small" in str(err)
    assert isinstance(err, VservoError) and isinstance(err, VisionErrorRoot)
    sized = {n: sized_features(h, 1.1e-3) for n, h in holes.items()}  # holes at 1.1 mm/px
    # a 30 mm cylinder seen at 0.1875 mm/px (160 px): the 37 mm hole is nearer in size
    m = nearest_hole(sized_features(peg, 0.1875e-3), sized, min_margin=0.03)
    assert (m.hole, m.runner_up) == ("hole_circle_small", "hole_circle_large")
    # a 44 mm cylinder (0.275 mm/px): the 45 mm hole
    m = nearest_hole(sized_features(peg, 0.275e-3), sized, min_margin=0.03)
    assert (m.hole, m.runner_up) == ("hole_circle_large", "hole_circle_small")
    assert m.distance < 0.1
    assert m.margin > SIZE_WEIGHT * math.log10(45.0 / 37.0) / 2


def test_relative_margin_refusal(holes: dict) -> None:
    peg = ar_descriptor(render_mask("square", 90.0, 0.2)[0])
    ok = nearest_hole(peg, holes)
    with pytest.raises(NoMatchError, match="relative margin"):
        nearest_hole(peg, holes, min_relative_margin=min(1.0, ok.relative_margin + 1e-6))
    with pytest.raises(NoMatchError, match="margin of at least"):
        nearest_hole(peg, holes, min_margin=ok.margin + 1e-6)


def test_hu_vectors_go_through_the_same_matching() -> None:
    """Plain feature vectors (the Hu peer) are matched the same way: the candidates'
    distances are the masks' hu_distance (whether Hu picks the right hole is the confusion's
    business: ``python -m vservo.vision.confusion``)."""
    masks = {n: render_mask(s, d, 0.3)[0] for n, (s, d) in HOLES.items()}
    peg = render_mask("hole_rectangle", 120.0, 1.0)[0]
    m = nearest_hole(hu_features(peg), {n: hu_features(v) for n, v in masks.items()})
    assert {c.name for c in m.candidates} == set(HOLES)
    for c in m.candidates:
        assert c.distance == pytest.approx(hu_distance(peg, masks[c.name]))


def test_bad_calls_are_refused(holes: dict) -> None:
    peg = ar_descriptor(render_mask("square", 90.0)[0])
    with pytest.raises(VisionError, match="at least two holes"):
        nearest_hole(peg, {"hole_square": holes["hole_square"]})
    with pytest.raises(VisionError, match="same method"):
        nearest_hole(peg, {"a": holes["hole_square"], "b": np.zeros(3)})
    with pytest.raises(VisionError, match="not finite"):
        nearest_hole(np.full(5, np.nan), holes)
    with pytest.raises(VisionError, match="m per px"):
        sized_features(peg, 0.0)


def _hole(index: int, name: str, radius_m: float) -> dict:
    shape = ar_descriptor(render_mask(name, 80.0, angle_rad=0.3 * index)[0])
    return {"index": index, "features": shape.features.tolist(), "mean_radius_m": radius_m,
            "centre_plate_m": [0.01 * index, 0.0]}


def test_choose_hole_leaves_out_holes_too_small_and_splits_sizes() -> None:
    holes = [_hole(0, "circle", 0.0225), _hole(1, "circle", 0.0185), _hole(2, "square", 0.021),
             _hole(3, "triangle", 0.02), _hole(4, "cross", 0.02)]
    big = ar_descriptor(render_mask("circle", 60.0, angle_rad=1.0)[0]).features
    # The large peg (r 20 mm) is nearer in log size to the small hole (18.5) than to the
    # large one (22.5): only "it must fit" sends it to the large one.
    m = choose_hole(big, 0.020, holes, min_margin=0.01)
    assert m["hole"] == 0 and 1 in m["too_small"], m
    m = choose_hole(big, 0.015, holes, min_margin=0.01)
    assert m["hole"] == 1 and m["runner_up"] == 0 and m["margin"] > 0.05, m
    sq = ar_descriptor(render_mask("square", 55.0, angle_rad=0.7)[0]).features
    assert choose_hole(sq, 0.017, holes, min_margin=0.05)["hole"] == 2
    with pytest.raises(NoMatchError):
        choose_hole(big, 0.015, holes, min_margin=5.0)
    sole = choose_hole(big, 0.0224, holes[:2], min_margin=0.05)  # only the large one fits
    assert sole["hole"] == 0 and sole["margin"] is None, sole
    with pytest.raises(VisionError, match="larger than the peg"):
        choose_hole(big, 0.023, holes[:2], min_margin=0.0)


def test_a_peg_must_fit_the_hole_by_its_extents() -> None:
    """The block (64 x 36 mm) is rounder on average than the rectangle hole (48 x 33 mm)
    is large, but it does not go in: refused, not matched to the rectangle."""
    rect = ar_descriptor(render_mask("hole_rectangle", 80.0)[0])
    holes = [
        {"index": 0, "features": rect.features.tolist(), "mean_radius_m": 0.0229,
         "extent_m": [0.048, 0.033], "centre_plate_m": [0.0, 0.0]},
        {"index": 1, "features": ar_descriptor(render_mask("circle", 80.0)[0]).features.tolist(),
         "mean_radius_m": 0.0225, "extent_m": [0.045, 0.045], "centre_plate_m": [0.0, 0.1]},
        {"index": 2, "features": ar_descriptor(render_mask("triangle", 80.0)[0]).features.tolist(),
         "mean_radius_m": 0.0235, "extent_m": [0.060, 0.052], "centre_plate_m": [0.0, 0.2]},
    ]  # fmt: skip
    block = ar_descriptor(render_mask("block", 70.0, angle_rad=0.4)[0]).features
    with pytest.raises(VisionError, match=r"extents 64\.0 x 36\.0 mm"):
        choose_hole(block, 0.021, holes, min_margin=0.0, peg_extent_m=[0.036, 0.064])
    flat = ar_descriptor(render_mask("peg_cuboid_flat", 60.0, angle_rad=0.4)[0]).features
    m = choose_hole(flat, 0.018, holes, min_margin=0.05, peg_extent_m=[0.040, 0.025])
    assert m["hole"] == 0 and m["too_small"] == [], m


def test_a_sole_hole_that_fits_is_taken_only_when_near() -> None:
    """The prism fits only the triangle hole: taken (no runner-up, no margin); the hexagon
    fits only it too, but is far from it: refused."""
    from vservo.vision.ar_shape import smoothed_mask

    def d(name: str, px: float, a: float = 0.0) -> list[float]:
        return ar_descriptor(smoothed_mask(render_mask(name, px, angle_rad=a)[0], 3.0)).features.tolist()

    holes = [
        {"index": 4, "features": d("triangle", 90.0), "mean_radius_m": 0.0235,
         "extent_m": [0.060, 0.052], "centre_plate_m": [0.038, -0.08]},
        {"index": 0, "features": d("circle", 90.0), "mean_radius_m": 0.0225,
         "extent_m": [0.045, 0.045], "centre_plate_m": [-0.04, -0.1]},
    ]  # fmt: skip
    m = choose_hole(d("triangle", 70.0, 0.5), 0.0195, holes, 0.05, peg_extent_m=[0.050, 0.043])
    assert m["hole"] == 4 and m["margin"] is None and m["too_small"] == [0], m
    with pytest.raises(VisionError, match="the only hole the peg fits"):
        choose_hole(d("hexagon", 80.0, 0.3), 0.022, holes, 0.05, peg_extent_m=[0.054, 0.047])
