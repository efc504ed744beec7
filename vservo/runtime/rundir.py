"""One way to name and make a run directory, and one way to stamp a record's time.

Every run of the cell (``vservo up``, a job, an experiment, a benchmark) writes into
``<base>/<YYYYmmdd-HHMMSS>-<tag>``, so that runs sort by time and say what they were.
"""

from __future__ import annotations

import os
import time

__all__ = ["make_run_dir", "run_dir_name", "stamp_iso"]


def run_dir_name(tag: str, when_s: float | None = None) -> str:
    """``YYYYmmdd-HHMMSS-<tag>`` for the local time ``when_s`` (now when ``None``)."""
    return time.strftime("%Y%m%d-%H%M%S", time.localtime(when_s)) + f"-{tag}"


def make_run_dir(base: str, tag: str) -> str:
    """Create and return the absolute path of a fresh run directory under ``base``."""
    d = os.path.abspath(os.path.join(base, run_dir_name(tag)))
    os.makedirs(d, exist_ok=True)
    return d


def stamp_iso(when_s: float | None = None) -> str:
    """Local time as ISO 8601 with its UTC offset, for ``started``/``finished`` fields."""
    return time.strftime("%Y-%m-%dT%H:%M:%S%z", time.localtime(when_s))
