"""The features service's ``spot_reference`` handler without a cell: its bus is a fake whose
image server answers with a synthetic scene (a textured background with a highlight that
looks exactly like the light spot), at a given head pose."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest

from protocol.bus import Refusal, RequestTimeout
from protocol.messages import (
    CaptureRequest,
    HeadState,
    Image,
    SpotReferenceRequest,
    StereoFrame,
)
from services.features.config import build_parser
from services.features.service import FeaturesService
from tests.unit.features.test_acquire_service import CAPTURED_NS, OfflineBus

HIGHLIGHT_PX = (200.0, 150.0)
SPOT_PX = (400.0, 300.0)


def head(pan_rad: float = 0.1) -> HeadState:
    return HeadState(pan_rad=pan_rad, tilt_rad=-0.2, vergence_rad=0.05,
                     focal_length_m=(0.017, 0.017), focus_distance_m=(1.4, 1.4))  # fmt: skip


def scene(spot: bool) -> np.ndarray:
    """(480, 640) uint8: texture, a highlight disc and (``spot``) an identical spot disc."""
    rng = np.random.default_rng(7)
    img = 70.0 + 8.0 * rng.standard_normal((480, 640)).clip(-2, 2)
    ys, xs = np.mgrid[0:480, 0:640]
    for (x, y), on in ((HIGHLIGHT_PX, True), (SPOT_PX, spot)):
        if on:
            img[np.hypot(xs - x, ys - y) <= 3.6] = 235.0
    return img.astype(np.uint8)


class PosedBus(OfflineBus):
    """:class:`OfflineBus` whose frames carry a head state (``pose``)."""

    pose: HeadState | None = None

    def request(self, key: str, msg: Any, reply_cls: type, **_kw: Any) -> Any:
        assert key == self.keys.stereo_capture and isinstance(msg, CaptureRequest)
        self.asked.append(msg)
        if self.frame is None:
            raise RequestTimeout(f"no answer on {key}")
        return frame_of(self.frame, self.pose, self)


def frame_of(images: tuple[np.ndarray, np.ndarray], pose: HeadState | None, bus: Any
             ) -> StereoFrame:  # fmt: skip
    return StereoFrame(header=bus.header(stamp_ns=CAPTURED_NS), frame_seq=1, head=pose,
                       left=Image.from_array(images[0]),
                       right=Image.from_array(images[1]))  # fmt: skip


@pytest.fixture()
def service(monkeypatch: pytest.MonkeyPatch) -> Iterator[FeaturesService]:
    monkeypatch.setattr("vservo.runtime.service.Bus", PosedBus)
    svc = FeaturesService(build_parser().parse_args(["--no-stream"]))
    yield svc
    svc.pool.shutdown()


def _spots(svc: FeaturesService, pose: HeadState | None) -> list[Any]:
    on = scene(spot=True)
    f = svc.measure(frame_of((on, on), pose, svc.bus), ["light_spot"])
    return [f.get("light_spot", cam) for cam in (0, 1)]


def test_reference_set_at_its_pose_finds_the_spot_a_highlight_hides(
    service: FeaturesService,
) -> None:
    bus: PosedBus = service.bus  # type: ignore[assignment]
    # Without a reference the highlight and the spot look alike: ambiguous, not found.
    for p in _spots(service, head()):
        assert p is not None and not p.found and "ambiguous" in p.reason, p

    off = scene(spot=False)
    bus.frame, bus.pose = (off, off), head()
    reply = service.on_spot_reference(
        SpotReferenceRequest(header=bus.header(), not_before_ns=1234)
    )
    assert bus.asked[-1].not_before_ns == 1234
    assert reply.ok, reply.message
    assert reply.head == head() and reply.header.stamp_ns == CAPTURED_NS
    assert bus.counters["spot_reference_set"] == 1
    for p in _spots(service, head()):
        assert p is not None and p.found and "spot-on minus spot-off" in p.reason, p
        assert np.hypot(p.x_px - SPOT_PX[0], p.y_px - SPOT_PX[1]) < 0.3, p
        assert p.confidence > 0.4

    # A blob found against the reference away from the spot (the spot hidden, the arm's
    # highlight moved there): not the spot, so not found, and why.
    moved = scene(spot=False)
    ys, xs = np.mgrid[0:480, 0:640]
    moved[np.hypot(xs - 500.0, ys - 100.0) <= 3.6] = 235
    f = service.measure(frame_of((moved, moved), head(), bus), ["light_spot"])
    for p in (f.get("light_spot", cam) for cam in (0, 1)):
        assert p is not None and not p.found and "off its place" in p.reason, p
    assert bus.counters["light_spot_off_anchor"] == 2
    for p in _spots(service, head()):  # the spot back: found again
        assert p is not None and p.found, p

    # Another head pose: the reference does not hold there (no reference, ambiguous).
    for p in _spots(service, head(pan_rad=0.2)):
        assert p is not None and not p.found and "spot-on minus" not in p.reason, p

    # Cleared: no frame asked for, and the spot is measured without a reference again.
    n_asked = len(bus.asked)
    cleared = service.on_spot_reference(SpotReferenceRequest(header=bus.header(), clear=True))
    assert cleared.ok and cleared.head is None and "cleared" in cleared.message
    assert len(bus.asked) == n_asked
    assert bus.counters["spot_reference_cleared"] == 1
    for p in _spots(service, head()):
        assert p is not None and not p.found and "ambiguous" in p.reason, p


def test_no_frame_is_refused_as_unavailable(service: FeaturesService) -> None:
    with pytest.raises(Refusal, match="no frame from the image server") as ei:
        service.on_spot_reference(SpotReferenceRequest(header=service.bus.header()))
    assert ei.value.code == "unavailable"
    assert service.bus.counters["spot_reference_set"] == 0  # type: ignore[attr-defined]
