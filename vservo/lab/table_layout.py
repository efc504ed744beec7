"""Layouts of the table's objects for experiments: every object with a grasp the arm can
make (evaluation side: it reads the scene's true shapes and uses the arm's model).

A layout is {object name: (x, y, yaw_deg)} in the base frame. It is *graspable* when each
object has at least one side grasp (:mod:`vservo.handling.grasp_plan`, on the objects'
true outlines) whose hand footprint misses every other object and whose grasp and transit
poses the arm's nominal IK reaches -- what the grasp job will find from the overhead
image, give or take its measurement. :func:`random_layout` draws such layouts (seeded) in
the objects area; :func:`layout_problems` says, per object, why one is not.

``python -m vservo.lab.table_layout [--seed S] [--tries N]`` prints a random layout and the
default one's problems.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Mapping, Sequence
from functools import cache

import numpy as np

from services.arm_driver.config import ArmConfig
from sim_robot.kinematics import ArmKinematics, IkResult
from sim_robot.scene import SceneConfig, nominal_arm_model
from sim_robot.scene.objects import DEFAULT_LAYOUT, TABLE_OBJECTS, TableObject
from vservo.cell import GRASP, OBJECTS_AREA
from vservo.cell.handling import quat_matrix
from vservo.handling.grasp_plan import (
    FOOTPRINT_MARGIN_M,
    GraspPlan,
    plans_on_table,
    table_directions,
)
from vservo.vision.grasp import long_edge_angles

__all__ = ["Layout", "default_layout", "graspable_plans", "layout_problems", "random_layout"]

Layout = dict[str, tuple[float, float, float]]
SEEN_GROWTH_M = 0.02
"""The footprint check here is on the true outlines; the job's is on the regions seen from
above, larger by the objects' sides in perspective and the segmentation (up to ~10 mm at
the area's corners, and the job's plan follows the seen outline): a random layout counts
as graspable only with this much to spare (12 mm was not enough in 1 of 14 grasps)."""
DEFAULT_GROWTH_M = 0.012
"""The cell's default layout (all seven objects: they do not fit with 20 mm) is checked
with this; measured on the cell: 7 of 7 grasped at the first attempt."""
REACH_SPARE_M = 0.01
"""The grasp must also be reachable this much farther from the base (the job's plan is a
few millimetres off the true one; near the edge of the reach that decides)."""
TRANSIT_M = 0.22
"""As the grasp job moves over the objects (services.controller.jobs.grasping)."""
LIMIT_SPARE_DEG = 1.0
"""Beyond the arm driver's own joint margin: a grasp whose wrist the nominal IK puts at the
margin is refused by the driver for the job's plan a few millimetres off (measured: joint 5
at -115.8 deg against 115 allowed, the layout had counted it reachable)."""
CONDITION_SPARE = 0.9
"""Of the driver's singularity limit (condition 30): a grasp the layout took had the way
down refused at 35."""
_BY_NAME = {o.name: o for o in TABLE_OBJECTS}


@cache
def _kinematics() -> ArmKinematics:
    return ArmKinematics(nominal_arm_model(SceneConfig()))


def default_layout() -> Layout:
    """The layout the cell starts with, in the base frame."""
    ax, ay = OBJECTS_AREA.centre_base_m
    return {n: (ax + dx, ay + dy, yaw) for n, (dx, dy, yaw) in DEFAULT_LAYOUT.items()}


def outline_base(obj: TableObject, pose: tuple[float, float, float]) -> np.ndarray:
    """(K, 2) the object's footprint on the table at ``pose``."""
    x, y, yaw = pose
    c, s = math.cos(math.radians(yaw)), math.sin(math.radians(yaw))
    return obj.outline_m() @ np.array([[c, s], [-s, c]]) + np.array([x, y])


_REACH: dict[tuple[float, float, float], bool] = {}


def _reachable(p: GraspPlan, q_park: np.ndarray) -> bool:
    """Whether the nominal IK reaches the grasp and its transit pose (cached on the tip's
    place to the millimetre and the fingers' direction to the degree)."""
    key = (round(float(p.tip_base_m[0]), 3), round(float(p.tip_base_m[1]), 3),
           round(math.degrees(math.atan2(float(p.u_base[1]), float(p.u_base[0])))))  # fmt: skip
    if key not in _REACH:
        kin = _kinematics()
        R = quat_matrix(p.quat_tip_base)
        # As the arm driver solves them: the transit from the park pose, the way down from
        # the transit's joints.
        over = kin.ik_nearest(p.above(TRANSIT_M - GRASP.height_m), R, q_park)
        radial = np.array([p.tip_base_m[0], p.tip_base_m[1], 0.0])
        farther = p.tip_base_m + REACH_SPARE_M * radial / float(np.linalg.norm(radial))
        _REACH[key] = _inside(over) and all(
            _inside(kin.ik_nearest(t, R, over.q)) for t in (p.tip_base_m, farther))
    return _REACH[key]


