"""Stereo images of a peg held upright above a hole of the real simulated board, rendered
in-process at the assembly view, with the true tangent points (ground truth: tests only).

The realistic cell (texture, shadows, antialiasing, defocus, sensor noise, lens distortion;
the arm's kinematic error off) with the head at ``vservo.cell.BOARD_VIEW``. The hand holds
the peg as the grasp left it (Section 6: fingers horizontal, pointing away from the arm's
base, tool x up; the hand tip ``GRASP.height_m`` above the peg's bottom face), both
cameras focused at the hole.

The true tangent point of a horizontal circle (centre c, radius r) for the board's long
edges (direction ``a``, board y) is c + r n, n the horizontal unit vector normal to ``a``
towards the cameras: its tangent is parallel to the edges (paper Fig. 10(b)).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, replace

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np

from sim_robot import names as N
from sim_robot.physics import CellPhysics
from sim_robot.render import StereoRenderer
from sim_robot.scene import SceneConfig
from sim_robot.scene.board import HOLES, PLATE_HALF_SIZE_M
from sim_robot.scene.objects import TABLE_OBJECTS
from sim_robot.truth import CameraTruth, camera_matrices
from vservo.cell import GRASP
from vservo.cell.board import BOARD_VIEW, BoardView

_OBJECTS = {o.name: o for o in TABLE_OBJECTS}
_HOLES = {h.name: h for h in HOLES}
PARK_M = (3.0, 3.0, 0.1)
NOISE_SIGMA = 0.5


@dataclass(frozen=True)
class Truth:
    """What the images show, projected by the true cameras (left, right)."""

    hole_tangent_px: tuple[np.ndarray, np.ndarray]
    """(2,) each: the hole's tangent point."""
    peg_tangent_px: tuple[np.ndarray, np.ndarray]
    """(2,) each: the peg's bottom face's tangent point."""
    near_edge_px: tuple[np.ndarray, np.ndarray]
    """(2, 2) each: the plate top face's near edge's ends."""
    far_edge_px: tuple[np.ndarray, np.ndarray]
    hole_centre_base_m: np.ndarray
    bottom_centre_base_m: np.ndarray


def hole_radius_m(hole: str) -> float:
    part = _HOLES[hole].parts[0]
    assert part.kind == "cylinder", hole
    return float(part.size[0])


def peg_radius_m(peg: str) -> float:
    kind, d = _OBJECTS[peg].outline
    assert kind == "circle", peg
    return float(d[0])


