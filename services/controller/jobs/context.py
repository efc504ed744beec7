"""What a job is handed: the cell client, its run directory and the status publishers.

A job function takes a :class:`JobContext` and its :data:`Params` and returns the path of
its main artefact and a short summary (``JobReply.summary``). It publishes a
:class:`ServoStatus` per stop or servo cycle (:meth:`JobContext.status`,
:meth:`JobContext.publish_cycle`) so that a recorder or a progress bar can follow it, and
writes its artefacts as JSON into the run directory (:meth:`JobContext.write_json`).
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from protocol.messages import ServoStatus
from services.controller.jobs.params import Params
from vservo.runtime.client import CellClient
from vservo.vs import CycleRecord

__all__ = ["JobContext", "JobFn", "TipSample"]


@dataclass
class TipSample:
    """One stopping place: the arm's reported hand tip and its detections.

    ``left`` and ``right`` are the detections as written to ``samples.json``: ``found``
    (and confident enough), ``x_px``, ``y_px``, ``confidence``, ``reason``.
    """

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

    def side(self, cam: int) -> dict[str, Any]:
        """The detection in camera ``cam`` (0 left, 1 right)."""
        return self.left if cam == 0 else self.right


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
        """A stop (or the end, ``done``) of ``task``: the hand's place and measurements."""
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

    def publish_cycle(self, task: str, rec: CycleRecord, p_tip_base_m: np.ndarray) -> None:
        """One servo cycle of ``task``; ``p_tip_base_m`` (3,) is the hand tip after it."""
        self.publish(
            ServoStatus(
                header=self.header(stage="control"),
                task=task,
                cycle=rec.cycle,
                q=[float(v) for v in rec.q],
                q_star=[float(v) for v in rec.q_star],
                control=[float(v) for v in rec.control],
                state=[float(v) for v in p_tip_base_m],
                error_norm=float(rec.error_norm),
                message=f"|Q*-Q| = {rec.error_norm:.2f} px",
            )
        )

    def write_json(self, name: str, payload: dict[str, Any]) -> str:
        """Write ``payload`` to ``<run_dir>/<name>``; returns the path."""
        os.makedirs(self.run_dir, exist_ok=True)
        path = os.path.join(self.run_dir, name)
        with open(path, "w") as fh:
            json.dump(payload, fh, indent=1)
        return path


JobFn = Callable[[JobContext, Params], tuple[str, Params]]
"""A job: runs on the cell, returns (main artefact's path, summary)."""
