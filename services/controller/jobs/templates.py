"""Finger-tip templates acquired at the calibration's first place (issue 9).

The features service verifies every hand tip by NCC with a finger-tip template: drawn
until one is acquired from real images of the fingers. The calibration acquires it at the
first of its places where the hand tip is found in both images, the hand at rest there,
from a frame captured after that move was done, before any sample is measured: then every
sample of the calibration is measured with the same, acquired, template.

A refused or failed acquisition is not fatal: the drawn template serves (as it did before)
and the job's summary says so, with the reason.
"""

from __future__ import annotations

import logging

import numpy as np

from protocol.bus import RemoteError, RequestTimeout
from services.controller.jobs.context import JobContext
from services.controller.jobs.sampling import tip_detection
from vservo.errors import ServoError

__all__ = ["SEARCH_PLACES", "acquire_at_first_place", "not_asked"]

log = logging.getLogger("vservo.controller")

SEARCH_PLACES = 5
"""The acquisition is tried at the first of this many places that shows the hand tip in
both images; a cell that shows it at none of them has a problem the calibration itself
will report (so the search does not visit every place twice)."""


def not_asked() -> str:
    """The summary's ``templates`` when the job was told not to acquire them."""
    return "drawn: not asked (acquire_templates false)"


def acquire_at_first_place(ctx: JobContext, places: np.ndarray) -> str:
    """Visit ``places`` (N, 3) in order, at most :data:`SEARCH_PLACES` of them, until the
    hand tip is found in both images; there have the features service acquire the
    templates (``not_before_ns`` = that move's ``done_ns``). Returns the outcome for the
    job's summary: ``"acquired (confidence 0.93 / 0.91)"`` or ``"drawn: <reason>"``.

    A move or measurement that fails raises (as sampling at that place would); the
    acquisition's own refusal or failure does not.
    """
    reason = "no places"
    for i, p in enumerate(places[:SEARCH_PLACES]):
        reply = ctx.client.move_to(p)
        if reply.done_ns == 0:
            raise ServoError(f"place {i}: the arm gave no settled state")
        feats = ctx.client.measure(not_before_ns=reply.done_ns)
        sides = {name: tip_detection(feats, cam, ctx.min_confidence)
                 for cam, name in enumerate(("left", "right"))}  # fmt: skip
        missing = [f"{name}: {s['reason']}" for name, s in sides.items() if not s["found"]]
        if missing:
            reason = f"hand tip not found in both images at place {i}: {'; '.join(missing)}"
            continue
        try:
            got = ctx.client.acquire_templates(not_before_ns=reply.done_ns)
        except (RemoteError, RequestTimeout) as exc:
            return _drawn(f"the features service did not acquire them: {exc}")
        if not got.ok:
            return _drawn(got.message)
        shown = " / ".join(f"{c:.2f}" for c in got.confidence)
        where = f", saved to {got.saved_path}" if got.saved_path else ""
        log.info("finger-tip templates acquired at place %d (confidence %s%s)", i, shown, where)
        return f"acquired (confidence {shown})"
    n = min(len(places), SEARCH_PLACES)
    return _drawn(f"{reason} (tried the first {n} places)")


def _drawn(reason: str) -> str:
    log.warning("finger-tip templates not acquired, the drawn ones stay: %s", reason)
    return f"drawn: {reason[:300]}"
