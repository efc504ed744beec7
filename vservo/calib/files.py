"""Writing a calibration document atomically: a temporary file beside the target, renamed
over it, so a crash or a failure never leaves half a file and the previous one stays."""

from __future__ import annotations

import json
import os
import tempfile
from typing import Any

__all__ = ["save_json_atomic"]


def save_json_atomic(path: str, payload: dict[str, Any], prefix: str = ".calibration-") -> str:
    """Write ``payload`` as JSON to ``path`` (its directory made if needed); returns ``path``."""
    d = os.path.dirname(os.path.abspath(path))
    os.makedirs(d, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=prefix, suffix=".json", dir=d)
    try:
        with os.fdopen(fd, "w") as fh:
            json.dump(payload, fh, indent=1)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path
