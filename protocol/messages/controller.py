"""The controller: servo status per cycle, calibration results, jobs."""

from __future__ import annotations

from typing import Annotated

from msgspec import Meta

from protocol.messages.base import (
    Header,
    Message,
    Name,
    NonNeg,
    Pair,
    Text,
    Vec3,
)


class ServoStatus(Message, kw_only=True):
    """One cycle of a servo task or job: Q, Q*, the control vector and the state."""

    header: Header
    task: Name
    cycle: NonNeg
    q: Annotated[list[float], Meta(max_length=64)] = []
    q_star: Annotated[list[float], Meta(max_length=64)] = []
    control: Annotated[list[float], Meta(max_length=64)] = []
    state: Annotated[list[float], Meta(max_length=64)] = []
    error_norm: float = 0.0
    done: bool = False
    message: Text = ""


class CalibratedCamera(Message, kw_only=True):
    name: Name
    M: Annotated[list[float], Meta(min_length=12, max_length=12)]
    """3x4 projection matrix, row-major."""
    rms_px: float
    axis_p1_base_m: Vec3 | None = None
    axis_p2_base_m: Vec3 | None = None


class Calibrated(Message, kw_only=True):
    """Published by the controller when a calibration has been computed and saved."""

    header: Header
    cameras: Annotated[list[CalibratedCamera], Meta(max_length=8)]
    samples_base_m: Annotated[list[Vec3], Meta(max_length=4096)] = []
    residuals_px: Annotated[list[Pair], Meta(max_length=4096)] = []
    """Per sample, the reprojection error (px) in camera 0 and camera 1."""
    path: Text = ""


class JobRequest(Message, kw_only=True):
    header: Header
    job: Name
    params: dict[Name, float | int | str | bool] = {}
    run_dir: Text = ""
    """Where the controller writes the job's artefacts (samples, results)."""


class JobReply(Message, kw_only=True):
    header: Header
    job: Name
    ok: bool
    message: Text = ""
    result_path: Text = ""
    summary: dict[Name, float | int | str | bool] = {}
