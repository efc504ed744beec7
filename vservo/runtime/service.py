"""What every service process shares: flags, logging, the bus, liveliness and health.

A service subclasses :class:`Service`, declares its streams in :meth:`Service.setup` and
leaves the rest to :func:`main`: SIGINT/SIGTERM end it cleanly (session closed, driver
released), a liveliness token announces it, and its :class:`Health` (with error counters)
is published every second and answered on request.
"""

from __future__ import annotations

import argparse
import logging
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Sequence
from typing import ClassVar

import msgspec

from protocol.bus import Bus
from protocol.keys import CellKeys
from protocol.messages import Health, Ping
from vservo import __version__
from vservo.errors import DriverError, VservoError
from vservo.runtime.env import LOG_LEVELS, Env, EnvError, read_env

log = logging.getLogger("vservo")


def base_parser(name: str, description: str, env: Env | None = None) -> argparse.ArgumentParser:
    """The flags every process on the bus shares; their defaults come from ``env``
    (:func:`~vservo.runtime.env.read_env` unless given). A variable that cannot be used
    ends the process with a message naming it, as a bad flag would."""
    if env is None:
        try:
            env = read_env()
        except EnvError as exc:
            raise SystemExit(f"{name}: error: {exc}") from None
    p = argparse.ArgumentParser(prog=f"python -m services.{name}", description=description)
    p.add_argument(
        "--connect",
        default=None,
        help="router endpoint(s), comma separated (default: $VSERVO_CONNECT or tcp/127.0.0.1:7447)",
    )
    p.add_argument(
        "--cell",
        default=env.cell,
        help="cell name: the key space vservo/<cell>/... (default: $VSERVO_CELL or sim)",
    )
    p.add_argument("--zenoh-config", default=None, help="a Zenoh JSON5 config file applied first")
    p.add_argument("--log-level", default=env.log_level, choices=list(LOG_LEVELS))
    return p


def setup_logging(name: str, level: str) -> None:
    logging.basicConfig(
        level=getattr(logging, level),
        format=f"%(asctime)s.%(msecs)03d {name} %(levelname)s %(name)s: %(message)s",
        datefmt="%H:%M:%S",
        stream=sys.stderr,
        force=True,
    )


class Service:
    """Base of the five services; one instance per process."""

    name: ClassVar[str] = "service"

    def __init__(self, args: argparse.Namespace, env: Env | None = None) -> None:
        """``env``: where ``--connect`` and ``--zenoh-config`` fall back to when not given
        (:func:`~vservo.runtime.env.read_env` unless passed)."""
        self.args = args
        self.env = read_env() if env is None else env
        self.keys = CellKeys(args.cell)
        self.bus = Bus(self.env.bus_config(args.connect, args.zenoh_config), self.keys, self.name)
        self.started = time.monotonic()
        self.status: str = "ok"
        self.message = ""
        self.driver_name = getattr(args, "driver", "")
        self.stopping = threading.Event()

    def stream_state(self, key: str, hz: float, make: Callable[[], msgspec.Struct]) -> None:
        """Publish ``make()`` on ``key`` at ``hz`` (state QoS) on a thread of its own; a
        :class:`DriverError` from ``make`` marks the service degraded with its reason."""
        pub = self.bus.publisher(key, "state")

        def loop() -> None:
            while not self.stopping.wait(1.0 / hz):
                try:
                    msg = make()
                except DriverError as exc:
                    self.status, self.message = "degraded", str(exc)
                    continue
                self.status, self.message = "ok", ""
                pub.put(msg)

        threading.Thread(target=loop, name=f"stream:{key}", daemon=True).start()

    def setup(self) -> None:
        """Declare subscriptions, queryables, publishers; load drivers."""

    def tick(self) -> None:
        """Called about once a second from the main thread (housekeeping)."""

    def teardown(self) -> None:
        """Release drivers (the bus is closed after this)."""

    def health(self) -> Health:
        with self.bus._lock:
            counters = dict(self.bus.counters)
        return Health(
            header=self.bus.header(),
            service=self.name,
            pid=os.getpid(),
            version=__version__,
            status=self.status,  # type: ignore[arg-type]
            uptime_s=time.monotonic() - self.started,
            driver=self.driver_name,
            counters=counters,
            message=self.message,
        )

    def run(self, stop: threading.Event) -> None:
        try:
            self.setup()
            self.bus.serve(self.keys.health(self.name), Ping, lambda _r: self.health())
            health_pub = self.bus.publisher(self.keys.health(self.name), "state")
            self.bus.declare_token(self.keys.alive(self.name))
            log.info(
                "%s up on cell %r (pid %d, connect %s)",
                self.name,
                self.keys.cell,
                os.getpid(),
                ",".join(self.bus.config.connect),
            )
            while not stop.wait(1.0):
                self.tick()
                health_pub.put(self.health())
        finally:
            self.stopping.set()
            try:
                self.teardown()
            finally:
                self.bus.close()
                log.info("%s stopped", self.name)


def main(
    service_cls: Callable[[argparse.Namespace], Service],
    parser: argparse.ArgumentParser,
    argv: Sequence[str] | None = None,
) -> int:
    args = parser.parse_args(argv)
    name = getattr(service_cls, "name", "service")
    setup_logging(name, args.log_level)
    stop = threading.Event()

    def on_signal(signum: int, _frame: object) -> None:
        log.info("signal %d: stopping", signum)
        stop.set()

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    try:
        service = service_cls(args)
        service.run(stop)
    except VservoError as exc:
        log.error("%s", exc)
        return 2
    return 0
