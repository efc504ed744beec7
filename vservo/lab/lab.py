"""A cell for an experiment, seen from the evaluation side: start one (or join a running
one), keep its ground-truth history (``truth/``) and set the experiment-only scene (the
light spot, through ``SimControl``). Experiments drive the cell only through the
controller's jobs, the head driver and this scene control.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Iterator
from contextlib import contextmanager

import numpy as np
from rich.console import Console

from protocol.bus import Bus, BusConfig, RemoteError, RequestTimeout
from protocol.keys import CellKeys
from protocol.messages import SimControl, vec3
from vservo.lab.truth import TruthHistory
from vservo.launch.launcher import CellLauncher
from vservo.runtime.client import CellClient

log = logging.getLogger("vservo.lab")

__all__ = ["Lab", "lab"]


class Lab:
    """A cell for an experiment, with the evaluation side's view of it."""

    def __init__(self, endpoint: str, cell: str, run_dir: str) -> None:
        self.bus = Bus(BusConfig(connect=(endpoint,)), CellKeys(cell), "experiment")
        self.client = CellClient(self.bus)
        self.truth = TruthHistory(self.bus)
        self.truth.latest(15.0)
        self.scene = self.bus.publisher(self.bus.keys.sim_control, "command")
        self.run_dir = run_dir

    def light_spot(self, p_base_m: np.ndarray | None) -> None:
        """Switch the light spot on at ``p_base_m`` (None: off) and wait until the world
        shows it. Switching it on, the experimenter first makes sure it is off and has the
        features service take a spot-off reference from a frame captured after that (the
        scene as it is now, the spot apart), then switches it on; off leaves the reference
        (the next on takes a new one)."""
        if p_base_m is not None:
            self._show(None)
            t0 = time.time_ns()
            try:
                self.client.spot_reference(not_before_ns=t0)
            except (RemoteError, RequestTimeout) as exc:
                # A frame later than its timeout on a loaded host (a wide realistic pair
                # renders in ~1.6 s on 2 cores): one hour-long run must not end on it.
                log.warning("spot-off reference: %s; asking once more", exc)
                self.client.spot_reference(not_before_ns=t0, timeout_s=20.0)
        self._show(p_base_m)

    def _show(self, p_base_m: np.ndarray | None) -> None:
        if p_base_m is None:
            self.scene.put(SimControl(header=self.bus.header(), hide_light_spot=True))
        else:
            self.scene.put(SimControl(header=self.bus.header(), light_spot_base_m=vec3(p_base_m)))
        # Wait until the world shows it, so the next capture sees the new scene.
        deadline = time.monotonic() + 3.0
        while time.monotonic() < deadline:
            t = self.truth.latest()
            shown = t.light_spot_base_m
            if (p_base_m is None and shown is None) or (
                p_base_m is not None
                and shown is not None
                and np.allclose(shown, p_base_m, atol=1e-9)
            ):
                time.sleep(0.05)
                return
            time.sleep(0.02)
        raise TimeoutError("the world did not show the light spot change")

    def close(self) -> None:
        self.bus.close()


@contextmanager
def lab(
    run_dir: str,
    connect: str | None = None,
    cell: str = "sim",
    time_scale: float = 1.0,
    console: Console | None = None,
) -> Iterator[Lab]:
    """A Lab on a running cell (``connect``), or on a cell started for the experiment."""
    if connect:
        lb = Lab(connect, cell, run_dir)
        try:
            yield lb
        finally:
            lb.close()
        return
    launcher = CellLauncher(run_dir, time_scale=time_scale, cell=cell)
    try:
        if console:
            with console.status("starting the cell ..."):
                launcher.start()
        else:
            launcher.start()
        lb = Lab(launcher.endpoint, cell, run_dir)
        try:
            yield lb
        finally:
            lb.close()
    finally:
        launcher.stop()
