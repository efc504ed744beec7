"""Section 10 of the paper as a reproducible benchmark: Tables 1-3 in simulation.

Evaluation side: this module reads ground truth (``truth/``, the scene model) to judge the
servo and to check before anything moves that a disturbed head still sees the goal; the
cell is driven only through the controller's jobs (``calibrate``, ``servo_spot``,
``look_and_move``), the head driver and the experiment-only scene control (light spot).

Setup as in the paper: the goal is the working-space centre, marked by a light spot, so Q*
is the spot detected in both images and Q the detected hand tip; the stacked Jacobian of
eq. (11) on the calibrated M1, M2 and the control law of eq. (10). Each trial starts from
a seeded random place in the working space; the positioning error is the true hand tip
minus the goal, per coordinate, taken at the instant of each cycle's measurement (the
first ground-truth state after the arm reported the motion done).

* ``table1``: calibrations with 225, 45, 8 samples; s = 0.5; exactly 11 cycles.
* ``table2``: s = 0.5, 0.7, 1.0; cycles until the error is under 2 mm in each coordinate.
* ``table3``: the head disturbed after calibration (the paper's six rows), s = 0.5, until
  under 4 mm; and the error of the ultimate look-and-move strategy.
* ``servo``: any row (disturbance, s, samples, eta, options) anyone wants.

The paper's stop criteria are on the world error, which the controller must not see: the
controller servos until its own image criterion (``||Q* - Q|| <= eta``) or a cycle limit,
and the experiment finds the first cycle whose world error is under the threshold. That
cycle's count and error are the paper's figures ("stop"); the controller's own end of the
run is reported too ("end"). Every table runs with the paper's P-controller and with the
online Jacobian update (Broyden) plus the adaptive servo factor.
"""

from __future__ import annotations

import bisect
import itertools
import json
import math
import os
import shutil
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
from rich.console import Console
from rich.table import Table

from protocol.messages import HeadState, TruthState
from vservo.cell import WORKING_SPACE
from vservo.errors import ConfigError
from vservo.lab.lab import Lab
from vservo.launch.launcher import CellLauncher
from vservo.runtime.client import CommandRejected

# --------------------------------------------------------------------------- the paper

PAPER_TABLE1: dict[int, tuple[float, float, float]] = {
    225: (0.70, 0.09, 0.40),
    45: (0.10, 0.20, 0.03),
    8: (1.30, 0.30, 0.50),
}
"""Samples -> final positioning error (dX, dY, dZ) mm after 11 cycles at s = 0.5."""

PAPER_TABLE2: dict[float, tuple[int, tuple[float, float, float], bool]] = {
    0.5: (11, (0.10, 0.20, 0.03), False),
    0.7: (8, (0.50, 0.70, 0.40), False),
    1.0: (3, (2.00, 0.10, 1.40), True),
}
"""s -> (cycles until < 2 mm, error mm, oversteering)."""

PAPER_TABLE3: list[tuple[tuple[float, float, float], int, tuple[float, float, float]]] = [
    ((5.0, 0.0, 0.0), 9, (2.50, 1.80, 2.80)),
    ((10.0, 0.0, 0.0), 11, (0.70, 0.20, 1.00)),
    ((10.0, 5.0, 0.0), 20, (0.80, 0.30, 1.30)),
    ((0.0, 0.0, -5.75), 20, (2.00, 0.10, 2.80)),
    ((10.0, 5.0, -5.75), 20, (2.00, 0.08, 3.00)),
    ((25.0, 5.0, -5.75), 22, (1.30, 0.50, 3.20)),
]
"""((pan deg, tilt deg, focal change mm), cycles until < 4 mm, error mm)."""

PAPER_LOOK_AND_MOVE: dict[int, tuple[float, float, float]] = {4: (3.0, 159.0, 91.0)}
"""Table 3 row index -> the look-and-move error (mm) the paper gives (fifth row only)."""

GOAL_BASE_M = np.array(WORKING_SPACE.centre_base_m)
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


class Section10Error(ConfigError):
    """A benchmark parameter is out of range; raised before anything moves."""


# --------------------------------------------------------------------------- settings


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


# --------------------------------------------------------------------------- geometry


@dataclass
class ViewGeometry:
    """What the disturbed cameras see (from the scene model: ground truth, experiment side)."""

    camera: str
    disturbance: Disturbance
    width_px: int
    height_px: int
    focal_px: float
    mm_per_px_at_goal: float
    half_fov_deg: tuple[float, float]
    goal_px: list[list[float]]
    goal_off_axis_deg: list[float]
    goal_margin_px: float
    workspace_off_axis_deg: float
    """Largest angle of the working space's corners (hand included) from either axis."""
    workspace_in_view: bool
    P: list[np.ndarray] = field(repr=False, default_factory=list)

    def hand_margin_px(self, p: np.ndarray) -> float:
        """Smallest distance (px) of the fingers at ``p`` inside either image (< 0: outside)."""
        pts = hand_points(p)
        m = float("inf")
        for P in self.P:
            uv = _project(P, pts)
            m = min(
                m,
                float(uv[:, 0].min()),
                float(uv[:, 1].min()),
                float(self.width_px - 1 - uv[:, 0].max()),
                float(self.height_px - 1 - uv[:, 1].max()),
            )
        return m

    def summary(self) -> dict[str, Any]:
        d = {k: v for k, v in asdict(self).items() if k != "P"}
        d["disturbance"] = asdict(self.disturbance)
        return d


