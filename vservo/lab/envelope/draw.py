"""The envelope's (disturbance, start) pairs: seeded random head disturbances over the
whole envelope of issue 10 and a random start place for each, every pair checked against
the true cameras (the scene model) before anything moves.

A pair is kept when, under its disturbance, the light spot at the goal (the working-space
centre) and the fingers of a hand there are in view of both cameras, the fingers at the
start place are too, and nothing on the straight path from the start to the goal would
lose the hand or blur it beyond the detector (``section10.views.path_problem``: the
image border, the field of sharp view at the zoom). A disturbance that loses the goal is redrawn (a
large pan with a zoom-in turns the goal out of even the wide cameras' field); a start
place that fails is redrawn for the same disturbance. Every redraw is counted by reason:
the benchmark reports what it could not ask of the servo.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from vservo.cell import WORKING_SPACE
from vservo.lab.section10 import (
    GOAL_BASE_M,
    MIN_START_DISTANCE_M,
    VIEW_MARGIN_PX,
    Disturbance,
    Row,
    Section10Error,
    ServoSpec,
    ViewGeometry,
    goal_in_view,
    pick_camera,
    view_geometry,
)
from vservo.lab.section10.views import path_problem

__all__ = [
    "DISTURBANCE_SEED_STREAM",
    "FOCAL_RANGE_MM",
    "PAN_RANGE_DEG",
    "PATH_POINTS",
    "REFUSED_BLUR",
    "REFUSED_GOAL",
    "REFUSED_NO_START",
    "REFUSED_PATH",
    "REFUSED_START",
    "START_SEED_STREAM",
    "TILT_RANGE_DEG",
    "Draw",
    "Pair",
    "draw_disturbance",
    "draw_pairs",
    "path_margin_px",
    "path_points",
    "row_of",
]

PAN_RANGE_DEG = (-25.0, 25.0)
TILT_RANGE_DEG = (-8.0, 8.0)
FOCAL_RANGE_MM = (-6.0, 5.0)
"""The envelope of issue 10: pan, tilt and focal-length change (nominal 17 mm) after
calibration, each drawn uniformly."""
DISTURBANCE_SEED_STREAM = 0xE1
START_SEED_STREAM = 0xE2
"""Disturbances and start places come from their own streams of ``--seed``."""
PATH_POINTS = 21
"""Points of the straight path start -> goal the fingers' margin is reported over (the
path itself is checked by ``section10.views.path_problem``)."""
MAX_START_DRAWS = 2000
"""Start places tried per disturbance before the disturbance itself is redrawn."""
MAX_DRAWS_PER_PAIR = 100
"""Disturbances tried per pair asked for before the run is refused."""
REFUSED_GOAL = "disturbance: goal out of view"
REFUSED_NO_START = "disturbance: no start place"
REFUSED_START = "start: hand out of view"
REFUSED_PATH = "path: the hand leaves the view on the way"
REFUSED_BLUR = "path: the hand outside the field of sharp view"
"""The reasons draws are refused for, as counted in :attr:`Draw.refused`."""


@dataclass(frozen=True, eq=False)
class Pair:
    """One (disturbance, start) pair of the benchmark, checked before anything moves."""

    index: int
    disturbance: Disturbance
    start_base_m: np.ndarray
    """(3,) the start place of the hand tip, base frame, m."""
    view: ViewGeometry = field(repr=False)
    """The true cameras under the disturbance (goal figures: the working-space centre)."""
    start_margin_px: float
    """The fingers at the start: smallest distance inside either image (px)."""
    path_margin_px: float
    """... and the smallest along the straight path to the goal (px)."""

    def summary(self) -> dict[str, Any]:
        """The pair for the JSON: disturbance, start, camera geometry summary."""
        start = self.start_base_m
        return {
            "index": self.index,
            "disturbance": asdict(self.disturbance),
            "label": self.disturbance.label(),
            "start_base_m": start.tolist(),
            "start_distance_mm": float(np.linalg.norm(start - GOAL_BASE_M) * 1e3),
            "geometry": self.view.summary()
            | {
                "start_hand_margin_px": self.start_margin_px,
                "path_hand_margin_px": self.path_margin_px,
            },
        }


@dataclass
class Draw:
    """What :func:`draw_pairs` settled: the camera profile, the pairs, the redraws."""

    camera: str
    pairs: list[Pair]
    refused: Counter[str]
    """Draws refused, by reason (``REFUSED_*``): disturbances that lose the goal or leave
    no start place, start places that lose the hand at the start or on the way."""
    refused_disturbances: list[dict[str, Any]]
    """The disturbances refused (for the map): ``disturbance`` and ``reason``."""

    def refused_summary(self) -> dict[str, Any]:
        return {
            "by_reason": dict(self.refused),
            "disturbances": self.refused_disturbances,
        }


def draw_disturbance(rng: np.random.Generator) -> Disturbance:
    """One disturbance uniform over the envelope (rounded to 0.01 deg / 0.01 mm, so the
    labels in the reports are the disturbances run)."""
    pan, tilt, focal = rng.uniform(
        (PAN_RANGE_DEG[0], TILT_RANGE_DEG[0], FOCAL_RANGE_MM[0]),
        (PAN_RANGE_DEG[1], TILT_RANGE_DEG[1], FOCAL_RANGE_MM[1]),
    )
    return Disturbance(round(float(pan), 2), round(float(tilt), 2), round(float(focal), 2))


def path_points(start: np.ndarray, goal: np.ndarray, n: int = PATH_POINTS) -> np.ndarray:
    """(n, 3) points evenly along the straight path from ``start`` to ``goal``, both ends in."""
    t = np.linspace(0.0, 1.0, n)[:, None]
    return np.asarray(start, dtype=float) + t * (np.asarray(goal, dtype=float) - start)


def path_margin_px(views: Sequence[ViewGeometry], start: np.ndarray, goal: np.ndarray) -> float:
    """The fingers' smallest distance inside any image along the straight path (px)."""
    return min(v.hand_margin_px(p) for v in views for p in path_points(start, goal))


