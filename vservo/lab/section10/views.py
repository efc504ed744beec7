"""What the disturbed cameras see, from the scene model (ground truth, experiment side),
and everything checked before anything moves: parameters, cameras, goals, start places."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from vservo.cell import WORKING_SPACE
from vservo.lab.detection import FOCUS_M
from vservo.lab.section10.config import (
    GOAL_BASE_M,
    MIN_START_DISTANCE_M,
    VIEW_MARGIN_PX,
    BenchConfig,
    Disturbance,
    Row,
    Section10Error,
    validate,
)
from vservo.lab.section10.goals import GoalSpec, trial_goals
from vservo.vs import project

__all__ = [
    "Plan",
    "ViewGeometry",
    "check_views",
    "goal_in_view",
    "hand_points",
    "path_problem",
    "pick_camera",
    "preflight",
    "start_places",
    "view_geometry",
]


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
    focal_m: float = 0.017
    pixel_pitch_m: float = 0.0
    f_number: float = 1.4
    focus_m: float = FOCUS_M[0]
    """The head's focus distance (the cell's at start: a disturbance leaves it)."""

    def blur_sigma_px(self, p: np.ndarray) -> float:
        """The larger defocus blur (Gaussian sigma, px) of a point ``p`` (3,) in either
        image: the thin-lens model the camera simulation renders with."""
        from sim_robot.render.defocus import blur_sigma_px

        out = 0.0
        for P in self.P:
            depth = float(P[2] @ np.append(np.asarray(p, dtype=float), 1.0))
            sigma = blur_sigma_px(
                np.array(depth), self.focus_m, self.focal_m, self.pixel_pitch_m, self.f_number
            )
            out = max(out, float(sigma))
        return out

    def hand_margin_px(self, p: np.ndarray) -> float:
        """Smallest distance (px) of the fingers at ``p`` inside either image (< 0: outside)."""
        pts = hand_points(p)
        m = float("inf")
        for P in self.P:
            uv = project(P, pts)
            m = min(
                m,
                float(uv[:, 0].min()),
                float(uv[:, 1].min()),
                float(self.width_px - 1 - uv[:, 0].max()),
                float(self.height_px - 1 - uv[:, 1].max()),
            )
        return m

    def point_margin_px(self, p: np.ndarray) -> float:
        """Smallest distance (px) of the point ``p`` (3,) inside either image (< 0: outside)."""
        m = float("inf")
        for P in self.P:
            u, v = project(P, np.asarray(p, dtype=float))
            m = min(m, float(u), float(v), self.width_px - 1 - u, self.height_px - 1 - v)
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
        g = project(ct.P, goal)
        goal_px.append(g.tolist())
        goal_deg.append(math.degrees(math.atan(math.hypot(g[0] - cx, g[1] - cy) / fx)))
        margin = min(margin, g[0], g[1], ct.width_px - 1 - g[0], ct.height_px - 1 - g[1])
        uv = project(ct.P, corners)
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
        focal_m=d.focal_m,
        pixel_pitch_m=spec.pixel_pitch_m,
        f_number=cfg.f_number,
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


def goal_in_view(views: Sequence[ViewGeometry], p: np.ndarray) -> bool:
    """The light spot at ``p`` and the fingers of a hand tip there at least
    :data:`VIEW_MARGIN_PX` inside both images under every disturbance."""
    return all(
        v.point_margin_px(p) >= VIEW_MARGIN_PX and v.hand_margin_px(p) >= VIEW_MARGIN_PX
        for v in views
    )


def _goal_text(goal: np.ndarray) -> str:
    if np.allclose(goal, GOAL_BASE_M):
        return "the goal (the working-space centre)"
    return "the goal (" + ", ".join(f"{v:.3f}" for v in goal) + ") m"


def check_views(
    rows: Sequence[Row], camera: str, goal: np.ndarray = GOAL_BASE_M
) -> dict[str, ViewGeometry]:
    """The geometry of every distinct disturbance (its goal figures for ``goal``); refuses
    one that loses the goal, or the hand at a goal other than the centre."""
    out: dict[str, ViewGeometry] = {}
    for r in rows:
        key = r.disturbance.label()
        if key in out:
            continue
        g = view_geometry(camera, r.disturbance, goal)
        if g.goal_margin_px < VIEW_MARGIN_PX:
            raise Section10Error(
                f"row {r.key!r}: with {key} {_goal_text(goal)} projects to "
                f"{[[round(v) for v in p] for p in g.goal_px]} px, outside the "
                f"{g.width_px} x {g.height_px} images of the {camera!r} cameras (margin "
                f"{VIEW_MARGIN_PX:g} px); use a smaller disturbance or VSERVO_CAMERA=wide"
                " (--camera wide)"
            )
        if not np.allclose(goal, GOAL_BASE_M) and g.hand_margin_px(goal) < VIEW_MARGIN_PX:
            raise Section10Error(
                f"row {r.key!r}: with {key} the fingers of a hand at {_goal_text(goal)} reach "
                f"{g.hand_margin_px(goal):.0f} px from the border of the {camera!r} cameras'"
                f" images (at least {VIEW_MARGIN_PX:g} px needed); give a goal nearer the"
                " working-space centre, a smaller disturbance or --camera wide"
            )
        out[key] = g
    return out


def pick_camera(rows: Sequence[Row], camera: str, goal: np.ndarray = GOAL_BASE_M) -> str:
    """``auto``: standard if it keeps the goal and the whole working space in view."""
    if camera != "auto":
        return camera
    for r in rows:
        g = view_geometry("standard", r.disturbance, goal)
        if g.goal_margin_px < VIEW_MARGIN_PX or not g.workspace_in_view:
            return "wide"
    return "standard"


MAX_BLUR_SIGMA_PX = 2.5
"""Defocus (Gaussian sigma, px) beyond which the hand-tip detector's edges are not
trusted: the field of sharp view at this zoom ends there."""
PATH_POINTS = 21


def path_problem(views: Sequence[ViewGeometry], start: np.ndarray, goal: np.ndarray) -> str | None:
    """What will fail on the straight way from ``start`` to ``goal`` (3,), or None: the
    fingers nearer the border of either image than :data:`VIEW_MARGIN_PX`, or the hand
    blurred beyond :data:`MAX_BLUR_SIGMA_PX` (outside the field of sharp view at the
    zoom), at any of :data:`PATH_POINTS` points of it, under any of ``views``."""
    a, b = np.asarray(start, dtype=float), np.asarray(goal, dtype=float)
    for t in np.linspace(0.0, 1.0, PATH_POINTS):
        p = a + t * (b - a)
        where = (
            f"{t * 100:.0f} % of the way from the start to the goal, at "
            + ", ".join(f"{v:.3f}" for v in p)
            + " m"
        )
        for v in views:
            m = v.hand_margin_px(p)
            if m < VIEW_MARGIN_PX:
                return (
                    f"the fingers come {m:.0f} px from the image border (at least "
                    f"{VIEW_MARGIN_PX:g} px needed) {where}, with {v.disturbance.label()}"
                )
            blur = v.blur_sigma_px(p)
            if blur > MAX_BLUR_SIGMA_PX:
                return (
                    f"the hand is blurred by {blur:.1f} px (sigma; at most "
                    f"{MAX_BLUR_SIGMA_PX:g} px: outside the field of sharp view at focal "
                    f"{v.focal_m * 1e3:.1f} mm, focus {v.focus_m:.2f} m) {where}, with "
                    f"{v.disturbance.label()}"
                )
    return None


def start_places(
    n: int, seed: int, views: Sequence[ViewGeometry], goal: np.ndarray = GOAL_BASE_M
) -> tuple[np.ndarray, int]:
    """``n`` seeded random places in the working space, each at least
    :data:`MIN_START_DISTANCE_M` from its trial's goal, with the fingers in view of both
    cameras and in the field of sharp view under every disturbance all the way to the goal
    (:func:`path_problem`); returns them and how many draws were refused for that.

    ``goal`` is one goal (3,) for every trial or one per trial (n, 3); with one goal the
    places are those of every earlier run with the same seed.
    """
    goals = np.broadcast_to(np.asarray(goal, dtype=float), (n, 3))
    rng = np.random.default_rng(seed)
    out: list[np.ndarray] = []
    refused = 0
    for _ in range(10000 * n):
        p = rng.uniform(WORKING_SPACE.lo, WORKING_SPACE.hi)
        if np.linalg.norm(p - goals[len(out)]) < MIN_START_DISTANCE_M:
            continue
        if path_problem(views, p, goals[len(out)]) is not None:
            refused += 1
            continue
        out.append(p)
        if len(out) == n:
            return np.array(out), refused
    raise Section10Error(
        f"only {len(out)} of {n} start places in the working space keep the hand in view; "
        "the disturbance is too large for these cameras"
    )


@dataclass
class Plan:
    """What :func:`preflight` settled before anything moves."""

    camera: str
    """The camera profile (``auto`` resolved)."""
    views: dict[str, ViewGeometry]
    """The cameras' geometry per disturbance (goal figures: the fixed goal or the centre)."""
    goals: np.ndarray
    """(trials, 3) each trial's goal, base frame, m (the same row for a fixed goal)."""
    starts: np.ndarray
    """(trials, 3) each trial's start place, base frame, m."""
    refused_starts: int
    """Random start places redrawn because the hand would have been out of view."""
    refused_goals: int
    """Random goals redrawn because the light spot or the hand there was out of view."""


def preflight(rows: Sequence[Row], cfg: BenchConfig) -> Plan:
    """Everything checked before anything moves: parameters, the cameras that keep every
    goal in view under every disturbance, the goals (each: the light spot and the hand
    there in view of both cameras) and start places with the hand in view."""
    validate(rows, cfg)
    spec: GoalSpec = cfg.goal
    fixed = None if spec.random else spec.fixed_m()
    camera = pick_camera(rows, cfg.camera, GOAL_BASE_M if fixed is None else fixed)
    views = check_views(rows, camera, GOAL_BASE_M if fixed is None else fixed)
    vs = list(views.values())
    goals, refused_goals = trial_goals(spec, cfg.trials, cfg.seed, lambda p: goal_in_view(vs, p))
    starts, refused = start_places(cfg.trials, cfg.seed, vs, goals)
    return Plan(camera, views, goals, starts, refused, refused_goals)
