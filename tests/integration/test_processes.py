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


def test_ctrl_c_during_the_demo_leaves_no_process(tmp_path) -> None:
    import signal
    import subprocess
    import sys

    import psutil

    p = subprocess.Popen([sys.executable, "-m", "vservo", "demo", "--no-calibrate",
                          "--runs", str(tmp_path)], stdout=subprocess.PIPE,
                         stderr=subprocess.STDOUT, start_new_session=True, text=True)
    children: list[psutil.Process] = []
    try:
        deadline = time.time() + 60
        assert p.stdout is not None
        for line in p.stdout:
            if "cell up" in line:
                break
            assert time.time() < deadline
        time.sleep(2.0)  # the tour is under way
        children = psutil.Process(p.pid).children(recursive=True)
        assert len(children) >= 7
        os.killpg(p.pid, signal.SIGINT)  # what a terminal's Ctrl-C does
        p.wait(timeout=30)
    finally:
        if p.poll() is None:
            p.kill()
    time.sleep(1.0)
    left = [c for c in children if c.is_running() and c.status() != psutil.STATUS_ZOMBIE]
    assert not left, [c.cmdline() for c in left]
    reports = [os.path.join(d, "report.json") for d, _, f in os.walk(tmp_path) if "report.json" in f]
    assert reports, "the interrupted demo still writes its report"
