"""Where the hand is sent: the working-space centre (the paper's goal), one goal given
(``--goal X,Y,Z``), or a seeded random goal per trial (``--random-goals``), each marked by
the light spot. Pure geometry: the checks against the cameras are in :mod:`.views`.

Goals stay :data:`GOAL_MARGIN_M` inside every face of the working space (the goal box): the
start places fill the whole working space, so a goal on a face would put half the
approaches outside it, and the servo overshoots by up to a few millimetres (Table 2); the
light spot (8 mm) and the fingers around the hand tip then stay inside the space the
cameras were aimed at and the arm's box (the working space grown by 60 mm) with room left.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from vservo.cell import WORKING_SPACE, WorkingSpace
from vservo.lab.section10.errors import Section10Error

__all__ = [
    "GOAL_BASE_M",
    "GOAL_MARGIN_M",
    "GOAL_SEED_STREAM",
    "GoalSpec",
    "box_text",
    "draw_goals",
    "goal_box",
    "trial_goals",
    "validate_goal",
]

GOAL_BASE_M = np.array(WORKING_SPACE.centre_base_m)
"""The paper's goal: the working-space centre."""
GOAL_MARGIN_M = 0.02
"""Goals keep 20 mm inside every face of the working space: the goal box is
160 x 360 x 160 mm, X 0.47..0.63, Y -0.18..0.18, Z 0.37..0.53 m in the base frame."""
GOAL_SEED_STREAM = 0x60A1
"""Random goals come from their own stream of ``--seed`` (the start places have theirs)."""


@dataclass(frozen=True)
class GoalSpec:
    """The goals of a run: the centre (default), a fixed goal, or random goals."""

    base_m: tuple[float, float, float] | None = None
    """A fixed goal (m, base frame); None: the working-space centre (or random goals)."""
    random: bool = False
    """One seeded random goal per trial, uniform in the goal box."""
    margin_m: float = GOAL_MARGIN_M
    """How far inside each face of the working space goals must be (m)."""

    @property
    def centre(self) -> bool:
        return self.base_m is None and not self.random

    def fixed_m(self) -> np.ndarray:
        """(3,) the one goal of every trial (the centre unless given); random goals: error."""
        if self.random:
            raise Section10Error("random goals have no single goal; use trial_goals()")
        return GOAL_BASE_M.copy() if self.base_m is None else np.array(self.base_m, float)

    def label(self) -> str:
        if self.random:
            return f"random goals ({self.margin_m * 1e3:g} mm inside the working space)"
        if self.base_m is None:
            return "goal = working-space centre"
        return "goal (" + ", ".join(f"{v:.3f}" for v in self.base_m) + ") m"


def goal_box(margin_m: float = GOAL_MARGIN_M) -> WorkingSpace:
    """The working space shrunk by ``margin_m`` on every side: where goals may be."""
    return WORKING_SPACE.grown(-margin_m)


def box_text(box: WorkingSpace) -> str:
    """``X 0.470..0.630, Y -0.180..0.180, Z 0.370..0.530 m``."""
    return (
        ", ".join(
            f"{c} {lo:.3f}..{hi:.3f}" for c, lo, hi in zip("XYZ", box.lo, box.hi, strict=True)
        )
        + " m"
    )


def validate_goal(spec: GoalSpec) -> None:
    """Refuse a goal outside the goal box, a margin out of range, or both modes at once."""
    half = min(WORKING_SPACE.size_m) / 2
    if not (math.isfinite(spec.margin_m) and 0.0 <= spec.margin_m < half):
        raise Section10Error(
            f"the goal margin must be in [0, {half * 1e3:g}) mm, got {spec.margin_m * 1e3:g} mm"
        )
    if spec.base_m is None:
        return
    if spec.random:
        raise Section10Error("--goal and --random-goals exclude each other: give one of them")
    p = np.asarray(spec.base_m, dtype=float)
    if p.shape != (3,) or not np.all(np.isfinite(p)):
        raise Section10Error(
            f"--goal must be three finite numbers X,Y,Z in metres, got {spec.base_m}"
        )
    box = goal_box(spec.margin_m)
    if not box.contains(p, tol_m=1e-9):
        raise Section10Error(
            "--goal " + ",".join(f"{v:g}" for v in p) + " m is outside the goal box "
            f"{box_text(box)} (the working space, base frame, shrunk by "
            f"{spec.margin_m * 1e3:g} mm so the light spot and the hand stay in view); "
            "give a goal inside it"
        )


def draw_goals(
    n: int,
    seed: int,
    margin_m: float = GOAL_MARGIN_M,
    accept: Callable[[np.ndarray], bool] | None = None,
    max_draws_per_goal: int = 1000,
) -> tuple[np.ndarray, int]:
    """(n, 3) goals uniform in the goal box from ``seed``'s goal stream, and how many draws
    ``accept`` refused (e.g. the light spot out of view under a disturbance); redrawing
    keeps them uniform over the accepted part of the box."""
    box = goal_box(margin_m)
    rng = np.random.default_rng((seed, GOAL_SEED_STREAM))
    out: list[np.ndarray] = []
    refused = 0
    for _ in range(max_draws_per_goal * n):
        p = rng.uniform(box.lo, box.hi)
        if accept is not None and not accept(p):
            refused += 1
            continue
        out.append(p)
        if len(out) == n:
            return np.array(out), refused
    raise Section10Error(
        f"only {len(out)} of {n} random goals in the goal box {box_text(box)} keep the light "
        "spot and the hand in view of both cameras; use a smaller disturbance or --camera wide"
    )


def trial_goals(
    spec: GoalSpec,
    n: int,
    seed: int,
    accept: Callable[[np.ndarray], bool] | None = None,
) -> tuple[np.ndarray, int]:
    """(n, 3) the goal of each trial and the random draws refused (0 for a fixed goal)."""
    validate_goal(spec)
    if spec.random:
        return draw_goals(n, seed, spec.margin_m, accept)
    return np.tile(spec.fixed_m(), (n, 1)), 0
