"""The realistic images: light level, sensor noise, lens distortion, anti-aliasing, shadows,
highlights, each against what it should do (no timing)."""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Iterator
from typing import Any

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np
import pytest

from sim_robot import names as N
from sim_robot.physics import CellPhysics
from sim_robot.render import StereoRenderer, distort_points, undistort_points
from sim_robot.scene import SceneConfig, SensorModel, ws_corners
from sim_robot.scene.realism import LAMP_SPECULAR, LENS_K1_17MM
from sim_robot.truth import camera_matrices, project
from tests.unit.test_sim_render import _spot_centroid

IDEAL = dataclasses.replace(SceneConfig().with_realism("off"), render_samples=0)


@pytest.fixture(scope="module")
def ideal() -> Iterator[tuple[CellPhysics, StereoRenderer]]:
    ph = CellPhysics(IDEAL)
    r = StereoRenderer(ph.model, ph.cfg)
    yield ph, r
    r.close()


def _cell(**fields: Any) -> tuple[CellPhysics, StereoRenderer]:
    ph = CellPhysics(dataclasses.replace(IDEAL, **fields))
    return ph, StereoRenderer(ph.model, ph.cfg)


def test_light_level_scales_the_scene_but_not_the_spot(
    ideal: tuple[CellPhysics, StereoRenderer],
) -> None:
    ph, r = ideal
    c = np.asarray(ph.cfg.ws_centre_base_m)
    ph.set_light_spot(c + np.array([0.0, 0.12, 0.05]))
    try:
        base = r.render_mono(ph.data, N.CAM_LEFT, None).astype(float)
        ph.set_light_level(0.5)
        half = r.render_mono(ph.data, N.CAM_LEFT, None).astype(float)
        ph.set_light_level(1.5)
        bright = r.render_mono(ph.data, N.CAM_LEFT, None).astype(float)
        rgb = r.render_overhead(ph.data).astype(float)
        ph.set_light_level(1.0)
        rgb1 = r.render_overhead(ph.data).astype(float)
    finally:
        ph.set_light_level(1.0)
        ph.set_light_spot(None)
    lit = (base > 40) & (base < 160)
    assert np.abs(half[lit] - 0.5 * base[lit]).max() <= 1.0  # rounding only
    assert np.abs(bright[lit] - np.minimum(1.5 * base[lit], 255)).max() <= 1.0
    assert (bright[base > 175] == 255).mean() > 0.99  # the table saturates at 150 %
    assert half.max() == 255  # the LED spot is not dimmed
    mid = (rgb1 > 20) & (rgb1 < 150)
    assert np.median(rgb[mid] / rgb1[mid]) == pytest.approx(1.5, abs=0.02)


def test_sensor_noise_follows_shot_and_read_noise(
    ideal: tuple[CellPhysics, StereoRenderer],
) -> None:
    """Photon transfer: the variance grows linearly with the mean, as Poisson electrons at
    the model's gain plus the read noise; the mean is unbiased; seeded noise repeats."""
    model = SensorModel()
    ph, r0 = ideal
    ph_s, r = _cell(sensor=model)
    try:
        clean = r0.render_mono(ph.data, N.CAM_LEFT, None).astype(float)
        rng = np.random.default_rng(1)
        imgs = np.array([r.render_mono(ph_s.data, N.CAM_LEFT, None, 0.0, rng) for _ in range(16)])
        again = r.render_mono(ph_s.data, N.CAM_LEFT, None, 0.0, np.random.default_rng(5))
        same = r.render_mono(ph_s.data, N.CAM_LEFT, None, 0.0, np.random.default_rng(5))
    finally:
        r.close()
    assert np.array_equal(again, same)
    mean, sd = imgs.astype(float).mean(axis=0), imgs.astype(float).std(axis=0, ddof=1)
    checked = 0
    for lo, hi in ((0, 20), (120, 140), (170, 200)):
        sel = (clean >= lo) & (clean < hi)
        if sel.sum() < 500:
            continue
        checked += 1
        # rounding to 8 bits adds about 1/12 grey level^2 (exactly so where sigma >~ 1)
        expect = float(np.mean([np.hypot(model.sigma_grey(g), 12**-0.5)
                                for g in clean[sel][::50]]))
        rel = 0.08 if lo > 0 else 0.2
        assert float(sd[sel].mean()) == pytest.approx(expect, rel=rel), (lo, hi)
        assert abs(float((mean - clean)[sel].mean())) < 0.05
    assert checked >= 2
    assert 1.0 <= model.sigma_grey(128.0) <= 2.0  # the 1-2 grey levels at mid-grey


