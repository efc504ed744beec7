"""The overhead camera over the bus (issue 11): calibrated by the arm (the gripper's marker
shown over the objects area; the DLT's reprojection error), the table mapping checked
against the true overhead camera, and the objects segmented by the features service and
placed on the table through that calibration, against the scene's true object places
(ground truth: this test only)."""

from __future__ import annotations

import os
from collections.abc import Iterator

import numpy as np
import pytest

from tests.conftest import CellHandle
from vservo.calib.overhead import OverheadCalibration, load_overhead
from vservo.cell import OBJECTS_AREA

pytestmark = pytest.mark.integration

TABLE_TOL_MM = 3.0
"""The mapping is in the arm's *reported* coordinates (what a grasp is commanded in): the
arm's kinematic error (0.5-2 mm) is part of it; the fit itself is ~0.5 mm (unit test)."""
OBJECT_TOL_MM = 4.5
"""A region's centre of gravity against the body centre: the segmentation's 3 px (the side
faces of tall objects; tests/unit/vision/test_overhead.py) at ~0.8 mm/px, plus the above."""


@pytest.fixture(scope="module")
def overhead(cell: CellHandle, tmp_path_factory: pytest.TempPathFactory
             ) -> Iterator[tuple[OverheadCalibration, dict]]:  # fmt: skip
    d = str(tmp_path_factory.mktemp("overhead"))
    out = os.path.join(d, "overhead_calibration.json")
    before = np.array(cell.client.arm_state().p_tip_base_m)
    # 2 x 3 places at two heights (the job's default is 3 x 3: 51 s here; this keeps make
    # test inside its budget and still spans the objects area).
    reply = cell.client.job("calibrate_overhead", {"output": out, "nx": 2, "ny": 3}, run_dir=d)
    assert reply.ok, reply.message
    print(f"summary: {reply.summary}")
    yield load_overhead(out), dict(reply.summary) | {"start_base_m": before.tolist()}


def test_calibrate_overhead_maps_the_table(
    cell: CellHandle, overhead: tuple[OverheadCalibration, dict]
) -> None:
    cal, s = overhead
    assert s["samples"] >= 10 and s["missed"] <= 2, s
    assert s["rms_px"] < 0.5, s
    cams = {c.name: c for c in cell.truth.latest().cameras}
    P = np.array(cams["overhead"].P).reshape(3, 4)
    xy = OBJECTS_AREA.grid_xy(7, 7, 0.9)
    X = np.column_stack([xy, np.full(len(xy), OBJECTS_AREA.table_z_base_m), np.ones(len(xy))])
    uvw = X @ P.T
    back = cal.to_plane(uvw[:, :2] / uvw[:, 2:3])
    err = 1e3 * np.linalg.norm(back - xy, axis=1)
    print(f"table error vs the true camera: median {np.median(err):.2f} max {err.max():.2f} mm")
    assert err.max() <= TABLE_TOL_MM
    # The arm is back where it started.
    st = cell.client.arm_state()
    back_mm = 1e3 * np.linalg.norm(np.array(st.p_tip_base_m) - np.array(s["start_base_m"]))
    assert back_mm < 0.5, (back_mm, st)


def test_objects_found_and_placed_on_the_table(
    cell: CellHandle, overhead: tuple[OverheadCalibration, dict]
) -> None:
    from sim_robot import names as N
    from tests.unit.vision.overhead_scene import OverheadScene

    cal, _ = overhead
    scene = OverheadScene()  # the world's layout, as it starts (objects at rest)
    try:
        scene.reset_layout()
        true = {b: scene.ph.body_pose(b)[0] for b in N.TABLE_OBJECTS}
    finally:
        scene.close()
    f = cell.client.overhead(kinds=["objects", "marker"])
    assert not f.message, f.message
    assert f.marker is not None and not f.marker.found  # the hand is away: no marker
    assert len(f.regions) == len(true), [r.centre_px for r in f.regions]
    errs = {}
    for body, p in true.items():
        placed = [cal.to_plane(np.array(r.centre_px), float(p[2])) for r in f.regions]
        k = int(np.argmin([np.linalg.norm(q - p[:2]) for q in placed]))
        errs[body] = 1e3 * float(np.linalg.norm(placed[k] - p[:2]))
        r = f.regions[k]
        assert r.grasp_width_px > 0 and not r.grasp_reason, (body, r)
    print("object place error (mm): " + ", ".join(f"{b} {e:.1f}" for b, e in errs.items()))
    assert max(errs.values()) <= OBJECT_TOL_MM, errs


def _body(t: object, name: str) -> np.ndarray:
    return np.array(next(b.p_base_m for b in t.bodies if b.name == name))  # type: ignore[attr-defined]


def test_grasp_takes_an_object_lifts_it_and_puts_it_back(
    cell: CellHandle, overhead: tuple[OverheadCalibration, dict], tmp_path
) -> None:
    """The flat cuboid (40 x 25 mm) taken from the side by its long edge at the a-priori
    height, checked by the jaws' width and the overhead view, set down where it stood;
    the true object (evaluation only) was lifted and is back within a few millimetres."""
    from sim_robot import names as N

    path = str(overhead[1]["path"])
    name = N.PEG_CUBOID_FLAT
    t0 = cell.truth.latest()
    p0 = _body(t0, name)
    reply = cell.client.job("grasp", {"overhead": path, "near_x_mm": 1e3 * float(p0[0]),
                                      "near_y_mm": 1e3 * float(p0[1])},
                            run_dir=str(tmp_path), timeout_s=120)  # fmt: skip
    assert reply.ok, reply.message
    s = dict(reply.summary)
    print(f"summary: {s}")
    assert s["held"] and s["attempts"] == 1, s
    assert abs(s["width_mm"] - 25.0) < 2.0, s  # the jaws closed on its 25 mm side
    assert s["lift_area_ratio"] > 1.1, s
    with cell.truth.lock:
        states = [t for t in cell.truth.states if t.header.stamp_ns >= t0.header.stamp_ns]
    z = np.array([_body(t, name)[2] for t in states])
    assert z.max() - p0[2] > 0.12, f"lifted by {1e3 * (z.max() - p0[2]):.0f} mm only"
    p1 = _body(cell.truth.latest(), name)
    moved = 1e3 * float(np.linalg.norm(p1[:2] - p0[:2]))
    print(f"lifted {1e3 * (z.max() - p0[2]):.0f} mm; put back {moved:.1f} mm from where it stood")
    assert moved < 5.0 and abs(p1[2] - p0[2]) < 0.001
    # Bad input: no object there, no calibration file; nothing moves the object.
    reply = cell.client.job("grasp", {"overhead": path, "near_x_mm": 300.0, "near_y_mm": 700.0})
    assert not reply.ok and "no object within 50 mm" in reply.message, reply.message
    reply = cell.client.job("grasp", {"overhead": str(tmp_path / "none.json")})
    assert not reply.ok and "calibrate_overhead" in reply.message, reply.message
