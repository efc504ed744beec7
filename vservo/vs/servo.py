"""Measurement-based control (paper Section 3) as one reusable perception-action loop.

The paper's three functions map onto this module as follows:

* eq. (1) transition ``S_v(t+1) = f_ts(S_v(t), C(t))`` -- :attr:`ServoTask.transition`
  (default :func:`transition_add`); in a real system the caller's ``actuate`` performs the
  motion and reports the reached state, and ``f_ts`` is only used when ``actuate`` is None;
* eq. (2) control ``C(t) = f_ct(S_v(t), Q(t), Q*)`` -- :meth:`ServoTask.control`, which is
  eq. (10) :func:`control_law` with the task's pseudo-inverse Jacobian at ``S_v(t)``;
* eq. (3) measurement ``Q(t) = f_ms(S_v(t), S_c)`` -- the caller's ``measure(cycle)``, which
  takes and analyses the images and returns a :class:`Measurement`.

Every servo task of the paper is a :class:`ServoTask` run by :func:`run_servo`: the plane
servo of Section 5 (:func:`plane_servo_task`, 2x2 Jacobian), the scalar servos of Section 7
(:func:`scalar_task`, J = 1: distance along the axis, rotation about it), the stereo point
servo of Sections 8/10 (:func:`stereo_point_task`, 4x3 Jacobian of eq. 11 with eq. 12) and
the 4-DOF cuboid servo of Section 9 (a ServoTask with a 6x4 ``jacobian`` supplied by the
caller).

Beyond the paper, off by default: Broyden's rank-one Jacobian update
(:class:`BroydenConfig`), a ViSP-style adaptive servo factor (:class:`AdaptiveGain`) and a
divergence guard (``ServoTask.divergence_ratio``).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from enum import StrEnum

import numpy as np
import numpy.typing as npt

from vservo.errors import ConfigError, ServoError, SingularJacobianError, VservoError
from vservo.vs.geometry import (
    DEFAULT_MAX_CONDITION,
    FloatArray,
    condition_number,
    image_center,
    jacobian,
    pinv,
    restrict_columns,
    stacked_jacobian,
)

__all__ = [
    "AdaptiveGain",
    "ApproachGain",
    "BroydenConfig",
    "ControlFn",
    "CycleRecord",
    "JacobianFn",
    "Measurement",
    "MeasurementFn",
    "ServoOutcome",
    "ServoResult",
    "ServoTask",
    "StateVector",
    "TransitionFn",
    "control_law",
    "overshoot_detected",
    "plane_servo_task",
    "plane_state_to_point",
    "point_task",
    "run_servo",
    "scalar_task",
    "stereo_point_task",
    "transition_add",
]

StateVector = FloatArray
#: f_ts of eq. (1): (S_v (n,), C (n,)) -> S_v (n,).
TransitionFn = Callable[[FloatArray, FloatArray], FloatArray]
#: f_ct of eq. (2): (S_v, Q (m,), Q* (m,)) -> C (n,).
ControlFn = Callable[[FloatArray, FloatArray, FloatArray], FloatArray]
#: State -> (m, n) Jacobian, or state -> (n, m) pseudo-inverse.
JacobianFn = Callable[[FloatArray], FloatArray]


def transition_add(state: FloatArray, control: FloatArray) -> FloatArray:
    """Default ``f_ts`` of eq. (1): ``S_v(t+1) = S_v(t) + C(t)``; both (n,)."""
    return np.asarray(state + control, dtype=np.float64)


def control_law(
    J_pinv: npt.ArrayLike,
    q: npt.ArrayLike,
    q_star: npt.ArrayLike,
    s: float,
    eta: float,
) -> FloatArray:
    """Eq. (10): ``C = s J^+ (Q* - Q)`` while ``||Q* - Q|| > eta``, else the zero vector.

    Args:
        J_pinv: (n, m) pseudo-inverse Jacobian at the current state.
        q: (m,) current measurement Q(t).
        q_star: (m,) desired measurement Q*.
        s: servoing factor (step size); 0 < s < 2 converges for an exact Jacobian.
        eta: threshold on the Euclidean image error, in the units of Q.

    Returns:
        (n,) control vector C(t).
    """
    Jp = np.asarray(J_pinv, dtype=np.float64)
    qv = np.asarray(q, dtype=np.float64).reshape(-1)
    qs = np.asarray(q_star, dtype=np.float64).reshape(-1)
    if qv.shape != qs.shape:
        raise ServoError(f"Q has shape {qv.shape} but Q* has {qs.shape}")
    if Jp.ndim != 2 or Jp.shape[1] != qv.size:
        raise ServoError(f"J^+ has shape {Jp.shape}; expected (n, {qv.size}) to act on Q")
    e = qs - qv
    if not float(np.linalg.norm(e)) > eta:
        return np.zeros(Jp.shape[0])
    return np.asarray(s * (Jp @ e), dtype=np.float64)


# --------------------------------------------------------------------------- options


@dataclass(frozen=True)
class AdaptiveGain:
    """ViSP's adaptive servo factor ``lambda(x) = (l0 - linf) exp(-l0' x / (l0 - linf)) + linf``.

    ``x = ||Q* - Q||``; lambda(0) = ``gain_at_zero`` (l0), lambda(inf) = ``gain_at_infinity``
    (linf), and the slope at 0 is ``-slope_at_zero`` (l0'). A large gain near the goal and a
    small one far away keeps big first steps (where the linearisation is poor) from
    overshooting while still finishing quickly. The result is clipped to ``max_gain``.
    """

    gain_at_zero: float
    gain_at_infinity: float
    slope_at_zero: float
    max_gain: float = 1.0

    def __post_init__(self) -> None:
        vals = (self.gain_at_zero, self.gain_at_infinity, self.slope_at_zero, self.max_gain)
        if not all(math.isfinite(v) for v in vals):
            raise ConfigError(f"adaptive gain parameters must be finite, got {vals}")
        if not (self.gain_at_zero > 0.0 and self.gain_at_infinity > 0.0):
            raise ConfigError("adaptive gain: gain_at_zero and gain_at_infinity must be > 0")
        if self.gain_at_zero < self.gain_at_infinity:
            raise ConfigError(
                "adaptive gain: gain_at_zero must be >= gain_at_infinity "
                f"({self.gain_at_zero} < {self.gain_at_infinity}); the law is decreasing"
            )
        if self.slope_at_zero < 0.0:
            raise ConfigError("adaptive gain: slope_at_zero must be >= 0")
        if not self.max_gain > 0.0:
            raise ConfigError("adaptive gain: max_gain must be > 0")

    def __call__(self, x: float) -> float:
        a = self.gain_at_zero - self.gain_at_infinity
        lam = (
            self.gain_at_zero
            if a == 0.0
            else a * math.exp(-self.slope_at_zero * x / a) + self.gain_at_infinity
        )
        return min(lam, self.max_gain)


@dataclass(frozen=True)
class ApproachGain(AdaptiveGain):
    """The servo factor the other way round: ``gain_at_infinity`` far from the goal, falling
    to ``gain_at_zero`` near it, ``lambda(x) = g_inf - (g_inf - g_0) exp(-l0' x / (g_inf -
    g_0))`` (``l0'`` = ``slope_at_zero``, the rise at x = 0).

    Far away big steps save cycles (the Broyden update corrects the Jacobian after the first
    of them); near the goal a small factor averages the detection noise over cycles, where a
    large one passes it on to the hand almost entirely.
    """

    def __post_init__(self) -> None:
        vals = (self.gain_at_zero, self.gain_at_infinity, self.slope_at_zero, self.max_gain)
        if not all(math.isfinite(v) for v in vals):
            raise ConfigError(f"approach gain parameters must be finite, got {vals}")
        if not 0.0 < self.gain_at_zero <= self.gain_at_infinity:
            raise ConfigError("approach gain: need 0 < gain_at_zero <= gain_at_infinity")
        if self.slope_at_zero < 0.0 or not self.max_gain > 0.0:
            raise ConfigError("approach gain: slope_at_zero >= 0 and max_gain > 0")

    def __call__(self, x: float) -> float:
        a = self.gain_at_infinity - self.gain_at_zero
        lam = self.gain_at_zero if a == 0.0 else (
            self.gain_at_infinity - a * math.exp(-self.slope_at_zero * x / a)
        )
        return min(lam, self.max_gain)


@dataclass(frozen=True)
class BroydenConfig:
    """Broyden rank-one update of the image Jacobian from each cycle's observed motion.

    With ``dS = S_v(t) - S_v(t-1)`` (the motion ``actuate`` reported) and
    ``dQ = Q(t) - Q(t-1)`` (the image motion observed)::

        J <- J + alpha (dQ - J dS) dS^T / (dS^T dS)

    The model Jacobian (``ServoTask.jacobian``) is evaluated once, at the first cycle's
    state; afterwards only these updates change the estimate, so errors of the calibrated M
    (a disturbed head, Section 10) are learned from the data.

    Rules: the update is skipped when ``||dS|| <= min_step`` (state units; image noise
    dominates dQ for tiny motions), and rolled back when the updated J has
    ``cond(J) > max_condition_growth * cond(J_0)`` (J_0 = the model Jacobian) or is non-finite.
    """

    alpha: float = 1.0
    min_step: float = 1e-6
    max_condition_growth: float = 5e4

    def __post_init__(self) -> None:
        if not 0.0 < self.alpha <= 1.0:
            raise ConfigError(f"Broyden alpha must be in (0, 1], got {self.alpha}")
        if not self.min_step >= 0.0:
            raise ConfigError(f"Broyden min_step must be >= 0, got {self.min_step}")
        if not self.max_condition_growth >= 1.0:
            raise ConfigError(
                f"Broyden max_condition_growth must be >= 1, got {self.max_condition_growth}"
            )


# --------------------------------------------------------------------------- task


@dataclass(frozen=True)
class ServoTask:
    """Description of one servo task for :func:`run_servo`.

    Attributes:
        name: shown in reasons and logs.
        dim_q: m, length of Q and Q*.
        dim_c: n, length of C (and of S_v with the default transition / Broyden).
        s: servoing factor of eq. (10) (ignored when ``adaptive_gain`` is set).
        eta: stop threshold on ``||Q* - Q||`` in units of Q.
        max_cycles: most actuations; one more measurement judges the result.
        jacobian: S_v -> (m, n) image Jacobian; its pseudo-inverse is taken by
            :func:`vservo.vs.pinv` (eq. 12, or the inverse when square).
        jacobian_pinv: S_v -> (n, m) pseudo-inverse, used directly if given (and Broyden off).
        q_star: default Q* (m,) for measurements that do not carry one (e.g. image centre).
        transition: f_ts of eq. (1); applied only when ``run_servo`` gets ``actuate=None``.
        max_condition: cond(J) guard passed to ``pinv``.
        adaptive_gain: optional ViSP-style lambda(||Q* - Q||) replacing ``s``.
        broyden: optional Broyden update of the Jacobian (needs ``jacobian``).
        divergence_ratio: if set, stop (status DIVERGED) once ``||Q* - Q||`` exceeds this
            multiple of the first cycle's error.
    """

    name: str
    dim_q: int
    dim_c: int
    s: float = 0.5
    eta: float = 1.0
    max_cycles: int = 50
    jacobian: JacobianFn | None = None
    jacobian_pinv: JacobianFn | None = None
    q_star: FloatArray | None = None
    transition: TransitionFn = transition_add
    max_condition: float = DEFAULT_MAX_CONDITION
    adaptive_gain: AdaptiveGain | None = None
    broyden: BroydenConfig | None = None
    divergence_ratio: float | None = None

    def __post_init__(self) -> None:
        where = f"servo task {self.name!r}"
        if self.dim_q < 1 or self.dim_c < 1:
            raise ConfigError(f"{where}: dim_q and dim_c must be >= 1")
        if not (math.isfinite(self.s) and self.s > 0.0):
            raise ConfigError(f"{where}: servoing factor s must be finite and > 0, got {self.s}")
        if not (math.isfinite(self.eta) and self.eta >= 0.0):
            raise ConfigError(f"{where}: eta must be finite and >= 0, got {self.eta}")
        if self.max_cycles < 0:
            raise ConfigError(f"{where}: max_cycles must be >= 0, got {self.max_cycles}")
        if self.jacobian is None and self.jacobian_pinv is None:
            raise ConfigError(f"{where}: give jacobian or jacobian_pinv")
        if self.broyden is not None and self.jacobian is None:
            raise ConfigError(f"{where}: the Broyden update needs jacobian (not only its pinv)")
        if self.q_star is not None:
            qs = np.array(self.q_star, dtype=np.float64).reshape(-1)
            if qs.shape != (self.dim_q,) or not np.all(np.isfinite(qs)):
                raise ConfigError(f"{where}: q_star must be a finite ({self.dim_q},) vector")
            qs.flags.writeable = False
            object.__setattr__(self, "q_star", qs)
        if not self.max_condition >= 1.0:
            raise ConfigError(f"{where}: max_condition must be >= 1")
        if self.divergence_ratio is not None and not self.divergence_ratio > 1.0:
            raise ConfigError(f"{where}: divergence_ratio must be > 1")

    def gain(self, error_norm: float) -> float:
        """Servoing factor for the current ``||Q* - Q||``."""
        return self.s if self.adaptive_gain is None else self.adaptive_gain(error_norm)

    def model_jacobian(self, state: FloatArray) -> FloatArray:
        """(m, n) model Jacobian at ``state`` (needs ``jacobian``)."""
        if self.jacobian is None:
            raise ConfigError(f"servo task {self.name!r} has no jacobian, only jacobian_pinv")
        J = np.asarray(self.jacobian(state), dtype=np.float64)
        if J.shape != (self.dim_q, self.dim_c):
            raise ServoError(
                f"servo task {self.name!r}: jacobian returned shape {J.shape}, "
                f"expected ({self.dim_q}, {self.dim_c})"
            )
        return J

    def pinv_at(self, state: FloatArray) -> FloatArray:
        """(n, m) pseudo-inverse Jacobian at ``state``; raises SingularJacobianError."""
        if self.jacobian_pinv is not None:
            Jp = np.asarray(self.jacobian_pinv(state), dtype=np.float64)
            if Jp.shape != (self.dim_c, self.dim_q):
                raise ServoError(
                    f"servo task {self.name!r}: jacobian_pinv returned shape {Jp.shape}, "
                    f"expected ({self.dim_c}, {self.dim_q})"
                )
            if not np.all(np.isfinite(Jp)):
                raise SingularJacobianError(
                    f"servo task {self.name!r}: pseudo-inverse Jacobian is non-finite"
                )
            return Jp
        return pinv(self.model_jacobian(state), max_condition=self.max_condition)

    def control(
        self, state: FloatArray, q: FloatArray, q_star: FloatArray, *, gain: float | None = None
    ) -> FloatArray:
        """f_ct of eq. (2): eq. (10) with this task's J^+ at ``state``; (n,)."""
        e = float(np.linalg.norm(np.asarray(q_star) - np.asarray(q)))
        g = self.gain(e) if gain is None else gain
        return control_law(self.pinv_at(state), q, q_star, g, self.eta)


# --------------------------------------------------------------------------- loop records


@dataclass(frozen=True)
class Measurement:
    """What ``measure(cycle)`` returns (f_ms of eq. 3).

    Attributes:
        q: (m,) current measurement Q(t) (e.g. hand-tip pixels of both cameras, eq. 13).
        q_star: (m,) desired measurement Q*; None uses ``ServoTask.q_star``.
        stamps: named times (e.g. image capture, detection) copied into the cycle record.
        confidence: detector confidence, recorded only.
    """

    q: npt.ArrayLike
    q_star: npt.ArrayLike | None = None
    stamps: Mapping[str, float] = field(default_factory=dict)
    confidence: float | None = None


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


def overshoot_detected(cycles: Sequence[CycleRecord], *, min_error: float = 0.0) -> bool:
    """True if the image error ``Q* - Q`` reversed direction between consecutive cycles.

    That is the controller's oversteering of Table 2: the hand passed the goal, so the
    error vector's dot product with the previous one is negative. Pairs where either error
    norm is <= ``min_error`` are ignored, since near the goal noise flips the sign freely.
    """
    prev: FloatArray | None = None
    for c in cycles:
        e = c.q_star - c.q
        if c.error_norm <= min_error:
            prev = None
            continue
        if prev is not None and e.shape == prev.shape and float(e @ prev) < 0.0:
            return True
        prev = e
    return False


# --------------------------------------------------------------------------- the loop


def _vec(x: npt.ArrayLike) -> FloatArray:
    return np.array(x, dtype=np.float64).reshape(-1)


def _describe(exc: BaseException) -> str:
    return f"{type(exc).__name__}: {exc}"


def _broyden_update(
    cfg: BroydenConfig,
    J: FloatArray,
    cond0: float,
    dS: FloatArray,
    dQ: FloatArray,
) -> tuple[FloatArray, str]:
    step = float(np.linalg.norm(dS))
    if not step > cfg.min_step:
        return J, f"broyden skipped: |dS| = {step:.3g} <= min_step {cfg.min_step:.3g}"
    J_new = J + cfg.alpha * np.outer(dQ - J @ dS, dS) / (step * step)
    cond = condition_number(J_new) if np.all(np.isfinite(J_new)) else float("inf")
    limit = cfg.max_condition_growth * cond0
    if not cond <= limit:
        return J, f"broyden rolled back: cond {cond:.3g} > {limit:.3g}"
    return J_new, f"broyden updated: cond {cond:.3g}"


def run_servo(
    task: ServoTask,
    measure: MeasurementFn,
    actuate: Callable[[FloatArray], npt.ArrayLike] | None,
    initial_state: npt.ArrayLike,
    *,
    on_cycle: Callable[[CycleRecord], None] | None = None,
    stop_when: Callable[[CycleRecord], bool] | None = None,
) -> ServoResult:
    """Run perception-action cycles of ``task`` until it converges or stops (Section 3).

    Each cycle t: ``measure(t)`` gives Q(t), Q*; if ``||Q* - Q|| <= eta`` the task has
    converged; otherwise C(t) = eq. (10) with J^+ at S_v(t), the cycle is recorded (and
    passed to ``on_cycle``), ``stop_when(record)`` may end the run before the motion, and
    ``actuate(C)`` moves the robot and returns S_v(t+1). With ``actuate=None`` the task's
    transition f_ts (eq. 1) is applied instead (pure simulation).

    At most ``task.max_cycles`` controls are applied; the measurement after the last one
    decides between CONVERGED and MAX_CYCLES. Nothing here raises for a failed servo: a
    non-finite Q, a singular Jacobian, an exception from ``measure`` or ``actuate`` end the
    run with ``converged=False`` and a reason naming the cause (see :class:`ServoOutcome`).

    Args:
        task: what to servo.
        measure: f_ms, cycle -> :class:`Measurement`.
        actuate: applies C (n,) and returns the reached S_v, or None for f_ts.
        initial_state: S_v(0).
        on_cycle: called with each :class:`CycleRecord` as soon as it is complete.
        stop_when: the caller's own stop criterion (e.g. per-coordinate world error).

    Returns:
        :class:`ServoResult`.
    """
    state = _vec(initial_state)
    records: list[CycleRecord] = []
    n_act = 0
    last_err = float("nan")
    err0: float | None = None
    J_est: FloatArray | None = None
    cond0 = float("nan")
    prev: tuple[FloatArray, FloatArray] | None = None

    def emit(rec: CycleRecord) -> None:
        records.append(rec)
        if on_cycle is not None:
            on_cycle(rec)

    def finish(status: ServoOutcome, reason: str, exc: Exception | None = None) -> ServoResult:
        return ServoResult(
            task=task.name,
            status=status,
            converged=status is ServoOutcome.CONVERGED,
            reason=f"{task.name}: {reason}",
            final_state=state,
            cycles=tuple(records),
            n_actuations=n_act,
            final_error=last_err,
            jacobian=None if J_est is None else J_est.copy(),
            error=exc,
        )

    for cycle in range(task.max_cycles + 1):
        # --- f_ms
        try:
            meas = measure(cycle)
            q = _vec(meas.q)
            q_star_src = meas.q_star if meas.q_star is not None else task.q_star
            if q_star_src is None:
                raise ServoError("measurement has no Q* and the task defines no q_star")
            q_star = _vec(q_star_src)
            if q.shape != (task.dim_q,) or q_star.shape != (task.dim_q,):
                raise ServoError(
                    f"measurement shapes Q {q.shape}, Q* {q_star.shape}; "
                    f"task expects ({task.dim_q},)"
                )
        except Exception as exc:
            return finish(
                ServoOutcome.MEASUREMENT_FAILED,
                f"measurement failed at cycle {cycle}: {_describe(exc)}",
                exc,
            )
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(q_star))):
            which = "Q" if not np.all(np.isfinite(q)) else "Q*"
            return finish(
                ServoOutcome.NON_FINITE,
                f"non-finite {which} at cycle {cycle}: Q = {q}, Q* = {q_star}",
            )
        err = float(np.linalg.norm(q_star - q))
        last_err = err
        if err0 is None:
            err0 = err

        note = ""
        if task.broyden is not None and J_est is not None and prev is not None:
            if state.shape == prev[0].shape == (task.dim_c,):
                J_est, note = _broyden_update(
                    task.broyden, J_est, cond0, state - prev[0], q - prev[1]
                )
            else:
                note = f"broyden skipped: state shape {state.shape} != ({task.dim_c},)"

        zeros = np.zeros(task.dim_c)
        base = CycleRecord(
            cycle=cycle,
            state=state.copy(),
            q=q,
            q_star=q_star,
            control=zeros,
            error_norm=err,
            gain=float("nan"),
            applied=False,
            stamps=dict(meas.stamps),
            confidence=meas.confidence,
            jacobian_note=note,
        )
        if not err > task.eta:
            emit(base)
            return finish(
                ServoOutcome.CONVERGED,
                f"converged at cycle {cycle}: ||Q*-Q|| = {err:.4g} <= eta = {task.eta:g} "
                f"after {n_act} actuation(s)",
            )

        terminal: tuple[ServoOutcome, str] | None = None
        if cycle == task.max_cycles:
            terminal = (
                ServoOutcome.MAX_CYCLES,
                f"max_cycles = {task.max_cycles} reached without convergence: "
                f"||Q*-Q|| = {err:.4g} > eta = {task.eta:g}",
            )
        elif task.divergence_ratio is not None and err > task.divergence_ratio * err0:
            terminal = (
                ServoOutcome.DIVERGED,
                f"diverging at cycle {cycle}: ||Q*-Q|| = {err:.4g} exceeds "
                f"{task.divergence_ratio:g} x the initial {err0:.4g} (servoing factor "
                f"s = {task.gain(err):g} too large, or a wrong Jacobian)",
            )
        if terminal is not None:
            emit(base)
            if stop_when is not None and stop_when(base):
                return finish(ServoOutcome.STOPPED, f"stop_when held at cycle {cycle}")
            return finish(*terminal)

        # --- f_ct
        try:
            if task.broyden is not None:
                if J_est is None:
                    J_est = task.model_jacobian(state)
                    cond0 = condition_number(J_est)
                J_pinv = pinv(J_est, max_condition=task.max_condition)
            else:
                J_pinv = task.pinv_at(state)
        except SingularJacobianError as exc:
            emit(base)
            return finish(
                ServoOutcome.SINGULAR_JACOBIAN,
                f"singular Jacobian at cycle {cycle} (state {state}): {exc}",
                exc,
            )
        except (VservoError, np.linalg.LinAlgError) as exc:
            emit(base)
            return finish(
                ServoOutcome.JACOBIAN_FAILED,
                f"Jacobian unavailable at cycle {cycle} (state {state}): {_describe(exc)}",
                exc,
            )
        gain = task.gain(err)
        control = control_law(J_pinv, q, q_star, gain, task.eta)
        if not np.all(np.isfinite(control)):
            emit(replace(base, gain=gain))
            return finish(ServoOutcome.NON_FINITE, f"non-finite control C = {control} at {cycle}")

        rec = replace(base, control=control, gain=gain, applied=True)
        if stop_when is not None and stop_when(rec):
            emit(replace(rec, applied=False))
            return finish(ServoOutcome.STOPPED, f"stop_when held at cycle {cycle}")
        emit(rec)

        # --- f_ts / the real motion
        prev = (state, q)
        try:
            new_state = task.transition(state, control) if actuate is None else actuate(control)
            new_vec = _vec(new_state)
        except Exception as exc:
            return finish(
                ServoOutcome.ACTUATION_FAILED,
                f"actuation failed at cycle {cycle} (C = {control}): {_describe(exc)}",
                exc,
            )
        n_act += 1
        if new_vec.shape != state.shape:
            return finish(
                ServoOutcome.ACTUATION_FAILED,
                f"actuation at cycle {cycle} returned a state of shape {new_vec.shape}, "
                f"expected {state.shape}",
            )
        if not np.all(np.isfinite(new_vec)):
            state = new_vec
            return finish(ServoOutcome.NON_FINITE, f"actuate returned a non-finite state {new_vec}")
        state = new_vec

    raise AssertionError("unreachable: the last cycle always finishes")  # pragma: no cover


