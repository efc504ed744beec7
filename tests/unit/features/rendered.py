"""Images of the real simulated scene, rendered in-process, with the true hand tip and light
spot projected (ground truth: tests only). Shared by the detector tests and the detection
table (``python -m tests.unit.features.detection_table``).

The arm is posed by the simulator's own IK with the fingers down, rotated about the left
camera's optical axis by ``roll_deg`` (Section 7's rotation); the stereo head is nominal.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, replace

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np

from sim_robot import names as N
from sim_robot.kinematics import R_DOWN
from sim_robot.physics import CellPhysics
from sim_robot.render import StereoRenderer
from sim_robot.scene import SceneConfig
from sim_robot.truth import camera_matrices

CALIBRATION_GRID = tuple(
    (ix, iy, iz)
    for ix in (-0.5, 0.0, 0.5)
    for iy in (-0.5, -0.25, 0.0, 0.25, 0.5)
    for iz in (-0.5, 0.0, 0.5)
)
"""The 45 calibration places (fractions of the working space about its centre)."""
CORNERS_AND_CENTRE = ((0.0, 0.0, 0.0),) + tuple(
    (sx, sy, sz) for sx in (-0.5, 0.5) for sy in (-0.5, 0.5) for sz in (-0.5, 0.5)
)


@dataclass(frozen=True)
class Shot:
    """One camera's image and the truth in it."""

    img: np.ndarray
    """(H, W) uint8."""
    tip_px: np.ndarray
    """(2,) the true hand tip projected (with the lens distortion of the config)."""
    cam: int
    place: tuple[float, float, float]
    roll_deg: float
    spot_px: np.ndarray | None = None


def rotation(axis: np.ndarray, angle_rad: float) -> np.ndarray:
    """(3, 3) rotation about the unit vector ``axis`` (Rodrigues)."""
    a = np.asarray(axis, float) / np.linalg.norm(axis)
    K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + np.sin(angle_rad) * K + (1 - np.cos(angle_rad)) * K @ K


class Cell:
    """Physics and renderer of one scene configuration."""

    def __init__(self, cfg: SceneConfig) -> None:
        self.cfg = cfg
        self.ph = CellPhysics(cfg)
        self.r = StereoRenderer(self.ph.model, cfg)
        self.q_home = self.ph.arm_q()
        self.rng = np.random.default_rng(1)

    def close(self) -> None:
        self.r.close()

    def project(self, cam: int, p: np.ndarray) -> np.ndarray:
        """True image point (2,) of the base-frame point p in camera ``cam`` (0 left), lens
        distortion included (where the image shows it)."""
        k1 = float(self.cfg.distortion_k1)
        t = camera_matrices(self.ph.model, self.ph.data, N.STEREO_CAMERAS[cam], k1)
        return t.image_points(p)[0]

    def pose(self, frac: tuple[float, float, float], roll_deg: float) -> bool:
        """Hand tip to the place ``frac`` of the working space, fingers rolled; False when
        the arm cannot reach it."""
        c = np.asarray(self.cfg.ws_centre_base_m)
        p = c + np.asarray(frac) * np.asarray(self.cfg.ws_size_m)
        axis = camera_matrices(self.ph.model, self.ph.data, N.CAM_LEFT).axis_base
        R = rotation(axis, np.radians(roll_deg)) @ R_DOWN
        for q0 in (self.q_home, self.ph.arm_q()):
            res = self.ph.kinematics.ik(p, R, q0)
            if res.converged:
                self.ph.set_arm_q(res.q)
                return True
        return False

    def shots(
        self, places: tuple[tuple[float, float, float], ...], roll_deg: float = 0.0,
        noise_sigma: float = 0.5,
    ) -> list[Shot]:  # fmt: skip
        """Both cameras' images at every reachable place."""
        out: list[Shot] = []
        for frac in places:
            if not self.pose(frac, roll_deg):
                continue
            imgs = self.r.render_stereo(self.ph.data, None, noise_sigma, self.rng)
            tip, _ = self.ph.hand_tip_pose()
            for cam, img in enumerate(imgs):
                out.append(Shot(img, self.project(cam, tip), cam, frac, roll_deg))
        return out

    def spot_shots(self, places_m: np.ndarray, noise_sigma: float = 0.5) -> list[tuple[Shot, Shot]]:
        """(spot on, spot off) pairs per camera with the arm parked upright out of the way."""
        self.ph.set_arm_q(np.zeros(6))
        out: list[tuple[Shot, Shot]] = []
        try:
            for p in places_m:
                self.ph.set_light_spot(None)
                off = self.r.render_stereo(self.ph.data, None, noise_sigma, self.rng)
                self.ph.set_light_spot(p)
                on = self.r.render_stereo(self.ph.data, None, noise_sigma, self.rng)
                for cam in (0, 1):
                    uv = self.project(cam, p)
                    z = (0.0, 0.0, 0.0)
                    out.append((Shot(on[cam], uv, cam, z, 0.0, uv), Shot(off[cam], uv, cam, z, 0.0)))
        finally:
            self.ph.set_light_spot(None)
            self.ph.set_arm_q(self.q_home)
        return out


def realistic_config() -> SceneConfig:
    """The simulator's realistic cell (every realism element) with the arm's kinematic error
    off (the truth follows the real tip anyway; this keeps the poses of the two configs
    alike)."""
    return replace(SceneConfig.realistic(), kinematic_error_scale=0.0)
