"""The actuation and measurement side of a controller's servo task, with cycle stamps.

:class:`ArmStepper` moves the hand (and waits until settled) and measures on a frame
captured after the motion; it keeps each cycle's stamps (the frame's trace, the
controller's own, the arm driver's reply trace) so that the cycle's latency splits by
stage (:func:`vservo.cell.latency.stage_times_ms`).

A servo that starts where the hand already is asks for a settled state
(``ArmStepper(client, task, settle=True)``): the streamed arm state can be a few tens of ms
old, which at full simulation speed is centimetres of the motion that brought the hand
here; the first step would then be relative to the wrong place, and the first frame could
predate the motion's end. A zero relative move answers with the settled state and its stamp.
"""

from __future__ import annotations

import logging
import time

import numpy as np

from protocol.bus import RemoteError, RequestTimeout
from protocol.messages import Features
from vservo.cell.latency import stage_times_ms
from vservo.errors import ServoError
from vservo.runtime.client import CellClient

__all__ = ["ArmStepper"]

log = logging.getLogger("vservo.controller")

RETRY_TIMEOUT_S = 10.0
"""The second look's patience (the first uses the client's default, 3 s)."""


class ArmStepper:
    """Moves and measures for one servo task; ``p_base_m`` (3,) is the hand tip's place.

    ``settle``: start from a settled, freshly reported state (and its ``done_ns``) rather
    than the newest streamed one; needed when the first step is relative to where the hand
    is, and when the first measurement must follow the last motion.
    """

    def __init__(self, client: CellClient, task: str, settle: bool = False) -> None:
        self.client = client
        self.task = task
        self.done_ns = 0
        if settle:
            reply = client.move_by((0.0, 0.0, 0.0))
            if reply.arm is None or reply.done_ns == 0:
                raise ServoError("the arm gave no settled state")
            self.done_ns = reply.done_ns
            self.p_base_m = np.array(reply.arm.p_tip_base_m)
        else:
            self.p_base_m = np.array(client.arm_state().p_tip_base_m)
        self._measure: dict[str, float] = {}
        self.retries = 0
        """Measurements asked for again after a timeout or an unavailable camera."""
        self.cycles: list[dict[str, float]] = []
        """One dict of stamps (ns) per motion: the preceding measurement's and the move's."""

    def move_to(self, p: np.ndarray) -> np.ndarray:
        stamps = dict(self._measure)
        stamps["control"] = float(time.time_ns())
        reply = self.client.move_to(p)
        if reply.arm is None or reply.done_ns == 0:
            raise ServoError("the arm gave no settled state")
        for st in reply.header.trace:
            stamps[st.stage] = float(st.stamp_ns)
        stamps["arm_done"] = float(reply.done_ns)
        stamps["reply_rx"] = float(time.time_ns())
        self.cycles.append(stamps)
        self._measure = {}
        self.done_ns = reply.done_ns
        self.p_base_m = np.array(reply.arm.p_tip_base_m)
        return self.p_base_m

    def measure(self, kinds: tuple[str, ...] = ("hand_tip",)) -> Features:
        # Measure only on a frame captured after the last motion was done.
        f, again = measure_patiently(self.client, self.task, self.done_ns, kinds)
        self.retries += again
        now = float(time.time_ns())
        if f.capture_ns < self.done_ns:
            raise ServoError("frame captured before the motion was done")
        self._measure = {st.stage: float(st.stamp_ns) for st in f.header.trace}
        self._measure["measured"] = now
        if self.cycles and "next_grab" not in self.cycles[-1] and "grab" in self._measure:
            self.cycles[-1]["next_grab"] = self._measure["grab"]
        return f

    def stages_ms(self) -> list[dict[str, float]]:
        """Per motion, the stage durations in ms."""
        return [stage_times_ms(c) for c in self.cycles]


def measure_patiently(
    client: CellClient, task: str, not_before_ns: int, kinds: tuple[str, ...] = ("hand_tip",)
) -> tuple[Features, int]:
    """A measurement on a frame captured after ``not_before_ns``, and how often it was
    asked again (0 or 1). One frame that did not come in time (a loaded host, a render
    slower than the capture's timeout) is not a dead camera: it is asked once more, with
    :data:`RETRY_TIMEOUT_S` of patience, before the error goes up."""
    try:
        return client.measure(not_before_ns=not_before_ns, kinds=kinds), 0
    except (RemoteError, RequestTimeout) as exc:
        log.warning("%s: measurement failed (%s); asking once more", task, exc)
        f = client.measure(not_before_ns=not_before_ns, kinds=kinds, timeout_s=RETRY_TIMEOUT_S)
        return f, 1
