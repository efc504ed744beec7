"""Rendered scenes shared by the detector tests (rendered once per test session)."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import pytest

from sim_robot.scene import SceneConfig
from tests.unit.features.rendered import (
    CALIBRATION_GRID,
    CORNERS_AND_CENTRE,
    Cell,
    Shot,
    realistic_config,
)


@pytest.fixture(scope="session")
def cell() -> Iterator[Cell]:
    """The idealised scene, anti-aliased (a sensor integrates over each pixel): the base
    each test perturbs with the one condition it is about (the realistic cell: below)."""
    c = Cell(SceneConfig.ideal(render_samples=4))
    yield c
    c.close()


@pytest.fixture(scope="session")
def grid_shots(cell: Cell) -> list[Shot]:
    """The 45 calibration places, both cameras, fingers down (90 images)."""
    return cell.shots(CALIBRATION_GRID)


@pytest.fixture(scope="session")
def some_shots(grid_shots: list[Shot]) -> list[Shot]:
    """Every third of the grid's images (30): the perturbed conditions."""
    return grid_shots[::3]


@pytest.fixture(scope="session")
def rolled_shots(cell: Cell) -> dict[int, list[Shot]]:
    """Corners and centre with the fingers rolled about the optical axis (Section 7)."""
    return {r: cell.shots(CORNERS_AND_CENTRE, r) for r in (45, 90)}


@pytest.fixture(scope="session")
def spot_pairs(cell: Cell) -> list[tuple[Shot, Shot]]:
    """(spot on, spot off) per camera at three places, arm parked out of view."""
    c = np.asarray(cell.cfg.ws_centre_base_m)
    places = c + np.array([[0.0, 0.0, 0.0], [-0.05, -0.15, -0.05], [0.07, 0.18, 0.07]])
    return cell.spot_shots(places)


@pytest.fixture(scope="session")
def realistic_cell() -> Iterator[Cell]:
    """The simulator's realistic cell (end faces, textures, shadows, highlights, sensor
    noise, lens distortion)."""
    c = Cell(realistic_config())
    yield c
    c.close()


@pytest.fixture(scope="session")
def realistic_shots(realistic_cell: Cell) -> list[Shot]:
    return realistic_cell.shots(CORNERS_AND_CENTRE)


@pytest.fixture(scope="session")
def realistic_spot_pairs(realistic_cell: Cell) -> list[tuple[Shot, Shot]]:
    c = np.asarray(realistic_cell.cfg.ws_centre_base_m)
    frac = np.array(CORNERS_AND_CENTRE[:3])
    return realistic_cell.spot_shots(c + frac * np.asarray(realistic_cell.cfg.ws_size_m))