def hand_points(p: np.ndarray) -> np.ndarray:
    """The fingers' extreme points for a hand tip at ``p`` (fingers down, 40 mm open)."""
    off = np.array(
        [[0.0, y, z] for y in (-0.032, 0.032) for z in (-0.004, 0.07)] + [[0.0, 0.0, -0.004]]
    )
    return np.asarray(p, dtype=float) + off


def _project(P: np.ndarray, X: np.ndarray) -> np.ndarray:
    Xh = np.hstack([np.atleast_2d(X), np.ones((np.atleast_2d(X).shape[0], 1))])
    x = Xh @ P.T
    return np.asarray(x[:, :2] / x[:, 2:3])


def view_geometry(camera: str, d: Disturbance, goal: np.ndarray = GOAL_BASE_M) -> ViewGeometry:
    """The true cameras of profile ``camera`` with the head at nominal + ``d``."""
    import mujoco

    from sim_robot import names as N
    from sim_robot.physics import CellPhysics
    from sim_robot.scene import SceneConfig, camera_profile, nominal_head
    from sim_robot.truth import camera_matrices

    try:
        spec = camera_profile(camera)
    except ValueError as exc:
        raise Section10Error(str(exc)) from None
    cfg = SceneConfig(stereo=spec)
    ph = CellPhysics(cfg)
    pan0, tilt0, verg0 = nominal_head(cfg)
    ph.set_head_q(pan0 + math.radians(d.pan_deg), tilt0 + math.radians(d.tilt_deg), verg0)
    ph.set_optics(d.focal_m, d.focal_m)
    mujoco.mj_forward(ph.model, ph.data)
    Ps, goal_px, goal_deg = [], [], []
    ws_deg = 0.0
    corners = np.vstack([hand_points(c) for c in WORKING_SPACE.corners()])
    margin = float("inf")
    in_view = True
    fx = 0.0
    for cam in (N.CAM_LEFT, N.CAM_RIGHT):
        ct = camera_matrices(ph.model, ph.data, cam)
        fx = float(ct.K[0, 0])
        cx, cy = float(ct.K[0, 2]), float(ct.K[1, 2])
        Ps.append(ct.P)
        g = _project(ct.P, goal)[0]
        goal_px.append(g.tolist())
        goal_deg.append(math.degrees(math.atan(math.hypot(g[0] - cx, g[1] - cy) / fx)))
        margin = min(margin, g[0], g[1], ct.width_px - 1 - g[0], ct.height_px - 1 - g[1])
        uv = _project(ct.P, corners)
        ws_deg = max(
            ws_deg,
            *(math.degrees(math.atan(math.hypot(u - cx, v - cy) / fx)) for u, v in uv),
        )
        in_view &= bool(
            uv[:, 0].min() >= VIEW_MARGIN_PX
            and uv[:, 1].min() >= VIEW_MARGIN_PX
            and uv[:, 0].max() <= ct.width_px - 1 - VIEW_MARGIN_PX
            and uv[:, 1].max() <= ct.height_px - 1 - VIEW_MARGIN_PX
        )
    dist = float(np.linalg.norm(goal - ph.data.cam_xpos[ph.model.camera(N.CAM_LEFT).id]))
    return ViewGeometry(
        camera=camera,
        disturbance=d,
        width_px=spec.width_px,
        height_px=spec.height_px,
        focal_px=fx,
        mm_per_px_at_goal=dist * spec.pixel_pitch_m / d.focal_m * 1e3,
        half_fov_deg=(
            math.degrees(math.atan(spec.sensor_w_m / 2 / d.focal_m)),
            math.degrees(math.atan(spec.sensor_h_m / 2 / d.focal_m)),
        ),
        goal_px=goal_px,
        goal_off_axis_deg=goal_deg,
        goal_margin_px=float(margin),
        workspace_off_axis_deg=ws_deg,
        workspace_in_view=in_view,
        P=Ps,
    )


def check_views(rows: Sequence[Row], camera: str) -> dict[str, ViewGeometry]:
    """The geometry of every distinct disturbance; refuses one that loses the goal."""
    out: dict[str, ViewGeometry] = {}
    for r in rows:
        key = r.disturbance.label()
        if key in out:
            continue
        g = view_geometry(camera, r.disturbance)
        if g.goal_margin_px < VIEW_MARGIN_PX:
            raise Section10Error(
                f"row {r.key!r}: with {key} the goal (the working-space centre) projects to "
                f"{[[round(v) for v in p] for p in g.goal_px]} px, outside the "
                f"{g.width_px} x {g.height_px} images of the {camera!r} cameras (margin "
                f"{VIEW_MARGIN_PX:g} px); use a smaller disturbance or VSERVO_CAMERA=wide"
                " (--camera wide)"
            )
        out[key] = g
    return out


def pick_camera(rows: Sequence[Row], camera: str) -> str:
    """``auto``: standard if it keeps the goal and the whole working space in view."""
    if camera != "auto":
        return camera
    for r in rows:
        g = view_geometry("standard", r.disturbance)
        if g.goal_margin_px < VIEW_MARGIN_PX or not g.workspace_in_view:
            return "wide"
    return "standard"


