"""The standardised inspection view of Section 7 (Fig. 8(b)), rendered in-process, with the
held object's true face projected (ground truth: tests only).

The realistic cell (shadows, texture, antialiasing, defocus, sensor noise, lens distortion;
the arm's kinematic error off). The robot holds a peg between its fingers and shows its
bottom face to the LEFT camera: the face centre on the camera's true optical axis, the
object's axis along it, the fingers orthogonal to it and (up to ``roll_rad``) along the
image's down direction, the object between them 5 mm above their tips, the face 45 mm
nearer the camera than the tip; zoom 30 mm, focus at the face. The face sits where the
calibration's sharp-view reference puts it, 0.10 m towards the camera (as
``/work/diag/inspect_view.py``). The background is taken with the waist swung by 90 deg,
which takes the whole arm out of the image (the base column it turns on stays).
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, replace

os.environ.setdefault("MUJOCO_GL", "egl")

import cv2
import mujoco
import numpy as np

from sim_robot import names as N
from sim_robot.physics import CellPhysics
from sim_robot.render import StereoRenderer
from sim_robot.scene import SceneConfig
from sim_robot.scene.objects import TABLE_OBJECTS
from sim_robot.truth import CameraTruth, camera_matrices

REFERENCE_BASE_M = (0.5500003778985163, 0.00021249527454951078, 0.45100408049058394)
"""The left camera's sharp-view reference of a calibration run (``cal8.json``); only its
distance from the camera is used, along the camera's true axis."""
FACE_OFFSET_M = -0.10
"""The face's place along the axis from that reference (negative: towards the camera)."""
ZOOM_M = 0.030
FACE_BEFORE_TIP_M = 0.045
"""How far the face stands out of the fingers towards the camera."""
ABOVE_TIP_M = 0.005
"""Gap between the object's lowest point and the finger tips."""
WAIST_SWING_RAD = math.pi / 2
PARK_M = (3.0, 3.0, 0.1)
NOISE_SIGMA = 0.5
_OBJECTS = {o.name: o for o in TABLE_OBJECTS}


def _axis_angle(axis: np.ndarray, angle_rad: float) -> np.ndarray:
    """(3, 3) rotation by ``angle_rad`` about the unit vector along ``axis``."""
    k = np.asarray(axis, float) / np.linalg.norm(axis)
    K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + math.sin(angle_rad) * K + (1.0 - math.cos(angle_rad)) * K @ K


@dataclass(frozen=True)
class Hold:
    """Where the hand and the object are."""

    body: str | None
    tip_m: np.ndarray
    """(3,) hand tip (base frame)."""
    R_tool: np.ndarray
    """(3, 3) tool axes: x along the optical axis (away), z along the fingers (down)."""
    opening_m: float
    face_base_m: np.ndarray | None
    """(K, 3) the object's face outline (base frame); None for the empty hand."""


