"""Controller jobs: scripted sequences over the cell, registered by name.

``tour`` visits the working space's 8 corners and its centre; ``grid`` an nx x ny x nz
grid of equidistant places (Section 4's stopping places). At each stop the arm's own
hand-tip position (the control unit's report, as in the paper) is paired with the hand
tip detected in both images on a frame captured after the motion was done; these are the
samples of the calibration phase.
"""

from __future__ import annotations

import json
import logging
import os
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from protocol.messages import Features, ServoStatus
from vservo.cell import WORKING_SPACE
from vservo.errors import ServoError, UnknownNameError
from vservo.runtime.client import CellClient

log = logging.getLogger("vservo.controller")

Params = dict[str, float | int | str | bool]


@dataclass
class TipSample:
    """One stopping place: the arm's reported hand tip and its detections."""

    index: int
    p_cmd_base_m: list[float]
    p_tip_base_m: list[float]
    done_ns: int
    capture_ns: int
    frame_seq: int
    left: dict[str, Any]
    right: dict[str, Any]

    @property
    def usable(self) -> bool:
        return bool(self.left["found"] and self.right["found"])


@dataclass
class JobContext:
    client: CellClient
    run_dir: str
    publish: Callable[[ServoStatus], None]
    header: Callable[..., Any]
    min_confidence: float = 0.5
    announce: Callable[[Any], None] = lambda _msg: None
    """Publishes a job's result message (e.g. :class:`Calibrated`) for recorders."""
    calibration_path: str = ""
    """The controller's calibration file (``--calibration``), the default for jobs."""

    def status(
        self,
        task: str,
        cycle: int,
        state: list[float],
        q: list[float],
        message: str = "",
        done: bool = False,
    ) -> None:
        self.publish(
            ServoStatus(
                header=self.header(stage="controller"),
                task=task,
                cycle=cycle,
                state=state,
                q=q,
                done=done,
                message=message,
            )
        )


def _point(f: Features, camera: int, min_conf: float) -> dict[str, Any]:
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
        feats = ctx.client.measure(not_before_ns=reply.done_ns)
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
            left=_point(feats, 0, ctx.min_confidence),
            right=_point(feats, 1, ctx.min_confidence),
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


def _write(ctx: JobContext, name: str, payload: dict[str, Any]) -> str:
    os.makedirs(ctx.run_dir, exist_ok=True)
    path = os.path.join(ctx.run_dir, name)
    with open(path, "w") as fh:
        json.dump(payload, fh, indent=1)
    return path


def _sample_job(ctx: JobContext, places: np.ndarray, task: str) -> tuple[str, Params]:
    t0 = time.monotonic()
    samples = collect_samples(ctx, places, task)
    elapsed = time.monotonic() - t0
    usable = sum(s.usable for s in samples)
    ctx.status(task, len(samples), [], [], message=f"{usable}/{len(samples)} usable", done=True)
    path = _write(
        ctx,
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


def job_tour(ctx: JobContext, params: Params) -> tuple[str, Params]:
    """The 8 corners of the working space, then its centre."""
    places = np.vstack([WORKING_SPACE.corners(), WORKING_SPACE.centre_base_m])
    return _sample_job(ctx, places, "tour")


def job_grid(ctx: JobContext, params: Params) -> tuple[str, Params]:
    """An ``nx x ny x nz`` grid over the working space (defaults 3 x 5 x 3 = 45)."""
    n = []
    for axis, default in (("nx", 3), ("ny", 5), ("nz", 3)):
        v = params.get(axis, default)
        if not isinstance(v, int) or isinstance(v, bool) or not 1 <= v <= 25:
            raise ServoError(f"grid parameter {axis} must be an integer in [1, 25], got {v!r}")
        n.append(v)
    return _sample_job(ctx, WORKING_SPACE.grid(*n), "grid")


JOBS: dict[str, Callable[[JobContext, Params], tuple[str, Params]]] = {
    "tour": job_tour,
    "grid": job_grid,
}


def get_job(name: str) -> Callable[[JobContext, Params], tuple[str, Params]]:
    if name not in JOBS:
        raise UnknownNameError("job", name, list(JOBS))
    return JOBS[name]
