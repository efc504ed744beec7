"""Liveness and errors: health reports, pings, error replies."""

from __future__ import annotations

from typing import Literal

from protocol.messages.base import (
    Header,
    Message,
    Name,
    NonNeg,
    Text,
)


class Health(Message, kw_only=True):
    header: Header
    service: Name
    pid: NonNeg
    version: Name
    status: Literal["ok", "degraded", "error"]
    uptime_s: float
    driver: Text = ""
    counters: dict[Name, int] = {}
    message: Text = ""


class Ping(Message, kw_only=True):
    """A request with no content (health probes)."""

    header: Header


class ErrorReply(Message, kw_only=True):
    """The payload of every ``reply_err``: a short code and a human-readable reason."""

    header: Header
    code: Literal["bad_request", "rejected", "timeout", "unavailable", "internal"]
    message: Text
