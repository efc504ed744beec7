"""The calibration acquires the finger-tip templates once, at the first place showing the
hand tip in both images, from a frame after that move; a refusal or a silent features
service leaves the drawn templates and the calibration goes on (on the fake cell)."""

from __future__ import annotations

from typing import Any

import pytest

from protocol.bus import RequestTimeout
from protocol.messages import AcquireTemplatesReply, CommandReply, Features
from services.controller.jobs import get_job
from services.controller.jobs.templates import SEARCH_PLACES
from tests.unit.controller.fake_cell import FakeCell, _header, context
from vservo.errors import ServoError

FAST = {"samples": 8, "axes": False}


class Recording(FakeCell):
    """Records every move, measurement and acquisition in order; camera 1 does not see
    the tip at the first ``blind_places`` moves; the acquisition answers ``answer``."""

    def __init__(self, blind_places: int = 0, answer: Any = None) -> None:
        super().__init__()
        self.events: list[tuple[str, int]] = []
        self.blind_places = blind_places
        self.answer = answer

    def move_to(self, p: Any, **kw: Any) -> CommandReply:
        r = super().move_to(p, **kw)
        self.events.append(("move", r.done_ns))
        return r

    def measure(self, not_before_ns: int = 0, *a: Any, **kw: Any) -> Features:
        f = super().measure(not_before_ns, *a, **kw)
        self.events.append(("measure", not_before_ns))
        if len(self.moves) <= self.blind_places:
            for p in f.points:
                if p.camera == 1:
                    p.found, p.reason = False, "occluded in the fake"
        return f

    def acquire_templates(self, not_before_ns: int = 0, timeout_s: float = 5.0
                          ) -> AcquireTemplatesReply:  # fmt: skip
        self.events.append(("acquire", not_before_ns))
        if isinstance(self.answer, Exception):
            raise self.answer
        return self.answer or super().acquire_templates(not_before_ns, timeout_s)


def _calibrate(cell: Recording, tmp_path: Any, **params: Any) -> dict:
    ctx = context(cell, str(tmp_path))
    _path, summary = get_job("calibrate").fn(ctx, {**FAST, "output": str(tmp_path / "c.json"),
                                                   **params})  # fmt: skip
    return dict(summary)


def test_acquired_once_at_the_first_place_before_any_sample(tmp_path) -> None:
    cell = Recording()
    summary = _calibrate(cell, tmp_path)
    assert summary["templates"] == "acquired (confidence 0.90 / 0.90)"
    assert summary["used"] == 8
    acquires = [i for i, (what, _) in enumerate(cell.events) if what == "acquire"]
    assert len(acquires) == 1
    # After the first move (from a frame after its end) and its measurement, before the
    # samples: the move back to the first place comes next.
    first_done = cell.events[0][1]
    assert cell.events[:3] == [("move", first_done), ("measure", first_done),
                               ("acquire", first_done)]  # fmt: skip
    assert cell.events[3][0] == "move"
    assert len(cell.moves) == 8 + 1


def test_acquired_at_the_first_place_that_shows_the_tip(tmp_path) -> None:
    cell = Recording(blind_places=2)
    summary = _calibrate(cell, tmp_path, **{"nx": 3, "ny": 3, "nz": 2})
    assert summary["templates"].startswith("acquired")
    moves = [done for what, done in cell.events if what == "move"]
    assert [e for e in cell.events if e[0] == "acquire"] == [("acquire", moves[2])]


def test_a_refusal_keeps_the_drawn_templates_and_the_calibration_goes_on(tmp_path) -> None:
    why = "camera 1: a template needs a hand tip found with confidence >= 0.60"
    cell = Recording(answer=AcquireTemplatesReply(header=_header(), ok=False, message=why))
    summary = _calibrate(cell, tmp_path)
    assert summary["templates"] == f"drawn: {why}"
    assert summary["used"] == 8


def test_a_silent_features_service_is_not_fatal(tmp_path) -> None:
    cell = Recording(answer=RequestTimeout("no answer on features/acquire_templates"))
    summary = _calibrate(cell, tmp_path)
    assert summary["templates"].startswith("drawn: the features service did not acquire them")
    assert "no answer on features/acquire_templates" in summary["templates"]
    assert summary["used"] == 8


def test_no_tip_at_the_first_places_gives_up_the_search(tmp_path) -> None:
    cell = Recording(blind_places=SEARCH_PLACES)
    summary = _calibrate(cell, tmp_path, **{"nx": 3, "ny": 3, "nz": 2})
    assert not [e for e in cell.events if e[0] == "acquire"]
    assert summary["templates"] == (
        f"drawn: hand tip not found in both images at place {SEARCH_PLACES - 1}: right: "
        f"occluded in the fake (tried the first {SEARCH_PLACES} places)"
    )


def test_turned_off_or_refused_by_name(tmp_path) -> None:
    cell = Recording()
    summary = _calibrate(cell, tmp_path, acquire_templates=False)
    assert summary["templates"] == "drawn: not asked (acquire_templates false)"
    assert not [e for e in cell.events if e[0] == "acquire"] and len(cell.moves) == 8
    bad = Recording()
    with pytest.raises(ServoError, match="parameter acquire_templates must be true or false"):
        _calibrate(bad, tmp_path, acquire_templates="yes")
    assert bad.moves == []