def _goal_problem(view: ViewGeometry) -> str | None:
    if not goal_in_view([view], GOAL_BASE_M):
        return (
            f"goal out of view: the light spot or a hand at the goal is "
            f"{min(view.goal_margin_px, view.hand_margin_px(GOAL_BASE_M)):.0f} px from an image"
            f" border of the {view.camera!r} cameras (at least {VIEW_MARGIN_PX:g} px needed)"
        )
    # The goal itself as a path of one point: a hand there outside the field of sharp view
    # would refuse every start place.
    at_goal = path_problem([view], GOAL_BASE_M, GOAL_BASE_M)
    return None if at_goal is None else f"goal out of view: {at_goal}"


def _start_for(
    rng: np.random.Generator, view: ViewGeometry, refused: Counter[str]
) -> tuple[np.ndarray, float, float] | None:
    """A start place for ``view``'s disturbance with its start and path margins, or None."""
    for _ in range(MAX_START_DRAWS):
        p = rng.uniform(WORKING_SPACE.lo, WORKING_SPACE.hi)
        if np.linalg.norm(p - GOAL_BASE_M) < MIN_START_DISTANCE_M:
            continue  # not a refusal: a trial should have work to do
        m = view.hand_margin_px(p)
        if m < VIEW_MARGIN_PX:
            refused[REFUSED_START] += 1
            continue
        why = path_problem([view], p, GOAL_BASE_M)
        if why is not None:
            refused[REFUSED_BLUR if "blurred" in why else REFUSED_PATH] += 1
            continue
        return p, m, path_margin_px([view], p, GOAL_BASE_M)
    return None


def row_of(d: Disturbance, samples: int, spec: ServoSpec) -> Row:
    """A Section-10 row for one disturbance (for the camera pick and the validation)."""
    return Row(key=d.label(), samples=samples, disturbance=d, spec=spec)


def draw_pairs(
    n: int, seed: int, camera: str = "auto", samples: int = 45, spec: ServoSpec | None = None
) -> Draw:
    """``n`` seeded (disturbance, start) pairs over the envelope, each checked against the
    true cameras of one profile for the whole run (``auto``: ``section10.pick_camera``
    over the first ``n`` disturbances drawn). The first pairs of a run do not depend on
    ``n`` unless the camera pick does."""
    if n < 1:
        raise Section10Error(f"--trials must be at least 1, got {n}")
    spec = spec or ServoSpec(stop_mm=1.0)
    rng_d = np.random.default_rng((seed, DISTURBANCE_SEED_STREAM))
    rng_s = np.random.default_rng((seed, START_SEED_STREAM))
    first = [draw_disturbance(rng_d) for _ in range(n)]
    cam = pick_camera([row_of(d, samples, spec) for d in first], camera)
    out = Draw(cam, [], Counter(), [])
    for k in range(MAX_DRAWS_PER_PAIR * n):
        d = first[k] if k < n else draw_disturbance(rng_d)
        try:
            view = view_geometry(cam, d)
        except Section10Error as exc:
            raise Section10Error(f"--camera {camera!r}: {exc}") from None
        reason = _goal_problem(view)
        start = None if reason else _start_for(rng_s, view, out.refused)
        if start is None:
            out.refused[REFUSED_GOAL if reason else REFUSED_NO_START] += 1
            reason = reason or (
                f"no start place in {MAX_START_DRAWS} draws keeps the hand in view on the way"
            )
            out.refused_disturbances.append({"disturbance": asdict(d), "reason": reason})
            continue
        p, m_start, m_path = start
        out.pairs.append(Pair(len(out.pairs), d, p, view, m_start, m_path))
        if len(out.pairs) == n:
            return out
    raise Section10Error(
        f"only {len(out.pairs)} of {n} disturbances over the envelope keep the goal and a "
        f"start place in view of the {cam!r} cameras; use --camera wide"
    )
