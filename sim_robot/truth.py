"""Ground-truth camera models of the simulated cell (EVALUATION ONLY).

Nothing that controls the robot may import this module: the servoing system has to estimate
its projection matrices itself (paper, Section 4). Tests and evaluation scripts use it to
check detectors and estimated matrices against the truth.

Conventions (OpenCV): camera frame x right, y down, z forward (along the optical axis);
pixel coordinates with the CENTRE of pixel (0, 0) at (0, 0), x to the right, y down, so the
principal point of a centred sensor is ((W-1)/2, (H-1)/2). ``P = K [R | t]`` maps homogeneous
base-frame points to homogeneous pixels.

What MuJoCo renders with (checked in tests/unit/test_sim_render.py): for a camera with a
non-zero ``cam_sensorsize`` the OpenGL frustum is built from ``cam_intrinsic`` (focal length
and principal-point offset, in metres) and ``cam_sensorsize``, ``cam_fovy`` is then ignored;
the frustum spans the sensor exactly onto the W x H viewport whose pixel centres sit at
half-integer window coordinates. Hence fx = f_x / sensor_w * W, fy = f_y / sensor_h * H,
cx = (W - 1)/2 - W * p_x / sensor_w and cy = (H - 1)/2 - H * p_y / sensor_h, p = MuJoCo's
principal offset (a positive p_x moves the principal point LEFT, a positive p_y moves it UP:
measured, see the tests). The camera pose comes from ``data.cam_xpos`` /
``data.cam_xmat`` (MuJoCo camera frame x right, y up, looking along -z), so ``data`` must be
forward-computed (``mj_forward`` or ``mj_kinematics`` + ``mj_camlight``).

Lens distortion: the matrices stay linear (the pinhole camera); with a distorting lens
(``SceneConfig.distortion_k1``) ``dist_coeffs`` carries OpenCV's coefficients
(k1, k2, p1, p2, k3) and :meth:`CameraTruth.image_points` projects through them, which is
where the rendered images show a point.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import mujoco
import numpy as np

from vservo.vs import project as vs_project

# MuJoCo camera frame (x right, y up, z backwards) -> OpenCV camera frame (x right, y down,
# z forward).
_MJ_TO_CV = np.diag([1.0, -1.0, -1.0])


def lens_image_px(xy: np.ndarray, K: np.ndarray, dist_coeffs: Sequence[float]) -> np.ndarray:
    """Pixels (N, 2) of normalised pinhole image points ``xy`` (N, 2) through a lens with
    OpenCV's distortion model (``dist_coeffs`` k1, k2, p1, p2, k3) and intrinsics K (3, 3)."""
    k1, k2, p1, p2, k3 = dist_coeffs
    r2 = (xy * xy).sum(axis=1, keepdims=True)
    radial = 1.0 + k1 * r2 + k2 * r2**2 + k3 * r2**3
    x, y = xy[:, :1], xy[:, 1:]
    xd = x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
    yd = y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y
    return np.hstack([K[0, 0] * xd + K[0, 1] * yd + K[0, 2], K[1, 1] * yd + K[1, 2]])


