"""The AR boundary descriptor (Dubois and Glanz): invariance and discrimination.

The discrimination test: a mask of any shape of the set, moved, rotated by any angle, scaled
and re-sampled on the pixel grid, stays nearer to its own reference descriptor than to any
other shape's, over many seeds and over hypothesis' examples.
"""

from __future__ import annotations

import functools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from vservo.vision import (
    SHAPES,
    ArParams,
    ShapeError,
    ar_descriptor,
    ar_descriptor_of_contour,
    ar_descriptor_of_radii,
    ar_distance,
    radius_sequence,
    render_mask,
)
from vservo.vision.shapes import equivalent_diameter

NAMES = tuple(SHAPES)
MIN_DIAMETER_PX = 44.0
"""Below 44 px the cell's two rectangles (aspect 1.45 and 1.6) can swap at grid-aligned
poses; every other shape holds from 30 px (``test_small_masks``)."""
SMALL_DIAMETER_PX = 30.0
CLOSE_PAIR = ("hole_rectangle", "peg_cuboid_flat")
MAX_DIAMETER_PX = 200.0


@functools.cache
def reference_features() -> np.ndarray:
    """(S, p + 2) every shape's descriptor at 100 px, angle 0, centred."""
    return np.stack([ar_descriptor(render_mask(n, 100.0)[0]).features for n in NAMES])


@pytest.fixture(scope="module")
def references() -> np.ndarray:
    return reference_features()


def query(name: str, rng: np.random.Generator, min_diameter_px: float = MIN_DIAMETER_PX,
          max_diameter_px: float = MAX_DIAMETER_PX) -> np.ndarray:  # fmt: skip
    """``name`` at a random size, angle, sub-pixel offset, placed anywhere in a larger image."""
    d = float(rng.uniform(min_diameter_px, max_diameter_px))
    m, _ = render_mask(name, d, float(rng.uniform(-np.pi, np.pi)),
                       tuple(rng.uniform(-0.5, 0.5, 2)))  # fmt: skip
    canvas = np.zeros((m.shape[0] + 300, m.shape[1] + 300), np.uint8)
    y, x = (int(v) for v in rng.integers(0, 300, 2))
    canvas[y : y + m.shape[0], x : x + m.shape[1]] = m
    return canvas


def own_and_other(features: np.ndarray, refs: np.ndarray, i: int) -> tuple[float, float]:
    d = np.linalg.norm(refs - features, axis=1)
    return float(d[i]), float(np.delete(d, i).min())


def test_transformed_masks_stay_nearest_themselves(references: np.ndarray) -> None:
    rng = np.random.default_rng(2024)
    worst: dict[str, float] = {}
    for i, name in enumerate(NAMES):
        for _ in range(25):
            own, other = own_and_other(ar_descriptor(query(name, rng)).features, references, i)
            assert own < other, (name, own, other)
            worst[name] = min(worst.get(name, 1.0), (other - own) / other)
    print("\nworst relative margin per shape: " +
          ", ".join(f"{k} {v:.2f}" for k, v in worst.items()))  # fmt: skip


def test_small_masks(references: np.ndarray) -> None:
    """30..44 px: every shape but the close pair stays nearest itself, at random and at
    grid-aligned poses."""
    rng = np.random.default_rng(7)
    for i, name in enumerate(NAMES):
        if name in CLOSE_PAIR:
            continue
        masks = [query(name, rng, SMALL_DIAMETER_PX, MIN_DIAMETER_PX) for _ in range(15)]
        masks += [render_mask(name, d, a)[0] for d in (30.0, 36.0, 42.0)
                  for a in (0.0, math.pi / 4)]  # fmt: skip
        for m in masks:
            own, other = own_and_other(ar_descriptor(m).features, references, i)
            assert own < other, (name, own, other)


@settings(max_examples=100, deadline=None)
@given(
    i=st.integers(0, len(NAMES) - 1),
    diameter=st.floats(MIN_DIAMETER_PX, MAX_DIAMETER_PX),
    angle=st.floats(-math.pi, math.pi),
    dx=st.floats(-0.5, 0.5),
    dy=st.floats(-0.5, 0.5),
)
def test_any_pose_stays_nearest_itself(i: int, diameter: float, angle: float, dx: float,
                                       dy: float) -> None:  # fmt: skip
    refs = reference_features()
    own, other = own_and_other(ar_descriptor(render_mask(NAMES[i], diameter, angle, (dx, dy))[0])
                               .features, refs, i)  # fmt: skip
    assert own < other, (NAMES[i], diameter, angle, own, other)