def _inside(r: IkResult) -> bool:
    """Converged, every joint clear of its limits by the arm driver's margin and a spare,
    and the arm's Jacobian as far from a singularity as the driver asks (with a spare)."""
    if not r.converged:
        return False
    kin = _kinematics()
    lo, hi = kin.joint_limits()
    cfg = ArmConfig()
    m = math.radians(cfg.joint_margin_deg + LIMIT_SPARE_DEG)
    if not bool(np.all((r.q >= lo + m) & (r.q <= hi - m))):
        return False
    return float(np.linalg.cond(kin.jacobian(r.q))) < CONDITION_SPARE * cfg.halt_condition


def graspable_plans(name: str, layout: Mapping[str, tuple[float, float, float]],
                    first_only: bool = False, growth_m: float = SEEN_GROWTH_M
                    ) -> tuple[list[GraspPlan], list[str]]:  # fmt: skip
    """The reachable free grasps of ``name`` in ``layout``, and why the others are not."""
    obj = _BY_NAME[name]
    outline = outline_base(obj, layout[name])
    centre = np.array(layout[name][:2])
    z = OBJECTS_AREA.table_z_base_m + GRASP.height_m
    if obj.outline[0] == "circle":
        edges = None
    else:
        edges = [np.array([math.cos(a), math.sin(a)]) for a in long_edge_angles(outline)]
    others = [outline_base(_BY_NAME[n], p) for n, p in layout.items() if n != name]
    plans, why = plans_on_table(outline, centre, table_directions(centre, edges), others, z,
                                margin_m=FOOTPRINT_MARGIN_M + growth_m)  # fmt: skip
    q_park = _park_q()
    ok = []
    for p in plans:
        if _reachable(p, q_park):
            ok.append(p)
            if first_only:
                break
        else:
            why.append(f"fingers at {p.turn_deg:+.0f} deg: out of the arm's reach")
    return ok, why


@cache
def _park_q() -> np.ndarray:
    from sim_robot.kinematics import R_DOWN
    from vservo.cell import WORKING_SPACE
    res = _kinematics().ik(np.array(WORKING_SPACE.centre_base_m), R_DOWN)
    return res.q


def layout_problems(layout: Mapping[str, tuple[float, float, float]],
                    min_gap_m: float = 0.025, growth_m: float = SEEN_GROWTH_M
                    ) -> dict[str, str]:  # fmt: skip
    """Object -> why it cannot be grasped (or overlaps another), for each that cannot."""
    out: dict[str, str] = {}
    names = list(layout)
    for i, a in enumerate(names):
        for b in names[i + 1:]:
            d = float(np.hypot(layout[a][0] - layout[b][0], layout[a][1] - layout[b][1]))
            if d < _radius(a) + _radius(b) + min_gap_m:
                out[a] = f"{d * 1e3:.0f} mm from {b}: they touch"
    for n in names:
        if n in out:
            continue
        if not OBJECTS_AREA.contains_xy(np.array(layout[n][:2]), _radius(n)):
            out[n] = "outside the objects area"
            continue
        plans, why = graspable_plans(n, layout, first_only=True, growth_m=growth_m)
        if not plans:
            out[n] = "; ".join(why)
    return out


def _radius(name: str) -> float:
    return float(np.linalg.norm(_BY_NAME[name].outline_m(), axis=1).max())


def random_layout(rng: np.random.Generator, names: Sequence[str] | None = None,
                  tries: int = 60, restarts: int = 30, pick: int | None = None
                  ) -> Layout:  # fmt: skip
    """A graspable layout of ``names`` (default: all; ``pick``: that many of them drawn at
    random) at random places and yaws in the objects area. The objects are added one at a
    time, the largest first, each re-drawn up to ``tries`` times until the layout so far
    stays graspable; a table that fills up so that the next one has no place is begun
    again (up to ``restarts`` times, then RuntimeError)."""
    names = list(names or _BY_NAME)
    if pick is not None:
        names = [str(n) for n in rng.choice(names, size=min(pick, len(names)), replace=False)]
    order = sorted(names, key=lambda n: -_radius(n))
    (cx, cy), (sx, sy) = OBJECTS_AREA.centre_base_m, OBJECTS_AREA.size_m
    stuck = ""
    for _ in range(restarts):
        layout: Layout = {}
        for n in order:
            r = _radius(n)
            for _ in range(tries):
                pose = (float(rng.uniform(cx - sx / 2 + r, cx + sx / 2 - r)),
                        float(rng.uniform(cy - sy / 2 + r, cy + sy / 2 - r)),
                        float(rng.uniform(-180.0, 180.0)))  # fmt: skip
                if not layout_problems(layout | {n: pose}):
                    layout[n] = pose
                    break
            else:
                stuck = f"{n} (placed: {', '.join(layout)})"
                break
        else:
            return {n: layout[n] for n in names}
    raise RuntimeError(f"no graspable layout after {restarts} tables; the last stuck at {stuck}")


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m vservo.lab.table_layout", description=__doc__)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--objects", type=int, default=5, help="objects on the table (of 7)")
    args = ap.parse_args(argv)
    print("default layout:", layout_problems(default_layout(), growth_m=DEFAULT_GROWTH_M)
          or "every object graspable")
    lay = random_layout(np.random.default_rng(args.seed), pick=args.objects)
    ax, ay = OBJECTS_AREA.centre_base_m
    for n, (x, y, yaw) in lay.items():
        print(f"    {n}: ({x - ax:+.3f}, {y - ay:+.3f}, {yaw:.0f}),")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
