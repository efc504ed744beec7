"""Where the hand tip truly is, and where a true camera sees a point (evaluation only).

A calibration pairs the arm's *reported* hand tip with the images; the images show the
*true* tip, which the arm's kinematic error puts 0.5-2 mm away (issue 9). So what a
calibrated projection matrix M should predict, for a place p the arm is sent to, is
where the true camera (lens distortion included) sees the true tip of that place, not
where it sees p itself. These two functions give that reference.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from protocol.messages import TruthCamera

__all__ = ["true_image_px", "true_tips_base_m"]


def true_image_px(cam: TruthCamera, points_base_m: Any) -> np.ndarray:
    """Pixels (N, 2) at which the true camera ``cam`` sees ``points_base_m`` (N, 3) [m]:
    its pinhole projection, then its lens distortion (OpenCV's model, dist_coeffs
    k1, k2, p1, p2, k3)."""
    from sim_robot.truth import lens_image_px

    P = np.array(cam.P, dtype=float).reshape(3, 4)
    K = np.array(cam.K, dtype=float).reshape(3, 3)
    pts = np.atleast_2d(np.asarray(points_base_m, dtype=float))
    x_cam = np.linalg.solve(K, P @ np.c_[pts, np.ones(len(pts))].T)  # (3, N): K^-1 P X
    return lens_image_px((x_cam[:2] / x_cam[2]).T, K, cam.dist_coeffs)


def true_tips_base_m(places_base_m: Any, cfg: Any = None) -> np.ndarray:
    """Where the real arm puts the hand tip (N, 3) [m] when its control unit is sent to
    each of ``places_base_m`` (N, 3), fingers down: the nominal IK the arm driver plans
    with, then the world's (perturbed) forward kinematics. ``cfg``: the cell's
    :class:`~sim_robot.scene.SceneConfig` (default: this process's default, which is the
    running cell's when both read the same ``VSERVO_REALISM``). The places themselves
    when the arm is exact."""
    from sim_robot.kinematics import R_DOWN
    from sim_robot.physics import CellPhysics

    ph = CellPhysics(cfg)
    places = np.atleast_2d(np.asarray(places_base_m, dtype=float))
    if ph.arm_error is None:
        return places.copy()
    q = ph.arm_q()
    out = []
    for p in places:
        res = ph.nominal_kinematics.ik(p, R_DOWN, q)
        if not res.converged:
            raise ValueError(f"no joint solution for place {np.round(p, 4).tolist()} m")
        q = res.q
        true, _ = ph.kinematics.fk(q)
        out.append(true)
    return np.array(out)
