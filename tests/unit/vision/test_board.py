"""The board's holes from the real rendered left image at the board view (realism on)."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import replace

import numpy as np
import pytest

from sim_robot import names as N
from tests.unit.vision.board_scene import BoardScene, true_area_m2, true_mask
from vservo.cell import BOARD_PLATE_SIZE_M, BOARD_VIEW
from vservo.vision.ar_shape import ar_descriptor
from vservo.vision.board import BoardHoles, BoardNotFoundError, BoardParams, board_holes
from vservo.vision.errors import VisionError
from vservo.vision.matching import sized_features

PARAMS = BoardParams(plate_size_m=BOARD_PLATE_SIZE_M)
CASES = [(0.5, 0), (1.0, 1), (1.0, 2), (1.5, 3)]
"""(light level, sensor-noise seed)."""


@pytest.fixture(scope="module")
def scene() -> Iterator[BoardScene]:
    s = BoardScene()
    yield s
    s.close()


@pytest.fixture(scope="module")
def results(scene: BoardScene) -> dict[tuple[float, int], BoardHoles]:
    return {c: board_holes(scene.render_left(*c), PARAMS) for c in CASES}


@pytest.fixture(scope="module")
def truth(scene: BoardScene) -> dict[str, tuple[np.ndarray, float, float, np.ndarray]]:
    """Hole -> (centre (2,) plate m, mean radius m, area m^2, sized features)."""
    s = PARAMS.m_per_px
    out = {}
    centres = scene.true_centres_plate_m()
    for h in N.BOARD_HOLES:
        m = true_mask(h, s)
        shape = ar_descriptor(m)
        area = true_area_m2(h)
        out[h] = (centres[h], shape.mean_radius_px * s, area, sized_features(shape, s))
    return out


def _assign(b: BoardHoles, truth: dict) -> dict[str, int]:
    """True hole -> index of the found hole nearest its centre."""
    return {
        h: int(np.argmin([np.linalg.norm(v.centre_plate_m - t[0]) for v in b.holes]))
        for h, t in truth.items()
    }


@pytest.mark.parametrize("case", CASES)
def test_every_hole_found_placed_and_sized(case, results, truth) -> None:
    b = results[case]
    assert len(b.holes) == len(N.BOARD_HOLES)
    idx = _assign(b, truth)
    assert sorted(idx.values()) == list(range(len(N.BOARD_HOLES)))  # one-to-one
    for h, i in idx.items():
        v, (c, r, a, _) = b.holes[i], truth[h]
        assert np.linalg.norm(v.centre_plate_m - c) < 0.002, h
        assert v.mean_radius_m == pytest.approx(r, rel=0.05), h
        assert v.area_m2 == pytest.approx(a, rel=0.05), h


@pytest.mark.parametrize("case", CASES)
def test_every_hole_nearest_its_own_true_shape(case, results, truth) -> None:
    b = results[case]
    for h, i in _assign(b, truth).items():
        f = sized_features(b.holes[i].shape, b.m_per_px)
        d = {k: float(np.linalg.norm(f - t[3])) for k, t in truth.items()}
        assert min(d, key=d.__getitem__) == h, (h, d)


def test_the_result_is_consistent(results) -> None:
    b = results[CASES[1]]
    assert b.rectified.shape == (360, 600) and b.rectified.dtype == np.uint8
    assert b.plate_corners_px.shape == (4, 2) and b.homography.shape == (3, 3)
    for v in b.holes:  # the image centre maps onto the rectified centre
        p = b.homography @ np.array([*v.centre_px, 1.0])
        assert p[:2] / p[2] == pytest.approx(v.centre_rectified_px, abs=1e-6)
    with pytest.raises(ValueError):
        b.plate_corners_px[0, 0] = 0.0  # read-only


def test_plate_not_in_view_is_a_clear_error(scene: BoardScene) -> None:
    scene.set_view(replace(BOARD_VIEW, pan_offset_rad=0.6))
    try:
        img = scene.render_left(1.0)
    finally:
        scene.set_view(BOARD_VIEW)
    with pytest.raises(BoardNotFoundError, match="the board plate was not found") as e:
        board_holes(img, PARAMS)
    assert isinstance(e.value, VisionError)


def test_wrong_image_is_refused() -> None:
    with pytest.raises(VisionError, match="uint8 grey"):
        board_holes(np.zeros((480, 640, 3), np.uint8), PARAMS)
