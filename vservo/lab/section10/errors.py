"""The benchmark's one error: a parameter out of range, refused before anything moves."""

from __future__ import annotations

from vservo.errors import ConfigError

__all__ = ["Section10Error"]


class Section10Error(ConfigError):
    """A benchmark parameter is out of range; raised before anything moves."""