class AssemblyScene:
    """Physics and renderer of the realistic cell, the head at the assembly view."""

    def __init__(self, view: BoardView = BOARD_VIEW) -> None:
        self.cfg = replace(SceneConfig.realistic(), kinematic_error_scale=0.0)
        self.ph = CellPhysics(self.cfg)
        self.r = StereoRenderer(self.ph.model, self.cfg)
        pan, tilt, verg = self.ph.head_q()
        self.view = view
        self.ph.set_head_q(pan + view.pan_offset_rad, tilt + view.tilt_offset_rad, verg)
        self.ph.set_optics(view.focal_length_m, view.focal_length_m)
        self._q = self.ph.arm_q()
        self._park_all()
        self.ph.forward()
        g = self.ph.model
        self._grip_qadr = [int(g.jnt_qposadr[g.joint(n).id]) for n in N.GRIPPER_JOINTS]

    def close(self) -> None:
        self.r.close()

    def cam(self, name: str) -> CameraTruth:
        return camera_matrices(self.ph.model, self.ph.data, name, self.cfg.distortion_k1)

    def _park_all(self) -> None:
        for b in N.TABLE_OBJECTS:
            self.ph.place_body(b, np.asarray(PARK_M), np.array([1.0, 0.0, 0.0, 0.0]))

    def hole_centre_base_m(self, hole: str) -> np.ndarray:
        return np.array(self.ph.data.site_xpos[self.ph.model.site(hole).id])

    def hold(self, peg: str, hole: str, hover_m: float, offset_xy_m: tuple[float, float] = (0, 0)
             ) -> Truth:  # fmt: skip
        """The peg's bottom face ``hover_m`` above the plate, its centre ``offset_xy_m``
        (base x, y) from the hole's; the fingers pointing away from the base."""
        obj = _OBJECTS[peg]
        h = self.hole_centre_base_m(hole)
        bottom = h + np.array([offset_xy_m[0], offset_xy_m[1], hover_m])
        rad = peg_radius_m(peg)
        u = np.array([bottom[0], bottom[1], 0.0])
        u /= np.linalg.norm(u)
        n = np.cross([0.0, 0.0, 1.0], u)
        R = np.column_stack([[0.0, 0.0, 1.0], n, u])
        tip = bottom + np.array([0.0, 0.0, GRASP.height_m]) + (rad + GRASP.tip_beyond_m) * u
        # from the last hold, to the arm driver's tolerances (the nearest-solution search
        # with its seven seeds takes a second)
        q = self.ph.kinematics.ik(tip, R, self._q, pos_tol_m=1e-6, rot_tol_rad=1e-4,
                                  max_iter=300)  # fmt: skip
        if not q.converged:
            q = self.ph.kinematics.ik_nearest(tip, R, self._q)
        if q.pos_err_m > 1e-4 or q.rot_err_rad > 0.01:
            raise RuntimeError(f"no IK for the hold ({q.pos_err_m:.4f} m, {q.rot_err_rad:.3f})")
        self._q = q.q
        self.ph.set_arm_q(q.q)
        self.ph.data.qpos[self._grip_qadr] = rad
        self._park_all()
        self.ph.place_body(peg, bottom + np.array([0.0, 0.0, obj.half_height_m]),
                           np.array([1.0, 0.0, 0.0, 0.0]))  # fmt: skip
        self.ph.forward()
        return self.truth(peg, hole, bottom)

    def truth(self, peg: str, hole: str, bottom_base_m: np.ndarray) -> Truth:
        p, Rb = self.ph.body_pose(N.BOARD)
        a = Rb[:, 1]
        n = np.array([a[1], -a[0], 0.0])  # horizontal, normal to the long edges
        cams = [self.cam(c) for c in N.STEREO_CAMERAS]
        if n @ (cams[0].C_base_m - p) < 0:
            n = -n
        hc = self.hole_centre_base_m(hole)
        hx, hy, _ = PLATE_HALF_SIZE_M
        xs = Rb[:, 0] * hx
        near = np.array([p + xs - hy * a, p + xs + hy * a])
        if n @ xs < 0:
            near = near - 2 * xs
        far = near - 2 * np.sign(n @ xs) * xs
        left, right = cams

        def both(X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            return left.image_points(X), right.image_points(X)

        hole_t = hc + hole_radius_m(hole) * n
        peg_t = np.asarray(bottom_base_m, float) + peg_radius_m(peg) * n
        (hl, hr), (pl, pr) = both(hole_t[None]), both(peg_t[None])
        return Truth((hl[0], hr[0]), (pl[0], pr[0]), both(near), both(far), hc,
                     np.asarray(bottom_base_m, float))

    def render(self, light_level: float = 1.0, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
        """(480, 640) uint8 left and right images, focused at the view's focus."""
        self.ph.set_light_level(light_level)
        self.ph.forward()
        f = self.view.focus_distance_m
        return self.r.render_stereo(self.ph.data, (f, f), NOISE_SIGMA, np.random.default_rng(seed))

    def put_board(self, dx_m: float, dy_m: float, yaw_deg: float) -> None:
        """The board moved on the table by (dx, dy) and turned about the vertical."""
        c, s = math.cos(math.radians(yaw_deg) / 2), math.sin(math.radians(yaw_deg) / 2)
        home = np.array(self.ph.model.body(N.BOARD).pos)
        self.ph.place_body(N.BOARD, home + np.array([dx_m, dy_m, 0.0]),
                           np.array([c, 0.0, 0.0, s]))  # fmt: skip
        self.ph.forward()
