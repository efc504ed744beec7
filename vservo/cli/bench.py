"""``vservo bench``: the benchmark commands (latency budgets, load, soak).

Interim: the commands still register themselves from ``vservo.lab.bench``; they move here.
"""

from __future__ import annotations

import typer

from vservo.lab.bench import register

__all__ = ["bench_app"]

bench_app: typer.Typer = register()
