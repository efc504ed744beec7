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


def test_inspect_grasps_views_describes_matches_and_puts_back(
    cell: CellHandle, calibrated, overhead: tuple[OverheadCalibration, dict], tmp_path
) -> None:
    """Sections 6-7 on the real services: the flat cuboid (40 x 25 mm) taken from the side
    by its long edge at the a-priori height, checked by the jaws' width and the overhead
    view; carried onto the left camera's estimated optical axis, approached on the finger
    width to the viewing set-up's Q*, turned until the fingers stand vertical; its face cut
    out against the background and described; the board's holes described from the board
    view; the rectangle hole chosen; the cuboid set down where it stood. Ground truth
    (evaluation only): the cuboid was really lifted and is back within a few millimetres,
    and the chosen hole's measured centre is the rectangle's."""
    import json

    from sim_robot import names as N
    from vservo.cell import INSPECTION
    from vservo.lab.inspection_exp import true_hole

    cal, _ = calibrated
    path = str(overhead[1]["path"])
    name = N.PEG_CUBOID_FLAT
    t0 = cell.truth.latest()
    p0 = _body(t0, name)
    reply = cell.client.job("inspect", {"overhead": path, "calibration": cal,
                                        "near_x_mm": 1e3 * float(p0[0]),
                                        "near_y_mm": 1e3 * float(p0[1])},
                            run_dir=str(tmp_path), timeout_s=300)  # fmt: skip
    with open(tmp_path / "inspect.json") as fh:
        rec = json.load(fh)
    print(f"summary: {dict(reply.summary)}; match {rec.get('match')}; timing "
          f"{rec.get('timing_s')}; view {rec.get('view', {}).get('notes')}")
    assert reply.ok, reply.message
    s = dict(reply.summary)
    grasp = rec["grasp"][-1]
    assert grasp["ok"] and abs(grasp["width_mm"] - 25.0) < 2.0, grasp  # across its 25 mm side
    # The approach ends at Q* (or at the near end of the field of sharp view) ...
    q_star = rec["setup"]["q_star_px"]
    last = rec["approach"][-1]
    assert abs(last["q"] - q_star) <= INSPECTION.width_tolerance_px + 0.05 or \
        abs(last["step"]) < 1e-3, (last, q_star)
    # ... and the turn with the fingers vertical in the image.
    assert abs(rec["standardise"][-1]["q"]) <= INSPECTION.tilt_tolerance_rad, rec["standardise"]
    assert len(rec["holes"]) == len(N.BOARD_HOLES), rec["holes"]
    chosen, off_m = true_hole([1e-3 * s["centre_x_mm"], 1e-3 * s["centre_y_mm"]])
    print(f"chose {chosen} ({1e3 * off_m:.1f} mm from its true centre), peg mean radius "
          f"{s['peg_radius_mm']} mm, margin {s['margin']}")
    assert chosen == N.HOLE_RECTANGLE and off_m < 0.003, (chosen, off_m)
    assert s["margin"] >= 0.05, s
    with cell.truth.lock:
        states = [t for t in cell.truth.states if t.header.stamp_ns >= t0.header.stamp_ns]
    z = np.array([_body(t, name)[2] for t in states])
    assert z.max() - p0[2] > 0.12, f"lifted by {1e3 * (z.max() - p0[2]):.0f} mm only"
    p1 = _body(cell.truth.latest(), name)
    moved = 1e3 * float(np.linalg.norm(p1[:2] - p0[:2]))
    print(f"lifted {1e3 * (z.max() - p0[2]):.0f} mm; put back {moved:.1f} mm from where it stood")
    assert moved < 5.0 and abs(p1[2] - p0[2]) < 0.001
    head = cell.client.head_state()  # the head as the calibration left it
    assert head.focal_length_m[0] == pytest.approx(0.017, abs=1e-5), head
    # Bad input: no object there, no calibration file; nothing moves the object.
    reply = cell.client.job("grasp", {"overhead": path, "near_x_mm": 300.0, "near_y_mm": 700.0})
    assert not reply.ok and "no object within 50 mm" in reply.message, reply.message
    reply = cell.client.job("inspect", {"overhead": str(tmp_path / "none.json"),
                                        "calibration": cal})  # fmt: skip
    assert not reply.ok and "calibrate_overhead" in reply.message, reply.message
