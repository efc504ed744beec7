"""The light-spot servo rides out frames that do not show what it needs (issue 10).

On the fake cell (ideal arm, two pinhole cameras, exact M from a noise-free calibration):
the hand hides the spot from one camera while its fingers are in front of it, the hand tip
is not found near the image border, one frame's detection picks a wrong edge. Each case is
checked on what the servo did: where it ended, which moves it made, what it counted.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pytest

from protocol.messages import Features, PointFeature
from services.controller.jobs import get_job
from tests.unit.controller.fake_cell import FakeCell, context
from vservo.errors import ServoError
from vservo.vs import project
from vservo.vs.tracking import PointTrack, stereo_residual_px

SPOT = np.array([0.58, -0.05, 0.47])
FINGERS_PX = (25.0, 5.0, 110.0)
"""The fingers hide a spot within 25 px of the tip's column, 5..110 px above the tip."""


@dataclass
class RealisticFake(FakeCell):
    """The fake cell with a hand that hides things and a detector that fails sometimes."""

    hide_in: tuple[int, ...] = ()
    """Cameras in which the fingers hide the spot behind them."""
    border_px: float = -1.0
    """Hand tip not found when its image is nearer the border than this (< 0: never)."""
    lost_frames: tuple[int, ...] = ()
    """Measurements (counted from 0) in which the hand tip is not found."""
    wrong_frames: dict[int, tuple[int, float, float]] = field(default_factory=dict)
    """Measurement -> (camera, dx, dy): the tip found off by (dx, dy) px in that frame."""
    n_measure: int = 0
    captures: list[int] = field(default_factory=list)
    """Each measurement's capture stamp, in order."""

    def _hidden(self, cam: int) -> bool:
        if cam not in self.hide_in or self.spot_base_m is None:
            return False
        M = self.cameras[cam]
        tu, tv = project(M, self.p_tip_base_m)
        su, sv = project(M, self.spot_base_m)
        du, above = FINGERS_PX[0], tv - sv
        return abs(su - tu) < du and FINGERS_PX[1] < above < FINGERS_PX[2]

    def measure(self, not_before_ns: int = 0, kinds: Any = ("hand_tip",), timeout_s: float = 3.0
                ) -> Features:  # fmt: skip
        f = super().measure(not_before_ns, kinds, timeout_s)
        i, self.n_measure = self.n_measure, self.n_measure + 1
        self.captures.append(f.capture_ns)
        out = []
        for p in f.points:
            if p.kind == "light_spot" and p.found and self._hidden(p.camera):
                p = PointFeature(kind="light_spot", camera=p.camera, found=False,
                                 reason="hidden by the fingers")  # fmt: skip
            if p.kind == "hand_tip":
                w, h = 640, 480
                margin = min(p.x_px, p.y_px, w - 1 - p.x_px, h - 1 - p.y_px)
                if i in self.lost_frames or margin < self.border_px:
                    p = PointFeature(kind="hand_tip", camera=p.camera, found=False,
                                     reason="fingers cut by the border")  # fmt: skip
                elif i in self.wrong_frames and self.wrong_frames[i][0] == p.camera:
                    _, dx, dy = self.wrong_frames[i]
                    p = PointFeature(kind="hand_tip", camera=p.camera, found=True,
                                     x_px=p.x_px + dx, y_px=p.y_px + dy, confidence=0.9)  # fmt: skip
            out.append(p)
        return Features(header=f.header, frame_seq=f.frame_seq, capture_ns=f.capture_ns,
                        points=out, scalars=f.scalars)  # fmt: skip


@pytest.fixture(scope="module")
def cal_path(tmp_path_factory) -> str:
    d = tmp_path_factory.mktemp("fake-cal")
    params = {"samples": 8, "output": str(d / "cal.json"), "axes": False, "sharp_view": False}
    path, _ = get_job("calibrate").fn(context(FakeCell(), str(d)), params)
    return path


def _hiding_start(cell: RealisticFake, cam: int) -> np.ndarray:
    """A start place whose fingers hide the spot from camera ``cam``: below it and nearer
    the cameras, so the fingers rise in front of it in that image."""
    M = cell.cameras[cam]
    for dz in np.linspace(-0.02, -0.08, 13):
        for dx in np.linspace(0.0, 0.08, 9):
            p = SPOT + np.array([dx, 0.0, dz])
            cell.p_tip_base_m = p
            if cell._hidden(cam) and np.linalg.norm(p - SPOT) > 0.05:
                return p
    raise AssertionError(f"no start hides the spot in camera {cam}: {project(M, SPOT)}")


def _servo(cell: RealisticFake, cal: str, tmp_path, **params: Any) -> dict[str, Any]:
    out, _ = get_job("servo_spot").fn(
        context(cell, str(tmp_path)), {"calibration": cal, "eta": 0.05, **params}
    )
    return dict(json.load(open(out)))


