"""Bringing a cell up: the process graph, the launcher, the embedded router, the recorder."""