@dataclass(frozen=True)
class CameraTruth:
    """True pinhole model of one camera at the current state of ``data``."""

    name: str
    K: np.ndarray
    """(3, 3) intrinsic matrix in pixels (OpenCV conventions)."""
    R_cam_base: np.ndarray
    """(3, 3) rotation taking base-frame vectors to the (OpenCV) camera frame."""
    t: np.ndarray
    """(3,) translation: X_cam = R_cam_base @ X_base + t."""
    C_base_m: np.ndarray
    """(3,) camera (optical) centre in the base frame."""
    axis_base: np.ndarray
    """(3,) unit direction of the optical axis (viewing direction) in the base frame."""
    P: np.ndarray
    """(3, 4) projection matrix K [R | t] mapping base-frame points to pixels."""
    width_px: int
    height_px: int
    focal_length_m: float
    pixel_pitch_m: float
    dist_coeffs: tuple[float, float, float, float, float] = (0.0, 0.0, 0.0, 0.0, 0.0)
    """OpenCV's (k1, k2, p1, p2, k3) of the lens; zeros: a pinhole (P is exact then)."""

    def image_points(self, X: np.ndarray) -> np.ndarray:
        """Where the images show base-frame points (N, 3): P, then the lens distortion;
        (N, 2) pixels (equal to ``project(P, X)`` without distortion)."""
        X = np.atleast_2d(np.asarray(X, dtype=float))
        x_cam = X @ self.R_cam_base.T + self.t
        return lens_image_px(x_cam[:, :2] / x_cam[:, 2:3], self.K, self.dist_coeffs)

    def depth(self, X: np.ndarray) -> np.ndarray:
        """Z-depth (distance along the optical axis) of base-frame points (N, 3) -> (N,)."""
        X = np.atleast_2d(np.asarray(X, dtype=float))
        return (X - self.C_base_m) @ self.axis_base

    def axis_distance(self, X: np.ndarray) -> np.ndarray:
        """Distance of base-frame points (N, 3) from the optical axis (line) -> (N,)."""
        X = np.atleast_2d(np.asarray(X, dtype=float))
        v = X - self.C_base_m
        along = v @ self.axis_base
        return np.linalg.norm(v - along[:, None] * self.axis_base, axis=1)


def intrinsic_matrix(model: mujoco.MjModel, cam_id: int) -> np.ndarray:
    """K (3, 3) in pixels for camera ``cam_id`` from the model's intrinsics."""
    w, h = (int(v) for v in model.cam_resolution[cam_id])
    sw, sh = (float(v) for v in model.cam_sensorsize[cam_id])
    if sh <= 0.0:  # fovy camera (no sensor): square pixels, symmetric frustum
        fy = 0.5 * h / np.tan(np.radians(model.cam_fovy[cam_id]) / 2.0)
        return np.array([[fy, 0.0, (w - 1) / 2.0], [0.0, fy, (h - 1) / 2.0], [0.0, 0.0, 1.0]])
    fxm, fym, pxm, pym = (float(v) for v in model.cam_intrinsic[cam_id])
    fx = fxm / sw * w
    fy = fym / sh * h
    cx = (w - 1) / 2.0 - w * pxm / sw
    cy = (h - 1) / 2.0 - h * pym / sh
    return np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])


def camera_matrices(
    model: mujoco.MjModel, data: mujoco.MjData, cam_name: str, distortion_k1: float = 0.0
) -> CameraTruth:
    """True K, pose and P of camera ``cam_name`` for the (forward-computed) state ``data``;
    ``distortion_k1`` is the lens's radial distortion (``SceneConfig.distortion_k1`` for the
    stereo cameras; the overhead camera has none)."""
    cid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, cam_name)
    if cid < 0:
        raise KeyError(f"no camera named {cam_name!r}")
    K = intrinsic_matrix(model, cid)
    C = np.array(data.cam_xpos[cid], dtype=float)
    R_base_mj = np.array(data.cam_xmat[cid], dtype=float).reshape(3, 3)  # columns = cam axes
    R = _MJ_TO_CV @ R_base_mj.T
    t = -R @ C
    P = K @ np.hstack([R, t[:, None]])
    axis = -R_base_mj[:, 2]
    w, h = (int(v) for v in model.cam_resolution[cid])
    sw = float(model.cam_sensorsize[cid][0])
    return CameraTruth(
        name=cam_name,
        K=K,
        R_cam_base=R,
        t=t,
        C_base_m=C,
        axis_base=axis / np.linalg.norm(axis),
        P=P,
        width_px=w,
        height_px=h,
        focal_length_m=float(model.cam_intrinsic[cid][0]),
        pixel_pitch_m=sw / w if sw > 0 else float("nan"),
        dist_coeffs=(float(distortion_k1), 0.0, 0.0, 0.0, 0.0),
    )


def project(P: np.ndarray, X: np.ndarray) -> np.ndarray:
    """Project base-frame points X (N, 3) (or (3,)) with P (3, 4) to pixels (N, 2).

    The maths is :func:`vservo.vs.project` (which gives (2,) for a (3,) point); this keeps
    the (N, 2) shape for tests/unit/test_sim_render.py, which indexes ``[0]``."""
    return vs_project(P, np.atleast_2d(np.asarray(X, dtype=float)))
