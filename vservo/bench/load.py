"""``vservo bench load``: several cells on one router, extra viewers, a soak mode."""

from __future__ import annotations
