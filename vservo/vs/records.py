"""What one servo run takes in and hands back: measurements, cycle records, the outcome.

``measure(cycle)`` (f_ms of eq. 3) returns a :class:`Measurement`; :func:`run_servo
<vservo.vs.loop.run_servo>` records each perception-action cycle as a :class:`CycleRecord`
and ends with a :class:`ServoResult` whose :class:`ServoOutcome` says why it stopped.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from enum import StrEnum

import numpy as np
import numpy.typing as npt

from vservo.vs.arrays import FloatArray

__all__ = [
    "CycleRecord",
    "Measurement",
    "MeasurementFn",
    "ServoOutcome",
    "ServoResult",
]


@dataclass(frozen=True)
class Measurement:
    """What ``measure(cycle)`` returns (f_ms of eq. 3).

    Attributes:
        q: (m,) current measurement Q(t) (e.g. hand-tip pixels of both cameras, eq. 13).
        q_star: (m,) desired measurement Q*; None uses ``ServoTask.q_star``.
        stamps: named times (e.g. image capture, detection) copied into the cycle record.
        confidence: detector confidence, recorded only.
        predicted: Q is not a measurement but a prediction (the frame did not show the
            point, :class:`~vservo.vs.tracking.PointTrack`): the loop controls on it, but
            neither converges, stops, judges divergence nor updates a Jacobian estimate on it.
    """

    q: npt.ArrayLike
    q_star: npt.ArrayLike | None = None
    stamps: Mapping[str, float] = field(default_factory=dict)
    confidence: float | None = None
    predicted: bool = False


#: f_ms of eq. (3) as the loop calls it: cycle index -> Measurement.
MeasurementFn = Callable[[int], Measurement]


@dataclass(frozen=True)
class CycleRecord:
    """One perception-action cycle.

    Attributes:
        cycle: index from 0.
        state: S_v(t) (n,) at which Q was measured.
        q, q_star: (m,) measurements.
        control: C(t) (n,); zeros when nothing was commanded.
        error_norm: ``||Q* - Q||``.
        gain: servoing factor used (nan if no control was computed).
        applied: whether ``control`` was handed to ``actuate``.
        stamps: the measurement's stamps.
        confidence: the measurement's confidence.
        jacobian_note: what the Jacobian estimate did this cycle (Broyden), else "".
        predicted: Q was predicted, not measured (see :class:`Measurement`).
    """

    cycle: int
    state: FloatArray
    q: FloatArray
    q_star: FloatArray
    control: FloatArray
    error_norm: float
    gain: float
    applied: bool
    stamps: Mapping[str, float] = field(default_factory=dict)
    confidence: float | None = None
    jacobian_note: str = ""
    predicted: bool = False


class ServoOutcome(StrEnum):
    """Why a servo run ended."""

    CONVERGED = "converged"  # ||Q* - Q|| <= eta
    STOPPED = "stopped"  # the caller's stop_when predicate held
    MAX_CYCLES = "max_cycles"
    DIVERGED = "diverged"  # divergence_ratio exceeded
    SINGULAR_JACOBIAN = "singular_jacobian"
    JACOBIAN_FAILED = "jacobian_failed"  # e.g. state on a camera's principal plane
    NON_FINITE = "non_finite"  # Q, Q* or C not finite
    MEASUREMENT_FAILED = "measurement_failed"
    ACTUATION_FAILED = "actuation_failed"


@dataclass(frozen=True)
class ServoResult:
    """Outcome of :func:`run_servo`; failures are reported here, never raised.

    Attributes:
        task: task name.
        status: why it ended.
        converged: True only for status CONVERGED (``||Q* - Q|| <= eta``).
        reason: human-readable cause, naming the cycle and the numbers involved.
        final_state: last S_v (after the last applied control).
        cycles: every recorded cycle in order.
        n_actuations: how many controls were applied.
        final_error: last measured ``||Q* - Q||`` (nan if never measured).
        jacobian: final Broyden estimate (m, n), else None.
        error: the exception that ended the run, if any (for re-raising or logging).
    """

    task: str
    status: ServoOutcome
    converged: bool
    reason: str
    final_state: FloatArray
    cycles: tuple[CycleRecord, ...]
    n_actuations: int
    final_error: float
    jacobian: FloatArray | None = None
    error: Exception | None = None

    @property
    def ok(self) -> bool:
        """Converged, or stopped by the caller's predicate (its own success criterion)."""
        return self.status in (ServoOutcome.CONVERGED, ServoOutcome.STOPPED)

    @property
    def error_norms(self) -> FloatArray:
        """(k,) ``||Q* - Q||`` per recorded cycle."""
        return np.array([c.error_norm for c in self.cycles], dtype=np.float64)