def start_places(
    n: int, seed: int, views: Sequence[ViewGeometry], goal: np.ndarray = GOAL_BASE_M
) -> tuple[np.ndarray, int]:
    """``n`` seeded random places in the working space, each at least
    :data:`MIN_START_DISTANCE_M` from the goal and with the fingers in view of both cameras
    under every disturbance; returns them and how many draws were refused for view."""
    rng = np.random.default_rng(seed)
    out: list[np.ndarray] = []
    refused = 0
    for _ in range(10000 * n):
        p = rng.uniform(WORKING_SPACE.lo, WORKING_SPACE.hi)
        if np.linalg.norm(p - goal) < MIN_START_DISTANCE_M:
            continue
        if any(v.hand_margin_px(p) < VIEW_MARGIN_PX for v in views):
            refused += 1
            continue
        out.append(p)
        if len(out) == n:
            return np.array(out), refused
    raise Section10Error(
        f"only {len(out)} of {n} start places in the working space keep the hand in view; "
        "the disturbance is too large for these cameras"
    )


# --------------------------------------------------------------------------- the cell


def truth_after(lb: Lab, stamp_ns: int, timeout_s: float = 2.0) -> TruthState:
    """The first ground-truth state published at or after ``stamp_ns``."""
    h = lb.truth
    deadline = time.monotonic() + timeout_s
    while True:
        with h.lock:
            i = bisect.bisect_left(h.stamps, stamp_ns)
            if i < len(h.stamps):
                return h.states[i]
        if time.monotonic() > deadline:
            raise TimeoutError(f"no ground truth after {stamp_ns}")
        time.sleep(0.01)


def err_mm(t: TruthState, goal: np.ndarray = GOAL_BASE_M) -> np.ndarray:
    return (np.array(t.p_tip_base_m) - goal) * 1e3


class Bench:
    """A running cell set up for Section 10: nominal head, calibrations, goal, trials."""

    def __init__(self, lb: Lab, run_dir: str, console: Console) -> None:
        self.lb = lb
        self.run_dir = run_dir
        self.console = console
        self.head0: HeadState = lb.client.head_state()
        self.calibrations: dict[int, dict[str, Any]] = {}

    def calibrate(self, samples: int) -> dict[str, Any]:
        """Calibrate (M1, M2 by the DLT; no axes: Section 10 needs only M) at the head now."""
        if samples in self.calibrations:
            return self.calibrations[samples]
        path = os.path.join(self.run_dir, f"calibration_{samples}.json")
        t0 = time.monotonic()
        self.lb.light_spot(None)
        reply = self.lb.client.job(
            "calibrate",
            {"samples": samples, "output": path, "axes": False, "sharp_view": False},
            run_dir=os.path.join(self.run_dir, f"calibrate_{samples}"),
        )
        if not reply.ok:
            raise RuntimeError(f"calibration with {samples} samples failed: {reply.message}")
        info = {
            "path": path,
            "samples": samples,
            "wall_s": round(time.monotonic() - t0, 1),
            **dict(reply.summary),
        }
        self.console.print(
            f"calibrated with {samples} samples in {info['wall_s']} s: reprojection RMS "
            f"{info.get('rms_px_left')} / {info.get('rms_px_right')} px"
        )
        self.calibrations[samples] = info
        return info

    def disturb(self, d: Disturbance) -> HeadState:
        h = self.head0
        reply = self.lb.client.head(
            pan_rad=h.pan_rad + math.radians(d.pan_deg),
            tilt_rad=h.tilt_rad + math.radians(d.tilt_deg),
            vergence_rad=h.vergence_rad,
            focal_length_m=(d.focal_m, d.focal_m),
            focus_distance_m=h.focus_distance_m,
        )
        assert reply.head is not None
        return reply.head

    def restore(self) -> None:
        h = self.head0
        self.lb.client.head(
            pan_rad=h.pan_rad,
            tilt_rad=h.tilt_rad,
            vergence_rad=h.vergence_rad,
            focal_length_m=h.focal_length_m,
            focus_distance_m=h.focus_distance_m,
        )

    def move(self, p: np.ndarray) -> int:
        reply = self.lb.client.move_to(p)
        return int(reply.done_ns)

    def look_and_move(self, cal: str, start: np.ndarray, tag: str) -> dict[str, Any]:
        """The ultimate look-and-move baseline from ``start``: its error against truth."""
        self.move(start)
        d = os.path.join(self.run_dir, "trials", tag)
        reply = self.lb.client.job("look_and_move", {"calibration": cal}, run_dir=d)
        path = os.path.join(d, "look_and_move.json")
        out: dict[str, Any] = {"ok": reply.ok, "message": reply.message}
        if os.path.exists(path):
            with open(path) as fh:
                rec = json.load(fh)
            out["triangulated_error_mm"] = (
                (np.array(rec["goal_base_m"]) - GOAL_BASE_M) * 1e3
            ).tolist()
            if rec.get("ok"):
                t = truth_after(self.lb, int(rec["final_done_ns"]))
                out["error_mm"] = err_mm(t).tolist()
            else:
                out["cause"] = rec.get("reason", reply.message)
        else:
            out["cause"] = reply.message
        return out

    def trial(
        self, cal: str, spec: ServoSpec, variant: Variant, start: np.ndarray, tag: str
    ) -> dict[str, Any]:
        """One servo from ``start`` onto the goal; its world error at every cycle."""
        t0 = time.monotonic()
        try:
            done0 = self.move(start)
        except CommandRejected as exc:
            return _failed_trial(start, f"start place refused: {exc}", t0)
        d = os.path.join(self.run_dir, "trials", tag)
        reply = self.lb.client.job("servo_spot", spec.job_params(cal, variant), run_dir=d)
        path = os.path.join(d, "servo_spot.json")
        if not os.path.exists(path):
            # The job failed before its first cycle (e.g. the goal not seen at the start).
            return _failed_trial(start, _cause(reply.message), t0)
        with open(path) as fh:
            rec = json.load(fh)
        cycles = []
        for c in rec["cycles"]:
            done = int(c["stamps"].get("done_ns", 0)) or done0
            t = truth_after(self.lb, done)
            e = err_mm(t)
            cycles.append(
                {
                    "cycle": c["cycle"],
                    "error_mm": e.tolist(),
                    "reported_vs_true_mm": float(
                        np.linalg.norm(np.array(c["state"]) - np.array(t.p_tip_base_m)) * 1e3
                    ),
                    "error_px": c["error_norm"],
                    "gain": c["gain"],
                    "jacobian_note": c.get("jacobian_note", ""),
                }
            )
        return evaluate_trial(start, cycles, rec, reply.ok, reply.message, spec, t0)


