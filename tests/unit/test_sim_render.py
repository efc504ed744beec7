"""Rendering versus ground truth: projection, image orientation, fingers, defocus, timing."""

from __future__ import annotations

import itertools
import os
from collections.abc import Iterator

os.environ.setdefault("MUJOCO_GL", "egl")

import cv2
import mujoco
import numpy as np
import pytest

from sim_robot import names as N
from sim_robot.physics import CellPhysics
from sim_robot.render import StereoRenderer
from sim_robot.scene import SceneConfig, ws_corners
from sim_robot.truth import CameraTruth, camera_matrices, project


@pytest.fixture(scope="module")
def cell() -> Iterator[tuple[CellPhysics, StereoRenderer]]:
    ph = CellPhysics(SceneConfig().with_realism("off"))  # the idealised cell's images
    r = StereoRenderer(ph.model, ph.cfg)
    yield ph, r
    r.close()


@pytest.fixture()
def parked(
    cell: tuple[CellPhysics, StereoRenderer],
) -> Iterator[tuple[CellPhysics, StereoRenderer]]:
    """Arm upright (out of the working space), spot hidden; restored afterwards."""
    ph, r = cell
    q0 = ph.arm_q()
    ph.set_arm_q(np.zeros(6))
    yield ph, r
    ph.set_light_spot(None)
    ph.set_optics(0.017, 0.017)
    ph.set_arm_q(q0)


def _truths(ph: CellPhysics) -> list[CameraTruth]:
    return [camera_matrices(ph.model, ph.data, c) for c in N.STEREO_CAMERAS]


def _spot_points(ph: CellPhysics) -> np.ndarray:
    c = np.asarray(ph.cfg.ws_centre_base_m)
    return np.vstack(
        [
            c,
            ws_corners(ph.cfg),
            c + np.array([0.03, -0.12, 0.07]),
            c + np.array([-0.07, 0.15, -0.04]),
        ]
    )


def _spot_centroid(img: np.ndarray, bg: np.ndarray) -> np.ndarray:
    """Threshold the bright blob, then centroid of its coverage (img - bg) / (255 - bg)."""
    ys, xs = np.nonzero(img >= 250)
    assert xs.size > 0, "no bright blob"
    x0, x1, y0, y1 = xs.min() - 3, xs.max() + 4, ys.min() - 3, ys.max() + 4
    b = bg[y0:y1, x0:x1].astype(float)
    w = np.clip((img[y0:y1, x0:x1].astype(float) - b) / np.maximum(255.0 - b, 1.0), 0.0, 1.0)
    yy, xx = np.mgrid[y0:y1, x0:x1]
    return np.array([(w * xx).sum() / w.sum(), (w * yy).sum() / w.sum()])


@pytest.mark.parametrize("focal_m", [0.017, 0.01125])
@pytest.mark.parametrize("defocus", [False, True])
def test_light_spot_matches_truth_projection(
    parked: tuple[CellPhysics, StereoRenderer], focal_m: float, defocus: bool
) -> None:
    ph, r = parked
    ph.set_optics(focal_m, focal_m)
    errs = []
    for p in _spot_points(ph):
        ph.set_light_spot(None)
        truths = _truths(ph)
        focus = tuple(float(t.depth(p)[0]) for t in truths) if defocus else None
        bgs = r.render_stereo(ph.data, focus)  # type: ignore[arg-type]
        assert max(int(b.max()) for b in bgs) < 240  # nothing else is that bright
        ph.set_light_spot(p)
        imgs = r.render_stereo(ph.data, focus)  # type: ignore[arg-type]
        for t, img, bg in zip(truths, imgs, bgs, strict=True):
            assert t.focal_length_m == pytest.approx(focal_m)
            uv = project(t.P, p)[0]
            errs.append(float(np.linalg.norm(_spot_centroid(img, bg) - uv)))
            assert img[round(uv[1]), round(uv[0])] >= 250
    assert max(errs) < 0.1, errs  # spec 0.25 px; measured <= 0.05 px


