"""The calibration file: what the calibration phase (Sections 4-5) leaves for every later phase.

A versioned JSON document with the projection matrices M1, M2 (camera parameters stay
implicit, as in the paper), the estimated optical axes, the fields of sharp view, the head
state it was taken at, the samples' count and residuals, and the date. It is written
atomically (a temporary file renamed over the old one), so a failed calibration leaves
the previous file untouched, and loading checks everything with a clear error that says
how to make a new one.
"""

from __future__ import annotations

import json
import math
import os
import time
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from protocol.messages import HeadState
from vservo.calib.files import save_json_atomic
from vservo.errors import CalibrationError

FORMAT = "vservo-calibration"
VERSION = 1
DEFAULT_PATH = os.path.join("runs", "calibration.json")
"""The calibration file when no one names another (relative to the working directory).

Nothing here reads the environment: whoever configures a process passes its path down."""
HOW_TO = "run `vservo run calibrate` (or `make demo`) against the cell to make one"


@dataclass
class AxisEstimate:
    """An optical axis in the arm's base frame from two servoed points (Section 5)."""

    p1_base_m: list[float]
    p2_base_m: list[float]
    point_base_m: list[float]
    direction_base: list[float]
    """Unit vector from P1 towards P2 (away from the camera when X1 > X2)."""
    cycles: list[int]
    final_error_px: list[float]


@dataclass
class SharpView:
    """Field of sharp view: a truncated pyramid about the estimated optical axis.

    ``near_offset_m`` and ``far_offset_m`` are signed distances along ``direction_base``
    from ``reference_base_m`` (the scan's reference: the midpoint of the two servoed axis
    points); the rectangles are given by their four corners each, in the base frame. The
    profile is the sharpness measured at each offset (see :mod:`vservo.calib.sharp_view`).
    """

    reference_base_m: list[float]
    direction_base: list[float]
    near_offset_m: float
    far_offset_m: float
    near_corners_base_m: list[list[float]]
    far_corners_base_m: list[list[float]]
    sharpness_threshold: float
    profile_offset_m: list[float]
    profile_sharpness: list[float]
    near_bounded: bool = True
    """False when sharpness never fell below the threshold on the near side within reach:
    the near limit is then at least ``near_offset_m``."""
    far_bounded: bool = True


@dataclass
class CameraCalibration:
    name: str
    M: list[list[float]]
    rms_px: float
    max_px: float
    n_used: int
    rejected: list[list[Any]]
    axis: AxisEstimate | None = None
    sharp_view: SharpView | None = None

    @property
    def matrix(self) -> np.ndarray:
        return np.array(self.M, dtype=float)


@dataclass
class Calibration:
    cameras: list[CameraCalibration]
    head: dict[str, Any]
    samples: int
    samples_used: int
    created: str = field(default_factory=lambda: time.strftime("%Y-%m-%dT%H:%M:%S%z"))
    cell: str = "sim"
    image_size: list[int] = field(default_factory=lambda: [640, 480])
    notes: list[str] = field(default_factory=list)

    @property
    def M1(self) -> np.ndarray:
        return self.cameras[0].matrix

    @property
    def M2(self) -> np.ndarray:
        return self.cameras[1].matrix

    def head_state(self) -> HeadState:
        return HeadState(**self.head)

    def head_moved(self, now: HeadState, tol_rad: float = 1e-3, tol_m: float = 1e-4) -> list[str]:
        """Which head axes differ from the calibration's (empty if none)."""
        ref = self.head_state()
        out = []
        for name in ("pan_rad", "tilt_rad", "vergence_rad"):
            if abs(getattr(now, name) - getattr(ref, name)) > tol_rad:
                out.append(f"{name} {getattr(ref, name):.4f} -> {getattr(now, name):.4f}")
        for name in ("focal_length_m",):
            for i in range(2):
                if abs(getattr(now, name)[i] - getattr(ref, name)[i]) > tol_m:
                    out.append(
                        f"{name}[{i}] {getattr(ref, name)[i]:.4f} -> {getattr(now, name)[i]:.4f}"
                    )
        return out

    def to_json(self) -> dict[str, Any]:
        return {"format": FORMAT, "version": VERSION, **asdict(self)}

    def save(self, path: str = DEFAULT_PATH) -> str:
        """Write atomically: a crash or a failure never leaves half a file."""
        return save_json_atomic(path, self.to_json(), prefix=".calibration-")


def _finite_matrix(M: Any, where: str) -> list[list[float]]:
    a = np.asarray(M, dtype=float)
    if a.shape != (3, 4) or not np.all(np.isfinite(a)):
        raise CalibrationError(f"{where}: M must be a finite 3x4 matrix, got {a.shape}")
    if np.linalg.matrix_rank(a) < 3:
        raise CalibrationError(f"{where}: M is rank-deficient")
    return a.tolist()


def _axis(d: dict[str, Any] | None) -> AxisEstimate | None:
    return None if d is None else AxisEstimate(**d)


def _sharp(d: dict[str, Any] | None) -> SharpView | None:
    return None if d is None else SharpView(**d)


def load(path: str = DEFAULT_PATH) -> Calibration:
    """Read and check a calibration file; :class:`CalibrationError` says what is wrong."""
    if not os.path.exists(path):
        raise CalibrationError(f"no calibration file at {path!r}; {HOW_TO}")
    try:
        with open(path) as fh:
            raw = json.load(fh)
    except (OSError, json.JSONDecodeError) as exc:
        raise CalibrationError(
            f"calibration file {path!r} is unreadable or corrupt ({exc}); {HOW_TO}"
        ) from None
    if not isinstance(raw, dict) or raw.get("format") != FORMAT:
        raise CalibrationError(f"{path!r} is not a vservo calibration file; {HOW_TO}")
    if raw.get("version") != VERSION:
        raise CalibrationError(
            f"{path!r} has calibration format version {raw.get('version')}, this build reads"
            f" {VERSION}; {HOW_TO}"
        )
    try:
        cams = []
        for i, c in enumerate(raw["cameras"]):
            cams.append(
                CameraCalibration(
                    name=str(c["name"]),
                    M=_finite_matrix(c["M"], f"{path}: camera {i}"),
                    rms_px=float(c["rms_px"]),
                    max_px=float(c["max_px"]),
                    n_used=int(c["n_used"]),
                    rejected=list(c.get("rejected", [])),
                    axis=_axis(c.get("axis")),
                    sharp_view=_sharp(c.get("sharp_view")),
                )
            )
        if len(cams) != 2:
            raise CalibrationError(f"{path!r}: expected 2 cameras, found {len(cams)}; {HOW_TO}")
        head = dict(raw["head"])
        HeadState(**head)  # validates the fields
        if not all(
            math.isfinite(float(v))
            for v in (head["pan_rad"], head["tilt_rad"], head["vergence_rad"])
        ):
            raise CalibrationError(f"{path!r}: head state is not finite")
        return Calibration(
            cameras=cams,
            head=head,
            samples=int(raw["samples"]),
            samples_used=int(raw["samples_used"]),
            created=str(raw["created"]),
            cell=str(raw.get("cell", "sim")),
            image_size=list(raw.get("image_size", [640, 480])),
            notes=list(raw.get("notes", [])),
        )
    except CalibrationError:
        raise
    except (KeyError, TypeError, ValueError) as exc:
        raise CalibrationError(
            f"calibration file {path!r} is malformed ({type(exc).__name__}: {exc}); {HOW_TO}"
        ) from None