def test_a_goal_hidden_at_the_start_is_uncovered_then_reached(cal_path, tmp_path) -> None:
    cell = RealisticFake(spot_base_m=SPOT, hide_in=(1,))
    start = _hiding_start(cell, 1)
    cell.p_tip_base_m = start
    rec = _servo(cell, cal_path, tmp_path)
    assert rec["ok"], rec["reason"]
    assert 1 <= len(rec["escape_moves_m"]) <= 3
    # Each escape step is the hand's width (100 mm) sideways or its height up in the image.
    assert all(60.0 < np.linalg.norm(s) * 1e3 < 200.0 for s in rec["escape_moves_m"])
    assert np.linalg.norm(cell.p_tip_base_m - SPOT) < 1e-4


def test_without_moves_out_of_the_way_a_hidden_goal_fails_with_the_cause(
    cal_path, tmp_path
) -> None:
    cell = RealisticFake(spot_base_m=SPOT, hide_in=(1,))
    cell.p_tip_base_m = _hiding_start(cell, 1)
    n0 = len(cell.moves)
    with pytest.raises(ServoError, match="goal lost from view: light spot not found in camera 1"):
        _servo(cell, cal_path, tmp_path, escapes=0)
    assert len(cell.moves) == n0 + 1  # only the settling zero move


def test_a_goal_hidden_on_the_way_is_kept_with_its_age(cal_path, tmp_path) -> None:
    # From below, beside and nearer the cameras, the fingers pass in front of the spot in
    # camera 0 on the way up: a start in view of it, and halfway (where the first cycle of
    # s = 0.5 takes the hand) hiding it.
    cell = RealisticFake(spot_base_m=SPOT, hide_in=(0,))
    for dy in np.linspace(0.0, 0.1, 21):
        start = SPOT + np.array([0.06, dy, -0.08])
        cell.p_tip_base_m = (start + SPOT) / 2
        if cell._hidden(0):
            cell.p_tip_base_m = start
            if not cell._hidden(0):
                break
    assert not cell._hidden(0)
    rec = _servo(cell, cal_path, tmp_path)
    assert rec["ok"], rec["reason"]
    assert rec["goal_missed_cycles"] >= 1 and rec["escape_moves_m"] == []
    ages = [c["stamps"]["goal_age"] for c in rec["cycles"]]
    assert max(ages) >= 1 and ages[-1] == 0
    assert np.linalg.norm(cell.p_tip_base_m - SPOT) < 1e-4


def test_frames_without_the_hand_tip_are_predicted_up_to_a_limit(cal_path, tmp_path) -> None:
    # Measurement 0 is cycle 0's; 1-4 are the first and second looks of cycles 1 and 2.
    cell = RealisticFake(spot_base_m=SPOT, p_tip_base_m=np.array([0.52, 0.06, 0.42]),
                         lost_frames=(1, 2, 3, 4))  # fmt: skip
    rec = _servo(cell, cal_path, tmp_path)
    assert rec["ok"], rec["reason"]
    assert rec["tip_predicted_cycles"] == 2
    assert [c["predicted"] for c in rec["cycles"][:4]] == [False, True, True, False]
    assert np.linalg.norm(cell.p_tip_base_m - SPOT) < 1e-4
    cell = RealisticFake(spot_base_m=SPOT, p_tip_base_m=np.array([0.52, 0.06, 0.42]),
                         lost_frames=(1, 2, 3, 4))  # fmt: skip
    with pytest.raises(ServoError, match=r"hand tip lost: .*2 cycle\(s\) in a row"):
        _servo(cell, cal_path, tmp_path, max_lost=1)


def test_a_hand_leaving_the_image_is_brought_back_by_the_prediction(cal_path, tmp_path) -> None:
    # The fake's field of view is wider than the arm's box: its "border" is 150 px wide.
    cell = RealisticFake(spot_base_m=SPOT, border_px=150.0)
    M = cell.cameras[0]

    def margin(p: np.ndarray) -> float:
        u, v = project(M, p)
        return float(min(u, v, 639 - u, 479 - v))

    assert margin(SPOT) > 150.0
    for y in np.linspace(0.0, 0.25, 101):
        p = np.array([0.50, y, 0.36])
        if margin(p) < 140.0:
            break
    assert margin(p) < 140.0
    cell.p_tip_base_m = p
    rec = _servo(cell, cal_path, tmp_path)
    assert rec["ok"], rec["reason"]
    assert rec["cycles"][0]["predicted"] and rec["tip_predicted_cycles"] >= 1
    assert np.linalg.norm(cell.p_tip_base_m - SPOT) < 1e-4


