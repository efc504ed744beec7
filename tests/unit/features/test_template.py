"""The finger-tip template: acquired from an image at set-up, saved, loaded, used; drawn
until then."""

from __future__ import annotations

import os
from dataclasses import replace

import numpy as np
import pytest

from services.features.handtip import (
    HandTipDetector,
    TemplateError,
    TipTemplate,
    draw_template,
    load_templates,
    save_templates,
)
from services.features.types import PointResult
from tests.unit.features import conditions as C
from tests.unit.features import perturb as P
from tests.unit.features.rendered import Shot
from tests.unit.features.tolerances import check
from vservo.errors import ConfigError


def _centre(grid_shots: list[Shot], cam: int) -> Shot:
    return next(s for s in grid_shots if s.place == (0.0, 0.0, 0.0) and s.cam == cam)


def test_drawn_template_has_exact_pixel_coverage() -> None:
    t = draw_template(9.5, 30.25, 50.0)
    tx, ty = t.tip
    assert t.source == "drawn" and t.patch.dtype == np.float32
    # Below the tip row: background; the bars end half way through the tip row.
    assert (t.patch[int(ty) + 1 :] == 255).all()
    col = round(tx - 30.25 / 2 - 9.5 / 2)  # a bar's middle column
    assert t.patch[int(ty), col] == pytest.approx(127.5)
    assert t.patch[int(ty) - 1, col] == pytest.approx(0.0)
    # Each bar covers 9.5 px of a row.
    row = 1.0 - t.patch[int(ty) - 1] / 255.0
    assert row.sum() == pytest.approx(2 * 9.5)


def test_acquired_template_is_used_and_holds(grid_shots: list[Shot]) -> None:
    det = HandTipDetector()
    centre = _centre(grid_shots, 0)
    r = det.detect(centre.img)
    tpl = det.acquire_template(centre.img, r)
    assert tpl.source == "acquired" and det.template is tpl
    assert tpl.width_px == pytest.approx(r.finger_width_px)
    again = det.detect(centre.img)
    assert "acquired template" in again.reason and "NCC (1.00" in again.reason
    # The template only seeds the search; the boundaries are refined from there, which
    # leaves a few hundredths of a pixel to where the search began (issue 10's sweep).
    assert np.hypot(again.x_px - r.x_px, again.y_px - r.y_px) < 0.05
    # The same camera's other places, and under a changed light level.
    left = [s for s in grid_shots if s.cam == 0]
    check(C.plain(left), det)
    check(C.mapped(left[::3], lambda im, i: P.gain(im, 0.6)), det)
    assert "acquired template" in det.detect(left[5].img).reason


def test_template_of_another_opening_falls_back_to_the_drawn_one(grid_shots: list[Shot]) -> None:
    det = HandTipDetector()
    centre = _centre(grid_shots, 1)
    tpl = det.acquire_template(centre.img, det.detect(centre.img))
    det.template = replace(tpl, gap_px=2.0 * tpl.gap_px)  # taken wider open
    r = det.detect(centre.img)
    assert r.found and "drawn template (opening differs" in r.reason


def test_acquire_refuses_a_poor_detection(grid_shots: list[Shot]) -> None:
    det = HandTipDetector()
    with pytest.raises(TemplateError, match="confidence"):
        det.acquire_template(grid_shots[0].img, PointResult(False, reason="not found"))
    weak = replace(det.detect(grid_shots[0].img), confidence=0.2)
    with pytest.raises(TemplateError, match=r"confidence >= 0\.60"):
        det.acquire_template(grid_shots[0].img, weak)
    assert det.template is None


def test_save_and_load(tmp_path: str, grid_shots: list[Shot]) -> None:
    det = HandTipDetector()
    templates: dict[int, TipTemplate] = {}
    for cam in (0, 1):
        s = _centre(grid_shots, cam)
        templates[cam] = det.template_from(s.img, det.detect(s.img))
    path = os.path.join(str(tmp_path), "calibration.tip_templates.npz")
    save_templates(path, templates)
    back = load_templates(path)
    assert sorted(back) == [0, 1]
    for cam in (0, 1):
        assert np.array_equal(back[cam].patch, templates[cam].patch)
        assert back[cam].tip == templates[cam].tip
        assert back[cam].width_px == templates[cam].width_px
        assert back[cam].gap_px == templates[cam].gap_px
    assert not os.path.exists(path + ".tmp.npz")


def test_load_errors_say_what_to_do(tmp_path: str) -> None:
    missing = os.path.join(str(tmp_path), "none.npz")
    with pytest.raises(ConfigError, match="acquire them again"):
        load_templates(missing)
    bad = os.path.join(str(tmp_path), "bad.npz")
    np.savez(bad, format=np.array(99))
    with pytest.raises(ConfigError, match="format 99"):
        load_templates(bad)
