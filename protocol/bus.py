"""Typed Zenoh transport: services publish, subscribe and call with messages, never bytes.

Quality of service is decided here, per kind of stream, so that every service gets it
right the same way:

* ``frame``: congestion control DROP (a slow consumer never slows the camera), receivers
  keep only the newest sample (a ring channel of 1), so nobody works on an old frame.
* ``state``: DROP, data priority; receivers may keep the newest only.
* ``command``: reliable, BLOCK, real-time priority, express (no batching delay).

Handlers run on our own threads, fed by Zenoh channels: a slow handler never blocks
Zenoh's network threads, and nothing busy-waits (that starves Zenoh's callbacks). Threads
end when the session closes, which is the only way we tear down (undeclaring while a
thread is blocked in ``recv`` is refused by zenoh-python).
"""

from __future__ import annotations

import itertools
import json
import logging
import os
import threading
import time
from collections import Counter
from collections.abc import Callable, Iterable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import Any, Literal, TypeVar

import msgspec
import zenoh

from protocol.codec import decode, encode
from protocol.errors import ProtocolError, VservoError
from protocol.keys import CellKeys
from protocol.messages import ErrorReply, Header, Stamp

log = logging.getLogger(__name__)

T = TypeVar("T", bound=msgspec.Struct)
R = TypeVar("R", bound=msgspec.Struct)

StreamKind = Literal["frame", "state", "command"]

DEFAULT_PORT = 7447
DEFAULT_CONNECT = (f"tcp/127.0.0.1:{DEFAULT_PORT}",)
"""The router a client joins when it is told none: the launcher's, on loopback."""


def parse_endpoints(text: str) -> tuple[str, ...]:
    """``"tcp/a:7447, tcp/b:7447"`` -> ``("tcp/a:7447", "tcp/b:7447")``; blanks are dropped."""
    return tuple(e.strip() for e in text.split(",") if e.strip())


class RemoteError(VservoError):
    """A peer answered a request with an error reply."""

    def __init__(self, key: str, reply: ErrorReply | None, raw: str = "") -> None:
        self.key = key
        self.reply = reply
        self.code = reply.code if reply else "internal"
        text = reply.message if reply else raw
        super().__init__(f"{key}: {self.code}: {text}")


class RequestTimeout(VservoError, TimeoutError):
    """Nobody answered a request in time (peer dead, not started, or too slow)."""


class Refusal(VservoError):
    """Raised by a request handler to answer with an error reply instead of a result."""

    def __init__(self, message: str, code: str = "rejected") -> None:
        self.code = code
        super().__init__(message)


@dataclass(frozen=True)
class BusConfig:
    """How a process joins the bus.

    ``connect`` endpoints (``tcp/127.0.0.1:7447``); ``zenoh_config`` names a Zenoh JSON5
    config file whose settings are applied first. protocol reads no environment: the
    runtime (``vservo.runtime.env``) decides between a process's flags, ``VSERVO_CONNECT``
    and ``VSERVO_ZENOH_CONFIG`` and passes the values in.
    """

    connect: tuple[str, ...] = DEFAULT_CONNECT
    mode: Literal["client", "peer", "router"] = "client"
    listen: tuple[str, ...] = ()
    zenoh_config: str | None = None

    @classmethod
    def client(
        cls, connect: str | Iterable[str] | None = None, zenoh_config: str | None = None
    ) -> BusConfig:
        """A client of the router(s) at ``connect``: comma-separated text or a sequence of
        endpoints; None for :data:`DEFAULT_CONNECT`."""
        if isinstance(connect, str):
            eps = parse_endpoints(connect)
        elif connect is None:
            eps = DEFAULT_CONNECT
        else:
            eps = tuple(connect)
        return cls(connect=eps, zenoh_config=zenoh_config or None)

    def to_zenoh(self) -> zenoh.Config:
        if self.zenoh_config:
            if not os.path.exists(self.zenoh_config):
                raise VservoError(
                    f"Zenoh config file {self.zenoh_config!r} not found; pass an existing"
                    " file or unset VSERVO_ZENOH_CONFIG"
                )
            conf = zenoh.Config.from_file(self.zenoh_config)
        else:
            conf = zenoh.Config()
        conf.insert_json5("mode", json.dumps(self.mode))
        # Discovery is explicit: multicast does not cross Docker bridges or namespaces and
        # would let two test runs on one machine find each other.
        conf.insert_json5("scouting/multicast/enabled", "false")
        conf.insert_json5("scouting/gossip/enabled", "false")
        if self.connect and self.mode != "router":
            conf.insert_json5("connect/endpoints", json.dumps(list(self.connect)))
            # Keep retrying forever and quickly, so a restarted router is found within ~1 s.
            conf.insert_json5("connect/timeout_ms", "-1")
            conf.insert_json5("connect/exit_on_failure", "false")
            conf.insert_json5(
                "connect/retry",
                "{period_init_ms: 100, period_max_ms: 1000, period_increase_factor: 1.5}",
            )
        if self.listen:
            conf.insert_json5("listen/endpoints", json.dumps(list(self.listen)))
        return conf


