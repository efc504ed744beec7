"""A job journal, so that nothing is left half-done without a record.

When a job starts, ``<run_dir>/job.json`` says ``running`` and the controller's journal
(``<runs_dir>/.controller-journal.json``) points to it; when it ends, both say how. A
controller that was killed mid-job finds the entry on its next start and marks the job
``interrupted``, with the time, instead of leaving "running" for ever.
"""

from __future__ import annotations

import json
import os
import tempfile
import time
from typing import Any


def _write(path: str, data: dict[str, Any]) -> None:
    d = os.path.dirname(os.path.abspath(path))
    os.makedirs(d, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=d, prefix=".journal-", suffix=".json")
    with os.fdopen(fd, "w") as fh:
        json.dump(data, fh, indent=1)
    os.replace(tmp, path)


class Journal:
    def __init__(self, path: str) -> None:
        self.path = path
        self.current: dict[str, Any] | None = None

    def _job_file(self, rec: dict[str, Any]) -> str:
        return os.path.join(rec["run_dir"], "job.json")

    def start(self, job: str, params: dict[str, Any], run_dir: str) -> None:
        rec = {"job": job, "params": params, "run_dir": os.path.abspath(run_dir),
               "status": "running", "started": time.strftime("%FT%T%z"), "pid": os.getpid()}
        self.current = rec
        _write(self._job_file(rec), rec)
        _write(self.path, rec)

    def end(self, status: str, message: str) -> None:
        if self.current is None:
            return
        rec = {**self.current, "status": status, "message": message,
               "ended": time.strftime("%FT%T%z")}
        _write(self._job_file(rec), rec)
        _write(self.path, rec)
        self.current = None

    def recover(self) -> list[dict[str, Any]]:
        """Mark a job left ``running`` by a previous controller as interrupted."""
        try:
            with open(self.path) as fh:
                rec = json.load(fh)
        except (OSError, json.JSONDecodeError):
            return []
        if rec.get("status") != "running" or rec.get("pid") == os.getpid():
            return []
        rec.update(status="interrupted", ended=time.strftime("%FT%T%z"),
                   message="the controller stopped while the job ran")
        _write(self._job_file(rec), rec)
        _write(self.path, rec)
        return [rec]
