"""Bring a whole cell up on one machine: router, simulated world, the five services, recorder.

Each is its own OS process, started with the command the process graph
(:mod:`vservo.launch.graph`, also written out by docker-compose.yml) gives it, its output
in ``<run_dir>/<name>.log``. Children get SIGTERM if the launcher dies, even by SIGKILL
(``PR_SET_PDEATHSIG``), so an interrupted run leaves nothing behind.
A child that exits is reported (``events``) and the others keep running.
"""

from __future__ import annotations

import contextlib
import ctypes
import logging
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field

from protocol.bus import Bus, BusConfig
from protocol.keys import CellKeys, service_from_key
from sim_robot.scene.realism import default_realism, realism_elements
from vservo.launch import graph
from vservo.runtime.env import ENV_REALISM, child_environ

log = logging.getLogger("vservo.launch.launcher")

PR_SET_PDEATHSIG = 1


def die_with_parent() -> None:
    # Runs in the child between fork and exec: ask the kernel for SIGTERM on parent death.
    with contextlib.suppress(OSError, AttributeError):
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGTERM)


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def wait_port(host: str, port: int, timeout_s: float) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        with socket.socket() as s:
            s.settimeout(0.2)
            if s.connect_ex((host, port)) == 0:
                return
        time.sleep(0.05)
    raise TimeoutError(f"nothing listens on {host}:{port} after {timeout_s:.0f} s")


@dataclass
class ProcSpec:
    name: str
    argv: list[str]
    env: dict[str, str] = field(default_factory=dict)
    restart: graph.Restart = "always"
    announces: bool = True
    """Declares a liveliness token: :meth:`CellLauncher.start` waits for it."""


@dataclass
class ExitEvent:
    name: str
    returncode: int
    when: float
    restarted: bool = False
    """Whether the launcher started the process again (or will, after a hold-down:
    :meth:`CellLauncher.kill`)."""