# --------------------------------------------------------------------------- factories


def _frozen_matrix(M: npt.ArrayLike) -> FloatArray:
    arr = np.array(M, dtype=np.float64)
    if arr.shape != (3, 4) or not np.all(np.isfinite(arr)):
        raise ConfigError(f"projection matrix must be a finite 3x4 array, got {arr.shape}")
    arr.flags.writeable = False
    return arr


def plane_state_to_point(plane_x_m: float, state: npt.ArrayLike) -> FloatArray:
    """(3,) point (X_plane, Y, Z) of the plane servo's state (Y, Z) (2,)."""
    yz = _vec(state)
    if yz.shape != (2,):
        raise ServoError(f"plane servo state must be (Y, Z), got shape {yz.shape}")
    return np.array([plane_x_m, yz[0], yz[1]], dtype=np.float64)


def plane_servo_task(
    M: npt.ArrayLike,
    plane_x_m: float,
    *,
    image_size: tuple[int, int] | None = (640, 480),
    q_star: npt.ArrayLike | None = None,
    s: float = 0.5,
    eta: float = 0.5,
    max_cycles: int = 50,
    name: str = "plane_servo",
    max_condition: float = DEFAULT_MAX_CONDITION,
    adaptive_gain: AdaptiveGain | None = None,
    broyden: BroydenConfig | None = None,
    divergence_ratio: float | None = None,
) -> ServoTask:
    """Section 5: servo the hand tip to the image centre on the plane X = ``plane_x_m``.

    State S_v = (Y, Z) [m]; Q = hand-tip pixel (2,); Q* = ``q_star`` or the centre of
    ``image_size`` (width, height). J = columns Y, Z of eq. (9) at (X_plane, Y, Z): a square
    2x2 matrix, inverted (``J^+ = J^-1``).
    """
    Mx = _frozen_matrix(M)
    x = float(plane_x_m)
    if not math.isfinite(x):
        raise ConfigError(f"plane_x_m must be finite, got {plane_x_m}")
    goal: FloatArray | None
    if q_star is not None:
        goal = _vec(q_star)
    elif image_size is not None:
        goal = image_center(*image_size)
    else:
        goal = None

    def jac(state: FloatArray) -> FloatArray:
        return restrict_columns(jacobian(Mx, plane_state_to_point(x, state)), (1, 2))

    return ServoTask(
        name=name,
        dim_q=2,
        dim_c=2,
        s=s,
        eta=eta,
        max_cycles=max_cycles,
        jacobian=jac,
        q_star=goal,
        max_condition=max_condition,
        adaptive_gain=adaptive_gain,
        broyden=broyden,
        divergence_ratio=divergence_ratio,
    )


