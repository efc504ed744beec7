"""A trial's figures (the paper's stop, the controller's end, oversteering) and a row's
statistics (median and max per coordinate, cycles, failures and their causes)."""

from __future__ import annotations

import itertools
import time
from typing import Any

import numpy as np

from vservo.lab.section10.config import (
    GOAL_BASE_M,
    OVERSTEER_COUPLING,
    OVERSTEER_NOISE_MM,
    ServoSpec,
)

__all__ = ["evaluate_trial", "failure_cause", "steering", "summarize"]


def failure_cause(message: str) -> str:
    """A short cause of a failed servo, from the controller's reason."""
    m = message.lower()
    if "light spot not found" in m:
        return f"goal lost from view: {message}"
    if "hand tip not found" in m or "confidence" in m:
        return f"hand lost from view: {message}"
    if "rejected" in m or "outside" in m or "refused" in m:
        return f"rejected move: {message}"
    if "max_cycles" in m:
        return f"no convergence within the cycle limit: {message}"
    if "diverg" in m:
        return f"diverged: {message}"
    return message


def steering(
    errors: np.ndarray,
    noise_mm: float = OVERSTEER_NOISE_MM,
    coupling: float = OVERSTEER_COUPLING,
) -> tuple[bool, bool]:
    """(overshoot, growth) of a (k, 3) world-error series, each coordinate separately.

    Between consecutive cycles k, k+1 a coordinate *overshoots* when its error changes sign
    with both magnitudes above the floor (the hand passed the goal along it), and *grows*
    when its error grows by more than the floor. The floor is ``max(noise_mm, coupling x
    ||e_k||)``: near the goal, detection jitter moves the hand by a few tenths of a mm;
    far from it, a straight step in the images is not straight in the world, and a
    coordinate that was nearly right moves by a few per cent of the whole error (the first
    step from 190 mm away moves X by about 10 mm) without any steering past the goal.
    Oversteering is either of them.
    """
    over = grow = False
    for a, b in itertools.pairwise(errors):
        floor = max(noise_mm, coupling * float(np.linalg.norm(a)))
        for ea, eb in zip(a, b, strict=True):
            if ea * eb < 0 and abs(ea) > floor and abs(eb) > floor:
                over = True
            if abs(eb) > abs(ea) + floor:
                grow = True
    return over, grow


def evaluate_trial(
    start: np.ndarray,
    cycles: list[dict[str, Any]],
    rec: dict[str, Any],
    job_ok: bool,
    message: str,
    spec: ServoSpec,
    t0: float,
    goal: np.ndarray = GOAL_BASE_M,
) -> dict[str, Any]:
    """The trial's figures: the paper's stop (first cycle under ``stop_mm``, or the fixed
    cycle count) and the controller's end, and whether it oversteered. ``cycles[k]
    ["error_mm"]`` is the true hand tip minus ``goal`` (this trial's), per coordinate."""
    E = np.array([c["error_mm"] for c in cycles]) if cycles else np.zeros((0, 3))
    stop: int | None = None
    cause = ""
    if spec.fixed_cycles:
        if len(cycles) == spec.fixed_cycles + 1:
            stop = spec.fixed_cycles
        else:
            cause = failure_cause(message or rec.get("reason", ""))
    else:
        assert spec.stop_mm is not None
        under = np.nonzero(np.all(np.abs(E) < spec.stop_mm, axis=1))[0]
        if under.size:
            stop = int(under[0])
        else:
            cause = (
                failure_cause(message or rec.get("reason", ""))
                if not job_ok
                else (
                    f"the controller converged (||Q*-Q|| <= eta) but the world error stayed "
                    f"above {spec.stop_mm:g} mm"
                )
            )
    over, grow = steering(E) if len(E) > 1 else (False, False)
    last = len(cycles) - 1
    return {
        "goal_base_m": np.asarray(goal, dtype=float).tolist(),
        "start_base_m": start.tolist(),
        "start_distance_mm": float(np.linalg.norm(start - goal) * 1e3),
        "success": stop is not None,
        "cause": cause,
        "controller": {"ok": job_ok, "status": rec.get("status"), "reason": rec.get("reason")},
        "stop_cycle": stop,
        "stop_error_mm": None if stop is None else cycles[stop]["error_mm"],
        "end_cycle": last if last >= 0 else None,
        "end_error_mm": cycles[last]["error_mm"] if last >= 0 else None,
        "overshoot": over,
        "growth": grow,
        "max_reported_vs_true_mm": max((c["reported_vs_true_mm"] for c in cycles), default=0.0),
        "cycles": cycles,
        "wall_s": round(time.monotonic() - t0, 2),
    }


def _stats3(vals: list[list[float]]) -> dict[str, Any] | None:
    if not vals:
        return None
    a = np.abs(np.array(vals))
    return {"median": np.median(a, axis=0).tolist(), "max": a.max(axis=0).tolist()}


def summarize(trials: list[dict[str, Any]]) -> dict[str, Any]:
    """Median and max |error| per coordinate, cycles, success rate, causes of failures.

    Failed trials stay in: their last measured error counts in the error figures, and
    they are listed with their cause.
    """
    ok = [t for t in trials if t["success"]]
    stop_err = [
        t["stop_error_mm"] if t["success"] else t["end_error_mm"]
        for t in trials
        if (t["stop_error_mm"] if t["success"] else t["end_error_mm"]) is not None
    ]
    end_err = [t["end_error_mm"] for t in trials if t["end_error_mm"] is not None]
    cyc = [t["stop_cycle"] for t in ok]
    end_cyc = [t["end_cycle"] for t in trials if t["end_cycle"] is not None]
    return {
        "trials": len(trials),
        "successes": len(ok),
        "success_rate": len(ok) / len(trials) if trials else 0.0,
        "failures": [
            {"trial": i, "cause": t["cause"]} for i, t in enumerate(trials) if not t["success"]
        ],
        "cycles": {"median": float(np.median(cyc)), "max": int(max(cyc))} if cyc else None,
        "error_mm": _stats3(stop_err),
        "end_cycles": (
            {"median": float(np.median(end_cyc)), "max": int(max(end_cyc))} if end_cyc else None
        ),
        "end_error_mm": _stats3(end_err),
        "overshoot_trials": sum(bool(t["overshoot"]) for t in trials),
        "growth_trials": sum(bool(t["growth"]) for t in trials),
        "max_reported_vs_true_mm": max(
            (t.get("max_reported_vs_true_mm", 0.0) for t in trials), default=0.0
        ),
        "wall_s": round(sum(t["wall_s"] for t in trials), 1),
    }
