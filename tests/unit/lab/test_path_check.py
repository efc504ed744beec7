"""The preflight checks the whole way from a start to the goal, not only its ends (issue 10):
the fingers in view and the hand in the field of sharp view at every point of it."""

from __future__ import annotations

import numpy as np
import pytest

from vservo.lab import section10 as s10
from vservo.lab.section10 import views as V


@pytest.fixture(scope="module")
def nominal() -> V.ViewGeometry:
    return V.view_geometry("standard", s10.Disturbance())


def test_a_way_inside_both_images_and_in_focus_passes(nominal: V.ViewGeometry) -> None:
    start = s10.GOAL_BASE_M + np.array([0.06, 0.10, -0.05])
    assert V.path_problem([nominal], start, s10.GOAL_BASE_M) is None


def test_a_way_that_leaves_an_image_is_refused_with_where(nominal: V.ViewGeometry) -> None:
    # Far to the side of the working space, the fingers leave the standard cameras' view.
    start = s10.GOAL_BASE_M + np.array([0.0, 0.45, 0.0])
    assert nominal.hand_margin_px(start) < s10.VIEW_MARGIN_PX
    why = V.path_problem([nominal], start, s10.GOAL_BASE_M)
    assert why is not None and "px from the image border" in why and "0 % of the way" in why


def test_a_zoomed_in_head_refuses_a_way_out_of_sharp_view() -> None:
    # At focal 29 mm (the range's end), 0.45 m in front of the focus is blurred beyond the
    # detector's limit while the working-space centre stays sharp.
    g = V.view_geometry("wide", s10.Disturbance(focal_delta_mm=12.0))
    assert g.blur_sigma_px(s10.GOAL_BASE_M) < 1.0
    near = s10.GOAL_BASE_M + np.array([0.45, 0.0, 0.0])
    assert g.blur_sigma_px(near) > V.MAX_BLUR_SIGMA_PX
    why = V.path_problem([g], near, s10.GOAL_BASE_M)
    assert why is not None and "field of sharp view" in why


def test_start_places_redraw_what_the_path_check_refuses(nominal: V.ViewGeometry) -> None:
    starts, _refused = s10.start_places(30, 3, [nominal])
    assert all(V.path_problem([nominal], p, s10.GOAL_BASE_M) is None for p in starts)
