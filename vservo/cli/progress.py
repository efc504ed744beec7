"""Progress bars for long work, drawn from the runtime's callbacks (the only ``rich`` user
besides the tables)."""

from __future__ import annotations

from typing import Any

from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

from protocol.bus import Bus
from protocol.messages import JobReply, ServoStatus
from vservo.cli.common import console
from vservo.runtime import jobs


def run_job(
    bus: Bus, job: str, params: dict[str, Any], run_dir: str, total: int | None
) -> JobReply:
    """Run a controller job with a progress bar fed by its ServoStatus messages."""
    with Progress(
        TextColumn("[bold]{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("{task.fields[msg]}"),
        TimeElapsedColumn(),
        console=console,
    ) as prog:
        task = prog.add_task(job, total=total, msg="")

        def on_status(st: ServoStatus) -> None:
            prog.update(task, completed=st.cycle + (0 if st.done else 1), msg=st.message)

        return jobs.run_job(bus, job, params, run_dir, on_status)
