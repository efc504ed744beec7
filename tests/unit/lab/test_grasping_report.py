"""The grasping experiment's report from a synthetic result: per-shape rows, the total,
false reports counted apart from grasps, the objects not grasped listed with the reason."""

from __future__ import annotations

import json

from vservo.lab.grasping_exp import grasping_markdown


def _obj(name: str, said: bool, rise_mm: float, reason: str = "") -> dict[str, object]:
    return {"object": name, "said_held": said, "rise_mm": rise_mm,
            "grasped": said and rise_mm >= 100.0, "false_report": said and rise_mm < 100.0,
            "attempts": 1, "width_mm": 25.0, "reason": reason, "put_back_mm": 1.5,
            "tipped": False}  # fmt: skip


def test_markdown_rows_and_failures() -> None:
    out = {"seed": 3, "light": [0.5, 1.5], "per_table": 2, "trials": [
        {"trial": 0, "seconds": 40.0, "objects": [_obj("peg_cuboid_flat", True, 150.0),
                                                  _obj("obj_block", True, 20.0)]},
        {"trial": 1, "seconds": 44.0, "objects": [
            _obj("peg_cuboid_flat", False, 0.0, "no free grasp: the hand would come down"),
            _obj("obj_block", True, 150.0)]},
    ]}  # fmt: skip
    md = grasping_markdown(out)
    json.dumps(out)  # the result is plain JSON
    assert "| peg_cuboid_flat | 2 | 1 | 50 % | 0 |" in md
    assert "| obj_block | 2 | 1 | 50 % | 1 |" in md  # one false report (no true rise)
    assert "| all | 4 | 2 | 50 % | 1 |" in md
    assert "trial 1, peg_cuboid_flat: no free grasp" in md
    assert "2 of the seven objects per table" in md and "21.0 s per object" in md