def point_task(
    Ms: Sequence[npt.ArrayLike],
    *,
    q_star: npt.ArrayLike | None = None,
    s: float = 0.5,
    eta: float = 0.5,
    max_cycles: int = 50,
    name: str = "point_servo",
    max_condition: float = DEFAULT_MAX_CONDITION,
    adaptive_gain: AdaptiveGain | None = None,
    broyden: BroydenConfig | None = None,
    divergence_ratio: float | None = None,
) -> ServoTask:
    """Point servo seen by k cameras: S_v = P (3,), Q = (p_1, ..., p_k) (2k,), J = eq. (11).

    Its pseudo-inverse is eq. (12); k = 1 gives a 2x3 J, for which J^T J is singular, so at
    least two cameras are needed for a 3D point.
    """
    mats = [_frozen_matrix(M) for M in Ms]
    if not mats:
        raise ConfigError("point_task needs at least one projection matrix")

    def jac(state: FloatArray) -> FloatArray:
        return stacked_jacobian(mats, state)

    return ServoTask(
        name=name,
        dim_q=2 * len(mats),
        dim_c=3,
        s=s,
        eta=eta,
        max_cycles=max_cycles,
        jacobian=jac,
        q_star=None if q_star is None else _vec(q_star),
        max_condition=max_condition,
        adaptive_gain=adaptive_gain,
        broyden=broyden,
        divergence_ratio=divergence_ratio,
    )


