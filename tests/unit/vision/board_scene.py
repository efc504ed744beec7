"""Left-camera images of the real simulated board at the board view, rendered in-process,
with each hole's true place and outline (ground truth: tests only).

The realistic cell (texture, shadows, antialiasing, sensor noise, lens distortion; the arm's
kinematic error off) with the head at ``vservo.cell.BOARD_VIEW``: the nominal pan/tilt plus
the view's offsets, the view's zoom and focus. The true outlines are drawn from the board's
own geometry (``sim_robot.scene.board.HOLES``) in the plate frame.
"""

from __future__ import annotations

import math
import os
from dataclasses import replace

os.environ.setdefault("MUJOCO_GL", "egl")

import cv2
import numpy as np

from sim_robot import names as N
from sim_robot.physics import CellPhysics
from sim_robot.render import StereoRenderer
from sim_robot.scene import SceneConfig
from sim_robot.scene.board import HOLES, HolePart
from vservo.cell.board import BOARD_VIEW, BoardView

_SUPERSAMPLE = 8


class BoardScene:
    """Physics and renderer of the realistic cell, the head at a board view."""

    def __init__(self, view: BoardView = BOARD_VIEW) -> None:
        self.cfg = replace(SceneConfig.realistic(), kinematic_error_scale=0.0)
        self.ph = CellPhysics(self.cfg)
        self.r = StereoRenderer(self.ph.model, self.cfg)
        self.nominal = self.ph.head_q()
        self.set_view(view)

    def close(self) -> None:
        self.r.close()

    def set_view(self, view: BoardView) -> None:
        pan, tilt, verg = self.nominal
        self.view = view
        self.ph.set_head_q(pan + view.pan_offset_rad, tilt + view.tilt_offset_rad, verg)
        self.ph.set_optics(view.focal_length_m, view.focal_length_m)

    def render_left(self, light_level: float = 1.0, seed: int = 0) -> np.ndarray:
        """(480, 640) uint8 left image (defocused at the view's focus, sensor noise)."""
        self.ph.set_light_level(light_level)
        self.ph.forward()
        return self.r.render_mono(
            self.ph.data, N.CAM_LEFT, self.view.focus_distance_m, 0.0, np.random.default_rng(seed)
        )

    def true_centres_plate_m(self) -> dict[str, np.ndarray]:
        """Hole -> its site (the opening's centre of area) in the plate frame (2,) (x, y) m:
        origin at the plate centre, axes along the plate's edges (the board body's x, y)."""
        p, R = self.ph.body_pose(N.BOARD)
        out = {}
        for h in N.BOARD_HOLES:
            sid = self.ph.model.site(h).id
            out[h] = (R.T @ (np.asarray(self.ph.data.site_xpos[sid]) - p))[:2]
        return out


def _part_polygon_m(part: HolePart, centre_m: tuple[float, float]) -> np.ndarray:
    """(K, 2) outline (x, y) in the plate frame of one geom of an opening."""
    x0, y0 = centre_m[0] + part.offset_m[0], centre_m[1] + part.offset_m[1]
    if part.kind == "cylinder":
        a = np.linspace(0.0, 2.0 * math.pi, 720, endpoint=False)
        pts = part.size[0] * np.column_stack([np.cos(a), np.sin(a)])
    elif part.kind == "box":
        hx, hy = part.size
        pts = np.array([[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy]])
    else:  # equilateral triangle, centroid at the origin, one vertex towards +x
        a = 2.0 * math.pi * np.arange(3) / 3
        pts = part.size[0] / math.sqrt(3.0) * np.column_stack([np.cos(a), np.sin(a)])
    return pts + np.array([x0, y0])


def true_mask(name: str, m_per_px: float, margin_px: int = 8) -> np.ndarray:
    """(H, W) uint8 0/255 mask of hole ``name``'s true opening at ``m_per_px``, drawn as the
    rectified view lays it out (rows along the plate's x, columns along y); a pixel is
    inside when the opening covers at least half of it."""
    spec = next(h for h in HOLES if h.name == name)
    polys = [_part_polygon_m(p, spec.centre_m) for p in spec.parts]
    allp = np.vstack(polys)
    lo = allp.min(axis=0)
    rows = math.ceil((allp[:, 0].max() - lo[0]) / m_per_px) + 2 * margin_px
    cols = math.ceil((allp[:, 1].max() - lo[1]) / m_per_px) + 2 * margin_px
    k = _SUPERSAMPLE
    fine = np.zeros((rows * k, cols * k), np.uint8)
    for poly in polys:
        # (col, row) of fine pixel centres: coarse pixel centres at integers
        # 0.3 px off the grid: no straight edge on pixel centres (half-covered pixels)
        rc = (poly - lo) / m_per_px + margin_px + 0.3
        q = np.column_stack([rc[:, 1], rc[:, 0]]) * k + (k - 1) / 2.0
        cv2.fillPoly(fine, [np.round(q * 16).astype(np.int32)], 1, shift=4)
    cover = cv2.resize(fine.astype(np.float32), (cols, rows), interpolation=cv2.INTER_AREA)
    return np.where(cover >= 0.5 - 1e-6, 255, 0).astype(np.uint8)


def true_area_m2(name: str, m_per_px: float = 1e-4) -> float:
    """Area of hole ``name``'s opening (its mask at 0.1 mm: within 0.3 %)."""
    return float(np.count_nonzero(true_mask(name, m_per_px))) * m_per_px**2
