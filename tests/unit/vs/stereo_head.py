"""A synthetic stereo head and point 'hand' for the Section 3 servo loop (pure numpy).

The stereo head looks at the centre of the paper's working space from 1.4 m (Section 10).
``measure`` projects the true hand position through the *true* cameras; the task's Jacobian
is built from the *model* cameras, which differ from the true ones when a disturbed head is
simulated.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from hypothesis import settings

from tests.unit.vs.synthetic import CENTRE, EXTENT, F_PX, look_at, rot_axis
from vservo.vs.loop import run_servo
from vservo.vs.projection import project
from vservo.vs.records import Measurement, ServoResult
from vservo.vs.tasks import stereo_point_task

HEAD = CENTRE + np.array([1.4, 0.0, 0.05])

BASELINE = 0.3

PROPS = settings(derandomize=True, database=None, deadline=None, max_examples=25)

K = np.array([[F_PX, 0.0, 325.0], [0.0, F_PX, 236.0], [0.0, 0.0, 1.0]])


def camera(C: np.ndarray, *, roll_deg: float = 0.0, target: np.ndarray = CENTRE) -> np.ndarray:
    """K [R | -R C] looking at ``target``, optionally rolled about its optical axis."""
    R = rot_axis([0, 0, 1], roll_deg) @ look_at(C, target)
    return K @ np.hstack([R, (-R @ C)[:, None]])


def stereo(roll_deg: float = 0.0) -> list[np.ndarray]:
    side = np.array([0.0, BASELINE / 2, 0.0])
    return [camera(HEAD - side, roll_deg=roll_deg), camera(HEAD + side, roll_deg=roll_deg)]


class Hand:
    """A point 'robot hand' moved exactly by C; measured through the true cameras."""

    def __init__(self, start: np.ndarray, cameras: Sequence[np.ndarray], goal: np.ndarray):
        self.P = np.array(start, float)
        self.cameras = list(cameras)
        self.q_star = self.image(goal)
        self.goal = goal

    def image(self, P: np.ndarray) -> np.ndarray:
        return np.concatenate([project(M, P) for M in self.cameras])

    def measure(self, cycle: int) -> Measurement:
        return Measurement(
            q=self.image(self.P), q_star=self.q_star, stamps={"t": 0.1 * cycle}, confidence=1.0
        )

    def actuate(self, C: np.ndarray) -> np.ndarray:
        self.P = self.P + C
        return self.P.copy()


def servo_point(
    start: np.ndarray,
    *,
    model: Sequence[np.ndarray],
    true: Sequence[np.ndarray] | None = None,
    **task_kw: object,
) -> tuple[ServoResult, Hand]:
    hand = Hand(start, model if true is None else true, CENTRE)
    task = stereo_point_task(model[0], model[1], **task_kw)  # type: ignore[arg-type]
    return run_servo(task, hand.measure, hand.actuate, start), hand


def start_at(u: np.ndarray) -> np.ndarray:
    return CENTRE + u * EXTENT
