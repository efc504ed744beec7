"""The inspection experiment's evaluation and report from synthetic job records: the chosen
hole mapped to the board's true holes, refusals of objects without a hole counted correct,
the per-peg table, the peers' choices from the same outlines, the confusion PNG."""

from __future__ import annotations

import json
import math

import numpy as np

from sim_robot import names as N
from sim_robot.scene.board import HOLES
from vservo.lab.inspection_exp import PEG_HOLES, _evaluate, inspection_markdown, true_hole
from vservo.lab.inspection_views import confusion_png

_CENTRE = {h.name: h.centre_m for h in HOLES}


def _circle(r_px: float, n: int = 64) -> list[list[float]]:
    t = np.linspace(0, 2 * math.pi, n, endpoint=False)
    return np.column_stack([100 + r_px * np.cos(t), 100 + r_px * np.sin(t)]).tolist()


def _triangle(r_px: float) -> list[list[float]]:
    t = np.pi / 2 + np.arange(3) * 2 * np.pi / 3
    return np.column_stack([100 + r_px * np.cos(t), 100 + r_px * np.sin(t)]).tolist()


def _record(hole: str | None) -> dict:
    holes = [{"index": 0, "centre_plate_m": list(_CENTRE[N.HOLE_CIRCLE_SMALL]),
              "mean_radius_m": 0.0185, "contour_px": _circle(37.0)},
             {"index": 1, "centre_plate_m": list(_CENTRE[N.HOLE_TRIANGLE]),
              "mean_radius_m": 0.021, "contour_px": _triangle(45.0)}]  # fmt: skip
    rec = {"grasp": [{"ok": True}], "holes": holes, "inspect_s": 21.5,
           "view": {"m_per_px": 0.0006, "region": {"contour_px": _circle(25.0),
                                                   "mean_radius_px": 25.0}}}  # fmt: skip
    if hole is not None:
        rec["match"] = {"hole": 0, "centre_plate_m": [_CENTRE[hole][0] + 0.001, _CENTRE[hole][1]]}
    return rec


def test_true_hole_is_the_nearest_true_centre() -> None:
    for h in HOLES:
        name, d = true_hole([h.centre_m[0] + 0.002, h.centre_m[1] - 0.001])
        assert name == h.name and d < 0.003


def test_evaluation_markdown_and_confusion(tmp_path) -> None:
    ok = _evaluate(N.PEG_CYLINDER_SMALL, True, "", _record(N.HOLE_CIRCLE_SMALL), 0.15, 0.001, 60)
    wrong = _evaluate(N.PEG_CYLINDER_SMALL, True, "", _record(N.HOLE_TRIANGLE), 0.15, 0.001, 60)
    refused = _evaluate(N.OBJ_BLOCK, False, "no hole matches clearly: relative margin 0.01",
                        _record(None), 0.15, 0.002, 50)  # fmt: skip
    dropped = _evaluate(N.PEG_CUBOID_SQUARE, False, "not held", {"grasp": [{"ok": False}]},
                        0.0, 0.0, 30)  # fmt: skip
    assert ok["correct"] and ok["grasped"] and ok["chosen"] == N.HOLE_CIRCLE_SMALL
    assert not wrong["correct"] and wrong["chosen"] == N.HOLE_TRIANGLE
    assert refused["correct"] and refused["chosen"] == "refused"  # no hole: refusal is right
    assert not dropped["correct"] and not dropped["grasped"]
    # the peers choose from the same outlines: the circle is nearest the circle hole
    assert ok["peers"]["hu"] == N.HOLE_CIRCLE_SMALL, ok["peers"]
    assert ok["peers"]["match_shapes"] == N.HOLE_CIRCLE_SMALL, ok["peers"]
    out = {"seed": 1, "light": [0.5, 1.5], "objects": list(PEG_HOLES),
           "trials": [{"trial": 0, "objects": [ok, wrong, refused, dropped]}]}  # fmt: skip
    json.dumps(out)
    md = inspection_markdown(out)
    assert "| peg_cylinder_small | 2 | 2 | 1 (50 %) | 0 | 2 | 2 | 21.5 / 21.5 |" in md, md
    assert "trial 0, peg_cylinder_small: chose hole_triangle (want hole_circle_small)" in md
    png = tmp_path / "c.png"
    confusion_png([ok, wrong, refused, dropped], str(png))
    assert png.stat().st_size > 10_000
