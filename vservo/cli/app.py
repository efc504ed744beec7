"""The ``vservo`` command: bring a cell up, look at it, run jobs on it, run the demo.

Only the root: the commands live one group a module (``cell``, ``jobs``, ``demo``,
``experiment``, ``bench``); each loads the heavy layers (launcher, lab) when it runs, so
``vservo --help`` stays fast.
"""

from __future__ import annotations

import sys

import typer

from vservo.cli.bench import bench_app
from vservo.cli.cell import down, status, up
from vservo.cli.demo import demo
from vservo.cli.experiment import experiment_app
from vservo.cli.jobs import calibrate, run

__all__ = ["app", "main"]

app = typer.Typer(
    add_completion=False,
    no_args_is_help=True,
    help="vservo: distributed visual servoing (after Pauli). Start with `vservo demo`.",
)
for command in (up, down, status, run, calibrate, demo):
    app.command()(command)
app.add_typer(experiment_app, name="experiment")
app.add_typer(bench_app, name="bench")


def main() -> None:  # pragma: no cover - console entry point
    app()


if __name__ == "__main__":
    sys.exit(app())
