"""The overhead camera's calibration file: image <-> table, made by the arm (issue 11).

The arm shows the gripper's calibration marker (:data:`vservo.cell.handling.MARKER`) to the
overhead camera at places over the objects area, at several heights; its centre in the
base frame follows from the arm's reported hand-tip pose and the gripper's data sheet, its
image from :func:`vservo.vision.markers.find_marker`. The 3 x 4 projection matrix of the
overhead camera is estimated from these pairs by the same DLT as Section 4's M1, M2
(:func:`vservo.vs.dlt.estimate_projection`: no calibration object, no explicit intrinsics);
the plane z = h of the base frame then maps to the image by the homography

    H(h) = [m1, m2, h m3 + m4]     (m_k the columns of M),

so a region's image point gives its place on the table (h = the table) or at a grasp
height (h = the table + half the object's height): :meth:`OverheadCalibration.to_plane`.

A versioned JSON document beside the stereo calibration, written atomically.
"""

from __future__ import annotations

import json
import math
import os
import time
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from vservo.calib.files import save_json_atomic
from vservo.errors import CalibrationError
from vservo.vs.dlt import estimate_projection

__all__ = [
    "FORMAT",
    "HOW_TO",
    "VERSION",
    "OverheadCalibration",
    "default_path",
    "estimate_overhead",
    "load_overhead",
]

FORMAT = "vservo-overhead-calibration"
VERSION = 1
HOW_TO = "run `vservo run calibrate_overhead` against the cell to make one"
FILE_NAME = "overhead_calibration.json"


def default_path(stereo_calibration_path: str) -> str:
    """The overhead calibration beside the stereo one (the same cell's state directory)."""
    return os.path.join(os.path.dirname(stereo_calibration_path) or ".", FILE_NAME)


@dataclass
class OverheadCalibration:
    """M of the overhead camera and how well it fits its samples."""

    M: list[list[float]]
    """3 x 4, base frame (m) -> image (px), scaled as :func:`normalize_projection` does."""
    table_z_base_m: float
    n_samples: int
    rms_px: float
    max_px: float
    rejected: list[list[Any]] = field(default_factory=list)
    samples_base_m: list[list[float]] = field(default_factory=list)
    samples_px: list[list[float]] = field(default_factory=list)
    created: str = field(default_factory=lambda: time.strftime("%Y-%m-%dT%H:%M:%S%z"))
    format: str = FORMAT
    version: int = VERSION

    @property
    def matrix(self) -> np.ndarray:
        return np.asarray(self.M, float)

    def plane_homography(self, z_base_m: float) -> np.ndarray:
        """(3, 3) H(z): (x, y, 1) of the plane z = ``z_base_m`` -> image (homogeneous)."""
        m = self.matrix
        return np.column_stack([m[:, 0], m[:, 1], z_base_m * m[:, 2] + m[:, 3]])

    def to_plane(self, uv_px: npt.ArrayLike, z_base_m: float | None = None) -> np.ndarray:
        """(N, 2) or (2,) base-frame (x, y) on the plane z (default: the table) of image
        points (N, 2) or (2,)."""
        z = self.table_z_base_m if z_base_m is None else z_base_m
        uv = np.atleast_2d(np.asarray(uv_px, float))
        h = np.linalg.inv(self.plane_homography(z))
        xyw = np.column_stack([uv, np.ones(len(uv))]) @ h.T
        out = xyw[:, :2] / xyw[:, 2:3]
        return out[0] if np.ndim(uv_px) == 1 else out

    def project(self, P_base_m: npt.ArrayLike) -> np.ndarray:
        """(N, 2) images of base-frame points (N, 3)."""
        P = np.atleast_2d(np.asarray(P_base_m, float))
        x = np.column_stack([P, np.ones(len(P))]) @ self.matrix.T
        return x[:, :2] / x[:, 2:3]

    def to_json(self) -> dict[str, Any]:
        return asdict(self)

    def save(self, path: str) -> str:
        """Write atomically: a failure leaves the previous file untouched."""
        return save_json_atomic(path, self.to_json(), prefix=".overhead-")


def estimate_overhead(
    P_base_m: npt.ArrayLike, p_px: npt.ArrayLike, table_z_base_m: float = 0.0,
    max_rms_px: float | None = 2.0,
) -> OverheadCalibration:  # fmt: skip
    """The overhead camera's M from marker centres (N, 3) and their images (N, 2); at least
    6 not coplanar (several heights). :class:`CalibrationError` as the DLT raises it."""
    res = estimate_projection(P_base_m, p_px, max_rms_px=max_rms_px)
    return OverheadCalibration(
        M=res.M.tolist(),
        table_z_base_m=float(table_z_base_m),
        n_samples=int(res.n_used),
        rms_px=float(res.rms_px),
        max_px=float(res.max_px),
        rejected=[[int(i), str(why)] for i, why in res.rejected],
        samples_base_m=np.asarray(P_base_m, float).tolist(),
        samples_px=np.asarray(p_px, float).tolist(),
    )


def load_overhead(path: str) -> OverheadCalibration:
    """The overhead calibration at ``path``; :class:`CalibrationError` saying how to make one."""
    try:
        with open(path) as fh:
            raw = json.load(fh)
    except FileNotFoundError:
        raise CalibrationError(f"no overhead calibration at {path}: {HOW_TO}") from None
    except (OSError, json.JSONDecodeError) as exc:
        raise CalibrationError(
            f"overhead calibration {path} unreadable ({exc}): {HOW_TO}"
        ) from None
    if not isinstance(raw, dict) or raw.get("format") != FORMAT:
        raise CalibrationError(
            f"{path} is not an overhead calibration (format {FORMAT!r}): {HOW_TO}"
        )
    if raw.get("version") != VERSION:
        raise CalibrationError(
            f"{path} has version {raw.get('version')}, this vservo reads {VERSION}: {HOW_TO}"
        )
    m = np.asarray(raw.get("M"), float) if raw.get("M") is not None else np.zeros(0)
    if m.shape != (3, 4) or not np.all(np.isfinite(m)):
        raise CalibrationError(f"{path}: M must be a finite 3 x 4 matrix: {HOW_TO}")
    z = raw.get("table_z_base_m")
    if not isinstance(z, int | float) or not math.isfinite(z):
        raise CalibrationError(f"{path}: table_z_base_m must be a finite number: {HOW_TO}")
    known = set(OverheadCalibration.__dataclass_fields__)
    return OverheadCalibration(**{k: v for k, v in raw.items() if k in known})
