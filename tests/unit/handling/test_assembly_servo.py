"""Section 8's stereo servo in-process: the realistic cell's images, the features of
``vservo.vision.assembly``, the goal and the control step of ``vservo.handling.assembly``,
the hand moved by the control (the scene re-posed, no dynamics). The projection matrices
are a DLT from the hand tip's true images at 27 places above the board with 0.08 px of
noise (what the assembly view's calibration gives: the lens distortion is in them);
ground truth only judges the end. The real job over the bus is the controller's."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim_robot import names as N
from sim_robot.scene.board import HOLES
from tests.unit.vision.assembly_scene import AssemblyScene, hole_radius_m, peg_radius_m
from vservo.cell.board import BOARD_PLATE_SIZE_M
from vservo.errors import ServoError
from vservo.handling.assembly import assembly_goal, board_normal, control_step
from vservo.vision.assembly import hole_feature, peg_feature, plate_lines
from vservo.vision.board import find_plate
from vservo.vs import estimate_projection, project
from vservo.vs.lines import triangulate

HOVER_M = 0.015
PREDICTION_ERROR_M = np.array([0.003, -0.002, 0.002])
_CENTRES = {h.name: h.centre_m for h in HOLES}


def _calibrated(sc: AssemblyScene, rng: np.random.Generator) -> list[np.ndarray]:
    g = np.stack(np.meshgrid(np.linspace(0.44, 0.58, 3), np.linspace(-0.14, 0.12, 3),
                             np.linspace(0.25, 0.33, 3)), -1).reshape(-1, 3)  # fmt: skip
    Ms = []
    for cam in N.STEREO_CAMERAS:
        p = sc.cam(cam).image_points(g) + rng.normal(0.0, 0.08, (len(g), 2))
        Ms.append(np.asarray(estimate_projection(g, p).M))
    return Ms


@pytest.mark.parametrize(("peg", "hole", "start_m"), [
    # (the small cylinder from (-0.015, 0.02, 0.05) ends 0.06 / 0.07 mm off after 9
    # cycles; one peg keeps make test inside its budget)
    (N.PEG_CYLINDER_LARGE, N.HOLE_CIRCLE_LARGE, (0.02, -0.015, 0.06)),
])  # fmt: skip
def test_tangent_point_servo_centres_the_peg_over_the_hole(
    peg: str, hole: str, start_m: tuple[float, float, float]
) -> None:
    rng = np.random.default_rng(5)
    sc = AssemblyScene()
    try:
        Ms = _calibrated(sc, rng)
        plates = [plate_lines(find_plate(im), BOARD_PLATE_SIZE_M) for im in sc.render()]
        imgs = sc.render(0.9, 1)
        holes = [hole_feature(im, pl, _CENTRES[hole], hole_radius_m(hole))
                 for im, pl in zip(imgs, plates, strict=True)]  # fmt: skip
        n = board_normal(Ms, [p.corners_px[3] for p in plates], [p.corners_px[2] for p in plates])
        assert n @ np.array([1.0, 0.0, 0.0]) > 0.99  # the board is square to the cameras
        goal = assembly_goal(Ms, [h.tangent_px for h in holes], n, hole_radius_m(hole),
                             peg_radius_m(peg), HOVER_M)  # fmt: skip
        state = np.array(start_m, float)  # (x, y) offset from the hole, hover
        errs = []
        for cycle in range(12):
            t = sc.hold(peg, hole, float(state[2]), (float(state[0]), float(state[1])))
            imgs = sc.render(float(rng.uniform(0.7, 1.3)), 100 + cycle)
            th = np.linspace(0.0, 2.0 * math.pi, 48, endpoint=False)
            circle = t.bottom_centre_base_m + peg_radius_m(peg) * np.column_stack(
                [np.cos(th), np.sin(th), np.zeros_like(th)]) + PREDICTION_ERROR_M
            q = np.concatenate([
                peg_feature(im, pl, np.asarray(project(M, circle)),
                            exclude=h.half.ellipse).tangent_px
                for im, pl, M, h in zip(imgs, plates, Ms, holes, strict=True)])  # fmt: skip
            err = float(np.linalg.norm(goal.q_star_px - q))
            errs.append(err)
            if err < 0.2:
                break
            x_peg = triangulate(Ms, [q[:2], q[2:]])
            state = state + control_step(Ms, x_peg, q, goal.q_star_px, 0.7, 0.02)
        else:
            pytest.fail(f"no convergence in 12 cycles: image errors {np.round(errs, 2)} px")
    finally:
        sc.close()
    # judged against the truth: the bottom face centred over the hole, at the hover height
    assert abs(state[0]) < 1e-3 and abs(state[1]) < 1e-3, state
    assert abs(state[2] - HOVER_M) < 1.5e-3, state
    assert len(errs) <= 9, errs


def test_a_peg_wider_than_the_hole_or_a_bad_hover_is_refused() -> None:
    M = np.hstack([np.eye(3), np.array([[0.0], [0.0], [2.0]])])
    Ms = [M, M + np.array([[0, 0, 0, 0.1], [0, 0, 0, 0], [0, 0, 0, 0]])]
    with pytest.raises(ServoError, match="does not fit"):
        assembly_goal(Ms, [(0.0, 0.0), (0.05, 0.0)], (1.0, 0.0, 0.0), 0.02, 0.021, 0.01)
    with pytest.raises(ServoError, match="hover"):
        assembly_goal(Ms, [(0.0, 0.0), (0.05, 0.0)], (1.0, 0.0, 0.0), 0.02, 0.019, math.nan)