def now_ns() -> int:
    return time.time_ns()


class Bus:
    """One process's typed view of the bus for one cell."""

    def __init__(self, config: BusConfig, keys: CellKeys, sender: str) -> None:
        self.config = config
        self.keys = keys
        self.sender = sender
        self.counters: Counter[str] = Counter()
        self._seq = itertools.count()
        self._lock = threading.Lock()
        self._threads: list[threading.Thread] = []
        self._pools: list[ThreadPoolExecutor] = []
        self._closed = threading.Event()
        self.session = zenoh.open(config.to_zenoh())
        self._keep: list[object] = []  # declared entities must stay referenced

    # ------------------------------------------------------------ headers

    def header(
        self,
        stamp_ns: int | None = None,
        trace: list[Stamp] | None = None,
        stage: str | None = None,
    ) -> Header:
        """A fresh header; ``stage`` appends this process's own stamp to ``trace``."""
        t = now_ns()
        tr = list(trace or [])
        if stage:
            tr.append(Stamp(stage=stage, stamp_ns=t))
        return Header(
            sender=self.sender,
            seq=next(self._seq),
            stamp_ns=t if stamp_ns is None else stamp_ns,
            trace=tr,
        )

    def count(self, what: str, n: int = 1) -> None:
        with self._lock:
            self.counters[what] += n

    # ------------------------------------------------------------ publish

    def publisher(self, key: str, kind: StreamKind) -> TypedPublisher:
        if kind == "command":
            pub = self.session.declare_publisher(
                key,
                congestion_control=zenoh.CongestionControl.BLOCK,
                priority=zenoh.Priority.REAL_TIME,
                express=True,
                reliability=zenoh.Reliability.RELIABLE,
            )
        elif kind == "frame":
            pub = self.session.declare_publisher(
                key,
                congestion_control=zenoh.CongestionControl.DROP,
                priority=zenoh.Priority.DATA_HIGH,
            )
        else:
            pub = self.session.declare_publisher(
                key,
                congestion_control=zenoh.CongestionControl.DROP,
                priority=zenoh.Priority.DATA_HIGH,
                express=True,
            )
        self._keep.append(pub)
        return TypedPublisher(self, key, pub)

    # ------------------------------------------------------------ subscribe

    def subscribe(
        self,
        key: str,
        cls: type[T],
        on_msg: Callable[[T], None],
        *,
        latest_only: bool = False,
        depth: int = 64,
    ) -> None:
        """Call ``on_msg`` on a thread of ours for each valid message on ``key``.

        Malformed payloads are logged, counted (``rx_bad:<key>``) and dropped; an exception
        in ``on_msg`` is logged and counted (``handler_error:<key>``) and the loop goes on.
        """
        handler: Any = (
            zenoh.handlers.RingChannel(1) if latest_only else zenoh.handlers.FifoChannel(depth)
        )
        sub = self.session.declare_subscriber(key, handler)

        def handle(sample: zenoh.Sample) -> None:
            try:
                msg = decode(sample.payload.to_bytes(), cls)
            except ProtocolError as exc:
                self.count(f"rx_bad:{key}")
                log.warning("refused payload on %s (%s): %s", sample.key_expr, exc.field, exc)
                return
            self.count(f"rx:{key}")
            on_msg(msg)

        self._drain(sub, key, handle)

    def _drain(self, sub: Any, key: str, handle: Callable[[zenoh.Sample], None]) -> None:
        """Feed every sample of ``sub`` to ``handle`` on a thread of ours, until the session
        closes; an exception in ``handle`` is logged and counted, and the loop goes on."""
        self._keep.append(sub)

        def loop() -> None:
            while True:
                try:
                    sample = sub.recv()
                except zenoh.ZError:
                    return  # session closed
                try:
                    handle(sample)
                except Exception:
                    self.count(f"handler_error:{key}")
                    log.exception("handler for %s failed", key)

        self._spawn(loop, f"sub:{key}")

    # ------------------------------------------------------------ serve

    def serve(
        self, key: str, cls: type[T], handler: Callable[[T], msgspec.Struct], *, workers: int = 1
    ) -> None:
        """Answer requests on ``key``: decode as ``cls``, reply with ``handler``'s result.

        A malformed request gets a ``bad_request`` error reply, a :class:`Refusal` its own
        code, any other exception ``internal``; every refusal is logged and counted, and
        the queryable keeps serving. ``workers`` > 1 lets slow requests overlap.
        """
        q = self.session.declare_queryable(key, zenoh.handlers.FifoChannel(64))
        self._keep.append(q)
        pool = (
            ThreadPoolExecutor(max_workers=workers, thread_name_prefix=f"q:{key}")
            if workers > 1
            else None
        )
        if pool:
            self._pools.append(pool)

        def answer(query: zenoh.Query) -> None:
            try:
                payload = query.payload.to_bytes() if query.payload is not None else b""
                try:
                    req = decode(payload, cls)
                except ProtocolError as exc:
                    self.count(f"rq_bad:{key}")
                    log.warning("refused request on %s (%s): %s", query.key_expr, exc.field, exc)
                    self._reply_err(query, "bad_request", str(exc))
                    return
                self.count(f"rq:{key}")
                try:
                    result = handler(req)
                except Refusal as exc:
                    self.count(f"rq_refused:{key}")
                    log.warning("refused request on %s: %s", key, exc)
                    self._reply_err(query, exc.code, str(exc))
                    return
                except Exception as exc:
                    self.count(f"handler_error:{key}")
                    log.exception("request handler for %s failed", key)
                    self._reply_err(query, "internal", f"{type(exc).__name__}: {exc}")
                    return
                # Reply on our own key, not the (maybe wildcard) query's: replies from
                # several queryables to one wildcard query must stay distinct.
                query.reply(key, encode(result))
            except zenoh.ZError as exc:  # the asker went away, or we are closing
                log.debug("could not reply on %s: %s", key, exc)
            finally:
                query.drop()

        def loop() -> None:
            while True:
                try:
                    query = q.recv()
                except zenoh.ZError:
                    return
                if pool:
                    pool.submit(answer, query)
                else:
                    answer(query)

        self._spawn(loop, f"serve:{key}")

    def _reply_err(self, query: zenoh.Query, code: str, message: str) -> None:
        err = ErrorReply(header=self.header(), code=code, message=message[:4000])  # type: ignore[arg-type]
        query.reply_err(encode(err))

    # ------------------------------------------------------------ request

    def request(
        self,
        key: str,
        msg: msgspec.Struct,
        reply_cls: type[R],
        *,
        timeout_s: float = 5.0,
        kind: StreamKind = "command",
    ) -> R:
        """Send one request and return the first valid reply.

        Raises :class:`RemoteError` on an error reply, :class:`RequestTimeout` when no
        queryable answered within ``timeout_s`` (none running, or too slow).
        """
        kwargs: dict[str, Any] = {}
        if kind == "command":
            kwargs = dict(
                congestion_control=zenoh.CongestionControl.BLOCK,
                priority=zenoh.Priority.REAL_TIME,
                express=True,
            )
        replies = self.session.get(
            key,
            payload=encode(msg),
            timeout=timeout_s,
            target=zenoh.QueryTarget.BEST_MATCHING,
            **kwargs,
        )
        for reply in replies:
            if reply.ok is not None:
                return decode(reply.ok.payload.to_bytes(), reply_cls)
            raw = reply.err.payload.to_bytes() if reply.err is not None else b""
            try:
                err: ErrorReply | None = decode(raw, ErrorReply)
            except ProtocolError:
                err = None
            raise RemoteError(key, err, raw.decode(errors="replace"))
        raise RequestTimeout(
            f"no answer on {key} within {timeout_s:.1f} s: is the service running"
            f" (vservo status) and connected to the same router?"
        )

    def request_all(
        self, key: str, msg: msgspec.Struct, reply_cls: type[R], *, timeout_s: float = 1.0
    ) -> list[R]:
        """Ask every queryable matching ``key`` (a wildcard) and collect the valid replies."""
        out: list[R] = []
        for reply in self.session.get(
            key,
            payload=encode(msg),
            timeout=timeout_s,
            target=zenoh.QueryTarget.ALL,
            consolidation=zenoh.ConsolidationMode.NONE,
        ):
            if reply.ok is None:
                continue
            try:
                out.append(decode(reply.ok.payload.to_bytes(), reply_cls))
            except ProtocolError as exc:
                log.warning("bad reply on %s: %s", key, exc)
        return out

    # ------------------------------------------------------------ liveliness

    def declare_token(self, key: str) -> None:
        self._keep.append(self.session.liveliness().declare_token(key))

    def watch_liveliness(self, key: str, on_change: Callable[[str, bool], None]) -> None:
        """Call ``on_change(token_key, alive)`` when a matching liveliness token appears or
        disappears (a process that dies loses its token at once: its session closes)."""
        sub = self.session.liveliness().declare_subscriber(key, zenoh.handlers.FifoChannel(256))
        self._drain(sub, key, lambda s: on_change(str(s.key_expr),
                                                  s.kind == zenoh.SampleKind.PUT))

    def alive(self, key: str, timeout_s: float = 1.0) -> list[str]:
        """Keys of the liveliness tokens matching ``key`` that are alive now."""
        out = []
        for r in self.session.liveliness().get(key, timeout=timeout_s):
            if r.ok is not None:
                out.append(str(r.ok.key_expr))
        return out

    # ------------------------------------------------------------ lifecycle

    def _spawn(self, fn: Callable[[], None], name: str) -> None:
        t = threading.Thread(target=fn, name=name, daemon=True)
        t.start()
        self._threads.append(t)

    @property
    def closed(self) -> bool:
        return self._closed.is_set()

    def close(self) -> None:
        if self._closed.is_set():
            return
        self._closed.set()
        for pool in self._pools:
            pool.shutdown(wait=False, cancel_futures=True)
        try:
            self.session.close()
        except zenoh.ZError as exc:
            log.debug("closing session: %s", exc)
        for t in self._threads:
            t.join(timeout=1.0)

    def __enter__(self) -> Bus:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


@dataclass
class TypedPublisher:
    bus: Bus
    key: str
    pub: zenoh.Publisher
    sent: int = field(default=0)

    def put(self, msg: msgspec.Struct) -> None:
        if self.bus.closed:
            return  # a worker thread finishing its last item during shutdown
        try:
            self.pub.put(encode(msg))
        except zenoh.ZError:
            if self.bus.closed:
                return
            raise
        self.sent += 1
