"""The features service's ``acquire_templates`` handler without a cell: its bus is a fake
whose image server answers with rendered images of the real scene."""

from __future__ import annotations

import os
import threading
from collections import Counter
from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest

from protocol.bus import Refusal, RequestTimeout
from protocol.messages import (
    AcquireTemplatesRequest,
    CaptureRequest,
    Header,
    Image,
    StereoFrame,
)
from services.features.config import build_parser
from services.features.service import FeaturesService
from tests.unit.features.rendered import Cell

CAPTURED_NS = 2_000_000_000_000_000_000


class OfflineBus:
    """What the service asks of its bus here: headers, counters, and the image server's
    capture query (answered with ``frame``, or not at all when it is None)."""

    def __init__(self, config: Any, keys: Any, sender: str) -> None:
        self.keys, self.sender = keys, sender
        self.counters: Counter[str] = Counter()
        self._lock = threading.Lock()
        self.frame: tuple[np.ndarray, np.ndarray] | None = None
        self.asked: list[CaptureRequest] = []

    def header(self, stamp_ns: int | None = None, trace: Any = None, stage: str | None = None
               ) -> Header:  # fmt: skip
        return Header(sender=self.sender, seq=0, stamp_ns=stamp_ns or 1, trace=list(trace or []))

    def count(self, what: str, n: int = 1) -> None:
        self.counters[what] += n

    def request(self, key: str, msg: Any, reply_cls: type, **_kw: Any) -> Any:
        assert key == self.keys.stereo_capture and isinstance(msg, CaptureRequest)
        self.asked.append(msg)
        if self.frame is None:
            raise RequestTimeout(f"no answer on {key}")
        left, right = self.frame
        return StereoFrame(header=self.header(stamp_ns=CAPTURED_NS), frame_seq=1,
                           left=Image.from_array(left), right=Image.from_array(right))  # fmt: skip


@pytest.fixture()
def service(monkeypatch: pytest.MonkeyPatch, tmp_path: Any) -> Iterator[FeaturesService]:
    monkeypatch.setattr("vservo.runtime.service.Bus", OfflineBus)
    args = build_parser().parse_args(["--no-stream"])
    svc = FeaturesService(args)
    # As --tip-templates PATH would set it (the flag's wiring is the config's test).
    svc.detectors.templates_path = os.path.join(str(tmp_path), "calibration.tip_templates.npz")
    yield svc
    svc.pool.shutdown()


@pytest.fixture(scope="module")
def centre(cell: Cell) -> tuple[np.ndarray, np.ndarray]:
    """Both images with the hand at rest at the working-space centre."""
    shots = cell.shots(((0.0, 0.0, 0.0),))
    return shots[0].img, shots[1].img


def _ask(svc: FeaturesService, not_before_ns: int = 5) -> Any:
    return svc.on_acquire_templates(
        AcquireTemplatesRequest(header=svc.bus.header(), not_before_ns=not_before_ns)
    )


def test_acquired_from_a_frame_after_the_instant_then_a_refusal_changes_nothing(
    service: FeaturesService, centre: tuple[np.ndarray, np.ndarray]
) -> None:
    bus: OfflineBus = service.bus  # type: ignore[assignment]
    bus.frame = centre
    reply = _ask(service, not_before_ns=1234)
    assert bus.asked[-1].not_before_ns == 1234
    assert reply.ok, reply.message
    assert reply.header.stamp_ns == CAPTURED_NS  # the frame's capture instant
    assert len(reply.confidence) == 2 and min(reply.confidence) >= 0.6, reply.confidence
    print(f"confidence {reply.confidence[0]:.3f} / {reply.confidence[1]:.3f}")
    assert reply.saved_path == service.detectors.templates_path
    assert os.path.exists(reply.saved_path)
    assert "acquired" in reply.message
    assert bus.counters["templates_acquired"] == 1
    taken = [t.template for t in service.detectors.tips]
    assert all(t is not None and t.source == "acquired" for t in taken)
    saved = open(reply.saved_path, "rb").read()

    # The right camera sees nothing: refused with the detector's reason, both unchanged.
    bus.frame = (centre[0], np.full_like(centre[1], 180))
    refused = _ask(service)
    assert not refused.ok and "camera 1" in refused.message, refused.message
    assert refused.saved_path == "" and len(refused.confidence) == 2
    assert refused.confidence[1] == 0.0
    assert bus.counters["templates_refused"] == 1
    assert all(t.template is was for t, was in zip(service.detectors.tips, taken, strict=True))
    assert open(reply.saved_path, "rb").read() == saved


def test_no_frame_is_refused_as_unavailable(service: FeaturesService) -> None:
    with pytest.raises(Refusal, match="no frame from the image server") as ei:
        _ask(service)
    assert ei.value.code == "unavailable"
    assert all(t.template is None for t in service.detectors.tips)
