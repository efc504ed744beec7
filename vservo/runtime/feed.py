"""The newest message of a stream, and a way to wait for one that satisfies a condition."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from typing import Generic, TypeVar

from vservo.errors import VservoError

T = TypeVar("T")


class FeedError(VservoError):
    """No (fresh enough) message has arrived on a stream."""


class Latest(Generic[T]):
    """Holds the newest message; ``put`` is a subscription callback."""

    def __init__(self, what: str, stale_s: float = 1.0) -> None:
        self.what = what
        self.stale_s = stale_s
        self.cond = threading.Condition()
        self.latest: T | None = None
        self.received_mono = 0.0
        self.count = 0

    def put(self, msg: T) -> None:
        with self.cond:
            self.latest = msg
            self.received_mono = time.monotonic()
            self.count += 1
            self.cond.notify_all()

    def age_s(self) -> float:
        with self.cond:
            return float("inf") if self.latest is None else time.monotonic() - self.received_mono

    def get(self) -> T:
        """The newest message; raises :class:`FeedError` if none, or if it is stale."""
        with self.cond:
            if self.latest is None:
                raise FeedError(f"no {self.what} received yet: is its publisher running?")
            age = time.monotonic() - self.received_mono
            if age > self.stale_s:
                raise FeedError(f"{self.what} is {age:.1f} s old: its publisher stopped")
            return self.latest

    def wait_for(
        self, pred: Callable[[T], bool], timeout_s: float, cancel: threading.Event | None = None
    ) -> T:
        """Block (without spinning) until the newest message satisfies ``pred``."""
        deadline = time.monotonic() + timeout_s
        with self.cond:
            while True:
                if self.latest is not None and pred(self.latest):
                    return self.latest
                if cancel is not None and cancel.is_set():
                    raise FeedError(f"cancelled while waiting for {self.what}")
                left = deadline - time.monotonic()
                if left <= 0:
                    raise FeedError(f"timed out after {timeout_s:.1f} s waiting for {self.what}")
                self.cond.wait(min(left, 0.05))