def _cause(message: str) -> str:
    """A short cause of a failed servo, from the controller's reason."""
    m = message.lower()
    if "light spot not found" in m:
        return f"goal lost from view: {message}"
    if "hand tip not found" in m or "confidence" in m:
        return f"hand lost from view: {message}"
    if "rejected" in m or "outside" in m or "refused" in m:
        return f"rejected move: {message}"
    if "max_cycles" in m:
        return f"no convergence within the cycle limit: {message}"
    if "diverg" in m:
        return f"diverged: {message}"
    return message


def _failed_trial(start: np.ndarray, cause: str, t0: float) -> dict[str, Any]:
    return {
        "start_base_m": start.tolist(),
        "success": False,
        "cause": cause,
        "cycles": [],
        "stop_cycle": None,
        "stop_error_mm": None,
        "end_cycle": None,
        "end_error_mm": None,
        "overshoot": None,
        "growth": None,
        "wall_s": round(time.monotonic() - t0, 2),
    }


def steering(
    errors: np.ndarray,
    noise_mm: float = OVERSTEER_NOISE_MM,
    coupling: float = OVERSTEER_COUPLING,
) -> tuple[bool, bool]:
    """(overshoot, growth) of a (k, 3) world-error series, each coordinate separately.

    Between consecutive cycles k, k+1 a coordinate *overshoots* when its error changes sign
    with both magnitudes above the floor (the hand passed the goal along it), and *grows*
    when its error grows by more than the floor. The floor is ``max(noise_mm, coupling x
    ||e_k||)``: near the goal, detection jitter moves the hand by a few tenths of a mm;
    far from it, a straight step in the images is not straight in the world, and a
    coordinate that was nearly right moves by a few per cent of the whole error (the first
    step from 190 mm away moves X by about 10 mm) without any steering past the goal.
    Oversteering is either of them.
    """
    over = grow = False
    for a, b in itertools.pairwise(errors):
        floor = max(noise_mm, coupling * float(np.linalg.norm(a)))
        for ea, eb in zip(a, b, strict=True):
            if ea * eb < 0 and abs(ea) > floor and abs(eb) > floor:
                over = True
            if abs(eb) > abs(ea) + floor:
                grow = True
    return over, grow


def evaluate_trial(
    start: np.ndarray,
    cycles: list[dict[str, Any]],
    rec: dict[str, Any],
    job_ok: bool,
    message: str,
    spec: ServoSpec,
    t0: float,
) -> dict[str, Any]:
    """The trial's figures: the paper's stop (first cycle under ``stop_mm``, or the fixed
    cycle count) and the controller's end, and whether it oversteered."""
    E = np.array([c["error_mm"] for c in cycles]) if cycles else np.zeros((0, 3))
    stop: int | None = None
    cause = ""
    if spec.fixed_cycles:
        if len(cycles) == spec.fixed_cycles + 1:
            stop = spec.fixed_cycles
        else:
            cause = _cause(message or rec.get("reason", ""))
    else:
        assert spec.stop_mm is not None
        under = np.nonzero(np.all(np.abs(E) < spec.stop_mm, axis=1))[0]
        if under.size:
            stop = int(under[0])
        else:
            cause = (
                _cause(message or rec.get("reason", ""))
                if not job_ok
                else (
                    f"the controller converged (||Q*-Q|| <= eta) but the world error stayed "
                    f"above {spec.stop_mm:g} mm"
                )
            )
    over, grow = steering(E) if len(E) > 1 else (False, False)
    last = len(cycles) - 1
    return {
        "start_base_m": start.tolist(),
        "start_distance_mm": float(np.linalg.norm(start - GOAL_BASE_M) * 1e3),
        "success": stop is not None,
        "cause": cause,
        "controller": {"ok": job_ok, "status": rec.get("status"), "reason": rec.get("reason")},
        "stop_cycle": stop,
        "stop_error_mm": None if stop is None else cycles[stop]["error_mm"],
        "end_cycle": last if last >= 0 else None,
        "end_error_mm": cycles[last]["error_mm"] if last >= 0 else None,
        "overshoot": over,
        "growth": grow,
        "max_reported_vs_true_mm": max((c["reported_vs_true_mm"] for c in cycles), default=0.0),
        "cycles": cycles,
        "wall_s": round(time.monotonic() - t0, 2),
    }


