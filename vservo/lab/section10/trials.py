"""One trial on a running cell: the bench (nominal head, calibrations, disturbance, the
light spot at the goal), a servo from a start place onto a goal, and its world error
against that goal at every cycle from ground truth."""

from __future__ import annotations

import bisect
import json
import math
import os
import time
from typing import Any

import numpy as np
from rich.console import Console

from protocol.messages import HeadState, TruthState
from vservo.lab.lab import Lab
from vservo.lab.section10.config import GOAL_BASE_M, Disturbance, ServoSpec, Variant
from vservo.lab.section10.stats import evaluate_trial, failure_cause
from vservo.runtime.client import CommandRejected

__all__ = ["Bench", "err_mm", "truth_after"]


def truth_after(lb: Lab, stamp_ns: int, timeout_s: float = 2.0) -> TruthState:
    """The first ground-truth state published at or after ``stamp_ns``."""
    h = lb.truth
    deadline = time.monotonic() + timeout_s
    while True:
        with h.lock:
            i = bisect.bisect_left(h.stamps, stamp_ns)
            if i < len(h.stamps):
                return h.states[i]
        if time.monotonic() > deadline:
            raise TimeoutError(f"no ground truth after {stamp_ns}")
        time.sleep(0.01)


def err_mm(t: TruthState, goal: np.ndarray = GOAL_BASE_M) -> np.ndarray:
    return (np.array(t.p_tip_base_m) - goal) * 1e3


