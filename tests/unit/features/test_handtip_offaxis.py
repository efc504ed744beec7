"""The hand-tip detector with the hand seen far off the optical axis at the ends of the zoom
range (issue 10; realistic cell, wide cameras, rendered in-process, no cell started): 20 and
35 deg off the axis at 11 mm, 20 and 24 deg at 22 mm (there the 17.6 x 13.2 mm sensor sees
26.6 deg at most, in its corners; about 24 with the fingers 60 px inside), the head panned
and tilted over the envelope so that the working space lies that far off the axis. The tip
is found within 1 px of the true tip, lens distortion included (k1 = -0.07: 20 px at 35 deg
and 11 mm)."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import pytest

from tests.unit.features.envelope_shots import ViewCell, error_px, off_axis_places


@pytest.fixture(scope="module")
def vc() -> Iterator[ViewCell]:
    c = ViewCell("wide")
    yield c
    c.close()


@pytest.mark.parametrize(("focal_mm", "angle_deg"), [(11, 20), (11, 35), (22, 20), (22, 24)])
def test_tip_found_off_axis(vc: ViewCell, focal_mm: int, angle_deg: float) -> None:
    found = off_axis_places(vc, focal_mm - 17.0, angle_deg, 2)
    assert len(found) == 2, f"no place {angle_deg} deg off axis at {focal_mm} mm"
    for v, cam, p in found:
        vc.view(v)
        s = vc.shoot_one(p, cam)
        assert s is not None, f"{v.label()}: the arm does not reach {np.round(p, 3)}"
        assert abs(float(s.truth["off_axis_deg"]) - angle_deg) <= 1.5, s.truth  # type: ignore[arg-type]
        assert s.truth["class"] in ("inside", "off_axis", "beyond_35"), s.truth  # in view
        e, reason = error_px(s, vc.detector(cam))
        assert e is not None and e <= 1.0, (v.label(), cam, s.truth, e, reason)
