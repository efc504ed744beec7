"""The detection experiment's mechanics on a tiny grid (the figures come from the full run)."""

from __future__ import annotations

import json
import math
import os

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np
import pytest

from vservo.lab.detection import CONDITIONS, _rotation, run_detection_experiment


def test_one_place_per_condition_writes_json_and_markdown(tmp_path: object) -> None:
    out = run_detection_experiment(str(tmp_path), ["idealised", "rotated_90"], grid=(1, 1, 1))
    rows = {r["name"]: r for r in out["rows"]}
    for r in rows.values():
        assert r["images"] == 2 and r["unreachable_places"] == 0
        assert r["detected"] + len(r["misses"]) == 2
    ideal = rows["idealised"]  # the easiest image there is: the centre, fingers down
    assert ideal["detected"] == 2, ideal["misses"]
    assert ideal["max_px"] < 1.0  # against the true tip projected: a detection, not noise
    with open(os.path.join(str(tmp_path), "detection.json")) as fh:
        assert json.load(fh)["rows"][0]["name"] == "idealised"
    with open(os.path.join(str(tmp_path), "detection.md")) as fh:
        md = fh.read()
    assert "| today's idealised cell (reference) | 2/2 (100 %)" in md and "rotated 90" in md


def test_conditions_and_refusals() -> None:
    names = [c.name for c in CONDITIONS]
    assert names[0] == "realistic" and "idealised" in names and len(set(names)) == len(names)
    with pytest.raises(ValueError, match="valid: realistic, light_50"):
        run_detection_experiment(None, ["fog"])
    v = np.array([-1.0, 0.0, -0.3])
    R = _rotation(v, math.radians(90))
    assert R @ v == pytest.approx(v) and np.allclose(R @ R.T, np.eye(3))
    assert np.linalg.det(R) == pytest.approx(1.0)
