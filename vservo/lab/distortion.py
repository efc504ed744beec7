"""What the paper's linear projection matrices do with lens distortion (issue 9).

``python -m vservo.lab.distortion``: exact hand-tip images (the tip through the true
camera and its lens, no detection error) at the calibration places, fitted by the DLT of
:func:`vservo.vs.estimate_projection` with and without the cell's radial distortion;
prints the reprojection error over the samples and the prediction error over the 5 x 9 x 5
grid of the working space. Evaluation only (reads the simulator's true cameras).
"""

from __future__ import annotations

import argparse
from typing import Any

import numpy as np

from vservo.cell import WORKING_SPACE
from vservo.lab.true_image import true_image_px
from vservo.vs import estimate_projection, project

__all__ = ["distortion_residuals", "main"]

SAMPLE_SETS = {8: (2, 2, 2), 45: (3, 5, 3), 225: (5, 9, 5)}
"""The paper's three calibration sets: samples -> grid (the 8 are the corners)."""


def _true_cameras(k1: float) -> list[Any]:
    from protocol.messages import TruthCamera
    from sim_robot import names
    from sim_robot.physics import CellPhysics
    from sim_robot.scene import SceneConfig
    from sim_robot.truth import camera_matrices

    ph = CellPhysics(SceneConfig.ideal(distortion_k1=k1))
    ph.reset_home()
    out = []
    for name in (names.CAM_LEFT, names.CAM_RIGHT):
        ct = camera_matrices(ph.model, ph.data, name, k1)
        out.append(TruthCamera(name=name, P=ct.P.ravel().tolist(), K=ct.K.ravel().tolist(),
                               centre_base_m=tuple(ct.C_base_m.tolist()),  # type: ignore[arg-type]
                               axis_base=tuple(ct.axis_base.tolist()),  # type: ignore[arg-type]
                               dist_coeffs=ct.dist_coeffs))
    return out


def distortion_residuals(k1: float) -> list[dict[str, Any]]:
    """Per camera and sample set: DLT reprojection RMS / max over the samples and the
    prediction RMS / max over the 5 x 9 x 5 grid (px), for radial distortion ``k1``."""
    test = WORKING_SPACE.grid(5, 9, 5)
    rows = []
    for cam in _true_cameras(k1):
        for n, g in SAMPLE_SETS.items():
            places = WORKING_SPACE.grid(*g)
            fit = estimate_projection(places, true_image_px(cam, places), outlier_px=None)
            pred = np.linalg.norm(project(fit.M, test) - true_image_px(cam, test), axis=1)
            rows.append({"k1": k1, "camera": cam.name, "samples": n, "rms_px": fit.rms_px,
                         "max_px": fit.max_px, "predict_rms_px": float(np.sqrt(np.mean(pred**2))),
                         "predict_max_px": float(pred.max())})
    return rows


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    ap.add_argument("--k1", type=float, default=None,
                    help="radial distortion (default: the realistic cell's)")
    args = ap.parse_args(argv)
    from sim_robot.scene.realism import LENS_K1_17MM

    k1 = LENS_K1_17MM if args.k1 is None else args.k1
    print("k1       camera      samples  fit rms / max px   5x9x5 prediction rms / max px")
    for k in (0.0, k1):
        for r in distortion_residuals(k):
            print(f"{r['k1']:+.3f}  {r['camera']:10s}  {r['samples']:7d}  "
                  f"{r['rms_px']:6.3f} / {r['max_px']:.3f}      "
                  f"{r['predict_rms_px']:6.3f} / {r['predict_max_px']:.3f}")


if __name__ == "__main__":
    main()
