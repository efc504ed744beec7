"""Overhead segmentation on real renders of the realistic cell (Section 6).

Every object on the table is one region whose centre of gravity lies within
``CENTRE_TOL_PX`` of the object's true centre projected, at light levels 50 %, 100 % and
150 %, with the cell's shadows, under a cast shadow across the table, with a colour
camera's noise, and for scattered layouts; the bare table gives no region.
"""

from __future__ import annotations

import math
from collections.abc import Iterator

import cv2
import numpy as np
import pytest

from sim_robot import names as N
from sim_robot.truth import camera_matrices
from tests.unit.vision.overhead_scene import OverheadScene
from vservo.vision import Segmentation, SegmentationError, grasp_of_region, segment_overhead

CENTRE_TOL_PX = 3.0
"""The silhouette's centre of gravity against the body centre projected: the overhead
camera's perspective shows the side faces of tall objects away from the image centre."""
LIGHT_LEVELS = (0.5, 1.0, 1.5)


@pytest.fixture(scope="module")
def scene() -> Iterator[OverheadScene]:
    s = OverheadScene()
    yield s
    s.close()


@pytest.fixture(scope="module")
def layout_images(scene: OverheadScene) -> dict[float, np.ndarray]:
    scene.reset_layout()
    return {lvl: scene.render(lvl) for lvl in LIGHT_LEVELS}


@pytest.fixture(scope="module")
def layout_truth(scene: OverheadScene, layout_images: dict[float, np.ndarray]) -> dict:
    scene.reset_layout()
    return scene.true_centres_px()


def assign(seg: Segmentation, truth: dict[str, np.ndarray]) -> dict[str, float]:
    """Object -> centre error (px); asserts one region per object and no other region."""
    centres = np.array([r.centre_px for r in seg.regions]).reshape(-1, 2)
    assert len(seg.regions) == len(truth), (
        f"{len(seg.regions)} regions for {len(truth)} objects: "
        f"{np.round(centres, 1).tolist()} vs {[np.round(v, 1).tolist() for v in truth.values()]}"
    )
    errors: dict[str, float] = {}
    taken: set[int] = set()
    for name, p in truth.items():
        d = np.linalg.norm(centres - p, axis=1)
        i = int(np.argmin(d))
        assert i not in taken, f"{name} and another object share region {i}"
        taken.add(i)
        errors[name] = float(d[i])
        assert not seg.regions[i].touches_border, f"{name}'s region touches the image border"
    return errors


@pytest.mark.parametrize("level", LIGHT_LEVELS)
def test_every_object_one_region_at_each_light_level(
    level: float, layout_images: dict[float, np.ndarray], layout_truth: dict
) -> None:
    seg = segment_overhead(layout_images[level])
    err = assign(seg, layout_truth)
    print(f"\nlight {level:.1f}: centre error px " + ", ".join(
        f"{k.removeprefix('peg_').removeprefix('obj_')} {v:.2f}" for k, v in err.items()
    ) + f"; max {max(err.values()):.2f}, mean {np.mean(list(err.values())):.2f}; "
        f"threshold {seg.table.threshold:.1f}")  # fmt: skip
    assert max(err.values()) < CENTRE_TOL_PX, err


def test_regions_independent_of_light_level(layout_images: dict[float, np.ndarray]) -> None:
    """The same regions at 50 % and 150 % as at 100 %: centres within 0.5 px, areas 3 %."""
    ref = segment_overhead(layout_images[1.0]).regions
    for level in (0.5, 1.5):
        regs = segment_overhead(layout_images[level]).regions
        assert len(regs) == len(ref)
        for r in ref:
            d = [float(np.linalg.norm(q.centre_px - r.centre_px)) for q in regs]
            q = regs[int(np.argmin(d))]
            assert min(d) < 0.5, (level, r.centre_px, q.centre_px)
            assert abs(q.area_px / r.area_px - 1.0) < 0.03, (level, r.area_px, q.area_px)


def test_cast_shadow_across_the_table(
    layout_images: dict[float, np.ndarray], layout_truth: dict
) -> None:
    """A soft shadow (luminance x 0.45) over the lower half of the image, its edge across
    the middle row of objects: the grey table stays grey, the objects' chroma shrinks."""
    img = layout_images[1.0].astype(np.float32)
    h = img.shape[0]
    rows = np.arange(h, dtype=np.float32)
    factor = 1.0 - 0.55 / (1.0 + np.exp(-(rows - 230.0) / 6.0))
    shaded = np.clip(img * factor[:, None, None] + 0.5, 0, 255).astype(np.uint8)
    err = assign(segment_overhead(shaded), layout_truth)
    assert max(err.values()) < CENTRE_TOL_PX, err


