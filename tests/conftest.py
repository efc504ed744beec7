"""Shared fixtures: a real cell (router, world, five services) on a random loopback port."""

from __future__ import annotations

import os
import tempfile
from collections.abc import Iterator

import pytest

os.environ.setdefault("MUJOCO_GL", "egl")

from protocol.bus import Bus, BusConfig
from protocol.keys import CellKeys
from vservo.lab.truth import TruthHistory
from vservo.launch.launcher import CellLauncher
from vservo.runtime.client import CellClient


class CellHandle:
    def __init__(self, launcher: CellLauncher) -> None:
        self.launcher = launcher
        self.bus = Bus(BusConfig(connect=(launcher.endpoint,)), CellKeys(launcher.cell), "test")
        self.client = CellClient(self.bus)
        self.truth = TruthHistory(self.bus)
        self.truth.latest(15.0)

    @property
    def keys(self) -> CellKeys:
        return self.bus.keys

    def close(self) -> None:
        self.bus.close()
        self.launcher.stop()


def start_cell(tag: str, **kw: object) -> CellHandle:
    run_dir = tempfile.mkdtemp(prefix=f"vservo-{tag}-")
    launcher = CellLauncher(run_dir, cell=f"t{os.getpid()}{tag}", **kw)  # type: ignore[arg-type]
    try:
        launcher.start(timeout_s=90.0)
    except Exception:
        launcher.stop()
        logs = []
        for name in os.listdir(run_dir):
            if name.endswith(".log"):
                with open(os.path.join(run_dir, name)) as fh:
                    logs.append(f"--- {name}\n{fh.read()[-3000:]}")
        raise RuntimeError("cell did not start:\n" + "\n".join(logs)) from None
    return CellHandle(launcher)


@pytest.fixture(scope="session")
def cell() -> Iterator[CellHandle]:
    """One cell shared by the integration tests that do not break it."""
    h = start_cell("shared", fps=5.0, record=False)
    yield h
    h.close()
