"""``vservo bench latency``: the servo cycle split by stage against a budget profile."""

from __future__ import annotations
