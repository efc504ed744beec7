"""Measurement-based control (paper Section 3) as one reusable perception-action loop.

The paper's three functions map onto :func:`run_servo` as follows:

* eq. (1) transition ``S_v(t+1) = f_ts(S_v(t), C(t))`` -- :attr:`ServoTask.transition`
  (default :func:`transition_add <vservo.vs.law.transition_add>`); in a real system the
  caller's ``actuate`` performs the motion and reports the reached state, and ``f_ts`` is
  only used when ``actuate`` is None;
* eq. (2) control ``C(t) = f_ct(S_v(t), Q(t), Q*)`` -- :meth:`ServoTask.control`, which is
  eq. (10) :func:`control_law <vservo.vs.law.control_law>` with the task's pseudo-inverse
  Jacobian at ``S_v(t)``;
* eq. (3) measurement ``Q(t) = f_ms(S_v(t), S_c)`` -- the caller's ``measure(cycle)``, which
  takes and analyses the images and returns a :class:`Measurement`.

Every servo task of the paper is a :class:`ServoTask` run by :func:`run_servo` (the
factories are in :mod:`vservo.vs.tasks`). Beyond the paper, off by default: Broyden's
rank-one Jacobian update (:class:`BroydenConfig`), an error-dependent servo factor
(:mod:`vservo.vs.gains`) and a divergence guard (``ServoTask.divergence_ratio``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace

import numpy as np
import numpy.typing as npt

from vservo.errors import ServoError, SingularJacobianError, VservoError
from vservo.vs.arrays import FloatArray, as_vector
from vservo.vs.broyden import broyden_update
from vservo.vs.law import control_law
from vservo.vs.linalg import condition_number, pinv
from vservo.vs.records import CycleRecord, MeasurementFn, ServoOutcome, ServoResult
from vservo.vs.task import ServoTask

__all__ = ["run_servo"]


def _describe(exc: BaseException) -> str:
    return f"{type(exc).__name__}: {exc}"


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
    state = as_vector(initial_state)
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
            q = as_vector(meas.q)
            q_star_src = meas.q_star if meas.q_star is not None else task.q_star
            if q_star_src is None:
                raise ServoError("measurement has no Q* and the task defines no q_star")
            q_star = as_vector(q_star_src)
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
        predicted = bool(meas.predicted)
        if not predicted:
            last_err = err
        if err0 is None and not predicted:
            err0 = err

        note = ""
        if predicted:
            # Nothing was measured: the secant to the next measurement spans both motions.
            note = "Q predicted" if task.broyden is None else "Q predicted; broyden waits"
        elif task.broyden is not None and J_est is not None and prev is not None:
            if state.shape == prev[0].shape == (task.dim_c,):
                J_est, note = broyden_update(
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
            predicted=predicted,
        )
        if not err > task.eta and not predicted:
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
        elif (
            task.divergence_ratio is not None
            and err0 is not None
            and not predicted
            and err > task.divergence_ratio * err0
        ):
            terminal = (
                ServoOutcome.DIVERGED,
                f"diverging at cycle {cycle}: ||Q*-Q|| = {err:.4g} exceeds "
                f"{task.divergence_ratio:g} x the initial {err0:.4g} (servoing factor "
                f"s = {task.gain(err):g} too large, or a wrong Jacobian)",
            )
        if terminal is not None:
            emit(base)
            if stop_when is not None and not predicted and stop_when(base):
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
        if stop_when is not None and not predicted and stop_when(rec):
            emit(replace(rec, applied=False))
            return finish(ServoOutcome.STOPPED, f"stop_when held at cycle {cycle}")
        emit(rec)

        # --- f_ts / the real motion
        if not predicted:
            prev = (state, q)
        try:
            new_state = task.transition(state, control) if actuate is None else actuate(control)
            new_vec = as_vector(new_state)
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