class Bench:
    """A running cell set up for Section 10: nominal head, calibrations, goal, trials."""

    def __init__(self, lb: Lab, run_dir: str, console: Console) -> None:
        self.lb = lb
        self.run_dir = run_dir
        self.console = console
        self.head0: HeadState = lb.client.head_state()
        self.calibrations: dict[int, dict[str, Any]] = {}
        self.spot_base_m: np.ndarray | None = None
        """Where this bench last put the light spot (None: hidden, or not put yet)."""

    def show_goal(self, goal: np.ndarray | None, fresh: bool = False) -> None:
        """Put the light spot at ``goal`` (None: hide it) and wait until the world shows it.
        A goal where this bench already put the spot costs nothing (one trial after another
        onto the same goal) unless ``fresh``: switched off and on again, so the spot-off
        reference the lab takes shows the scene as it is now (the arm at a trial's start);
        hiding always asks the world (the cell may have had a spot)."""
        shown = self.spot_base_m
        if not fresh and goal is not None and shown is not None and np.array_equal(goal, shown):
            return
        self.lb.light_spot(goal)
        self.spot_base_m = None if goal is None else np.array(goal, dtype=float)

    def calibrate(self, samples: int) -> dict[str, Any]:
        """Calibrate (M1, M2 by the DLT; no axes: Section 10 needs only M) at the head now."""
        if samples in self.calibrations:
            return self.calibrations[samples]
        path = os.path.join(self.run_dir, f"calibration_{samples}.json")
        t0 = time.monotonic()
        self.show_goal(None)
        reply = self.lb.client.job(
            "calibrate",
            {"samples": samples, "output": path, "axes": False, "sharp_view": False},
            run_dir=os.path.join(self.run_dir, f"calibrate_{samples}"),
        )
        if not reply.ok:
            raise RuntimeError(f"calibration with {samples} samples failed: {reply.message}")
        info = {
            "path": path,
            "samples": samples,
            "wall_s": round(time.monotonic() - t0, 1),
            **dict(reply.summary),
        }
        self.console.print(
            f"calibrated with {samples} samples in {info['wall_s']} s: reprojection RMS "
            f"{info.get('rms_px_left')} / {info.get('rms_px_right')} px"
        )
        self.calibrations[samples] = info
        return info

    def disturb(self, d: Disturbance) -> HeadState:
        h = self.head0
        reply = self.lb.client.head(
            pan_rad=h.pan_rad + math.radians(d.pan_deg),
            tilt_rad=h.tilt_rad + math.radians(d.tilt_deg),
            vergence_rad=h.vergence_rad,
            focal_length_m=(d.focal_m, d.focal_m),
            focus_distance_m=h.focus_distance_m,
        )
        assert reply.head is not None
        return reply.head

    def restore(self) -> None:
        h = self.head0
        self.lb.client.head(
            pan_rad=h.pan_rad,
            tilt_rad=h.tilt_rad,
            vergence_rad=h.vergence_rad,
            focal_length_m=h.focal_length_m,
            focus_distance_m=h.focus_distance_m,
        )

    def move(self, p: np.ndarray) -> int:
        reply = self.lb.client.move_to(p)
        return int(reply.done_ns)

    def look_and_move(
        self, cal: str, start: np.ndarray, tag: str, goal: np.ndarray = GOAL_BASE_M
    ) -> dict[str, Any]:
        """The ultimate look-and-move baseline from ``start`` onto ``goal`` (the light spot
        is put there, the arm at the start): its error against truth."""
        self.move(start)
        self.show_goal(goal, fresh=True)
        d = os.path.join(self.run_dir, "trials", tag)
        reply = self.lb.client.job("look_and_move", {"calibration": cal}, run_dir=d)
        path = os.path.join(d, "look_and_move.json")
        out: dict[str, Any] = {"ok": reply.ok, "message": reply.message}
        if os.path.exists(path):
            with open(path) as fh:
                rec = json.load(fh)
            out["triangulated_error_mm"] = ((np.array(rec["goal_base_m"]) - goal) * 1e3).tolist()
            if rec.get("ok"):
                t = truth_after(self.lb, int(rec["final_done_ns"]))
                out["error_mm"] = err_mm(t, goal).tolist()
            else:
                out["cause"] = rec.get("reason", reply.message)
        else:
            out["cause"] = reply.message
        return out

    def trial(
        self,
        cal: str,
        spec: ServoSpec,
        variant: Variant,
        start: np.ndarray,
        tag: str,
        goal: np.ndarray = GOAL_BASE_M,
    ) -> dict[str, Any]:
        """One servo from ``start`` onto ``goal`` (the light spot is put there); its world
        error against ``goal`` at every cycle."""
        t0 = time.monotonic()
        try:
            done0 = self.move(start)
        except CommandRejected as exc:
            return _failed_trial(start, f"start place refused: {exc}", t0, goal)
        # The spot switched on with the arm at the start: its spot-off reference shows it.
        self.show_goal(goal, fresh=True)
        d = os.path.join(self.run_dir, "trials", tag)
        reply = self.lb.client.job("servo_spot", spec.job_params(cal, variant), run_dir=d)
        path = os.path.join(d, "servo_spot.json")
        if not os.path.exists(path):
            # The job failed before its first cycle (e.g. the goal not seen at the start).
            return _failed_trial(start, failure_cause(reply.message), t0, goal)
        with open(path) as fh:
            rec = json.load(fh)
        cycles = []
        for c in rec["cycles"]:
            done = int(c["stamps"].get("done_ns", 0)) or done0
            t = truth_after(self.lb, done)
            e = err_mm(t, goal)
            cycles.append(
                {
                    "cycle": c["cycle"],
                    "error_mm": e.tolist(),
                    "reported_vs_true_mm": float(
                        np.linalg.norm(np.array(c["state"]) - np.array(t.p_tip_base_m)) * 1e3
                    ),
                    "error_px": c["error_norm"],
                    "gain": c["gain"],
                    "jacobian_note": c.get("jacobian_note", ""),
                    # The true state after the cycle's motion: enough to render its frame
                    # again in-process (``vservo.lab.replay``).
                    "arm_q_rad": list(t.arm_q_rad),
                    "sim_time_s": t.sim_time_s,
                    "light_scale": t.light_scale,
                }
            )
        return evaluate_trial(start, cycles, rec, reply.ok, reply.message, spec, t0, goal)


def _failed_trial(start: np.ndarray, cause: str, t0: float, goal: np.ndarray) -> dict[str, Any]:
    return {
        "goal_base_m": np.asarray(goal, dtype=float).tolist(),
        "start_base_m": start.tolist(),
        "start_distance_mm": float(np.linalg.norm(start - goal) * 1e3),
        "success": False,
        "cause": cause,
        "cycles": [],
        "stop_cycle": None,
        "stop_error_mm": None,
        "end_cycle": None,
        "end_error_mm": None,
        "overshoot": None,
        "growth": None,
        "wall_s": round(time.monotonic() - t0, 2),
    }
