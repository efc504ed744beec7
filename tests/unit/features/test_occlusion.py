"""A finger end hidden behind the light spot (the goal marker between the camera and the
fingers: Table 1's failed trial in the realistic cell) is not measured, never measured wrong."""

from __future__ import annotations

import numpy as np

from services.features.handtip import HandTipDetector
from tests.unit.features.rendered import Cell

HIDDEN_AT_MM = (-10.7, 28.1, -10.5)
"""The fingers' place relative to the spot (the working-space centre) where the spot hides
the left finger's end in camera 0 (Table 1, 225 samples, P-control, trial 4, cycle 2)."""


def test_a_finger_end_hidden_by_the_spot_is_not_measured_wrong(cell: Cell) -> None:
    cfg = cell.cfg
    centre = np.asarray(cfg.ws_centre_base_m)
    assert cell.pose(tuple(np.array(HIDDEN_AT_MM) * 1e-3 / np.asarray(cfg.ws_size_m)), 0.0)
    try:
        cell.ph.set_light_spot(centre)
        imgs = cell.r.render_stereo(cell.ph.data, None, 0.5, np.random.default_rng(0))
        tip, _ = cell.ph.hand_tip_pose()
        truth = [cell.project(cam, tip) for cam in (0, 1)]
    finally:
        cell.ph.set_light_spot(None)
        cell.ph.set_arm_q(cell.q_home)
    for cam, img in enumerate(imgs):
        r = HandTipDetector().detect(img)
        if r.found:
            err = float(np.hypot(*(np.array([r.x_px, r.y_px]) - truth[cam])))
            assert err < 1.0, (cam, err, r.reason)
        else:
            # Refused for the hidden end itself, or by the template verification that the
            # end line no longer matches (which of the two depends on the image's dark
            # levels, the board's holes among them): never a guess.
            assert "finger end" in r.reason or "template match" in r.reason, (cam, r.reason)
    # camera 0 sees the spot over the left finger's end: it must say so, not guess
    assert not HandTipDetector().detect(imgs[0]).found
