"""Benchmarks: commands that print medians and ratios measured in one run (not tests)."""

from __future__ import annotations

import typer

bench_app = typer.Typer(no_args_is_help=True, help="Benchmarks: latency budgets, load, soak.")


def register() -> typer.Typer:
    """Import the benchmark modules (each adds its commands to ``bench_app``)."""
    from vservo.lab.bench import latency, load  # noqa: F401

    return bench_app
