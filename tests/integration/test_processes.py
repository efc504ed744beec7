"""Process-level behaviour: status from liveliness, one dead service leaves the rest up."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time

import pytest

from protocol.keys import SERVICES, service_from_key
from tests.conftest import CellHandle, start_cell

pytestmark = pytest.mark.integration


def test_status_lists_every_service(cell: CellHandle) -> None:
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "vservo",
            "status",
            "--connect",
            cell.launcher.endpoint,
            "--cell",
            cell.launcher.cell,
            "--json",
        ],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert out.returncode == 0, out.stderr
    rows = {r["service"]: r for r in json.loads(out.stdout)}
    for s in SERVICES:
        assert rows[s]["alive"] and rows[s]["pid"] and rows[s]["version"], rows[s]
        assert rows[s]["pid"] == cell.launcher.procs[s].pid


def test_killing_one_service_leaves_the_others_up() -> None:
    h = start_cell("kill", fps=2.0, record=False, restart=False)
    try:
        victim = "features"
        h.launcher.kill(victim)
        deadline = time.time() + 10
        while time.time() < deadline and not h.launcher.events:
            time.sleep(0.1)
        assert [e.name for e in h.launcher.events] == [victim]
        assert h.launcher.events[0].returncode == -9
        assert not h.launcher.events[0].restarted
        time.sleep(1.0)
        alive = {service_from_key(k) for k in h.bus.alive(h.keys.alive_all, 2.0)}
        assert alive == (set(SERVICES) | {"world"}) - {victim}
        # The rest still work: the arm moves, the camera captures.
        reply = h.client.move_by((0.0, 0.01, 0.0))
        assert reply.status == "done"
        assert h.client.capture(reply.done_ns).left.width == 640
        log = os.path.join(h.launcher.run_dir, f"{victim}.log")
        assert os.path.exists(log)
    finally:
        h.close()
    assert all(p.poll() is not None for p in h.launcher.procs.values()), "processes left behind"


def test_the_launcher_restarts_a_dead_service(cell: CellHandle) -> None:
    cell.launcher.kill("head_driver")
    deadline = time.time() + 20
    while time.time() < deadline:
        alive = {service_from_key(k) for k in cell.bus.alive(cell.keys.alive_all, 1.0)}
        if "head_driver" in alive and any(e.name == "head_driver" and e.restarted
                                          for e in cell.launcher.events):
            break
        time.sleep(0.2)
    else:
        raise AssertionError("head_driver was not restarted")
    time.sleep(0.5)
    assert cell.client.head_state().focal_length_m[0] > 0
    # Restarts are expected here; remove the event so other tests see a clean record.
    cell.launcher.events[:] = [e for e in cell.launcher.events if e.name != "head_driver"]
