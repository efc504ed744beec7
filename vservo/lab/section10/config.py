"""Section 10's settings: the ranges refused before anything moves, a head disturbance, a
controller variant, a row's servo and the benchmark's configuration (with its goals,
:mod:`.goals`)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

from vservo.lab.section10.errors import Section10Error
from vservo.lab.section10.goals import GOAL_BASE_M, GoalSpec, validate_goal

__all__ = [
    "FOCAL_DELTA_MM",
    "GOAL_BASE_M",
    "MAX_PAN_DEG",
    "MAX_TILT_DEG",
    "MIN_START_DISTANCE_M",
    "NOMINAL_FOCAL_M",
    "ONLINE",
    "OVERSTEER_COUPLING",
    "OVERSTEER_NOISE_MM",
    "PAPER",
    "VARIANTS",
    "VIEW_MARGIN_PX",
    "BenchConfig",
    "Disturbance",
    "Row",
    "Section10Error",
    "ServoSpec",
    "Variant",
    "validate",
]

NOMINAL_FOCAL_M = 0.017

# Ranges refused before anything moves (the head driver's own limits apply on top).
MAX_PAN_DEG = 40.0
MAX_TILT_DEG = 15.0
FOCAL_DELTA_MM = (-8.0, 12.0)

MIN_START_DISTANCE_M = 0.05
"""Start places closer to the goal than this are redrawn: a trial should have work to do."""
VIEW_MARGIN_PX = 12.0
"""The goal and the hand's fingers must project at least this far inside both images."""
OVERSTEER_NOISE_MM = 0.3
"""World-error changes below this are noise (detection jitter, arm settling), not steering."""
OVERSTEER_COUPLING = 0.1
"""... and so are changes along one coordinate below this fraction of the error's norm."""


@dataclass(frozen=True)
class Disturbance:
    """The head's change after calibration: pan and tilt (deg) and focal length (mm)."""

    pan_deg: float = 0.0
    tilt_deg: float = 0.0
    focal_delta_mm: float = 0.0

    @property
    def none(self) -> bool:
        return self.pan_deg == 0.0 and self.tilt_deg == 0.0 and self.focal_delta_mm == 0.0

    @property
    def focal_m(self) -> float:
        return NOMINAL_FOCAL_M + self.focal_delta_mm * 1e-3

    def label(self) -> str:
        return (
            f"pan {self.pan_deg:g} deg, tilt {self.tilt_deg:g} deg, "
            f"focal {self.focal_delta_mm:+g} mm"
        )


@dataclass(frozen=True)
class Variant:
    """Which controller: the paper's P-controller, or with the options beyond it."""

    name: str
    broyden: bool
    adaptive: bool
    adaptive_law: str = "approach"
    """``approach``: large servo factor far from the goal, small near it; ``visp``: ViSP's
    law, the other way round (see services/controller/calibrate.py servo_options)."""

    @property
    def label(self) -> str:
        if not (self.broyden or self.adaptive):
            return "P-control (paper)"
        parts = (["Broyden"] if self.broyden else []) + (
            [f"adaptive s ({self.adaptive_law})"] if self.adaptive else []
        )
        return " + ".join(parts)


PAPER = Variant("paper", False, False)
ONLINE = Variant("online", True, True)
VARIANTS: dict[str, tuple[Variant, ...]] = {
    "both": (PAPER, ONLINE),
    "paper": (PAPER,),
    "online": (ONLINE,),
}


@dataclass(frozen=True)
class ServoSpec:
    """The servo of one row: the controller's parameters and the experiment's stop."""

    s: float = 0.5
    eta: float = 0.1
    """The controller's own stop, px on ||Q* - Q|| (both images) ..."""
    eta_mm: float = 0.15
    """... or on ||J^+ (Q* - Q)||, the distance its Jacobian says is left (mm) ..."""
    stall_ratio: float = 0.8
    """... once ||Q* - Q|| has also stopped falling (> this times the previous cycle's)."""
    max_cycles: int = 40
    fixed_cycles: int = 0
    """> 0: exactly this many cycles (Table 1's 11); the error after the last is final."""
    stop_mm: float | None = None
    """The paper's criterion on the world error, each coordinate (None with fixed_cycles)."""
    goal_each_cycle: bool = True
    """Q* from every frame (as Section 8 has it) rather than once at the start: at some
    start places the arm hides part of the spot from one camera, and a goal measured
    only then is wrong for the whole run."""
    perspective: bool = True
    """The hand tip corrected for the fingers' depth difference (the servo_spot job's
    ``perspective``, :mod:`vservo.vs.perspective`; the default); off: the image midpoint of
    the fingers."""

    def job_params(self, calibration: str, variant: Variant) -> dict[str, float | int | str | bool]:
        p: dict[str, float | int | str | bool] = {
            "calibration": calibration,
            "s": self.s,
            "eta": self.eta,
            "eta_mm": self.eta_mm,
            "stall_ratio": self.stall_ratio,
            "max_cycles": self.max_cycles,
            "broyden": variant.broyden,
            "adaptive": variant.adaptive,
            "adaptive_law": variant.adaptive_law,
            "goal_each_cycle": self.goal_each_cycle,
            "perspective": self.perspective,
        }
        if self.fixed_cycles:
            p["fixed_cycles"] = self.fixed_cycles
        return p