def test_opengl_projection_is_unbiased(parked: tuple[CellPhysics, StereoRenderer]) -> None:
    """Independent of the spot compositing: OpenGL's own sphere (binary pixel centres)."""
    ph, r = parked
    rng = np.random.default_rng(3)
    c = np.asarray(ph.cfg.ws_centre_base_m)
    s = np.asarray(ph.cfg.ws_size_m)
    for focal in (0.017, 0.01125):
        ph.set_optics(focal, focal)
        errs = []
        for p in c + (rng.random((12, 3)) - 0.5) * s:
            ph.set_light_spot(p)
            for t in _truths(ph):
                g = cv2.cvtColor(r.render_rgb(ph.data, t.name), cv2.COLOR_RGB2GRAY)
                ys, xs = np.nonzero(g >= 250)
                errs.append(np.array([xs.mean(), ys.mean()]) - project(t.P, p)[0])
        e = np.array(errs)
        assert np.linalg.norm(e, axis=1).max() < 0.45  # binary quantisation only
        assert np.abs(e.mean(axis=0)).max() < 0.06  # no systematic offset


def test_rendering_uses_intrinsic_and_sensorsize_not_fovy(
    parked: tuple[CellPhysics, StereoRenderer],
) -> None:
    ph, r = parked
    m = ph.model
    cid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_CAMERA, N.CAM_LEFT)
    p = ws_corners(ph.cfg)[0]
    ph.set_light_spot(p)

    def blob() -> np.ndarray:
        g = cv2.cvtColor(r.render_rgb(ph.data, N.CAM_LEFT), cv2.COLOR_RGB2GRAY)
        ys, xs = np.nonzero(g >= 250)
        return np.array([xs.mean(), ys.mean()])

    def truth_uv() -> np.ndarray:
        return project(camera_matrices(m, ph.data, N.CAM_LEFT).P, p)[0]

    base = blob()
    fovy = float(m.cam_fovy[cid])
    m.cam_fovy[cid] = 40.0
    assert blob() == pytest.approx(base, abs=1e-9)  # fovy ignored with a sensor size
    m.cam_fovy[cid] = fovy
    for k, delta in ((2, 0.0005), (3, 0.0005)):  # principal point offsets
        m.cam_intrinsic[cid][k] = delta
        assert np.linalg.norm(blob() - truth_uv()) < 0.45
        m.cam_intrinsic[cid][k] = 0.0
    ph.set_optics(0.01125, 0.017)
    moved = blob()
    assert np.linalg.norm(moved - base) > 20.0 and np.linalg.norm(moved - truth_uv()) < 0.45
    assert m.cam_fovy[cid] == pytest.approx(np.degrees(2 * np.arctan(0.0033 / 0.01125)))


def test_image_orientation(parked: tuple[CellPhysics, StereoRenderer]) -> None:
    ph, r = parked
    c = np.asarray(ph.cfg.ws_centre_base_m)
    uv = {}
    for name, dp in (("up", [0, 0, 0.08]), ("down", [0, 0, -0.08]), ("plus_y", [0, 0.15, 0])):
        ph.set_light_spot(c + dp)
        left, _ = r.render_stereo(ph.data, None)
        ys, xs = np.nonzero(left >= 250)
        uv[name] = (xs.mean(), ys.mean())
    assert uv["up"][1] < 240 < uv["down"][1]  # row 0 is the top of the image
    assert uv["plus_y"][0] > 400  # world +Y appears on the right


