"""Benchmarks: runs that measure medians and ratios in one go (not tests).

:mod:`.latency`: the servo cycle split by stage against a budget profile. :mod:`.load`:
several cells on one router, extra viewers, memory over time (a package). Each exposes plain
functions that return what they measured; ``vservo bench`` (:mod:`vservo.cli.bench`) runs and
prints them.
"""