@dataclass(frozen=True)
class Row:
    """One line of a table: calibration samples, head disturbance, servo."""

    key: str
    samples: int
    disturbance: Disturbance
    spec: ServoSpec
    paper: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class BenchConfig:
    trials: int = 6
    seed: int = 1
    variants: tuple[Variant, ...] = (PAPER, ONLINE)
    camera: str = "standard"
    noise_sigma: float = 0.5
    time_scale: float = 0.0
    record: bool = True
    look_and_move: bool = True
    render_samples: int = 4
    """MSAA samples per pixel (``VSERVO_RENDER_SAMPLES``): a sensor integrates over each
    pixel, a point-sampled render would pixel-lock the fingers' edges (see the README)."""
    goal: GoalSpec = field(default_factory=GoalSpec)
    """Where the hand is sent: the working-space centre, a fixed goal or random goals."""


def validate(rows: Sequence[Row], cfg: BenchConfig) -> None:
    """Refuse out-of-range parameters with a clear message (nothing has moved yet)."""
    if not isinstance(cfg.trials, int) or cfg.trials < 1:
        raise Section10Error(f"--trials must be at least 1, got {cfg.trials}")
    if cfg.trials > 1000:
        raise Section10Error(f"--trials must be at most 1000, got {cfg.trials}")
    if not (math.isfinite(cfg.noise_sigma) and 0.0 <= cfg.noise_sigma <= 20.0):
        raise Section10Error(f"--noise-sigma must be in [0, 20] grey levels, got {cfg.noise_sigma}")
    if not (math.isfinite(cfg.time_scale) and cfg.time_scale >= 0.0):
        raise Section10Error(f"time scale must be >= 0, got {cfg.time_scale}")
    if not cfg.variants:
        raise Section10Error("no controller variant selected")
    if not 0 <= cfg.render_samples <= 16:
        raise Section10Error(f"--render-samples must be in [0, 16], got {cfg.render_samples}")
    validate_goal(cfg.goal)
    for r in rows:
        sp, d = r.spec, r.disturbance
        where = f"row {r.key!r}"
        if r.samples not in (8, 45, 225):
            raise Section10Error(f"{where}: --samples must be 8, 45 or 225, got {r.samples}")
        if not (math.isfinite(sp.s) and 0.0 < sp.s <= 2.0):
            raise Section10Error(f"{where}: --s must be in (0, 2] (eq. 10), got {sp.s}")
        if not (math.isfinite(sp.eta) and 0.0 <= sp.eta <= 50.0):
            raise Section10Error(f"{where}: --eta must be in [0, 50] px, got {sp.eta}")
        if not (math.isfinite(sp.eta_mm) and 0.0 <= sp.eta_mm <= 100.0):
            raise Section10Error(f"{where}: --eta-mm must be in [0, 100] mm, got {sp.eta_mm}")
        if not 1 <= sp.max_cycles <= 500:
            raise Section10Error(f"{where}: --max-cycles must be in [1, 500], got {sp.max_cycles}")
        if not 0 <= sp.fixed_cycles <= 500:
            raise Section10Error(f"{where}: fixed cycles must be in [0, 500]")
        if sp.stop_mm is not None and not (math.isfinite(sp.stop_mm) and sp.stop_mm > 0.0):
            raise Section10Error(f"{where}: --stop-mm must be > 0, got {sp.stop_mm}")
        if not sp.fixed_cycles and sp.stop_mm is None:
            raise Section10Error(f"{where}: give a stop criterion (stop_mm) or fixed cycles")
        vals = (d.pan_deg, d.tilt_deg, d.focal_delta_mm)
        if not all(math.isfinite(v) for v in vals):
            raise Section10Error(f"{where}: the disturbance must be finite, got {vals}")
        if abs(d.pan_deg) > MAX_PAN_DEG:
            raise Section10Error(f"{where}: --pan-deg must be within +-{MAX_PAN_DEG:g}")
        if abs(d.tilt_deg) > MAX_TILT_DEG:
            raise Section10Error(f"{where}: --tilt-deg must be within +-{MAX_TILT_DEG:g}")
        lo, hi = FOCAL_DELTA_MM
        if not lo <= d.focal_delta_mm <= hi:
            raise Section10Error(
                f"{where}: --focal-delta-mm must be in [{lo:g}, {hi:g}] "
                f"(focal length {NOMINAL_FOCAL_M * 1e3 + lo:g} to {NOMINAL_FOCAL_M * 1e3 + hi:g}"
                " mm)"
            )
