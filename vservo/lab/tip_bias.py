"""Where the servo ends in depth: the hand tip's stereo bias at the goal, with and without the
perspective correction (:mod:`vservo.vs.perspective`), over the envelope's head views.

In-process (evaluation side: ground truth), the default realistic cell, wide cameras. M1,
M2 are estimated as the calibration does (DLT on the hand tips detected over a 3 x 3 x 3
grid of the working space, nominal head; the 3D points are the true tips here: the
comparison is of the two hand-tip measurements, not of the arm's kinematic error) and used
stale, as the servo uses them, under each pair's disturbance (``draw_pairs(n, seed)``, the
envelope benchmark's pairs). Per view the light spot is at the goal (the working-space
centre, a spot-off reference taken with the hand away) and the hand tip a few random
places within 1.5 mm of it: a servo converged there has the detected tip's images on the
spot's, so its true end error is, to first order, (spot triangulated - goal) - (tip
triangulated - true tip), both triangulated through the true cameras.

``python -m vservo.lab.tip_bias --views 20 --places 3`` prints every place and the summary
(median and max |bias| per coordinate, share over 1 mm in X) for both measurements.
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
import os
from collections.abc import Sequence
from typing import Any

import numpy as np

__all__ = ["main", "run"]

NEAR_GOAL_M = 0.0015
"""Places within this (per coordinate) of the goal: the pixel phase of a converged servo."""


def _triangulate_true(cts: Sequence[Any], uvs: Any) -> np.ndarray:
    """(3,) base-frame point from its distorted images in the true cameras (DLT on the
    undistorted normalised points)."""
    import cv2

    rows = []
    for ct, uv in zip(cts, uvs, strict=True):
        n = cv2.undistortPoints(np.array([[uv]], float), ct.K, np.array(ct.dist_coeffs))
        x, y = n.reshape(2)
        P = np.hstack([ct.R_cam_base, ct.t[:, None]])
        rows += [x * P[2] - P[0], y * P[2] - P[1]]
    _, _, vt = np.linalg.svd(np.array(rows))
    return np.asarray(vt[-1, :3] / vt[-1, 3])


def _calibrate(cell: Any) -> list[np.ndarray]:
    """M1, M2 by DLT from the hand tips detected over a 3 x 3 x 3 grid (nominal head)."""
    import mujoco

    from sim_robot.kinematics import R_DOWN
    from vservo.cell import WORKING_SPACE
    from vservo.lab.detection import FOCUS_M
    from vservo.vs.dlt import estimate_projection

    ph, rng = cell.ph, np.random.default_rng(1)
    P, p = [], [[], []]  # type: ignore[var-annotated]
    q = ph.arm_q()
    for place in WORKING_SPACE.grid(3, 3, 3):
        res = ph.kinematics.ik(place, R_DOWN, q, max_iter=300)
        if not res.converged:
            continue
        q = np.asarray(res.q)
        ph.set_arm_q(q)
        mujoco.mj_forward(ph.model, ph.data)
        imgs = cell.renderer.render_stereo(ph.data, FOCUS_M, 0.5, rng)
        rs = [det.detect(img) for det, img in zip(cell.detectors, imgs, strict=True)]
        if all(r.found for r in rs):
            P.append(ph.hand_tip_pose()[0])
            for k, r in enumerate(rs):
                p[k].append((r.x_px, r.y_px))
    return [estimate_projection(np.array(P), np.array(pk)).M for pk in p]


def _place_records(cell: Any, Ms: list[np.ndarray], n_places: int, rng: np.random.Generator,
                   nominal_arm: bool = True) -> list[dict[str, Any]]:  # fmt: skip
    """Both biases (mm) at ``n_places`` hand places near the goal in the current view. With
    ``nominal_arm`` the joints are those the arm's control unit commands for the place (its
    nominal model's IK, fingers down by that model), on the real arm, as in the servo; else
    the real arm's own IK (fingers exactly down)."""
    import mujoco

    from services.features.cameras import spot_params
    from services.features.spot import detect_light_spot
    from sim_robot import names as N
    from sim_robot.kinematics import R_DOWN
    from sim_robot.truth import camera_matrices
    from vservo.lab.detection import FOCUS_M
    from vservo.vs.perspective import midpoint_correction_px

    ph, k1 = cell.ph, float(cell.cfg.distortion_k1)
    goal = np.asarray(cell.cfg.ws_centre_base_m)
    q = ph.arm_q()
    res = ph.kinematics.ik(goal + np.array([0.04, 0.06, 0.05]), R_DOWN, q, max_iter=300)
    q = np.asarray(res.q)
    ph.set_arm_q(q)
    ph.set_light_spot(None)
    mujoco.mj_forward(ph.model, ph.data)
    refs = cell.renderer.render_stereo(ph.data, FOCUS_M, 0.5, rng)
    ph.set_light_spot(goal)
    head = _head_state(ph)
    out: list[dict[str, Any]] = []
    kin = ph.nominal_kinematics if nominal_arm else ph.kinematics
    for _ in range(n_places):
        res = kin.ik(goal + rng.uniform(-NEAR_GOAL_M, NEAR_GOAL_M, 3), R_DOWN, q, max_iter=300)
        q = np.asarray(res.q)
        ph.set_arm_q(q)
        mujoco.mj_forward(ph.model, ph.data)
        tip = ph.hand_tip_pose()[0]
        imgs = cell.renderer.render_stereo(ph.data, FOCUS_M, 0.5, rng)
        cts = [camera_matrices(ph.model, ph.data, c, k1) for c in N.STEREO_CAMERAS]
        tips, spots, ends = [], [], []
        px_err: list[list[list[float]]] = []
        for c, (img, det) in enumerate(zip(imgs, cell.detectors, strict=True)):
            rt = det.detect(img)
            rs = detect_light_spot(img, refs[c], spot_params(head, c))
            if not (rt.found and rs.found and len(rt.finger_ends_px) == 4):
                break
            tips.append((rt.x_px, rt.y_px))
            spots.append((rs.x_px, rs.y_px))
            px_err.append([(np.array(tips[-1]) - cts[c].image_points(tip)[0]).tolist(),
                           (np.array(spots[-1]) - cts[c].image_points(goal)[0]).tolist()])
            ends.append(np.reshape(rt.finger_ends_px, (2, 2)))
        if len(tips) < 2:
            out.append({"found": False})
            continue
        corr = midpoint_correction_px(Ms, ends)
        spot_err = _triangulate_true(cts, spots) - goal
        plain = spot_err - (_triangulate_true(cts, tips) - tip)
        fixed = plain if corr is None else (
            spot_err - (_triangulate_true(cts, np.asarray(tips) + corr) - tip))
        out.append({"found": True, "uncorrected_mm": (1e3 * plain).tolist(),
                    "corrected_mm": (1e3 * fixed).tolist(),
                    "correction_px": None if corr is None else corr.tolist(),
                    "tip_spot_px_error": px_err})  # fmt: skip
    return out


