"""Rendered images of the realistic cell with the head disturbed (pan, tilt, zoom) and the
hand aimed at a chosen pixel of one camera: the fingers at an image border or far off the
optical axis (ground truth: tests only). Shared by test_handtip_border.py and
test_handtip_offaxis.py.

As the features service does, each camera's detector takes its finger-tip template at set-up,
at the nominal head with the hand at the working-space centre (:meth:`ViewCell.detector`
gives a fresh copy of it per image, so no image's tracking state leaks into the next).
"""

from __future__ import annotations

import os
from copy import deepcopy
from dataclasses import dataclass

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np

from services.features.handtip import HandTipDetector, HandTipParams
from sim_robot import names as N
from sim_robot.kinematics import R_DOWN
from sim_robot.physics import CellPhysics
from sim_robot.render import StereoRenderer, undistort_points
from sim_robot.scene import SceneConfig, camera_profile
from sim_robot.truth import CameraTruth, camera_matrices
from vservo.lab.detection_views import HeadView, classify, set_view

FOCUS_M = (1.4, 1.4)
"""The cell's focus distances (the head's focus is not changed with the zoom)."""


@dataclass(frozen=True)
class ViewShot:
    """One camera's image with the hand where it was aimed, and the truth."""

    img: np.ndarray
    """(H, W) uint8."""
    tip_px: np.ndarray
    """(2,) the true hand tip projected (lens distortion included)."""
    cam: int
    truth: dict[str, object]
    """:func:`vservo.lab.detection_views.classify` of this image: class, margins, sides."""


class ViewCell:
    """The realistic cell of camera profile ``camera`` (kinematic error off: the truth is
    the real tip anyway) with detectors set up at the nominal head."""

    def __init__(self, camera: str) -> None:
        cfg = SceneConfig(stereo=camera_profile(camera)).with_realism("on")
        self.cfg = cfg
        self.ph = CellPhysics(cfg)
        self.r = StereoRenderer(self.ph.model, cfg)
        self.rng = np.random.default_rng(7)
        params = HandTipParams(end_face_depth_mm=1e3 * cfg.finger_end_face_m)
        imgs = self.r.render_stereo(self.ph.data, FOCUS_M, 0.5, self.rng)
        self._dets = []
        for img in imgs:
            det = HandTipDetector(params)
            res = det.detect(img)
            assert res.found, res.reason
            det.acquire_template(img, res)
            det.forget()
            self._dets.append(det)

    def close(self) -> None:
        self.r.close()

    def detector(self, cam: int) -> HandTipDetector:
        return deepcopy(self._dets[cam])

    def view(self, v: HeadView) -> None:
        """The head at nominal + ``v``; the light spot on the goal (working-space centre)."""
        self.ph.reset_home()
        set_view(self.ph, v)
        self.ph.set_light_spot(np.asarray(self.cfg.ws_centre_base_m))

    def camera(self, cam: int) -> CameraTruth:
        return camera_matrices(self.ph.model, self.ph.data, N.STEREO_CAMERAS[cam],
                               float(self.cfg.distortion_k1))  # fmt: skip

    def place_for(self, cam: int, uv: tuple[float, float]) -> np.ndarray | None:
        """The point (3,) of the working space on the viewing ray of pixel ``uv`` of camera
        ``cam`` nearest the working-space centre; None if the ray misses the space."""
        ct = self.camera(cam)
        xn = np.linalg.solve(ct.K, np.array([uv[0], uv[1], 1.0]))[:2]
        xn = undistort_points(xn, float(self.cfg.distortion_k1))
        d = ct.R_cam_base.T @ np.array([xn[0], xn[1], 1.0])
        d /= np.linalg.norm(d)
        c = np.asarray(self.cfg.ws_centre_base_m)
        t = float((c - ct.C_base_m) @ d)
        half = 0.5 * np.asarray(self.cfg.ws_size_m)
        with np.errstate(divide="ignore", invalid="ignore"):
            a, b = (c - half - ct.C_base_m) / d, (c + half - ct.C_base_m) / d
        t0, t1 = float(np.nanmax(np.minimum(a, b))), float(np.nanmin(np.maximum(a, b)))
        if not t1 > t0 > 0:
            return None
        return np.asarray(ct.C_base_m + min(max(t, t0), t1) * d)

    def look(self, p: np.ndarray | None) -> list[dict[str, object]] | None:
        """Pose the hand tip at ``p`` (fingers down; None: the arm parked upright) and say
        what each camera would show (:func:`classify`), without rendering; None when the arm
        cannot reach ``p``."""
        if p is None:
            self.ph.set_arm_q(np.zeros(6))
        else:
            res = self.ph.kinematics.ik(p, R_DOWN, self.ph.home_arm_q(), max_iter=300)
            if not res.converged:
                return None
            self.ph.set_arm_q(res.q)
        tip, _ = self.ph.hand_tip_pose()
        return [classify(self.ph, self.camera(cam), tip) for cam in (0, 1)]

    def shoot(self, p: np.ndarray | None) -> list[ViewShot]:
        """Both cameras' images with the hand tip at ``p`` ([] when unreachable)."""
        truths = self.look(p)
        if truths is None:
            return []
        imgs = self.r.render_stereo(self.ph.data, FOCUS_M, 0.5, self.rng)
        return [ViewShot(img, np.asarray(t["tip_px"], float), cam, t)
                for cam, (img, t) in enumerate(zip(imgs, truths, strict=True))]  # fmt: skip

    def shoot_one(self, p: np.ndarray, cam: int) -> ViewShot | None:
        """Camera ``cam``'s image alone with the hand tip at ``p`` (None when unreachable)."""
        truths = self.look(p)
        if truths is None:
            return None
        img = self.r.render_mono(self.ph.data, N.STEREO_CAMERAS[cam], FOCUS_M[cam], 0.5,
                                 self.rng)  # fmt: skip
        return ViewShot(img, np.asarray(truths[cam]["tip_px"], float), cam, truths[cam])

    def aim(self, cam: int, uvs: list[tuple[float, float]], cls: str) -> ViewShot | None:
        """Camera ``cam``'s image with the true tip at the first pixel of ``uvs`` where the
        image shows the hand as class ``cls`` (the truth decides; only that one is
        rendered); None if none does."""
        for uv in uvs:
            p = self.place_for(cam, uv)
            if p is None:
                continue
            truths = self.look(p)
            if truths is not None and truths[cam]["class"] == cls:
                return self.shoot_one(p, cam)
        return None


