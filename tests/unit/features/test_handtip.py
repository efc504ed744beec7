"""The hand-tip detector on rendered images of the real scene, perturbed as a real camera and
a real cell would (no cell is started). Tolerances are the issue's: detections >= 99 % of the
cases where the tip is visible, error median <= 0.2 px and max <= 1 px against the true tip
projected; "not found", with the reason, where it is not visible."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from services.features.handtip import HandTipDetector, HandTipParams
from tests.unit.features import conditions as C
from tests.unit.features import perturb as P
from tests.unit.features.rendered import Shot, realistic_config
from tests.unit.features.tolerances import check


def test_grid_both_cameras(grid_shots: list[Shot]) -> None:
    assert len(grid_shots) == 90
    check(C.plain(grid_shots))


@pytest.mark.parametrize("g", [0.5, 1.5])
def test_light_level(some_shots: list[Shot], g: float) -> None:
    check(C.mapped(some_shots, lambda im, i: P.gain(im, g)))


def test_low_contrast(some_shots: list[Shot]) -> None:
    check(C.mapped(some_shots, lambda im, i: P.low_contrast(im)))


def test_textured_table_and_sensor_noise(some_shots: list[Shot]) -> None:
    rng = np.random.default_rng(2)
    check(C.mapped(some_shots, lambda im, i: P.sensor_noise(P.texture(im, rng), rng)))


def test_defocus_and_noise(some_shots: list[Shot]) -> None:
    rng = np.random.default_rng(3)
    check(C.mapped(some_shots, lambda im, i: P.gaussian_noise(P.blur(im, 1.2), rng, 2.0)))


def test_clutter_and_highlight(some_shots: list[Shot]) -> None:
    check(C.clutter(some_shots))


@pytest.mark.parametrize("roll", [45, 90])
def test_fingers_rolled_about_the_optical_axis(
    rolled_shots: dict[int, list[Shot]], roll: int
) -> None:
    assert len(rolled_shots[roll]) >= 10
    check(C.plain(rolled_shots[roll]))


def test_any_orientation_in_the_image(some_shots: list[Shot]) -> None:
    """Fingers pointing up, left, right (exact turns) and at arbitrary angles."""
    sub = some_shots[::2]
    check(C.rotated90(sub))
    check(C.rotated(sub, (20, 70, 110, 160, 200, 250, 290, 340)))


def test_direction_reported(grid_shots: list[Shot]) -> None:
    img, p = P.rot90(grid_shots[0].img, grid_shots[0].tip_px, 1)
    for im, expect in ((grid_shots[0].img, 90.0), (img, 0.0)):  # down, then right
        r = HandTipDetector().detect(im)
        assert r.found and abs(np.degrees(r.direction_rad) - expect) < 6.0, r
        assert 7.0 < r.finger_width_px < 12.0 and 25.0 < r.gap_px < 45.0, r
    del p


def test_one_finger_cut_by_the_border_is_still_found(some_shots: list[Shot]) -> None:
    check(C.finger_cut_lengthwise(some_shots))


def test_tips_outside_the_image_are_not_found(some_shots: list[Shot]) -> None:
    check(C.tips_cut_off(some_shots[::2]))


def test_no_hand_no_tip(spot_pairs: list[tuple[Shot, Shot]]) -> None:
    check(C.no_hand([off.img for _, off in spot_pairs]))
    r = HandTipDetector().detect(np.full((480, 640), 180, np.uint8))
    assert not r.found and "need two" in r.reason


def test_refuses_a_bad_image() -> None:
    r = HandTipDetector().detect(np.zeros((4, 4, 3), np.uint8))
    assert not r.found and "(H, W) uint8" in r.reason


def test_confidence_falls_with_noise(grid_shots: list[Shot]) -> None:
    """Confidence ~0.9 on clean images; it falls as the boundaries get ragged (measured:
    ~0.9 at noise sigma 12, ~0.7 at 40, ~0.45 at 60 grey levels over a contrast of ~180)."""
    rng = np.random.default_rng(4)
    det = HandTipDetector()
    for shot in grid_shots[::15]:
        clean = det.detect(shot.img)
        noisy = [det.detect(P.gaussian_noise(shot.img, rng, 40.0)) for _ in range(2)]
        assert 0.8 < clean.confidence < 1.0, clean
        for r in noisy:
            assert r.found and r.confidence < clean.confidence - 0.1, (clean, r)
            assert np.hypot(r.x_px - shot.tip_px[0], r.y_px - shot.tip_px[1]) < 1.0


def test_end_face_correction_moves_the_tip_up_the_axis(grid_shots: list[Shot]) -> None:
    """3 mm end face seen 15 deg from above: 1.5 mm x sin 15 deg = 0.39 mm up the hand axis
    (towards the palm), in pixels from the measured finger width (10 mm)."""
    img = grid_shots[22].img
    a = HandTipDetector().detect(img)
    b = HandTipDetector(replace(HandTipParams(), end_face_depth_mm=3.0)).detect(img)
    d = np.array([np.cos(a.direction_rad), np.sin(a.direction_rad)])
    shift = np.array([b.x_px - a.x_px, b.y_px - a.y_px])
    expect = 1.5 * np.sin(np.radians(15.0)) * a.finger_width_px / 10.0
    assert float(shift @ d) == pytest.approx(-expect, abs=0.02)
    assert abs(float(shift @ np.array([d[1], -d[0]]))) < 0.02


def test_realistic_cell_with_end_faces(realistic_shots: list[Shot]) -> None:
    """The simulator's realistic cell: flat 3 mm end faces, textures, shadows, highlights,
    shot + read noise, lens distortion (the truth distorted alike)."""
    face_mm = 1e3 * realistic_config().finger_end_face_m
    det = HandTipDetector(replace(HandTipParams(), end_face_depth_mm=face_mm))
    check(C.plain(realistic_shots), det)


def test_finger_ends_are_the_fingers_end_centres(grid_shots: list[Shot]) -> None:
    """Each finger's end centre, left to right for fingers pointing down, one finger width +
    gap apart; on knife edges their image midpoint is the hand tip (the stereo consumer's
    perspective correction starts from it), with an end face the tip moves and they do not."""
    for shot in grid_shots[::9]:
        r = HandTipDetector().detect(shot.img)
        assert r.found and len(r.finger_ends_px) == 4, r
        a, b = np.reshape(r.finger_ends_px, (2, 2))
        assert a[0] < b[0], r.finger_ends_px
        assert np.linalg.norm(b - a) == pytest.approx(r.gap_px + r.finger_width_px, abs=1.0)
        np.testing.assert_allclose((a + b) / 2, [r.x_px, r.y_px], atol=0.02)
        f = HandTipDetector(replace(HandTipParams(), end_face_depth_mm=3.0)).detect(shot.img)
        np.testing.assert_allclose(f.finger_ends_px, r.finger_ends_px, atol=1e-9)
        assert np.hypot(f.x_px - r.x_px, f.y_px - r.y_px) > 0.1
