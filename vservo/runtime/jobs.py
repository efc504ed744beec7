"""Run a controller job from outside the controller, with progress from its status stream.

The CLI draws a progress bar from the callback, an experiment logs it, a test ignores it:
this module knows nothing of terminals.
"""

from __future__ import annotations

import os
import threading
from collections.abc import Callable, Mapping
from typing import Any

from protocol.bus import Bus
from protocol.messages import JobReply, ServoStatus
from vservo.runtime.client import CellClient

__all__ = ["ProgressFn", "run_job"]

ProgressFn = Callable[[ServoStatus], None]
"""Called with every :class:`ServoStatus` the controller publishes while the job runs."""


def run_job(
    bus: Bus,
    job: str,
    params: Mapping[str, Any],
    run_dir: str,
    on_status: ProgressFn | None = None,
) -> JobReply:
    """Ask the controller to run ``job`` with ``params``, writing into ``run_dir``.

    Blocks until the controller replies; ``on_status`` sees each cycle's status meanwhile.
    Raises :class:`protocol.bus.RemoteError` / ``RequestTimeout`` when the controller
    refuses or does not answer.
    """
    client = CellClient(bus)
    active = threading.Event()
    if on_status is not None:
        callback = on_status

        def forward(st: ServoStatus) -> None:
            # The bus has no unsubscribe: a later job's statuses must not reach this callback.
            if active.is_set():
                callback(st)

        active.set()
        bus.subscribe(bus.keys.servo_status, ServoStatus, forward, depth=256)
    try:
        return client.job(job, dict(params), run_dir=os.path.abspath(run_dir))
    finally:
        active.clear()
