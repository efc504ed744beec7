"""An embedded Zenoh router: a Python process in router mode, for one machine or a test.

zenohd (or the ``eclipse/zenoh`` image in compose) does the same job with plugins (REST,
storages) that vservo does not need. ``python -m vservo.launch.router --listen tcp/127.0.0.1:7447``.
"""

from __future__ import annotations

import argparse
import logging
import signal
import threading
from collections.abc import Sequence

import zenoh

from protocol.bus import BusConfig, parse_endpoints
from vservo.runtime import setup_logging

log = logging.getLogger("vservo.launch.router")


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m vservo.launch.router", description=__doc__)
    p.add_argument(
        "--listen", default="tcp/127.0.0.1:7447", help="endpoint(s) to listen on, comma separated"
    )
    p.add_argument("--zenoh-config", default=None)
    p.add_argument("--log-level", default="INFO")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    setup_logging("router", args.log_level)
    stop = threading.Event()
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    cfg = BusConfig(
        connect=(),
        mode="router",
        listen=parse_endpoints(args.listen),
        zenoh_config=args.zenoh_config,
    )
    try:
        session = zenoh.open(cfg.to_zenoh())
    except zenoh.ZError as exc:
        log.error("cannot listen on %s: %s (is another router on that port?)", args.listen, exc)
        return 2
    log.info("router listening on %s (zid %s)", args.listen, session.info.zid())
    stop.wait()
    session.close()
    log.info("router stopped")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
