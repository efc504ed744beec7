"""The cell's processes, described once: what runs, with which flags, environment and restart.

A cell is a Zenoh router, the simulated world (simulation only), the five services and a
recorder. :class:`~vservo.launch.launcher.CellLauncher` builds its process specs from
:data:`GRAPH`; ``docker-compose.yml`` writes the same graph out for containers and
``tests/unit/test_process_graph.py`` checks the two agree.

Each node runs ``python -m <module>`` with, in this order: the bus flags (``--connect``,
``--cell``) for a bus client, the node's own flags (:attr:`Node.args`, templates filled from
:class:`LaunchParams`) and whatever the caller adds (a later flag overrides an earlier one).
"""

from __future__ import annotations

import os
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Literal

from protocol.keys import SERVICES
from vservo.errors import UnknownNameError

__all__ = [
    "ENV",
    "ENV_DEFAULTS",
    "GRAPH",
    "LaunchParams",
    "Node",
    "Restart",
    "node",
    "nodes",
]

Restart = Literal["always", "never"]

ENV_DEFAULTS: Mapping[str, str] = {"MUJOCO_GL": "egl"}
"""Environment every process gets unless the launching shell sets the variable: headless
rendering (the world and the simulated camera and arm drivers render with MuJoCo)."""
ENV: Mapping[str, str] = {"PYTHONUNBUFFERED": "1"}
"""Environment every process gets whatever the shell says: logs reach the file at once."""


@dataclass(frozen=True)
class LaunchParams:
    """What a launch fills into the nodes' flag templates."""

    endpoint: str
    """The router's endpoint, ``tcp/host:port``: the router listens, the others connect."""
    cell: str
    run_dir: str
    """Where the controller's jobs and the recording go."""
    time_scale: float
    """The world's ``--time-scale``."""
    fps: float
    """The image server's ``--fps``."""

    def values(self) -> dict[str, str]:
        return {
            "endpoint": self.endpoint,
            "cell": self.cell,
            "run_dir": self.run_dir,
            "recording": os.path.join(self.run_dir, "recording.rrd"),
            "time_scale": str(self.time_scale),
            "fps": str(self.fps),
        }


@dataclass(frozen=True)
class Node:
    """One process of the cell."""

    name: str
    module: str
    """Run as ``python -m <module>``."""
    args: tuple[str, ...] = ()
    """Its own flags; ``{endpoint}``, ``{cell}``, ``{run_dir}``, ``{recording}``,
    ``{time_scale}`` and ``{fps}`` are filled from :class:`LaunchParams`."""
    env: Mapping[str, str] = field(default_factory=dict)
    """Environment of this process on top of :data:`ENV_DEFAULTS` and :data:`ENV`."""
    restart: Restart = "always"
    """``always``: started again when it exits while the cell is up (the launcher limits
    the rate; compose says ``unless-stopped``); ``never``: its exit is only reported."""
    sim_only: bool = False
    """Part of the simulation only: a cell with real drivers runs without it."""
    bus_client: bool = True
    """Joins the bus as a client: gets ``--connect <endpoint> --cell <cell>``."""
    announces: bool = True
    """Declares the liveliness token ``alive/<name>``: a launch waits for it."""
    optional: bool = False
    """Started only when the launch asks for it (the recorder: ``record=True``)."""
    loads_driver: bool = False
    """Loads a hardware driver (``--driver``, ``--driver-opt``); the simulated one unless
    told otherwise, which is what a real robot changes."""

    def argv(
        self, params: LaunchParams, python: str = sys.executable, extra: Sequence[str] = ()
    ) -> list[str]:
        """The command line of this node for ``params``; ``extra`` flags go last."""
        values = params.values()
        bus = ["--connect", params.endpoint, "--cell", params.cell] if self.bus_client else []
        own = [a.format(**values) for a in self.args]
        return [python, "-m", self.module, *bus, *own, *extra]


_SERVICE_ARGS: Mapping[str, tuple[str, ...]] = {
    "image_server": ("--fps", "{fps}"),
    "controller": ("--runs-dir", "{run_dir}"),
}
_DRIVER_SERVICES = ("image_server", "arm_driver", "head_driver")

GRAPH: tuple[Node, ...] = (
    Node(
        "router",
        "vservo.launch.router",
        args=("--listen", "{endpoint}"),
        bus_client=False,
        announces=False,
    ),
    Node("world", "sim_robot.world", args=("--time-scale", "{time_scale}"), sim_only=True),
    *(
        Node(
            svc,
            f"services.{svc}",
            args=_SERVICE_ARGS.get(svc, ()),
            loads_driver=svc in _DRIVER_SERVICES,
        )
        for svc in SERVICES
    ),
    Node(
        "recorder",
        "vservo.launch.recorder",
        args=("--out", "{recording}"),
        announces=False,
        optional=True,
    ),
)
"""The cell in start order: the router first, the recorder last."""


def node(name: str) -> Node:
    """The node called ``name``; :class:`UnknownNameError` listing the valid names otherwise."""
    for n in GRAPH:
        if n.name == name:
            return n
    raise UnknownNameError("process", name, [n.name for n in GRAPH])


def nodes(*, router: bool = True, record: bool = True, simulated: bool = True) -> list[Node]:
    """The nodes one launch starts: without the router when joining another launch's,
    without the optional ones unless ``record``, without the simulation unless
    ``simulated``."""
    return [
        n
        for n in GRAPH
        if (router or n.name != "router")
        and (record or not n.optional)
        and (simulated or not n.sim_only)
    ]