# --------------------------------------------------------------------------- statistics


def _stats3(vals: list[list[float]]) -> dict[str, Any] | None:
    if not vals:
        return None
    a = np.abs(np.array(vals))
    return {"median": np.median(a, axis=0).tolist(), "max": a.max(axis=0).tolist()}


def summarize(trials: list[dict[str, Any]]) -> dict[str, Any]:
    """Median and max |error| per coordinate, cycles, success rate, causes of failures.

    Failed trials stay in: their last measured error counts in the error figures, and
    they are listed with their cause.
    """
    ok = [t for t in trials if t["success"]]
    stop_err = [
        t["stop_error_mm"] if t["success"] else t["end_error_mm"]
        for t in trials
        if (t["stop_error_mm"] if t["success"] else t["end_error_mm"]) is not None
    ]
    end_err = [t["end_error_mm"] for t in trials if t["end_error_mm"] is not None]
    cyc = [t["stop_cycle"] for t in ok]
    end_cyc = [t["end_cycle"] for t in trials if t["end_cycle"] is not None]
    return {
        "trials": len(trials),
        "successes": len(ok),
        "success_rate": len(ok) / len(trials) if trials else 0.0,
        "failures": [
            {"trial": i, "cause": t["cause"]} for i, t in enumerate(trials) if not t["success"]
        ],
        "cycles": {"median": float(np.median(cyc)), "max": int(max(cyc))} if cyc else None,
        "error_mm": _stats3(stop_err),
        "end_cycles": (
            {"median": float(np.median(end_cyc)), "max": int(max(end_cyc))} if end_cyc else None
        ),
        "end_error_mm": _stats3(end_err),
        "overshoot_trials": sum(bool(t["overshoot"]) for t in trials),
        "growth_trials": sum(bool(t["growth"]) for t in trials),
        "max_reported_vs_true_mm": max(
            (t.get("max_reported_vs_true_mm", 0.0) for t in trials), default=0.0
        ),
        "wall_s": round(sum(t["wall_s"] for t in trials), 1),
    }


# --------------------------------------------------------------------------- runner


def preflight(
    rows: Sequence[Row], cfg: BenchConfig
) -> tuple[str, dict[str, ViewGeometry], np.ndarray, int]:
    """Everything checked before anything moves: parameters, the cameras that keep the goal
    in view under every disturbance, and start places with the hand in view.

    Returns the camera profile, the geometry per disturbance, the start places and how
    many random draws were refused because the hand would have been out of view.
    """
    validate(rows, cfg)
    camera = pick_camera(rows, cfg.camera)
    views = check_views(rows, camera)
    starts, refused = start_places(cfg.trials, cfg.seed, list(views.values()))
    return camera, views, starts, refused


def run_rows(
    name: str,
    rows: Sequence[Row],
    cfg: BenchConfig,
    run_dir: str,
    console: Console | None = None,
    title: str = "",
    lab: Lab | None = None,
) -> dict[str, Any]:
    """Validate, start a cell (or use ``lab``'s), calibrate once per sample count at the
    nominal head, run every row's trials; everything refusable is refused first."""
    console = console or Console(stderr=True)
    camera, views, starts, refused = preflight(rows, cfg)
    os.makedirs(run_dir, exist_ok=True)
    t_start = time.monotonic()
    result: dict[str, Any] = {
        "experiment": name,
        "title": title,
        "started": time.strftime("%FT%T%z"),
        "config": {
            **{k: v for k, v in asdict(cfg).items() if k != "variants"},
            "camera": camera,
            "variants": [asdict(v) | {"label": v.label} for v in cfg.variants],
            "goal_base_m": GOAL_BASE_M.tolist(),
            "min_start_distance_mm": MIN_START_DISTANCE_M * 1e3,
            "oversteer_noise_mm": OVERSTEER_NOISE_MM,
            "oversteer_coupling": OVERSTEER_COUPLING,
            "start_draws_refused_for_view": refused,
        },
        "geometry": {k: v.summary() for k, v in views.items()},
        "start_places_base_m": starts.tolist(),
        "rows": [],
    }
    if lab is not None:
        _run_on(lab, name, rows, cfg, camera, starts, result, run_dir, console)
    else:
        launcher = CellLauncher(
            run_dir,
            time_scale=cfg.time_scale,
            fps=0.0,  # no stream: every frame used is captured on request
            record=cfg.record,
            extra_env=cell_env(camera, cfg.render_samples),
            service_args={"image_server": ["--noise-sigma", str(cfg.noise_sigma)]},
        )
        with console.status(f"starting the cell ({camera} cameras) ..."):
            launcher.start()
        lb = Lab(launcher.endpoint, launcher.cell, run_dir)
        try:
            _run_on(lb, name, rows, cfg, camera, starts, result, run_dir, console)
        finally:
            lb.close()
            launcher.stop()
    result["finished"] = time.strftime("%FT%T%z")
    result["wall_s"] = round(time.monotonic() - t_start, 1)
    _save(result, run_dir, name)
    return result


