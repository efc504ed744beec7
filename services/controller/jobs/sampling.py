"""Calibration samples (Section 4): the hand stops on places, the tip is measured at each.

At each stop the arm's own hand-tip position (the control unit's report, as in the paper)
is paired with the hand tip detected in both images on a frame captured after the motion
was done. A place where the tip is not found (or not confidently) is kept, marked not
usable, with the detector's reason.
"""

from __future__ import annotations

import logging
import time
from dataclasses import asdict
from typing import Any

import numpy as np

from protocol.messages import Features
from services.controller.jobs.context import JobContext, TipSample
from services.controller.jobs.params import Params
from services.controller.stepper import measure_patiently
from vservo.errors import ServoError

__all__ = ["collect_samples", "run_sample_job", "tip_detection"]

log = logging.getLogger("vservo.controller")


def tip_detection(f: Features, camera: int, min_conf: float) -> dict[str, Any]:
    """The hand tip in one camera as a sample records it (found only if confident)."""
    p = f.get("hand_tip", camera)
    if p is None:
        return {
            "found": False,
            "x_px": 0.0,
            "y_px": 0.0,
            "confidence": 0.0,
            "reason": "no hand-tip result",
        }
    found = p.found and p.confidence >= min_conf
    reason = p.reason
    if p.found and p.confidence < min_conf:
        reason = f"confidence {p.confidence:.2f} below {min_conf:.2f}"
    return {
        "found": found,
        "x_px": p.x_px,
        "y_px": p.y_px,
        "confidence": p.confidence,
        "reason": reason,
    }


def collect_samples(ctx: JobContext, places: np.ndarray, task: str) -> list[TipSample]:
    """Visit ``places`` (N, 3) and measure the hand tip at each stop."""
    samples: list[TipSample] = []
    for i, p in enumerate(places):
        reply = ctx.client.move_to(p)
        if reply.arm is None or reply.done_ns == 0:
            raise ServoError(f"place {i}: the arm gave no settled state")
        feats, _ = measure_patiently(ctx.client, task, reply.done_ns)
        if feats.capture_ns < reply.done_ns:
            # The features service promises this; a violation would corrupt calibration.
            raise ServoError(
                f"place {i}: frame captured {feats.capture_ns} before the motion"
                f" was done {reply.done_ns}"
            )
        s = TipSample(
            index=i,
            p_cmd_base_m=[float(v) for v in p],
            p_tip_base_m=list(reply.arm.p_tip_base_m),
            done_ns=reply.done_ns,
            capture_ns=feats.capture_ns,
            frame_seq=feats.frame_seq,
            left=tip_detection(feats, 0, ctx.min_confidence),
            right=tip_detection(feats, 1, ctx.min_confidence),
        )
        samples.append(s)
        q = [s.left["x_px"], s.left["y_px"], s.right["x_px"], s.right["y_px"]]
        ctx.status(
            task,
            i,
            s.p_tip_base_m,
            q,
            message=f"place {i + 1}/{len(places)}" + ("" if s.usable else " (hand tip not found)"),
        )
        log.info(
            "%s place %d/%d at %s: left %s right %s",
            task,
            i + 1,
            len(places),
            np.round(s.p_tip_base_m, 4).tolist(),
            "found" if s.left["found"] else s.left["reason"],
            "found" if s.right["found"] else s.right["reason"],
        )
    return samples


def run_sample_job(ctx: JobContext, places: np.ndarray, task: str) -> tuple[str, Params]:
    """Collect samples at ``places`` (N, 3) and write them to ``samples.json``."""
    t0 = time.monotonic()
    samples = collect_samples(ctx, places, task)
    elapsed = time.monotonic() - t0
    usable = sum(s.usable for s in samples)
    ctx.status(task, len(samples), [], [], message=f"{usable}/{len(samples)} usable", done=True)
    path = ctx.write_json(
        "samples.json",
        {
            "task": task,
            "n": len(samples),
            "usable": usable,
            "elapsed_s": elapsed,
            "samples": [asdict(s) for s in samples],
        },
    )
    return path, {"samples": len(samples), "usable": usable, "elapsed_s": round(elapsed, 2)}
