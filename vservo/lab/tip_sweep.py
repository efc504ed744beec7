"""How smoothly the hand-tip measurement follows the hand: a sweep in small steps at one head
view of the envelope, per camera the detected tip minus the true tip's image and the stereo
tip error (issue 10).

In-process (evaluation side: ground truth), the default realistic cell, wide cameras. The
hand tip steps along one base axis through the goal (the working-space centre) by
``--step-mm``; each step is rendered (sensor noise included: its share is ~0.002 px) and
detected by a detector that forgets its tracking state first (``--stateful``: one that keeps
it, as the features service does). A smooth detector's errors change slowly; jumps between
neighbouring steps are what make a converged servo end anywhere within their range.

``python -m vservo.lab.tip_sweep --pair 7 --axis y --steps 16 --step-mm 0.1`` prints every
step and the summary: per camera the range and the largest step-to-step jump of the x error,
and the range of the stereo depth (X) error.
"""

from __future__ import annotations

import argparse
import os
from collections.abc import Sequence
from typing import Any

import numpy as np

__all__ = ["main", "sweep"]

AXES = {"x": 0, "y": 1, "z": 2}


def sweep(pair: int, axis: str, steps: int, step_m: float, seed: int = 1,
          stateful: bool = False, log: Any = print) -> dict[str, Any]:  # fmt: skip
    """The sweep's rows and summary (module docstring)."""
    import mujoco

    from sim_robot import names as N
    from sim_robot.kinematics import R_DOWN
    from sim_robot.scene import SceneConfig, camera_profile
    from sim_robot.truth import camera_matrices
    from vservo.lab import envelope as env
    from vservo.lab.detection import FOCUS_M, open_detection_cell
    from vservo.lab.detection_views import HeadView, set_view
    from vservo.lab.tip_bias import _triangulate_true

    os.environ.setdefault("MUJOCO_GL", "egl")
    cfg = SceneConfig(stereo=camera_profile("wide")).with_realism("on")
    cell = open_detection_cell(cfg, 0)
    rows: list[dict[str, Any]] = []
    try:
        ph, k1 = cell.ph, float(cfg.distortion_k1)
        d = env.draw_pairs(pair + 1, seed).pairs[pair].disturbance
        ph.reset_home()
        set_view(ph, HeadView(d.pan_deg, d.tilt_deg, d.focal_delta_mm))
        goal = np.asarray(cfg.ws_centre_base_m)
        q, rng = ph.arm_q(), np.random.default_rng(0)
        for k in range(steps):
            p = goal.copy()
            p[AXES[axis]] += (k - steps // 2) * step_m
            q = np.asarray(ph.kinematics.ik(p, R_DOWN, q, max_iter=300).q)
            ph.set_arm_q(q)
            mujoco.mj_forward(ph.model, ph.data)
            tip = ph.hand_tip_pose()[0]
            imgs = cell.renderer.render_stereo(ph.data, FOCUS_M, 0.5, rng)
            cts = [camera_matrices(ph.model, ph.data, c, k1) for c in N.STEREO_CAMERAS]
            found, err = [], []
            for c, det in enumerate(cell.detectors):
                if not stateful:
                    det.forget()
                r = det.detect(imgs[c])
                if not r.found:
                    break
                found.append((r.x_px, r.y_px))
                err.append((np.array(found[-1]) - cts[c].image_points(tip)[0]).tolist())
            if len(found) < 2:
                log(f"step {k}: hand tip not found")
                continue
            X = 1e3 * (_triangulate_true(cts, found) - tip)
            rows.append({"offset_mm": 1e3 * (p[AXES[axis]] - goal[AXES[axis]]),
                         "error_px": err, "stereo_error_mm": X.tolist()})  # fmt: skip
            e0, e1 = err
            log(f"{rows[-1]['offset_mm']:+6.2f} mm: camera 0 ({e0[0]:+.3f}, {e0[1]:+.3f}),"
                f" camera 1 ({e1[0]:+.3f}, {e1[1]:+.3f}) px; stereo {np.round(X, 2)} mm")
    finally:
        cell.close()
    return {"rows": rows, "summary": summary(rows), "pair": pair,
            "disturbance": {"pan_deg": d.pan_deg, "tilt_deg": d.tilt_deg,
                            "focal_delta_mm": d.focal_delta_mm}}  # fmt: skip


def summary(rows: list[dict[str, Any]]) -> dict[str, Any]:
    if len(rows) < 2:
        return {"steps": len(rows)}
    ex = np.array([[r["error_px"][c][0] for c in (0, 1)] for r in rows])
    X = np.array([r["stereo_error_mm"][0] for r in rows])
    return {
        "steps": len(rows),
        "x_error_range_px": np.round(np.ptp(ex, axis=0), 3).tolist(),
        "x_error_max_jump_px": np.round(np.abs(np.diff(ex, axis=0)).max(axis=0), 3).tolist(),
        "depth_error_range_mm": round(float(np.ptp(X)), 2),
        "depth_error_median_mm": round(float(np.median(X)), 2),
    }


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--pair", type=int, default=7, help="the envelope pair (head view), 0..199")
    ap.add_argument("--seed", type=int, default=1, help="the envelope's seed")
    ap.add_argument("--axis", choices=sorted(AXES), default="y", help="base axis of the steps")
    ap.add_argument("--steps", type=int, default=16)
    ap.add_argument("--step-mm", type=float, default=0.1)
    ap.add_argument("--stateful", action="store_true",
                    help="keep the detector's tracking state between steps (as the service)")
    a = ap.parse_args(argv)
    if not (0 <= a.pair < 200 and 2 <= a.steps <= 200 and 0.0 < a.step_mm <= 5.0):
        ap.error("--pair must be in 0..199, --steps in 2..200, --step-mm in (0, 5]")
    res = sweep(a.pair, a.axis, a.steps, a.step_mm * 1e-3, a.seed, a.stateful)
    print(f"summary: {res['summary']}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