def test_a_wrong_edge_in_one_frame_does_not_drive_the_arm(cal_path, tmp_path) -> None:
    # Measurement 1 (cycle 1's first look) has the tip 15 px up the fingers in camera 1:
    # across the epipolar lines, so the two images are no longer one point.
    cell = RealisticFake(spot_base_m=SPOT, p_tip_base_m=np.array([0.52, 0.06, 0.42]),
                         wrong_frames={1: (1, 0.0, -15.0)})  # fmt: skip
    rec = _servo(cell, cal_path, tmp_path)
    assert rec["ok"] and rec["frames_looked_at_again"] == 1
    assert rec["tip_predicted_cycles"] == 0
    # The cycle's Q is the second look's: the true tip.
    q1 = np.array(rec["cycles"][1]["q"])
    true_q1 = np.concatenate([project(M, rec["cycles"][1]["state"]) for M in cell.cameras])
    assert np.abs(q1 - true_q1).max() < 1e-6
    # ... and so are its stamps (measurement 1 was the first look, 2 the second).
    assert cell.captures[1] != cell.captures[2]
    assert rec["cycles"][1]["stamps"]["capture_ns"] == cell.captures[2]


def test_the_stereo_residual_and_the_prediction() -> None:
    cell = FakeCell()
    Ms = tuple(cell.cameras)
    p = np.array([0.55, 0.02, 0.44])
    q = np.concatenate([project(M, p) for M in Ms])
    assert stereo_residual_px(Ms, q) < 1e-6
    q_bad = q + np.array([0.0, 0.0, 0.0, 8.0])  # 8 px down in the right image
    assert 3.0 < stereo_residual_px(Ms, q_bad) < 8.0
    track = PointTrack(Ms)  # type: ignore[arg-type]
    offset = np.array([3.0, -2.0, 3.5, -2.5])  # what a stale M gets wrong
    track.update(q + offset, p)
    p2 = p + np.array([0.0, -0.03, 0.02])
    q2 = np.concatenate([project(M, p2) for M in Ms])
    assert np.abs(track.predict(p2) - (q2 + offset)).max() < 1e-9
    assert track.jump_px(q2 + offset, p2) < 1e-9


def _yawed_hand_features(Ms: list[np.ndarray], ends: bool) -> tuple[Features, np.ndarray]:
    """Features of a hand whose fingers are 25 deg off square to the baseline (one 38 mm
    nearer the cameras than the other): the tip as the ends' image midpoint, the ends
    themselves when ``ends``; and the true tip (the 3D midpoint)."""
    from protocol.messages import FINGER_END_KINDS
    from tests.unit.controller.fake_cell import _header

    tip = SPOT + np.array([0.02, 0.01, -0.03])
    a = np.radians(25.0)
    d = 0.045 * np.array([-np.sin(a), np.cos(a), 0.0])
    pts = []
    for cam, M in enumerate(Ms):
        ea, eb = project(M, tip - d), project(M, tip + d)
        mid = (ea + eb) / 2
        pts.append(PointFeature(kind="hand_tip", camera=cam, found=True, x_px=mid[0],
                                y_px=mid[1], confidence=0.9))  # fmt: skip
        if ends:
            for kind, e in zip(FINGER_END_KINDS, (ea, eb), strict=True):
                pts.append(PointFeature(kind=kind, camera=cam, found=True, x_px=e[0],
                                        y_px=e[1], confidence=0.9))  # fmt: skip
    return Features(header=_header(), frame_seq=1, capture_ns=1, points=pts), tip


def test_the_perspective_correction_puts_q_on_the_images_of_the_tip() -> None:
    from services.controller.jobs.stereo_sensor import StereoSensor

    Ms = [np.asarray(M) for M in FakeCell().cameras]
    f, tip = _yawed_hand_features(Ms, ends=True)
    true_q = np.concatenate([project(M, tip) for M in Ms])
    plain = StereoSensor(None, (Ms[0], Ms[1]), perspective=False)  # type: ignore[arg-type]
    q0, _ = plain._tip_in(f)
    assert q0 is not None and np.abs(q0 - true_q).max() > 0.02  # the effect is there
    fixed = StereoSensor(None, (Ms[0], Ms[1]))  # type: ignore[arg-type]  # on by default
    q1, _ = fixed._tip_in(f)
    assert q1 is not None and np.abs(q1 - true_q).max() < 1e-6
    assert len(fixed.perspective_px) == 1 and fixed.perspective_skipped == 0
    # Without the ends (an older features service) the tip is used as measured, counted.
    f2, _ = _yawed_hand_features(Ms, ends=False)
    q2, _ = fixed._tip_in(f2)
    assert q2 is not None and np.allclose(q2, q0) and fixed.perspective_skipped == 1
