"""vservo: distributed visual servoing for object inspection and handling."""

__version__ = "0.1.0"