def cell_env(camera: str, render_samples: int) -> dict[str, str]:
    """The environment that gives a launched cell these cameras and this anti-aliasing."""
    return {"VSERVO_CAMERA": camera, "VSERVO_RENDER_SAMPLES": str(render_samples)}


def _run_on(
    lb: Lab,
    name: str,
    rows: Sequence[Row],
    cfg: BenchConfig,
    camera: str,
    starts: np.ndarray,
    result: dict[str, Any],
    run_dir: str,
    console: Console,
) -> None:
    from sim_robot.scene import camera_profile

    spec = camera_profile(camera)
    frame = lb.client.capture()
    if (frame.left.width, frame.left.height) != (spec.width_px, spec.height_px):
        raise Section10Error(
            f"the cell's cameras give {frame.left.width} x {frame.left.height} images, the "
            f"{camera!r} profile {spec.width_px} x {spec.height_px}: start the cell with "
            f"VSERVO_CAMERA={camera}"
        )
    bench = Bench(lb, run_dir, console)
    result["nominal_head"] = {k: getattr(bench.head0, k) for k in bench.head0.__struct_fields__}
    for n in sorted({r.samples for r in rows}, reverse=True):
        bench.calibrate(n)
    result["calibrations"] = {str(k): v for k, v in bench.calibrations.items()}
    for ri, row in enumerate(rows):
        result["rows"].append(_run_row(bench, ri, row, cfg, starts, console))
        _save(result, run_dir, name)  # partial results survive an interruption


def _run_row(
    bench: Bench,
    ri: int,
    row: Row,
    cfg: BenchConfig,
    starts: np.ndarray,
    console: Console,
) -> dict[str, Any]:
    cal = bench.calibrations[row.samples]["path"]
    t0 = time.monotonic()
    head = bench.disturb(row.disturbance) if not row.disturbance.none else bench.head0
    bench.lb.light_spot(GOAL_BASE_M)
    out: dict[str, Any] = {
        "key": row.key,
        "samples": row.samples,
        "disturbance": asdict(row.disturbance),
        "spec": asdict(row.spec),
        "paper": row.paper,
        "head": {k: getattr(head, k) for k in head.__struct_fields__},
        "variants": {},
    }
    try:
        if cfg.look_and_move:
            out["look_and_move"] = bench.look_and_move(cal, starts[0], f"r{ri}-look_and_move")
        for v in cfg.variants:
            trials = []
            for i, p in enumerate(starts):
                tr = bench.trial(cal, row.spec, v, p, f"r{ri}-{v.name}-{i:03d}")
                trials.append(tr)
                console.print(f"  {row.key} [{v.name}] trial {i}: {_trial_text(tr)}")
            out["variants"][v.name] = {
                "label": v.label,
                "summary": summarize(trials),
                "trials": trials,
            }
    finally:
        if not row.disturbance.none:
            bench.restore()
    out["wall_s"] = round(time.monotonic() - t0, 1)
    console.print(_row_text(out))
    return out


def _trial_text(t: dict[str, Any]) -> str:
    if not t["success"]:
        return f"[red]failed[/]: {t['cause'][:160]}"
    e = t["stop_error_mm"]
    return (
        f"{t['stop_cycle']} cycles, ({abs(e[0]):.2f}, {abs(e[1]):.2f}, {abs(e[2]):.2f}) mm"
        f" [{t['wall_s']:.1f} s]"
    )


def _row_text(r: dict[str, Any]) -> str:
    parts = [f"[bold]{r['key']}[/]"]
    for name, v in r["variants"].items():
        s = v["summary"]
        parts.append(
            f"{name}: {s['successes']}/{s['trials']} ok, cycles {_cyc(s['cycles'])}, "
            f"error median {_tri(s['error_mm'], 'median')} max {_tri(s['error_mm'], 'max')}"
        )
    return " | ".join(parts)


# --------------------------------------------------------------------------- tables


def table1_rows(
    samples: Sequence[int] = (225, 45, 8), s: float = 0.5, cycles: int = 11
) -> list[Row]:
    return [
        Row(
            key=f"{n} samples",
            samples=n,
            disturbance=Disturbance(),
            spec=ServoSpec(s=s, fixed_cycles=cycles, max_cycles=cycles),
            paper={"error_mm": PAPER_TABLE1.get(n)},
        )
        for n in samples
    ]


def table2_rows(
    factors: Sequence[float] = (0.5, 0.7, 1.0),
    samples: int = 45,
    stop_mm: float = 2.0,
    eta: float = 0.1,
    max_cycles: int = 40,
    eta_mm: float = 0.15,
) -> list[Row]:
    rows = []
    for s in factors:
        p = PAPER_TABLE2.get(round(s, 2))
        rows.append(
            Row(
                key=f"s = {s:.2f}",
                samples=samples,
                disturbance=Disturbance(),
                spec=ServoSpec(s=s, eta=eta, eta_mm=eta_mm, max_cycles=max_cycles, stop_mm=stop_mm),
                paper=({"cycles": p[0], "error_mm": p[1], "oversteering": p[2]} if p else {}),
            )
        )
    return rows