def _head_state(ph: Any) -> Any:
    """The head state the features service would get (only the zoom matters to the spot)."""
    from protocol.messages import HeadState
    from vservo.lab.detection import FOCUS_M

    f = ph.optics()
    return HeadState(pan_rad=0.0, tilt_rad=0.0, vergence_rad=0.0,
                     focal_length_m=(float(f[0]), float(f[1])), focus_distance_m=FOCUS_M)


def summary(records: list[dict[str, Any]], key: str) -> dict[str, Any]:
    b = np.abs([r[key] for r in records if r.get("found")])
    if not len(b):
        return {"places": 0}
    return {"places": len(b), "median_abs_mm": np.round(np.median(b, 0), 2).tolist(),
            "max_abs_mm": np.round(b.max(0), 2).tolist(),
            "over_1mm_x_pct": round(100.0 * float((b[:, 0] > 1.0).mean()), 1)}  # fmt: skip


def run(n_views: int, n_places: int, seed: int = 1, log: Any = None, nominal_arm: bool = True
        ) -> dict[str, Any]:  # fmt: skip
    """Both biases over the first ``n_views`` envelope pairs of ``seed``; ``log`` gets a
    line per place (default: printed as it comes)."""
    log = log or functools.partial(print, flush=True)
    from sim_robot.scene import SceneConfig, camera_profile
    from vservo.lab import envelope as env
    from vservo.lab.detection import open_detection_cell
    from vservo.lab.detection_views import HeadView, set_view

    os.environ.setdefault("MUJOCO_GL", "egl")
    cell = open_detection_cell(SceneConfig(stereo=camera_profile("wide")).with_realism("on"), 0)
    try:
        Ms = _calibrate(cell)
        rng = np.random.default_rng(seed)
        records: list[dict[str, Any]] = []
        for i, pair in enumerate(env.draw_pairs(n_views, seed).pairs):
            d = pair.disturbance
            cell.ph.reset_home()
            set_view(cell.ph, HeadView(d.pan_deg, d.tilt_deg, d.focal_delta_mm))
            for r in _place_records(cell, Ms, n_places, rng, nominal_arm):
                r.update(pair=i, disturbance=dataclasses.asdict(d))
                records.append(r)
                if r["found"]:
                    log(f"pair {i} (pan {d.pan_deg:+.1f}, tilt {d.tilt_deg:+.1f}, focal "
                        f"{d.focal_delta_mm:+.1f} mm): bias uncorrected "
                        f"{np.round(r['uncorrected_mm'], 2)} corrected "
                        f"{np.round(r['corrected_mm'], 2)} mm; px error (tip, spot) per "
                        f"camera {np.round(r['tip_spot_px_error'], 2).tolist()}")  # fmt: skip
    finally:
        cell.close()
    return {"records": records, "uncorrected": summary(records, "uncorrected_mm"),
            "corrected": summary(records, "corrected_mm")}  # fmt: skip


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--views", type=int, default=20, help="envelope pairs (head views)")
    ap.add_argument("--places", type=int, default=3, help="hand places near the goal per view")
    ap.add_argument("--seed", type=int, default=1, help="the envelope's seed")
    ap.add_argument("--arm", choices=("nominal", "true"), default="nominal",
                    help="joints from the control unit's nominal model (as the servo) or the"
                    " real arm's")  # fmt: skip
    a = ap.parse_args(argv)
    if not 1 <= a.views <= 200 or not 1 <= a.places <= 50:
        ap.error("--views must be in 1..200 and --places in 1..50")
    res = run(a.views, a.places, a.seed, nominal_arm=a.arm == "nominal")
    for key in ("uncorrected", "corrected"):
        print(f"{key}: {res[key]}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