def test_hand_tip_lies_between_finger_blobs(cell: tuple[CellPhysics, StereoRenderer]) -> None:
    ph, r = cell
    q0 = ph.arm_q()
    c = np.asarray(ph.cfg.ws_centre_base_m)
    try:
        for p in (
            c,
            ws_corners(ph.cfg)[0],
            ws_corners(ph.cfg)[7],
            c + np.array([0.05, -0.1, 0.05]),
        ):
            ph.set_arm_q(ph.kinematics.ik(p, q_init=q0).q)
            tip, _ = ph.hand_tip_pose()
            for t, img in zip(_truths(ph), r.render_stereo(ph.data, None), strict=True):
                u, v = project(t.P, tip)[0]
                x0, y0 = int(u) - 70, int(v) - 90
                roi = img[y0 : int(v) + 12, x0 : int(u) + 70]
                n, lab, stats, _ = cv2.connectedComponentsWithStats((roi < 40).astype(np.uint8))
                big = [i for i in range(1, n) if stats[i, cv2.CC_STAT_AREA] > 150]
                assert len(big) == 2, (p, t.name, stats)
                big.sort(key=lambda i: stats[i, cv2.CC_STAT_LEFT])
                # inner finger edges in the black rows just above the tip
                rows = np.arange(int(v) - 6, int(v)) - y0
                cols_l = [np.nonzero(lab[rr] == big[0])[0] for rr in rows]
                cols_r = [np.nonzero(lab[rr] == big[1])[0] for rr in rows]
                lx1 = x0 + np.mean([c.max() for c in cols_l])  # right edge of left finger
                rx0 = x0 + np.mean([c.min() for c in cols_r])  # left edge of right finger
                assert lx1 < u < rx0
                assert abs((lx1 + rx0) / 2.0 - u) < 1.0
                for i in big:
                    bottom = y0 + np.nonzero((lab == i).any(axis=1))[0].max()  # last black row
                    assert v - 1.5 < bottom < v + 0.5 + 1e-9, (bottom, v)
                    # crisp, black, ~9 px wide (10 mm at 1.4 m)
                    assert np.median(roi[lab == i]) < 15
                    widths = (lab == i).sum(axis=1)
                    assert 7 <= np.median(widths[widths > 0]) <= 12  # + side face when oblique
    finally:
        ph.set_arm_q(q0)


def test_defocus_is_sharpest_at_tip_distance(cell: tuple[CellPhysics, StereoRenderer]) -> None:
    ph, r = cell
    tip, _ = ph.hand_tip_pose()
    t = camera_matrices(ph.model, ph.data, N.CAM_LEFT)
    d = float(t.depth(tip)[0])
    u, v = project(t.P, tip)[0]
    x, y = round(u), round(v)

    def sharpness(s: float) -> float:
        img = r.render_mono(ph.data, N.CAM_LEFT, s)
        roi = img[y - 50 : y + 8, x - 35 : x + 35].astype(np.float64)
        return float(cv2.Laplacian(roi, cv2.CV_64F).var())

    ratios = [0.5, 0.7, 0.85, 1.0, 1.2, 1.6, 3.0]
    vals = [sharpness(k * d) for k in ratios]
    i0 = ratios.index(1.0)
    assert int(np.argmax(vals)) == i0, vals
    assert all(a < b for a, b in itertools.pairwise(vals[: i0 + 1])), vals
    assert all(a > b for a, b in itertools.pairwise(vals[i0:])), vals
    # the blur model itself: zero at the focus distance, thin-lens formula elsewhere
    f, n_f, pitch = 0.017, ph.cfg.f_number, 0.0088 / 640
    sig = r.blur_sigma_px(N.CAM_LEFT, np.array([d, 0.7]), d)
    assert sig[0] == pytest.approx(0.0, abs=1e-12)
    coc = (f / n_f) * f * abs(0.7 - d) / (0.7 * (d - f))
    assert sig[1] == pytest.approx(coc / pitch / 4.0)


def test_noise_is_reproducible_and_images_are_uint8(
    cell: tuple[CellPhysics, StereoRenderer],
) -> None:
    ph, r = cell
    a = r.render_stereo(ph.data, (1.4, 1.4), 2.0, np.random.default_rng(7))
    b = r.render_stereo(ph.data, (1.4, 1.4), 2.0, np.random.default_rng(7))
    clean = r.render_stereo(ph.data, (1.4, 1.4))
    for x, y, z in zip(a, b, clean, strict=True):
        assert x.dtype == np.uint8 and x.shape == (480, 640)
        assert np.array_equal(x, y)
        assert 1.5 < float(np.std(x.astype(float) - z)) < 2.5
    o = r.render_overhead(ph.data)
    assert o.dtype == np.uint8 and o.shape == (480, 640, 3)
    # saturated objects on a neutral table: chroma (U/V) separates them
    yuv = cv2.cvtColor(o, cv2.COLOR_RGB2YUV).astype(int)
    chroma = np.abs(yuv[..., 1] - 128) + np.abs(yuv[..., 2] - 128)
    assert (chroma > 40).mean() > 0.03 and np.median(chroma) < 10
    depth = r.render_depth(ph.data, N.CAM_LEFT)
    assert depth.shape == (480, 640) and depth.min() > 1.0
