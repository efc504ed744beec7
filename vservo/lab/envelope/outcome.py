"""What a trial of the envelope came to (success, or a failure classified by its cause),
each controller's figures over the pairs, and issue 10's targets with PASS/FAIL."""

from __future__ import annotations

from collections import Counter
from typing import Any

import numpy as np

__all__ = [
    "FAILURE_CLASSES",
    "MIN_PAIRS",
    "SUCCESS_MM",
    "TARGET_SUCCESS_RATE",
    "classify",
    "envelope_success",
    "failure_text",
    "summarize_run",
    "summarize_variant",
    "targets",
]

SUCCESS_MM = 1.0
"""A trial succeeds when it reached the stop (the world error under this, each coordinate)
and the controller's own end error is also under it (mm)."""
MIN_PAIRS = 100
TARGET_SUCCESS_RATE = 0.99
"""Issue 10: success >= 99 % over >= 100 pairs."""

FAILURE_CLASSES: dict[str, str] = {
    "goal_occluded": "occlusion of the goal (light spot not found)",
    "hand_not_found": "hand not found / at the border",
    "outside_workspace": "moved outside the working space (move refused)",
    "diverged": "diverged",
    "max_cycles": "cycle limit reached",
    "off_target": "ended more than 1 mm off",
    "other": "other",
}
"""Failure class -> its words in the reports, in the order the reports list them."""
BORDER_CLASSES = ("goal_occluded", "hand_not_found")
"""The classes issue 10 allows not one failure of."""


def envelope_success(trial: dict[str, Any]) -> bool:
    """Reached the stop, and the controller's end error <= 1 mm in each coordinate."""
    end = trial.get("end_error_mm")
    return bool(trial["success"] and end is not None and float(np.max(np.abs(end))) <= SUCCESS_MM)


def classify(trial: dict[str, Any]) -> str | None:
    """The trial's failure class (a key of :data:`FAILURE_CLASSES`) from its ``cause``
    text (``section10.stats.failure_cause`` and the controller's reasons); None: success."""
    if envelope_success(trial):
        return None
    if trial["success"]:
        return "off_target"  # reached the stop, then the controller ended > 1 mm off
    m = str(trial.get("cause", "")).lower()
    if m.startswith("start place refused"):
        return "other"  # the arm refused the start itself: not the servo's doing
    if "light spot not found" in m or "goal lost" in m:
        return "goal_occluded"
    if "hand tip not found" in m or "hand lost" in m or "finger" in m:
        return "hand_not_found"
    if "outside" in m or "rejected move" in m or "refused" in m:
        return "outside_workspace"
    if "diverg" in m:
        return "diverged"
    if "max_cycles" in m or "cycle limit" in m:
        return "max_cycles"
    if "world error stayed above" in m:
        return "off_target"
    return "other"


def _stats3(vals: list[list[float]]) -> dict[str, list[float]] | None:
    if not vals:
        return None
    a = np.abs(np.array(vals, dtype=float))
    return {"median": np.median(a, axis=0).tolist(), "max": a.max(axis=0).tolist()}


def _cycles(vals: list[int]) -> dict[str, float] | None:
    return {"median": float(np.median(vals)), "max": int(max(vals))} if vals else None


def summarize_variant(pairs: list[dict[str, Any]], name: str) -> dict[str, Any]:
    """One controller's figures over the pairs run: success, failures by class (each with
    its pair and cause), the final (controller's end) error over the successes, cycles,
    wall time per trial, and the controllers that failed after reaching the stop."""
    trials = [(p["index"], p["variants"][name]) for p in pairs if name in p["variants"]]
    ok = [t for _, t in trials if t["envelope_success"]]
    by_class: Counter[str] = Counter(
        t["failure_class"] for _, t in trials if t["failure_class"] is not None
    )
    reached = [t for _, t in trials if t["success"] and t["end_error_mm"] is not None]
    walls = [t["wall_s"] for _, t in trials]
    return {
        "pairs": len(trials),
        "successes": len(ok),
        "success_rate": len(ok) / len(trials) if trials else 0.0,
        "failures_by_class": {k: by_class[k] for k in FAILURE_CLASSES if by_class[k]},
        "failures": [
            {"pair": i, "class": t["failure_class"], "cause": failure_text(t)}
            for i, t in trials
            if t["failure_class"] is not None
        ],
        "final_error_mm": _stats3([t["end_error_mm"] for t in ok]),
        "stop_cycles": _cycles([t["stop_cycle"] for t in ok]),
        "end_cycles": _cycles([t["end_cycle"] for t in ok]),
        "reached_stop": len(reached),
        "reached_stop_end_over_mm": sum(
            float(np.max(np.abs(t["end_error_mm"]))) > SUCCESS_MM for t in reached
        ),
        "controller_failed_after_stop": sum(
            not (t.get("controller") or {}).get("ok", True) for t in ok
        ),
        "wall_s_per_trial": (
            {"median": float(np.median(walls)), "max": float(max(walls))} if walls else None
        ),
    }


def failure_text(t: dict[str, Any]) -> str:
    """A failed trial's cause; for one that reached the stop and ended > 1 mm off (its
    ``cause`` is empty: Section 10 counts it a success) where it ended."""
    if t.get("cause"):
        return str(t["cause"])
    e = t.get("end_error_mm")
    if e is None:
        return ""
    tri = ", ".join(f"{abs(v):.2f}" for v in e)
    return (
        f"reached the {SUCCESS_MM:g} mm stop at cycle {t['stop_cycle']}, but the controller "
        f"ended at cycle {t['end_cycle']} ({tri}) mm off"
    )


def targets(summary: dict[str, Any], label: str) -> list[dict[str, Any]]:
    """Issue 10's three targets for one controller's summary: each ``target`` (words),
    ``measured`` (words) and ``pass``."""
    n, k = summary["pairs"], summary["successes"]
    rate = summary["success_rate"]
    over = summary["reached_stop_end_over_mm"]
    border = {c: summary["failures_by_class"].get(c, 0) for c in BORDER_CLASSES}
    return [
        {
            "controller": label,
            "target": f"success >= {TARGET_SUCCESS_RATE:.0%} over >= {MIN_PAIRS} pairs",
            "measured": f"{k}/{n} = {rate:.1%}" + ("" if n >= MIN_PAIRS else f" (only {n} pairs)"),
            "pass": n >= MIN_PAIRS and rate >= TARGET_SUCCESS_RATE,
        },
        {
            "controller": label,
            "target": f"final error <= {SUCCESS_MM:g} mm per coordinate in every success",
            "measured": (
                f"{summary['reached_stop'] - over}/{summary['reached_stop']} trials that "
                f"reached the stop ended within {SUCCESS_MM:g} mm"
            ),
            "pass": over == 0 and summary["reached_stop"] > 0,
        },
        {
            "controller": label,
            "target": "no failure from occlusion of the goal or the hand at the border",
            "measured": (
                f"{border['goal_occluded']} goal occlusion(s), "
                f"{border['hand_not_found']} hand not found / border"
            ),
            "pass": sum(border.values()) == 0,
        },
    ]


def summarize_run(res: dict[str, Any]) -> None:
    """Set ``res["summary"]`` (per controller) and ``res["targets"]`` from its pairs."""
    variants = res["config"]["variants"]
    res["summary"] = {v["name"]: summarize_variant(res["pairs"], v["name"]) for v in variants}
    res["targets"] = [t for v in variants for t in targets(res["summary"][v["name"]], v["label"])]
