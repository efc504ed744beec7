"""Section 8's features on the realistic cell's stereo images (rendered in-process) against
the true projections: the plate's edges, the hole's and the held cylinder's lower
half-ellipses, the tangent points, their correspondence between the two images, and the
peers (``cv2.fitEllipse`` / ``fitEllipseAMS`` on the same edge points)."""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass

import cv2
import numpy as np
import pytest

from sim_robot import names as N
from sim_robot.scene.board import HOLES
from tests.unit.vision.assembly_scene import AssemblyScene, Truth, hole_radius_m, peg_radius_m
from vservo.cell.board import BOARD_PLATE_SIZE_M
from vservo.vision.assembly import TangentFeature, hole_feature, peg_feature, plate_lines
from vservo.vision.board import find_plate
from vservo.vision.half_ellipse import Ellipse, tangent_point
from vservo.vs import project
from vservo.vs.lines import triangulate

PAIRS = ((N.PEG_CYLINDER_LARGE, N.HOLE_CIRCLE_LARGE), (N.PEG_CYLINDER_SMALL, N.HOLE_CIRCLE_SMALL))
POSES = {N.PEG_CYLINDER_LARGE: ((0.05, (0.0, 0.0)), (0.02, (0.006, -0.005))),
         N.PEG_CYLINDER_SMALL: ((0.02, (0.0, 0.0)), (0.05, (0.006, -0.005)))}
"""(hover m, (x, y) offset m) of the bottom face from the hole's centre: each peg aligned
at one height and off at the other (the servo's start and end heights)."""
PREDICTION_ERROR_M = np.array([0.003, -0.002, 0.002])
"""The bottom face's circle as the controller would predict it: the grasp's and the
calibration's errors, a few millimetres."""
_CENTRES = {h.name: h.centre_m for h in HOLES}


@dataclass(frozen=True)
class Case:
    peg: str
    hover_m: float
    offset_m: tuple[float, float]
    camera: int
    truth: Truth
    hole: TangentFeature
    hole_parallel: TangentFeature
    peg_feature: TangentFeature
    vanishing_h: np.ndarray


def _cases() -> Iterator[Case]:
    sc = AssemblyScene()
    rng = np.random.default_rng(7)
    try:
        # the board is found before the peg comes near (as the job looks at it first: a
        # peg in front of the plate's far edge hides what find_plate needs)
        plates = [plate_lines(find_plate(im), BOARD_PLATE_SIZE_M) for im in sc.render()]
        for peg, hole in PAIRS:
            for hover, off in POSES[peg]:
                t = sc.hold(peg, hole, hover, off)
                imgs = sc.render(float(rng.uniform(0.6, 1.4)), int(rng.integers(1 << 16)))
                th = np.linspace(0.0, 2.0 * math.pi, 64, endpoint=False)
                circle = t.bottom_centre_base_m + peg_radius_m(peg) * np.column_stack(
                    [np.cos(th), np.sin(th), np.zeros_like(th)]) + PREDICTION_ERROR_M
                for i, (im, pl) in enumerate(zip(imgs, plates, strict=True)):
                    hf = hole_feature(im, pl, _CENTRES[hole], hole_radius_m(hole))
                    hp = hole_feature(im, pl, _CENTRES[hole], hole_radius_m(hole),
                                      rule="parallel")  # fmt: skip
                    pred = sc.cam(N.STEREO_CAMERAS[i]).image_points(circle)
                    pf = peg_feature(im, pl, pred, exclude=hf.half.ellipse)
                    yield Case(peg, hover, off, i, t, hf, hp, pf, pl.vanishing_h)
    finally:
        sc.close()


@pytest.fixture(scope="module")
def cases() -> list[Case]:
    return list(_cases())


def _err(c: Case, which: str) -> np.ndarray:
    if which == "peg":
        return np.abs(c.peg_feature.tangent_px - c.truth.peg_tangent_px[c.camera])
    f = c.hole if which == "hole" else c.hole_parallel
    return np.abs(f.tangent_px - c.truth.hole_tangent_px[c.camera])


def test_plate_edges_are_the_true_ones(cases: list[Case]) -> None:
    for c in cases[::4]:
        near = c.truth.near_edge_px[c.camera]
        v_true = np.cross(np.cross([*near[0], 1.0], [*near[1], 1.0]),
                          np.cross([*c.truth.far_edge_px[c.camera][0], 1.0],
                                   [*c.truth.far_edge_px[c.camera][1], 1.0]))  # fmt: skip
        # the vanishing point's direction from the hole, to a few tenths of a degree
        h = c.truth.hole_tangent_px[c.camera]

        def towards(v: np.ndarray, h: np.ndarray = h) -> float:
            return math.atan2(v[1] - h[1] * v[2], v[0] - h[0] * v[2])

        d = math.remainder(towards(c.vanishing_h) - towards(v_true), math.pi)
        assert abs(d) < math.radians(0.3), math.degrees(d)


