"""The calibration's stopping places: counts, bounds, the corners, and refusals."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from vservo import calib
from vservo.cell import WORKING_SPACE, WorkingSpace
from vservo.errors import CalibrationError

# Off-centre and not a cube, so that a swapped axis or a centred-at-zero bug shows.
WS = WorkingSpace(centre_base_m=(0.3, -0.1, 0.8), size_m=(0.1, 0.4, 0.2))


@pytest.mark.parametrize("ws", [WORKING_SPACE, WS])
@pytest.mark.parametrize("n", [8, 45, 225])
def test_sample_sets_have_their_count_and_stay_inside(ws: WorkingSpace, n: int) -> None:
    p = calib.sample_places(ws, n)
    assert p.shape == (n, 3)
    assert np.all(p >= ws.lo - 1e-12) and np.all(p <= ws.hi + 1e-12)
    assert len({tuple(np.round(r, 9)) for r in p}) == n  # no place twice
    # Every set spans the whole working space: both faces of every axis are visited.
    assert np.allclose(p.min(axis=0), ws.lo) and np.allclose(p.max(axis=0), ws.hi)


def test_eight_samples_are_exactly_the_corners() -> None:
    p = calib.sample_places(WS, 8)
    lo, hi = WS.lo, WS.hi
    expected = {
        (x, y, z) for x, y, z in itertools.product((lo[0], hi[0]), (lo[1], hi[1]), (lo[2], hi[2]))
    }
    assert {tuple(r) for r in p} == expected
    assert np.allclose(calib.corner_places(WS), p)
    # Hand-computed for the off-centre box: X in {0.25, 0.35}, Y in {-0.3, 0.1}, Z in {0.7, 0.9}.
    assert np.allclose(p[0], [0.25, -0.3, 0.7]) and np.allclose(p[-1], [0.35, 0.1, 0.9])


def test_grids_are_equidistant_with_x_slowest() -> None:
    p = calib.sample_places(WS, 45)  # 3 x 5 x 3
    xs, ys, zs = (np.unique(np.round(p[:, i], 12)) for i in range(3))
    assert (len(xs), len(ys), len(zs)) == (3, 5, 3)
    assert np.allclose(np.diff(ys), 0.1) and np.allclose(np.diff(xs), 0.05)
    assert np.allclose(np.diff(zs), 0.1)
    assert np.all(np.diff(p[:, 0]) >= -1e-12)  # X never decreases: slowest
    assert np.allclose(p[:3, 2], zs)  # Z fastest
    big = calib.sample_places(WS, 225)
    assert [len(np.unique(np.round(big[:, i], 12))) for i in range(3)] == [5, 9, 5]


def test_any_grid_and_a_single_place_is_the_centre() -> None:
    assert calib.grid_places(WS, 2, 3, 4).shape == (24, 3)
    assert np.allclose(calib.grid_places(WS, 1, 1, 1), [WS.centre_base_m])
    one_x = calib.grid_places(WS, 1, 2, 2)
    assert np.allclose(one_x[:, 0], WS.centre_base_m[0])


def test_tour_is_the_corners_then_the_centre() -> None:
    t = calib.tour_places(WS)
    assert t.shape == (9, 3)
    assert np.allclose(t[:8], calib.corner_places(WS)) and np.allclose(t[8], WS.centre_base_m)


@pytest.mark.parametrize("bad", [7, 0, 46, True])
def test_unknown_sample_counts_are_refused_with_the_valid_ones(bad: int) -> None:
    with pytest.raises(CalibrationError, match=r"samples must be one of \[8, 45, 225\]"):
        calib.sample_places(WS, bad)


@pytest.mark.parametrize("n", [(0, 3, 3), (3, 26, 3), (3, 3, True), (2.0, 3, 3)])
def test_bad_grids_are_refused_naming_the_axis_and_range(n: tuple) -> None:
    with pytest.raises(CalibrationError, match=r"grid n[xyz] must be an integer in \[1, 25\]"):
        calib.grid_places(WS, *n)