def test_integer_translation_changes_nothing() -> None:
    m = render_mask("ell", 80.0, 0.7)[0]
    big = np.zeros((400, 500), np.uint8)
    big[123 : 123 + m.shape[0], 301 : 301 + m.shape[1]] = m
    np.testing.assert_allclose(ar_descriptor(big).features, ar_descriptor(m).features, atol=1e-9)


def dense_outline(name: str, n_points: int, scale: float = 50.0) -> np.ndarray:
    """The outline (n_points, 2) at equal arc length (a boundary already resampled)."""
    p = SHAPES[name] * scale
    z = np.append(p[:, 0] + 1j * p[:, 1], p[0, 0] + 1j * p[0, 1])
    s = np.concatenate([[0.0], np.cumsum(np.abs(np.diff(z)))])
    t = np.arange(n_points) * s[-1] / n_points
    return np.column_stack([np.interp(t, s, z.real), np.interp(t, s, z.imag)]) + 200.0


@pytest.mark.parametrize("name", ["square", "triangle", "ell", "hole_rectangle"])
def test_starting_point_and_direction(name: str) -> None:
    """Exact for a radius sequence shifted cyclically or reversed; within 1 % of the nearest
    other shape's distance for a boundary started anywhere (measured <= 0.1 %)."""
    c = dense_outline(name, 8 * ArParams().n_samples)
    centre = np.array([200.0, 200.0])
    ref = ar_descriptor_of_contour(c, centre)
    r = ref.radii * ref.mean_radius_px
    for k in (1, 7, 33):
        np.testing.assert_allclose(ar_descriptor_of_radii(np.roll(r, k), centre).features,
                                   ref.features, atol=1e-12)  # fmt: skip
    np.testing.assert_allclose(ar_descriptor_of_radii(r[::-1], centre).features, ref.features,
                               atol=1e-12)  # fmt: skip
    refs = reference_features()
    other = float(np.delete(np.linalg.norm(refs - ref.features, axis=1), NAMES.index(name)).min())
    for k in range(1, 8 * ArParams().n_samples, 13):
        d = ar_distance(ar_descriptor_of_contour(np.roll(c, k, axis=0), centre), ref)
        assert d < 0.01 * other, (k, d, other)
    reverse = ar_descriptor_of_contour(c[::-1], centre)
    assert ar_distance(reverse, ref) < 0.01 * other


def test_scale_is_divided_out(references: np.ndarray) -> None:
    """Each shape at 44 and at 200 px: the two nearer to each other than 0.4 of the nearest
    other shape's distance (measured <= 0.32: the hexagon, whose radius varies by only 4 %,
    so that the boundary's pixel noise weighs in at 44 px)."""
    for i, name in enumerate(NAMES):
        a = ar_descriptor(render_mask(name, 44.0, 0.4)[0])
        b = ar_descriptor(render_mask(name, 200.0, 0.4)[0])
        assert b.mean_radius_px / a.mean_radius_px == pytest.approx(200.0 / 44.0, rel=0.01)
        other = float(np.delete(np.linalg.norm(references - b.features, axis=1), i).min())
        assert ar_distance(a, b) < 0.4 * other, (name, ar_distance(a, b), other)


