"""The runtime the services share: service base, bus client, feeds, driver interfaces, jobs."""

from vservo.runtime.service import Service, base_parser, main, setup_logging

__all__ = ["Service", "base_parser", "main", "setup_logging"]
