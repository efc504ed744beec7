"""``python -m vservo``: the same as the ``vservo`` command."""

from vservo.cli.app import app

app()