class CellLauncher:
    """Starts and watches the processes of one cell."""

    def __init__(
        self,
        run_dir: str,
        *,
        port: int | None = None,
        cell: str = "sim",
        time_scale: float = 1.0,
        fps: float = 10.0,
        record: bool = True,
        host: str = "127.0.0.1",
        extra_env: dict[str, str] | None = None,
        service_args: dict[str, list[str]] | None = None,
        router: bool = True,
        restart: bool = True,
    ) -> None:
        """``restart``: start a process again when it exits unexpectedly (at most 5 times a
        minute each); its exit is reported in ``events`` either way."""
        self.run_dir = run_dir
        # router=False: join the router another launcher runs at host:port (several cells
        # on one router, each in its own key space).
        self.router = router
        self.port = port or free_port()
        self.host = host
        self.cell = cell
        self.time_scale = time_scale
        self.fps = fps
        self.record = record
        self.extra_env = extra_env or {}
        self.service_args = service_args or {}
        self.procs: dict[str, subprocess.Popen[bytes]] = {}
        self.specs: dict[str, ProcSpec] = {}
        self.events: list[ExitEvent] = []
        self.on_exit: Callable[[ExitEvent], None] | None = None
        self.restart = restart
        self.restarts: dict[str, list[float]] = {}
        self._hold_until: dict[str, float] = {}
        """Monotonic time before which a killed process is not restarted (``kill``)."""
        self._spawn_lock = threading.Lock()
        self._stopping = threading.Event()
        self._monitor: threading.Thread | None = None
        os.makedirs(run_dir, exist_ok=True)

    @property
    def endpoint(self) -> str:
        return f"tcp/{self.host}:{self.port}"

    def specs_list(self) -> list[ProcSpec]:
        """The processes of this launch, in start order, from :data:`graph.GRAPH`;
        ``service_args`` of a process go after the graph's flags."""
        params = graph.LaunchParams(
            endpoint=self.endpoint,
            cell=self.cell,
            run_dir=self.run_dir,
            time_scale=self.time_scale,
            fps=self.fps,
        )
        return [
            ProcSpec(
                n.name,
                n.argv(params, sys.executable,
                       [*self._sim_args(n.name), *self.service_args.get(n.name, ())]),
                env=dict(n.env),
                restart=n.restart,
                announces=n.announces,
            )
            for n in graph.nodes(router=self.router, record=self.record)
        ]

    def _sim_args(self, name: str) -> list[str]:
        """Flags that make a service match the simulated cell it runs in: knife-edge fingers
        (the ``fingers`` realism element off) have no end face to correct for."""
        if name != "features":
            return []
        spec = self.extra_env.get(ENV_REALISM) or default_realism()
        return [] if "fingers" in realism_elements(spec) else ["--finger-end-face-mm", "0"]

    def _spawn(self, spec: ProcSpec) -> None:
        env = child_environ(graph.ENV_DEFAULTS, {**graph.ENV, **self.extra_env, **spec.env})
        logf = open(os.path.join(self.run_dir, f"{spec.name}.log"), "ab")  # noqa: SIM115
        self.procs[spec.name] = subprocess.Popen(
            spec.argv,
            stdout=logf,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
            env=env,
            preexec_fn=die_with_parent,
        )
        logf.close()
        self.specs[spec.name] = spec

    def start(self, timeout_s: float = 60.0) -> None:
        """Start everything and wait until the world and all five services are alive."""
        specs = self.specs_list()
        for spec in specs:
            if spec.name == "router":
                self._spawn(spec)
        wait_port(self.host, self.port, 10.0)
        for spec in specs:
            if spec.name != "router":
                self._spawn(spec)
        self._monitor = threading.Thread(target=self._watch, name="launcher-watch", daemon=True)
        self._monitor.start()
        self.wait_alive([s.name for s in specs if s.announces], timeout_s)

    def wait_alive(self, names: list[str], timeout_s: float) -> None:
        keys = CellKeys(self.cell)
        with Bus(BusConfig(connect=(self.endpoint,)), keys, "launcher") as bus:
            deadline = time.monotonic() + timeout_s
            missing = set(names)
            while missing and time.monotonic() < deadline:
                dead = [n for n in missing if n in self.procs and self.procs[n].poll() is not None]
                if dead:
                    raise RuntimeError(
                        f"{', '.join(dead)} exited during start-up; see "
                        + ", ".join(os.path.join(self.run_dir, f"{n}.log") for n in dead)
                    )
                alive = {service_from_key(k) for k in bus.alive(keys.alive_all, 1.0)}
                missing -= alive
                if missing:
                    time.sleep(0.2)
            if missing:
                raise TimeoutError(
                    f"not alive after {timeout_s:.0f} s: {', '.join(sorted(missing))}; see their"
                    f" logs in {self.run_dir}"
                )

    MAX_RESTARTS_PER_MIN = 5

    def _watch(self) -> None:
        seen: dict[str, int] = {}  # pid of the process an exit was already handled for
        due: dict[str, float] = {}  # held-down restarts: monotonic time each one is due
        while not self._stopping.wait(0.1):
            for name, t_due in list(due.items()):
                if time.monotonic() >= t_due:
                    del due[name]
                    with self._spawn_lock:
                        if self._stopping.is_set():
                            return
                        self._spawn(self.specs[name])
            for name, proc in list(self.procs.items()):
                rc = proc.poll()
                if rc is None or seen.get(name) == proc.pid or self._stopping.is_set():
                    continue
                seen[name] = proc.pid
                recent = [t for t in self.restarts.get(name, []) if time.time() - t < 60.0]
                again = (
                    self.restart
                    and self.specs[name].restart == "always"
                    and len(recent) < self.MAX_RESTARTS_PER_MIN
                )
                ev = ExitEvent(name, rc, time.time(), restarted=again)
                self.events.append(ev)
                log.error("%s exited with code %d; %s (its log: %s)", name, rc,
                          "restarting it" if again else "the other processes keep running",
                          os.path.join(self.run_dir, f"{name}.log"))
                hold = self._hold_until.pop(name, 0.0)
                if again and hold > time.monotonic():
                    self.restarts[name] = [*recent, time.time()]
                    due[name] = hold
                elif again:
                    with self._spawn_lock:  # never start anything once stop() has begun
                        if self._stopping.is_set():
                            return
                        self.restarts[name] = [*recent, time.time()]
                        self._spawn(self.specs[name])
                if self.on_exit:
                    self.on_exit(ev)

    def kill(self, name: str, sig: int = signal.SIGKILL, hold_down_s: float = 0.0) -> None:
        """Send ``sig`` to process ``name``. ``hold_down_s`` > 0: when it exits, restart it
        (if it would be) only that long after this call, so that the outage is real (the
        fault tests issue commands while it lasts; an immediate restart can beat them)."""
        if hold_down_s > 0:
            self._hold_until[name] = time.monotonic() + hold_down_s
        self.procs[name].send_signal(sig)

    def alive_names(self) -> list[str]:
        return [n for n, p in self.procs.items() if p.poll() is None]

    def stop(self, timeout_s: float = 8.0) -> None:
        """SIGTERM everything (router last), then SIGKILL what is left."""
        with self._spawn_lock:
            self._stopping.set()
        order = [n for n in reversed(list(self.procs)) if n != "router"] + (
            ["router"] if "router" in self.procs else []
        )
        # The recorder first, so it closes its file while the others still publish.
        if "recorder" in order:
            order.remove("recorder")
            order.insert(0, "recorder")
            self._terminate("recorder", timeout_s)
            order.pop(0)
        for name in order:
            p = self.procs[name]
            if p.poll() is None:
                p.send_signal(signal.SIGTERM)
        deadline = time.monotonic() + timeout_s
        for name in order:
            p = self.procs[name]
            try:
                p.wait(timeout=max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                log.warning("%s did not stop in time: killing it", name)
                p.kill()
                try:
                    p.wait(timeout=10.0)  # SIGKILL cannot be refused; a loaded host is slow
                except subprocess.TimeoutExpired:
                    log.error("%s (pid %d) survived SIGKILL for 10 s", name, p.pid)

    def _terminate(self, name: str, timeout_s: float) -> None:
        p = self.procs[name]
        if p.poll() is None:
            p.send_signal(signal.SIGTERM)
            try:
                p.wait(timeout=timeout_s)
            except subprocess.TimeoutExpired:
                p.kill()
                with contextlib.suppress(subprocess.TimeoutExpired):
                    p.wait(timeout=10.0)

    def __enter__(self) -> CellLauncher:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()