def test_hole_tangent_points_within_a_fifth_of_a_pixel(cases: list[Case]) -> None:
    e = np.array([_err(c, "hole") for c in cases])
    assert e.max() < 0.25, e.max(axis=0)
    assert np.median(e, axis=0).max() < 0.12


def test_vanishing_point_beats_the_papers_translated_line(cases: list[Case]) -> None:
    """The paper translates the bottom line keeping its image orientation; where the
    board's edges converge that lands 0.2-0.3 px beside the true tangent point in x."""
    ours = np.median([_err(c, "hole")[0] for c in cases])
    paper = np.median([_err(c, "parallel")[0] for c in cases])
    assert ours < 0.6 * paper, (ours, paper)


def test_peg_tangent_points(cases: list[Case]) -> None:
    e = np.array([_err(c, "peg") for c in cases])
    aligned = np.array([_err(c, "peg") for c in cases if c.offset_m == (0.0, 0.0)])
    assert aligned.max() < 0.55, aligned.max(axis=0)
    assert e.max() < 0.9, e.max(axis=0)
    assert np.median(e, axis=0).max() < 0.25


def test_tangent_points_correspond_between_the_images(cases: list[Case]) -> None:
    """Triangulated with the true cameras, the two images' tangent points are the scene
    point the true ones are (Fig. 10(b)): the stereo depth of a 0.1 px error is ~1 mm
    here (the cameras are 1.4 m away and 0.27 m apart)."""
    sc = AssemblyScene()
    try:
        P = [sc.cam(n).P for n in N.STEREO_CAMERAS]
    finally:
        sc.close()
    by_pose: dict[tuple[str, float, tuple[float, float]], list[Case]] = {}
    for c in cases:
        by_pose.setdefault((c.peg, c.hover_m, c.offset_m), []).append(c)
    for (_peg, _h, _o), (left, right) in by_pose.items():
        t = left.truth
        X = triangulate(P, [left.peg_feature.tangent_px, right.peg_feature.tangent_px])
        X_true = triangulate(P, list(t.peg_tangent_px))
        assert np.linalg.norm(X - X_true) < 2.5e-3
        H = triangulate(P, [left.hole.tangent_px, right.hole.tangent_px])
        H_true = triangulate(P, list(t.hole_tangent_px))
        assert np.linalg.norm(H - H_true) < 1.5e-3
        # the ellipses' centres (``rule="centre"``) are the circles' centres' images
        for c, Pc in ((left, P[0]), (right, P[1])):
            for f, X, tol in ((c.hole, t.hole_centre_base_m, 0.3),
                              (c.peg_feature, t.bottom_centre_base_m, 0.5)):  # fmt: skip
                off = np.hypot(*(np.asarray(f.half.ellipse.centre_px) - project(Pc, X)))
                assert off < tol, (c.peg, c.hover_m, c.camera, off)


def _peer(pts: np.ndarray, fit: str) -> Ellipse:
    (cx, cy), (w, h), ang = getattr(cv2, fit)(pts.astype(np.float32))
    a, b, th = w / 2, h / 2, math.radians(ang)
    if b > a:
        a, b, th = b, a, th + math.pi / 2
    return Ellipse((cx, cy), a, b, math.remainder(th, math.pi))


@pytest.mark.parametrize("fit", ["fitEllipse", "fitEllipseAMS"])
def test_peers_on_the_same_edge_points(cases: list[Case], fit: str) -> None:
    """OpenCV's fits of the same inliers give the same hole tangent points (the half is
    well seen); ours is no worse than theirs against the truth."""
    ours, peer, gap = [], [], []
    for c in cases:
        p = tangent_point(_peer(c.hole.half.inliers_px, fit), c.vanishing_h)
        gap.append(float(np.hypot(*(p - c.hole.tangent_px))))
        peer.append(float(np.hypot(*(p - c.truth.hole_tangent_px[c.camera]))))
        ours.append(float(np.hypot(*(c.hole.tangent_px - c.truth.hole_tangent_px[c.camera]))))
    assert np.median(gap) < 0.15
    assert np.median(ours) <= np.median(peer) + 0.02