def error_px(shot: ViewShot, det: HandTipDetector) -> tuple[float | None, str]:
    """(distance of the detection from the true tip, px, or None if not found; reason)."""
    r = det.detect(shot.img)
    if not r.found:
        return None, r.reason
    return float(np.hypot(r.x_px - shot.tip_px[0], r.y_px - shot.tip_px[1])), r.reason


def off_axis_places(
    vc: ViewCell, focal_delta_mm: float, angle_deg: float, n: int, tol_deg: float = 1.0
) -> list[tuple[HeadView, int, np.ndarray]]:
    """Up to ``n`` (head view, camera, place) with the hand tip at the place seen
    ``angle_deg`` (+- ``tol_deg``) off that camera's optical axis, its tip >= 60 px inside the
    image (the fingers in view), places of the working space (a 5 x 9 x 5 grid), head views
    over the envelope's pans and tilts at the focal change given; one per view and camera,
    the pans of both signs first."""
    c, half = np.asarray(vc.cfg.ws_centre_base_m), 0.5 * np.asarray(vc.cfg.ws_size_m)
    axes = [np.linspace(-h, h, k) for h, k in zip(half, (5, 9, 5), strict=True)]
    grid = c + np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    out: list[tuple[HeadView, int, np.ndarray]] = []
    for pan in (25.0, -25.0, 20.0, -20.0, 15.0, -15.0, 10.0, -10.0):
        for tilt in (8.0, -8.0, 0.0):
            v = HeadView(pan, tilt, focal_delta_mm)
            vc.view(v)
            for cam in (0, 1):
                ct = vc.camera(cam)
                rays = grid - ct.C_base_m
                ang = np.degrees(np.arccos(np.clip(
                    rays @ ct.axis_base / np.linalg.norm(rays, axis=1), -1.0, 1.0)))
                uv = ct.image_points(grid)
                margin = np.minimum.reduce([uv[:, 0], uv[:, 1], ct.width_px - 1 - uv[:, 0],
                                            ct.height_px - 1 - uv[:, 1]])  # fmt: skip
                ok = np.flatnonzero((np.abs(ang - angle_deg) <= tol_deg) & (margin >= 60.0))
                if ok.size:
                    out.append((v, cam, grid[ok[np.argmin(np.abs(ang[ok] - angle_deg))]]))
                if len(out) >= n:
                    return out
    return out
