"""Controller service: runs one job at a time on request (``controller/job``).

A job drives the cell through the other services only (arm, head, features), never
through the simulator, and publishes a :class:`ServoStatus` per cycle or stop so that a
recorder or a viewer can follow it. A second job while one runs is refused, and a failed
job stops the arm and answers with the cause.
"""

from __future__ import annotations

import argparse
import logging
import os
import threading

from protocol.bus import Refusal, RemoteError, RequestTimeout
from protocol.messages import JobReply, JobRequest
from services.controller.config import ControllerConfig
from services.controller.jobs import JobContext, get_job
from services.controller.journal import Journal
from vservo import calib
from vservo.errors import CalibrationError, UnknownNameError, VservoError
from vservo.runtime import Service
from vservo.runtime.client import CellClient, CommandRejected
from vservo.runtime.rundir import run_dir_name

log = logging.getLogger("vservo.controller")


class ControllerService(Service):
    name = "controller"

    def __init__(self, args: argparse.Namespace) -> None:
        super().__init__(args)
        self.cfg = ControllerConfig.from_args(args)
        self.busy = threading.Lock()
        self.current = ""

    def setup(self) -> None:
        self.client = CellClient(self.bus)
        self.status_pub = self.bus.publisher(self.keys.servo_status, "state")
        self.calib_pub = self.bus.publisher(self.keys.calibration, "state")
        self._load_calibration()
        self.journal = Journal(os.path.join(self.cfg.runs_dir, ".controller-journal.json"))
        for rec in self.journal.recover():
            log.error("job %s (started %s, run dir %s) was interrupted: the controller stopped"
                      " while it ran; marked interrupted", rec["job"], rec["started"],
                      rec["run_dir"])
            self.bus.count("jobs_interrupted")
        self.bus.serve(self.keys.controller_job, JobRequest, self.on_job, workers=2)

    def on_job(self, req: JobRequest) -> JobReply:
        try:
            spec = get_job(req.job)
        except UnknownNameError as exc:
            raise Refusal(str(exc), "bad_request") from None
        if not self.busy.acquire(blocking=False):
            raise Refusal(f"busy: job {self.current!r} is running", "rejected")
        self.current = req.job
        run_dir = req.run_dir or os.path.join(self.cfg.runs_dir, run_dir_name(req.job))
        ctx = JobContext(
            client=self.client,
            run_dir=run_dir,
            publish=self.status_pub.put,
            header=self.bus.header,
            min_confidence=self.cfg.min_confidence,
            announce=self.calib_pub.put,
            calibration_path=self.cfg.calibration,
        )
        self.journal.start(req.job, dict(req.params), run_dir)
        try:
            log.info("job %s started (run dir %s)", req.job, run_dir)
            path, summary = spec.fn(ctx, req.params)
            self.journal.end("done", "")
            log.info("job %s done: %s", req.job, summary)
            if req.job == "calibrate":
                self._load_calibration()
            return JobReply(
                header=self.bus.header(), job=req.job, ok=True, result_path=path, summary=summary
            )
        except (VservoError, RemoteError, RequestTimeout, CommandRejected) as exc:
            self.bus.count("job_failed")
            log.error("job %s failed: %s", req.job, exc)
            self.journal.end("failed", str(exc))
            self._safe_stop()
            return JobReply(header=self.bus.header(), job=req.job, ok=False, message=str(exc))
        finally:
            self.current = ""
            self.busy.release()

    def _load_calibration(self) -> None:
        """Load the calibration file at start; without one, only calibration jobs can run."""
        try:
            cal = calib.load(self.cfg.calibration)
        except CalibrationError as exc:
            self.message = str(exc)
            log.warning("%s", exc)
            return
        self.message = f"calibration {self.cfg.calibration} ({cal.created}, {cal.samples} samples)"
        log.info("loaded %s", self.message)

    def _safe_stop(self) -> None:
        try:
            self.client.stop()
        except VservoError as exc:
            log.error("could not stop the arm after a failed job: %s", exc)
