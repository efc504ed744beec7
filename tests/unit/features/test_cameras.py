"""The features service's per-camera detector state: templates and spot references."""

from __future__ import annotations

import argparse
import os

import numpy as np
import pytest

from protocol.messages import HeadState
from services.features.cameras import CameraDetectors
from services.features.handtip import TemplateError
from tests.unit.features.rendered import Shot

HEAD = HeadState(pan_rad=0.0, tilt_rad=0.26, vergence_rad=0.1, focal_length_m=(0.017, 0.017),
                 focus_distance_m=(1.4, 1.4))  # fmt: skip


def _stereo(grid_shots: list[Shot], place: tuple[float, float, float]) -> tuple[np.ndarray, np.ndarray]:
    left = next(s for s in grid_shots if s.place == place and s.cam == 0)
    right = next(s for s in grid_shots if s.place == place and s.cam == 1)
    return left.img, right.img


def test_templates_acquired_saved_and_loaded(tmp_path: str, grid_shots: list[Shot]) -> None:
    path = os.path.join(str(tmp_path), "calibration.tip_templates.npz")
    cams = CameraDetectors(templates_path=path)
    assert all(t.template is None for t in cams.tips)
    got = cams.acquire_templates(_stereo(grid_shots, (0.0, 0.0, 0.0)))
    assert sorted(got) == [0, 1] and os.path.exists(path)
    again = CameraDetectors(templates_path=path)
    for cam in (0, 1):
        t = again.tips[cam].template
        assert t is not None and np.array_equal(t.patch, got[cam].patch)
    left, right = _stereo(grid_shots, (0.5, 0.25, -0.5))
    assert "acquired template" in again.hand_tip(0, left).reason
    assert "acquired template" in again.hand_tip(1, right).reason


def test_acquisition_is_both_cameras_or_neither(grid_shots: list[Shot]) -> None:
    cams = CameraDetectors()
    left, _ = _stereo(grid_shots, (0.0, 0.0, 0.0))
    with pytest.raises(TemplateError, match="camera 1"):
        cams.acquire_templates((left, np.full_like(left, 180)))
    assert all(t.template is None for t in cams.tips)


def test_spot_reference_only_at_its_head_pose(spot_pairs: list[tuple[Shot, Shot]]) -> None:
    (on_l, off_l), (on_r, off_r) = spot_pairs[0], spot_pairs[1]
    cams = CameraDetectors()
    cams.set_spot_reference((off_l.img, off_r.img), HEAD)
    assert "spot-on minus spot-off" in cams.light_spot(0, on_l.img, HEAD).reason
    assert "spot-on minus spot-off" in cams.light_spot(1, on_r.img, HEAD).reason
    moved = HeadState(pan_rad=0.01, tilt_rad=HEAD.tilt_rad, vergence_rad=HEAD.vergence_rad,
                      focal_length_m=HEAD.focal_length_m, focus_distance_m=(1.3, 1.3))  # fmt: skip
    r = cams.light_spot(0, on_l.img, moved)
    assert r.found and "bright compact blob" in r.reason
    cams.clear_spot_reference()
    assert "bright compact blob" in cams.light_spot(0, on_l.img, HEAD).reason


def test_flags_reach_the_detector() -> None:
    from services.features.config import build_parser

    args = build_parser().parse_args(["--finger-end-face-mm", "2.5", "--view-elevation-deg",
                                      "18", "--tip-templates", "t.npz"])
    p = CameraDetectors.params_from(args)
    assert p.end_face_depth_mm == 2.5 and p.view_elevation_deg == 18.0
    assert args.tip_templates == "t.npz"
    # The service's defaults are the cell's fingers (3 mm end faces); the detector's own
    # default, outside the service, is a knife edge.
    p = CameraDetectors.params_from(build_parser().parse_args([]))
    assert p.end_face_depth_mm == 3.0 and p.view_elevation_deg == 15.0
    p = CameraDetectors.params_from(argparse.Namespace())
    assert p.end_face_depth_mm == 0.0