def stereo_point_task(
    M1: npt.ArrayLike,
    M2: npt.ArrayLike,
    *,
    q_star: npt.ArrayLike | None = None,
    s: float = 0.5,
    eta: float = 0.5,
    max_cycles: int = 50,
    name: str = "stereo_point",
    max_condition: float = DEFAULT_MAX_CONDITION,
    adaptive_gain: AdaptiveGain | None = None,
    broyden: BroydenConfig | None = None,
    divergence_ratio: float | None = None,
) -> ServoTask:
    """Sections 8/10: servo the hand point P (3,) so Q = (p1, p2) reaches Q* = (p1*, p2*).

    J = eq. (11), the 4x3 stack of both cameras' eq. (9); J^+ = eq. (12). Q* usually comes
    with each measurement (the goal detected in both images, eq. 13).
    """
    return point_task(
        [M1, M2],
        q_star=q_star,
        s=s,
        eta=eta,
        max_cycles=max_cycles,
        name=name,
        max_condition=max_condition,
        adaptive_gain=adaptive_gain,
        broyden=broyden,
        divergence_ratio=divergence_ratio,
    )


def scalar_task(
    name: str,
    *,
    s: float = 0.5,
    eta: float = 0.5,
    max_cycles: int = 50,
    jacobian_value: float = 1.0,
    q_star: float | None = None,
    adaptive_gain: AdaptiveGain | None = None,
    broyden: BroydenConfig | None = None,
    divergence_ratio: float | None = None,
) -> ServoTask:
    """Section 7: a scalar servo (finger thickness -> distance along the axis; finger tilt ->
    rotation about it) with the constant Jacobian J = ``jacobian_value`` (paper: 1).

    The paper notes s sets the step size anyway; ``jacobian_value`` only fixes sign and
    units when the caller's C must move opposite to the measured quantity.
    """
    jv = float(jacobian_value)
    if not (math.isfinite(jv) and jv != 0.0):
        raise ConfigError(f"scalar task {name!r}: jacobian_value must be finite and non-zero")
    J = np.array([[jv]])

    def jac(_state: FloatArray) -> FloatArray:
        return J

    return ServoTask(
        name=name,
        dim_q=1,
        dim_c=1,
        s=s,
        eta=eta,
        max_cycles=max_cycles,
        jacobian=jac,
        q_star=None if q_star is None else np.array([float(q_star)]),
        adaptive_gain=adaptive_gain,
        broyden=broyden,
        divergence_ratio=divergence_ratio,
    )