class InspectionScene:
    """Physics and renderer of the realistic cell for inspection views."""

    def __init__(self) -> None:
        self.cfg = replace(SceneConfig.realistic(), kinematic_error_scale=0.0)
        self.ph = CellPhysics(self.cfg)
        self.r = StereoRenderer(self.ph.model, self.cfg)
        self.ph.set_optics(ZOOM_M, 0.017)
        self._park_all()
        self.ph.forward()
        self.cam: CameraTruth = camera_matrices(
            self.ph.model, self.ph.data, N.CAM_LEFT, self.cfg.distortion_k1
        )
        axis = self.cam.axis_base
        ref = np.asarray(REFERENCE_BASE_M)
        self.face_distance_m = float((ref - self.cam.C_base_m) @ axis) + FACE_OFFSET_M
        self.face_centre_m = self.cam.C_base_m + self.face_distance_m * axis
        down = self.cam.R_cam_base[1]  # the image's y (down) in the base frame
        down = down - (down @ axis) * axis
        self._down = down / np.linalg.norm(down)
        self._q = self.ph.arm_q()
        g = self.ph.model
        self._grip_qadr = [int(g.jnt_qposadr[g.joint(n).id]) for n in N.GRIPPER_JOINTS]
        self.hold: Hold | None = None

    def close(self) -> None:
        self.r.close()

    def _park_all(self) -> None:
        for b in N.TABLE_OBJECTS:
            self.ph.place_body(b, np.asarray(PARK_M), np.array([1.0, 0.0, 0.0, 0.0]))

    def _tool_frame(self, roll_rad: float) -> np.ndarray:
        x = self.cam.axis_base
        z0 = self._down
        y0 = np.cross(z0, x)
        c, s = math.cos(roll_rad), math.sin(roll_rad)
        return np.column_stack([x, -s * z0 + c * y0, c * z0 + s * y0])

    def _place_hand(self, tip: np.ndarray, R: np.ndarray, opening_m: float) -> None:
        q = self.ph.kinematics.ik(tip, R, self._q, max_iter=400)
        if not q.converged:
            raise RuntimeError("no IK solution for the inspection view")
        self._q = q.q
        self.ph.set_arm_q(q.q)
        self.ph.set_gripper_target(opening_m)
        self.ph.data.qpos[self._grip_qadr] = opening_m / 2
        self.ph.forward()

    def show(self, body: str, yaw_rad: float = 0.0, roll_rad: float = 0.0,
             tilt_rad: float = 0.0, tilt_dir_rad: float = 0.0) -> Hold:  # fmt: skip
        """Hold ``body`` (its face at the view's place, turned ``yaw_rad`` about its axis),
        the fingers touching it, the hand rolled ``roll_rad`` about the optical axis.

        ``tilt_rad``: the object's axis off the line of sight, about the axis at
        ``tilt_dir_rad`` from the grip axis (the fingers' closing direction, ~ the image's
        x) towards the fingers' direction (~ the image's y). The part about the grip axis
        turns the object in the jaws (its weight; about the grip point), the part about the
        fingers' direction turns the hand with it (the arm's kinematic error; about the face
        centre): the jaws keep touching the object's sides either way."""
        obj = _OBJECTS[body]
        R = self._tool_frame(roll_rad)
        t_grip, t_hand = tilt_rad * math.cos(tilt_dir_rad), tilt_rad * math.sin(tilt_dir_rad)
        if t_hand:
            R = _axis_angle(R[:, 2], t_hand) @ R
        # body frame: z = tool x (the face at body z = -h faces the camera), x = tool z
        Rb = np.column_stack([R[:, 2], -R[:, 1], R[:, 0]])
        c, s = math.cos(yaw_rad), math.sin(yaw_rad)
        Rb = Rb @ np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        ol = obj.outline_m(96) @ np.array([[c, s], [-s, c]])  # outline turned by the yaw
        tz, ty = ol[:, 0], -ol[:, 1]  # its tool z and y
        width = float(ty.max() - ty.min())
        origin_tool = np.array([-FACE_BEFORE_TIP_M, -(ty.max() + ty.min()) / 2,
                                -ABOVE_TIP_M - tz.max()])  # fmt: skip
        # the face centre (the body origin on the face) on the optical axis
        tip = self.face_centre_m - R @ origin_tool
        self._park_all()
        self._place_hand(tip, R, width)
        centre = self.face_centre_m + obj.half_height_m * R[:, 0]
        if t_grip:
            Rt = _axis_angle(R[:, 1], t_grip)
            grip = self.face_centre_m + FACE_BEFORE_TIP_M * R[:, 0]
            centre = grip + Rt @ (centre - grip)
            Rb = Rt @ Rb
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, Rb.reshape(-1))
        self.ph.place_body(body, centre, quat)
        self.ph.forward()
        ol0 = obj.outline_m(192)
        face_b = np.column_stack([ol0, np.full(len(ol0), -obj.half_height_m)])
        self.hold = Hold(body, tip, R, width, centre + face_b @ Rb.T)
        return self.hold

    def show_empty(self, opening_m: float, roll_rad: float = 0.0,
                   like: str = N.PEG_CUBOID_SQUARE) -> Hold:  # fmt: skip
        """The empty hand where it holds ``like`` (unturned), opened to ``opening_m``."""
        h = self.show(like, 0.0, roll_rad)
        self._park_all()
        self.ph.set_gripper_target(opening_m)
        self.ph.data.qpos[self._grip_qadr] = opening_m / 2
        self.ph.forward()
        self.hold = Hold(None, h.tip_m, h.R_tool, opening_m, None)
        return self.hold

    def render(self, light_level: float = 1.0, seed: int = 0) -> np.ndarray:
        """(H, W) uint8 left image, focused at the face."""
        self.ph.set_light_level(light_level)
        self.ph.forward()
        return self.r.render_mono(self.ph.data, N.CAM_LEFT, self.face_distance_m, NOISE_SIGMA,
                                  np.random.default_rng(seed))  # fmt: skip

    def render_lights(self, levels: Sequence[float], seeds: Sequence[int]) -> list[np.ndarray]:
        """:meth:`render` at each light level (and noise seed) of one unchanged scene: the
        OpenGL image is rendered once (the light level only scales it: ``render_mono``
        steps 2-6 are redone per level)."""
        with self._gl_once():
            return [self.render(lv, sd) for lv, sd in zip(levels, seeds, strict=True)]

    @contextmanager
    def _gl_once(self) -> Iterator[None]:
        r = self.r
        gl = r._render
        done: dict[tuple[object, ...], tuple[np.ndarray, np.ndarray]] = {}

        def once(data: mujoco.MjData, cam: str, depth: bool, spot: bool,
                 margin: int = 0) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
            key = (cam, depth, spot, margin)
            if key not in done:
                rgb, zb = gl(data, cam, depth, spot, margin)
                done[key] = (rgb.copy(), zb.copy())
            rgb, zb = done[key]
            return rgb.copy(), zb.copy()

        r._render = once  # type: ignore[method-assign]
        try:
            yield
        finally:
            del r._render

    def render_background(self, light_level: float = 1.0, seed: int = 0) -> np.ndarray:
        """The same view with the arm swung out of it (and the held object with it)."""
        return self.render_backgrounds([light_level], [seed])[0]

    def render_backgrounds(self, levels: Sequence[float], seeds: Sequence[int]) -> list[np.ndarray]:
        """:meth:`render_background` at each light level (one OpenGL render)."""
        q = self.ph.arm_q()
        saved = {b: self.ph.body_pose(b) for b in N.TABLE_OBJECTS}
        self._park_all()
        self.ph.set_arm_q(q + np.array([WAIST_SWING_RAD, 0, 0, 0, 0, 0]))
        img = self.render_lights(levels, seeds)
        self.ph.set_arm_q(q)
        for b, (p, Rm) in saved.items():
            qt = np.zeros(4)
            mujoco.mju_mat2Quat(qt, np.ascontiguousarray(Rm).reshape(-1))
            self.ph.place_body(b, p, qt)
        self.ph.forward()
        return img

    def true_face_mask(self) -> np.ndarray:
        """(H, W) bool: the pixels whose centre the held object's face covers."""
        if self.hold is None or self.hold.face_base_m is None:
            raise RuntimeError("no object held")
        px = self.cam.image_points(self.hold.face_base_m)
        m = np.zeros((self.cam.height_px, self.cam.width_px), np.uint8)
        cv2.fillPoly(m, [np.round(px * 16).astype(np.int32)], 1, cv2.LINE_8, shift=4)
        return m.astype(bool)

    def tip_px(self) -> np.ndarray:
        """(2,) the true hand tip projected."""
        assert self.hold is not None
        return self.cam.image_points(self.hold.tip_m)[0]