def table3_rows(
    s: float = 0.5,
    samples: int = 45,
    stop_mm: float = 4.0,
    eta: float = 0.1,
    max_cycles: int = 60,
    eta_mm: float = 0.15,
) -> list[Row]:
    rows = []
    for i, ((pan, tilt, df), cyc, e) in enumerate(PAPER_TABLE3):
        paper: dict[str, Any] = {"cycles": cyc, "error_mm": e}
        if i in PAPER_LOOK_AND_MOVE:
            paper["look_and_move_mm"] = PAPER_LOOK_AND_MOVE[i]
        rows.append(
            Row(
                key=f"pan {pan:g}, tilt {tilt:g}, focal {df:+g}",
                samples=samples,
                disturbance=Disturbance(pan, tilt, df),
                spec=ServoSpec(s=s, eta=eta, eta_mm=eta_mm, max_cycles=max_cycles, stop_mm=stop_mm),
                paper=paper,
            )
        )
    return rows


# --------------------------------------------------------------------------- output


def _tri(st: dict[str, Any] | None, key: str, fmt: str = "{:.2f}") -> str:
    if not st:
        return "-"
    return "(" + ", ".join(fmt.format(v) for v in st[key]) + ")"


def _cyc(c: dict[str, Any] | None) -> str:
    return "-" if not c else f"{c['median']:g} / {c['max']}"


def _paper_tri(v: Sequence[float] | None) -> str:
    return "-" if not v else "(" + ", ".join(f"{x:.2f}" for x in v) + ")"


def _rate(s: dict[str, Any]) -> str:
    return f"{s['successes']}/{s['trials']}"


def _lm(r: dict[str, Any]) -> str:
    lm = r.get("look_and_move")
    if not lm:
        return "-"
    tri = lm.get("error_mm") or lm.get("triangulated_error_mm")
    txt = "(" + ", ".join(f"{abs(v):.1f}" for v in tri) + ")" if tri else "-"
    return txt if lm.get("ok") else f"{txt} (move refused)"


def markdown(res: dict[str, Any]) -> str:
    """The table with the paper's figures beside ours (both controllers), and notes."""
    name = res["experiment"]
    cfg = res["config"]
    variants = [v["name"] for v in cfg["variants"]]
    labels = {v["name"]: v["label"] for v in cfg["variants"]}
    lines = [f"# {res.get('title') or name}", ""]
    lines.append(
        f"{cfg['trials']} trials per row from seeded random start places (seed {cfg['seed']}),"
        f" {cfg['camera']} cameras, image noise sigma {cfg['noise_sigma']:g} grey levels,"
        f" {cfg.get('render_samples', 0)} samples per pixel,"
        f" goal = working-space centre (light spot). Errors |true hand tip - goal| in mm,"
        " per coordinate (dX, dY, dZ): median / max over the trials; cycles median / max;"
        " ok = trials that met the criterion."
    )
    lines.append("")
    hdr = ["row", "paper cycles", "paper error"]
    if name == "table2":
        hdr.append("paper oversteer")
    sub = []
    for v in variants:
        sub += [
            f"{labels[v]}: ok",
            "cycles",
            "error median",
            "error max",
        ]
        if name == "table2":
            sub.append("oversteer (trials)")
    hdr += sub
    with_lm = any(r.get("look_and_move") for r in res["rows"])
    if with_lm:
        hdr += ["look-and-move ours", "look-and-move paper"]
    lines.append("| " + " | ".join(hdr) + " |")
    lines.append("|" + "---|" * len(hdr))
    for r in res["rows"]:
        p = r["paper"] or {}
        cells = [
            r["key"],
            str(p.get("cycles", 11 if name == "table1" else "-")),
            _paper_tri(p.get("error_mm")),
        ]
        if name == "table2":
            ov = p.get("oversteering")
            cells.append("-" if ov is None else ("yes" if ov else "no"))
        for v in variants:
            vv = r["variants"].get(v)
            if not vv:
                cells += ["-"] * (5 if name == "table2" else 4)
                continue
            s = vv["summary"]
            cells += [
                _rate(s),
                _cyc(s["cycles"]),
                _tri(s["error_mm"], "median"),
                _tri(s["error_mm"], "max"),
            ]
            if name == "table2":
                cells.append(
                    f"{max(s['overshoot_trials'], s['growth_trials'])}/{s['trials']}"
                    f" (overshoot {s['overshoot_trials']}, growth {s['growth_trials']})"
                )
        if with_lm:
            lm_paper = p.get("look_and_move_mm")
            cells += [_lm(r), _paper_tri(lm_paper).replace(".00", "") if lm_paper else "-"]
        lines.append("| " + " | ".join(cells) + " |")
    lines += [
        "",
        "After the stop, the controller servoed on to its own image criterion "
        "(||Q* - Q|| <= eta) or its cycle limit; there:",
        "",
    ]
    hdr2 = ["row"] + [
        f"{labels[v]}: {c}" for v in variants for c in ("cycles", "error median", "error max")
    ]
    lines.append("| " + " | ".join(hdr2) + " |")
    lines.append("|" + "---|" * len(hdr2))
    for r in res["rows"]:
        cells = [r["key"]]
        for v in variants:
            vv = r["variants"].get(v)
            if not vv:
                cells += ["-"] * 3
                continue
            s = vv["summary"]
            cells += [
                _cyc(s["end_cycles"]),
                _tri(s["end_error_mm"], "median"),
                _tri(s["end_error_mm"], "max"),
            ]
        lines.append("| " + " | ".join(cells) + " |")
    fails = [
        (r["key"], v, f)
        for r in res["rows"]
        for v, vv in r["variants"].items()
        for f in vv["summary"]["failures"]
    ]
    lines += [
        "",
        "Failed trials (counted above, never dropped):" if fails else "No trial failed.",
        "",
    ]
    for key, v, f in fails:
        lines.append(f"* {key} [{labels[v]}], trial {f['trial']}: {f['cause']}")
    geo = res.get("geometry", {})
    if geo:
        lines += [
            "",
            "Camera geometry per disturbance (true cameras, from the scene model):",
            "",
            "| disturbance | image px | focal px | mm/px at goal | half FOV deg |"
            " goal off axis deg (L, R) | working space off axis deg |",
            "|---|---|---|---|---|---|---|",
        ]
        for k, g in geo.items():
            lines.append(
                f"| {k} | {g['width_px']} x {g['height_px']} | {g['focal_px']:.0f} |"
                f" {g['mm_per_px_at_goal']:.2f} | {g['half_fov_deg'][0]:.1f} x"
                f" {g['half_fov_deg'][1]:.1f} | {g['goal_off_axis_deg'][0]:.1f},"
                f" {g['goal_off_axis_deg'][1]:.1f} | {g['workspace_off_axis_deg']:.1f} |"
            )
    lines += ["", f"Wall time {res.get('wall_s', '-')} s."]
    return "\n".join(lines) + "\n"