def test_colour_camera_noise(layout_images: dict[float, np.ndarray], layout_truth: dict) -> None:
    """Independent Gaussian noise of 2 levels per channel: the threshold follows the table's
    own chroma spread up, and nothing of the table becomes a region."""
    rng = np.random.default_rng(3)
    for level in (0.5, 1.0):
        img = layout_images[level].astype(np.float32)
        noisy = np.clip(img + rng.normal(0.0, 2.0, img.shape) + 0.5, 0, 255).astype(np.uint8)
        seg = segment_overhead(noisy)
        assert seg.table.sigma > 0.8, seg.table
        assert seg.table.threshold == pytest.approx(6.0 * seg.table.sigma)
        err = assign(seg, layout_truth)
        assert max(err.values()) < CENTRE_TOL_PX, (level, err)


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_scattered_layouts(scene: OverheadScene, seed: int) -> None:
    level = float(np.random.default_rng(seed).uniform(0.5, 1.5))
    scene.scatter(seed)
    try:
        img = scene.render(level)
        truth = scene.true_centres_px()
    finally:
        scene.reset_layout()
    err = assign(segment_overhead(img), truth)
    print(f"\nseed {seed} light {level:.2f}: max centre error {max(err.values()):.2f} px")
    assert max(err.values()) < CENTRE_TOL_PX, err


def test_grasp_lines_of_the_scene(scene: OverheadScene) -> None:
    """The block's and the flat cuboid's jaws run along their long side (the body x axis
    projected) within 3 degrees, at the layout and scattered."""
    for seed in (None, 4, 5):
        if seed is None:
            scene.reset_layout()
        else:
            scene.scatter(seed)
        try:
            regions = segment_overhead(scene.render(1.0)).regions
            cam = camera_matrices(scene.ph.model, scene.ph.data, N.CAM_OVERHEAD)
            for body in (N.OBJ_BLOCK, N.PEG_CUBOID_FLAT):
                p, R = scene.ph.body_pose(body)
                a, b = cam.image_points(np.stack([p, p + 0.02 * R[:, 0]]))
                region = min(regions, key=lambda r: float(np.linalg.norm(r.centre_px - a)))
                g = grasp_of_region(region)
                true = math.atan2(b[1] - a[1], b[0] - a[0])
                err = abs(math.remainder(g.angle_rad - true, math.pi))
                assert math.degrees(err) < 3.0, (body, seed, math.degrees(g.angle_rad),
                                                 math.degrees(true))  # fmt: skip
        finally:
            scene.reset_layout()


def test_bare_table_gives_no_region(scene: OverheadScene) -> None:
    scene.clear_table()
    try:
        images = [scene.render(lvl) for lvl in LIGHT_LEVELS]
    finally:
        scene.reset_layout()
    for lvl, img in zip(LIGHT_LEVELS, images, strict=True):
        seg = segment_overhead(img)
        assert seg.regions == (), (lvl, [r.centre_px for r in seg.regions])
        assert seg.table.fraction > 0.999, seg.table


def test_channel_order(layout_images: dict[float, np.ndarray]) -> None:
    rgb = layout_images[1.0]
    a = segment_overhead(rgb, "rgb")
    b = segment_overhead(cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR), "bgr")
    assert [r.area_px for r in a.regions] == [r.area_px for r in b.regions]
    for ra, rb in zip(a.regions, b.regions, strict=True):
        np.testing.assert_allclose(ra.centre_px, rb.centre_px)
        np.testing.assert_allclose(ra.mean_colour, rb.mean_colour[::-1])
    # the most red region (V high, U near 0: the scene's red cylinder; orange has U far
    # below 0) is red in RGB order
    red = max(a.regions, key=lambda r: r.mean_yuv[2] - abs(r.mean_yuv[1]))
    assert red.mean_colour[0] > 2 * red.mean_colour[1]


def test_bad_input_is_refused() -> None:
    with pytest.raises(SegmentationError, match=r"\(H, W, 3\) uint8"):
        segment_overhead(np.zeros((48, 64), np.uint8))
    with pytest.raises(SegmentationError, match=r"\(H, W, 3\) uint8"):
        segment_overhead(np.zeros((48, 64, 3), np.float32))
    with pytest.raises(SegmentationError, match="valid: rgb, bgr"):
        segment_overhead(np.zeros((48, 64, 3), np.uint8), "hsv")  # type: ignore[arg-type]
    quads = np.zeros((48, 64, 3), np.uint8)
    colours = [(200, 30, 30), (30, 200, 30), (30, 30, 200), (200, 200, 30)]
    for k, c in enumerate(colours):
        quads[(k // 2) * 24 : (k // 2 + 1) * 24, (k % 2) * 32 : (k % 2 + 1) * 32] = c
    with pytest.raises(SegmentationError, match="no homogeneous table"):
        segment_overhead(quads)