def test_square_radii_by_arc_length() -> None:
    """Along the side of a square of half-side 1 at arc length t from its middle, r =
    sqrt(1 + t^2) (sampled by angle it would be 1 / cos(phi)): the unsmoothed sequence of a
    dense outline follows it, and the spread std(r) / mean(r) = 0.1099 (mean
    (sqrt 2 + asinh 1) / 2, E[r^2] = 4/3; by angle 0.1048). The default smoothing rounds
    the corners by a tenth of that."""
    raw = ArParams(smoothing=0.0)
    half = 60.0
    c = dense_outline("square", 8 * raw.n_samples, scale=2 * half)
    # start in the middle of a side: the outline's first vertex is a corner (-1, -1)
    c = np.roll(c, -len(c) // 8, axis=0)
    r = radius_sequence(c, np.array([200.0, 200.0]), raw) / half
    t = (np.arange(len(r)) % (len(r) // 4)) / (len(r) // 8)
    t = np.where(t > 1.0, t - 2.0, t)
    np.testing.assert_allclose(r, np.sqrt(1.0 + t * t), atol=1e-6)
    mean = (math.sqrt(2.0) + math.asinh(1.0)) / 2.0
    expected = math.sqrt(4.0 / 3.0 - mean**2) / mean
    assert ar_descriptor_of_radii(r * half, np.zeros(2), raw).radius_spread == pytest.approx(
        expected, rel=0.01
    )
    s = ar_descriptor(render_mask("square", 150.0, 0.3)[0])
    assert s.radius_spread == pytest.approx(expected, rel=0.12)
    assert s.radii.mean() == pytest.approx(1.0)
    assert s.radii.shape == (ArParams().n_samples * ArParams().oversample,)


def test_circle_has_nothing_to_predict() -> None:
    for d in (32.0, 100.0):
        s = ar_descriptor(render_mask("circle", d)[0])
        assert s.radius_spread < 0.015, d
        assert np.abs(s.coefficients).max() < 0.3, s.coefficients
        assert s.residual_ratio > 0.5, s.residual_ratio


def test_features_layout() -> None:
    p = ArParams()
    s = ar_descriptor(render_mask("hexagon", 90.0)[0])
    assert s.features.shape == (p.order + 2,)
    np.testing.assert_array_equal(s.features[: p.order], s.coefficients)
    assert s.features[p.order] == pytest.approx(
        p.spread_weight * math.log10(math.sqrt(s.radius_spread**2 + p.spread_floor**2))
    )
    assert s.features[p.order + 1] == pytest.approx(
        p.residual_weight * 0.5 * math.log10(s.residual_ratio)
    )
    with pytest.raises(ValueError):
        s.features[0] = 1.0  # read-only
    assert equivalent_diameter(SHAPES["square"] * 10) == pytest.approx(2 * 10 / math.sqrt(math.pi))


def test_bad_masks_are_refused() -> None:
    with pytest.raises(ShapeError, match="empty"):
        ar_descriptor(np.zeros((20, 20), np.uint8))
    tiny = np.zeros((20, 20), np.uint8)
    tiny[10, 10:12] = 1
    with pytest.raises(ShapeError):
        ar_descriptor(tiny)
    with pytest.raises(ShapeError, match=r"\(H, W\)"):
        ar_descriptor(np.zeros((4, 4, 3), np.uint8))
    a = ar_descriptor(render_mask("square", 60.0)[0])
    b = ar_descriptor(render_mask("square", 60.0)[0], ArParams(order=4))
    with pytest.raises(ShapeError, match="same ArParams"):
        ar_distance(a, b)
    with pytest.raises(ValueError, match="n_samples"):
        ArParams(n_samples=8, order=4)


def test_the_same_metric_smoothing_makes_two_views_of_a_shape_comparable() -> None:
    """A triangle seen sharp (100 px) with a thin residue along one side (2 px wide: what a
    finger's edge leaves after the suppression), and one imaged coarsely across (2.5 times
    fewer rows, then resampled to the same scale: the oblique board view); their descriptors
    differ; both smoothed by the same amount in shape units, they nearly agree."""
    import cv2

    from vservo.vision.ar_shape import smoothed_mask

    sharp, c = render_mask("triangle", 100.0, angle_rad=0.2)
    tail = sharp.copy()
    _, xs = np.nonzero(sharp)
    x0 = int(xs.min())
    tail[int(c[1]) - 60 : int(c[1]), x0 : x0 + 2] = 1
    h, w = sharp.shape
    few = cv2.resize(sharp.astype(np.float32), (w, int(h / 2.5)), interpolation=cv2.INTER_AREA)
    coarse = cv2.resize(few, (w, h), interpolation=cv2.INTER_LINEAR) > 0.5
    raw = ar_distance(ar_descriptor(tail), ar_descriptor(coarse))
    sm = ar_distance(ar_descriptor(smoothed_mask(tail, 5.0)),
                     ar_descriptor(smoothed_mask(coarse, 5.0)))  # fmt: skip
    print(f"residue vs coarse: {raw:.3f} raw, {sm:.3f} smoothed alike")
    assert sm < 0.5 * raw, (raw, sm)
    assert smoothed_mask(sharp, 0.0).shape == sharp.shape