def test_lens_distortion_moves_points_where_the_truth_says() -> None:
    ph, r = _cell(distortion_k1=LENS_K1_17MM)
    try:
        ph.set_arm_q(np.zeros(6))  # out of the way
        truth = camera_matrices(ph.model, ph.data, N.CAM_LEFT, LENS_K1_17MM)
        assert truth.dist_coeffs == (LENS_K1_17MM, 0.0, 0.0, 0.0, 0.0)
        # points seen near the image corners and edges, 1.5 m in front of the camera
        targets = [(40.0, 40.0), (600.0, 440.0), (600.0, 40.0), (320.0, 240.0), (40, 240)]
        K, Rc, t = truth.K, truth.R_cam_base, truth.t
        moved = []
        for u, v in targets:
            ray = np.linalg.solve(K, [u, v, 1.0]) * 1.5
            p = Rc.T @ (ray - t)
            ph.set_light_spot(None)
            bg = r.render_mono(ph.data, N.CAM_LEFT, None)
            ph.set_light_spot(p)
            img = r.render_mono(ph.data, N.CAM_LEFT, None)
            got = _spot_centroid(img, bg)
            want = truth.image_points(p)[0]
            assert np.linalg.norm(got - want) < 0.05, (u, v, got, want)
            moved.append(float(np.linalg.norm(want - project(truth.P, p)[0])))
        # barrel: |k1| r^3 f = 1.87 px 40 px in from a corner (2.9 px at the corner) ...
        assert 1.7 < max(moved) < 2.1
        assert moved[3] < 0.01  # ... none at the centre
    finally:
        r.close()
    xy = np.array([[0.3, -0.2], [0.01, 0.02]])
    assert undistort_points(distort_points(xy, -0.07), -0.07) == pytest.approx(xy, abs=1e-9)


def test_antialiasing_integrates_over_the_pixel() -> None:
    """Point-sampled, a finger's side jumps from black (~6) to the arm behind it (>= 108) in
    one pixel; anti-aliased, the pixels the side crosses take values in between."""
    out = []
    for samples in (0, 4):
        ph, r = _cell(render_samples=samples)
        try:
            tip, _ = ph.hand_tip_pose()
            t = camera_matrices(ph.model, ph.data, N.CAM_LEFT)
            u, v = (round(x) for x in project(t.P, tip)[0])
            img = r.render_mono(ph.data, N.CAM_LEFT, None).astype(float)
        finally:
            r.close()
        sides = img[v - 20 : v - 1, u - 40 : u + 40]  # the fingers' sides above the tip
        out.append(int(((sides > 15) & (sides < 100)).sum()))
    assert out[0] < 5 and out[1] > 20, out


def test_shadows_darken_the_board_under_the_arm_and_highlights_saturate() -> None:
    ph0, r0 = _cell()
    ph1, r1 = _cell(shadows=True, lamp_specular=LAMP_SPECULAR)
    try:
        plain, shadowed = (r.render_mono(p.data, N.CAM_LEFT, None).astype(float)
                           for p, r in ((ph0, r0), (ph1, r1)))
        board = camera_matrices(ph0.model, ph0.data, N.CAM_LEFT)
        c = np.asarray(ph0.cfg.ws_centre_base_m)
        def patch(dx: float, dy: float) -> tuple[slice, slice]:
            u, v = project(board.P, np.array([c[0] + dx, c[1] + dy, 0.221]))[0]
            return slice(round(v) - 3, round(v) + 4), slice(round(u) - 3, round(u) + 4)

        under, beside = patch(-0.06, 0.0), patch(-0.06, 0.1)  # board under the arm / not
        assert plain[under].mean() - shadowed[under].mean() > 30.0  # measured 46
        assert abs(plain[beside].mean() - shadowed[beside].mean()) < 3.0
        tip, _ = ph1.hand_tip_pose()
        probe = tip + np.array([-0.03, 0.05, -0.005])
        for ph in (ph0, ph1):
            ph.set_specular_probe(probe)
        dull, shiny = (r.render_mono(p.data, N.CAM_LEFT, None)
                       for p, r in ((ph0, r0), (ph1, r1)))
        u, v = (round(x) for x in project(board.P, probe)[0])
        near = (slice(v - 15, v + 16), slice(u - 15, u + 16))  # the probe, 27 px across
        assert dull[near].max() < 200 and shiny[near].max() >= 250
    finally:
        r0.close()
        r1.close()


def test_realistic_stereo_pair_shapes_and_truth() -> None:
    cfg = SceneConfig.realistic()
    ph = CellPhysics(cfg)
    with StereoRenderer(ph.model, cfg) as r:
        left, right = r.render_stereo(ph.data, (1.4, 1.4), 0.5, np.random.default_rng(0))
        assert r.margin_px(N.CAM_LEFT) == 6
    for img in (left, right):
        assert img.dtype == np.uint8 and img.shape == (480, 640)
    p = ws_corners(cfg)
    t = camera_matrices(ph.model, ph.data, N.CAM_RIGHT, cfg.distortion_k1)
    assert np.abs(t.image_points(p) - project(t.P, p)).max() < 1.0  # the ws is near the centre