def plot(res: dict[str, Any], path: str) -> None:
    """|error| per coordinate over the cycles, one curve per trial; a row per table row,
    the controllers in colour (paper: blue, online: orange)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = res["rows"]
    fig, axes = plt.subplots(
        len(rows), 3, figsize=(11, 2.3 * len(rows) + 0.6), sharex=True, squeeze=False
    )
    colours = {"paper": "tab:blue", "online": "tab:orange"}
    for ri, r in enumerate(rows):
        stop = r["spec"].get("stop_mm")
        for v, vv in r["variants"].items():
            for ti, t in enumerate(vv["trials"]):
                if not t["cycles"]:
                    continue
                E = np.abs(np.array([c["error_mm"] for c in t["cycles"]]))
                k = np.arange(len(E))
                for ax_i in range(3):
                    axes[ri, ax_i].semilogy(
                        k,
                        np.maximum(E[:, ax_i], 1e-3),
                        color=colours.get(v, "grey"),
                        alpha=0.55,
                        lw=1.0,
                        label=vv["label"] if ti == 0 and ax_i == 0 else None,
                    )
        for ax_i, coord in enumerate("XYZ"):
            ax = axes[ri, ax_i]
            if stop:
                ax.axhline(stop, color="k", ls="--", lw=0.8)
            ax.grid(True, which="both", alpha=0.25)
            ax.set_ylim(1e-2, 400)
            if ri == 0:
                ax.set_title(f"|d{coord}| mm")
            if ax_i == 0:
                ax.set_ylabel(r["key"], fontsize=8)
            if ri == len(rows) - 1:
                ax.set_xlabel("servo cycle")
        if ri == 0:
            axes[0, 0].legend(fontsize=7, loc="upper right")
    fig.suptitle(res.get("title") or res["experiment"], fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def _save(res: dict[str, Any], run_dir: str, name: str) -> None:
    with open(os.path.join(run_dir, f"{name}.json"), "w") as fh:
        json.dump(res, fh, indent=1)


def write_outputs(res: dict[str, Any], run_dir: str, docs_dir: str | None = None) -> list[str]:
    """JSON, markdown and PNG into ``run_dir`` (and the PNG and markdown to ``docs_dir``)."""
    name = res["experiment"]
    _save(res, run_dir, name)
    md = os.path.join(run_dir, f"{name}.md")
    with open(md, "w") as fh:
        fh.write(markdown(res))
    png = os.path.join(run_dir, f"{name}.png")
    plot(res, png)
    out = [os.path.join(run_dir, f"{name}.json"), md, png]
    if docs_dir:
        os.makedirs(docs_dir, exist_ok=True)
        for p in (md, png):
            shutil.copy(p, os.path.join(docs_dir, os.path.basename(p)))
    return out


def print_table(console: Console, res: dict[str, Any]) -> None:
    t = Table(title=res.get("title") or res["experiment"])
    t.add_column("row")
    t.add_column("paper")
    for v in res["config"]["variants"]:
        t.add_column(f"{v['label']}: ok, cycles, error median (max)")
    for r in res["rows"]:
        p = r["paper"] or {}
        cells = [r["key"], f"{p.get('cycles', '')} {_paper_tri(p.get('error_mm'))}"]
        for v in res["config"]["variants"]:
            vv = r["variants"].get(v["name"])
            if not vv:
                cells.append("-")
                continue
            s = vv["summary"]
            cells.append(
                f"{_rate(s)}, {_cyc(s['cycles'])}, {_tri(s['error_mm'], 'median')}"
                f" ({_tri(s['error_mm'], 'max')})"
            )
        t.add_row(*cells)
    console.print(t)


TABLES: dict[str, tuple[str, Callable[..., list[Row]]]] = {
    "table1": ("Table 1: calibrations with 225, 45, 8 samples; s = 0.5, 11 cycles", table1_rows),
    "table2": ("Table 2: servo factor s; cycles until < 2 mm in each coordinate", table2_rows),
    "table3": ("Table 3: head disturbed after calibration; s = 0.5, until < 4 mm", table3_rows),
}
