"""The detection experiment over the head's envelope: the hand-tip detector with the head
disturbed (pan, tilt, zoom), the fingers cut by the image border and seen far off the optical
axis, in both camera profiles, against the true tip projected (evaluation side: ground truth).

In-process as :mod:`vservo.lab.detection`: per camera profile a realistic cell
(``SceneConfig(...).with_realism("on")``), its detectors set up at the nominal head (the
template acquired at the working-space centre, as the features service does at calibration);
then per head view (a disturbance of :data:`ENVELOPE`, set on ``CellPhysics`` as Section 10's
``view_geometry`` does) hand places in the working space, fingers down: random ones, three
aimed at each border of each image (the true tip a few pixels inside or outside it), two
aimed 20-35 deg off each optical axis, and a frame with the arm parked upright; the light
spot marks the goal (the working-space centre) as in Section 10. Each image is classed from
the truth (:func:`classify`; :data:`CLASSES`) and its detection scored (:func:`score`).

Targets (issue 10), for the classes where the tip must be found (:data:`MUST_FIND`):
detections >= 99 %, no wrong detection (> 2 px), median <= 0.3 px, max <= 1 px; where it may
not be (``tip_border``, ``finger_out``): no wrong detection, and a "not found" that names the
border ("border" and its side: left, right, top, bottom); without fingers in view: nothing
found. ``python -m vservo.lab.detection_views`` prints the tables (:func:`envelope_markdown`).
"""

from __future__ import annotations

import json
import math
import os
import time
from collections.abc import Sequence
from copy import deepcopy
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from vservo.cell import WORKING_SPACE
from vservo.lab.detection import FOCUS_M, open_detection_cell, write_json_and_markdown
from vservo.runtime.rundir import stamp_iso

__all__ = [
    "CLASSES",
    "ENVELOPE",
    "ENVELOPE_TARGETS",
    "MUST_FIND",
    "HeadView",
    "classify",
    "envelope_markdown",
    "envelope_views",
    "run_envelope_experiment",
    "score",
    "set_view",
]

ENVELOPE = {"pan_deg": (-25.0, 25.0), "tilt_deg": (-8.0, 8.0), "focal_delta_mm": (-6.0, 5.0)}
"""The head disturbances of Section 10's envelope benchmark (nominal focal length 17 mm)."""
ENVELOPE_TARGETS = {"detected_pct": 99.0, "wrong_pct": 0.0, "median_px": 0.3, "max_px": 1.0}
WRONG_PX = 2.0
"""A detection farther than this from the true tip is wrong."""
TIP_INSIDE_PX = 10.0
"""The tip must be found when it is at least this far inside the image (and both finger
ends at least half in view)."""
CLASSES = ("inside", "off_axis", "cut", "beyond_35", "finger_out", "tip_border", "no_hand",
           "parked_in_view")
"""inside: fingers wholly in view, tip < 20 deg off the axis; off_axis: 20-35 deg; cut: a
finger (or both) cut by the border, the tip >= 10 px inside, each finger end at least half in
view; beyond_35: wholly in view, > 35 deg (reported); finger_out: the tip >= 10 px inside but
a finger end less than half in view; tip_border: the tip < 10 px inside or outside, a finger
in view; no_hand: no finger in view; parked_in_view: the arm parked upright (fingers up) and
yet in view (reported: only a wrong detection counts)."""
MUST_FIND = ("inside", "off_axis", "cut")
MAY_FIND = ("finger_out", "tip_border")
NOMINAL_FOCAL_MM = 17.0
SIDE_MARGINS_PX = {"left": (-6.0, 40.0), "right": (-6.0, 40.0), "top": (4.0, 80.0),
                   "bottom": (-8.0, 22.0)}
"""Where the border-aimed places put the true tip: px inside that border (fingers point
down the image: the top border cuts them at the palm end, the bottom one at the tips)."""
SIDES = ("left", "right", "top", "bottom")
PER_SIDE = 3
"""Places aimed at each border of each camera per head view."""
AIM_TRIES = 40
"""Aims drawn along a border (or around the axis) until one's ray meets the working space."""


@dataclass(frozen=True)
class HeadView:
    """A head disturbance from the nominal pose (deg, deg, mm of focal length)."""

    pan_deg: float
    tilt_deg: float
    focal_delta_mm: float

    def label(self) -> str:
        return (f"pan {self.pan_deg:+.0f}, tilt {self.tilt_deg:+.0f}, "
                f"focal {NOMINAL_FOCAL_MM + self.focal_delta_mm:.0f} mm")


FIXED_VIEWS: tuple[HeadView, ...] = (
    HeadView(0.0, 0.0, 0.0),
    HeadView(-10.0, 5.0, 3.0),  # the issue's: a pan of the other sign, a tilt, a zoom-in
    HeadView(-25.0, -8.0, -6.0),
    HeadView(25.0, 8.0, 5.0),
    HeadView(-25.0, 8.0, 5.0),
    HeadView(25.0, -8.0, -6.0),
)


def envelope_views(n: int, seed: int) -> list[HeadView]:
    """The first ``n`` of :data:`FIXED_VIEWS` (nominal, the issue's, four corners of the
    envelope), then seeded uniform draws over :data:`ENVELOPE`."""
    rng = np.random.default_rng(seed)
    out = list(FIXED_VIEWS[:n])
    while len(out) < n:
        p, t, f = (float(rng.uniform(*ENVELOPE[k])) for k in ENVELOPE)
        out.append(HeadView(round(p, 1), round(t, 1), round(f, 1)))
    return out


def set_view(ph: Any, v: HeadView) -> None:
    """The head of ``ph`` (a CellPhysics) at nominal + ``v``, both focal lengths set."""
    import mujoco

    from sim_robot.scene import nominal_head

    pan0, tilt0, verg0 = nominal_head(ph.cfg)
    ph.set_head_q(pan0 + math.radians(v.pan_deg), tilt0 + math.radians(v.tilt_deg), verg0)
    f_m = (NOMINAL_FOCAL_MM + v.focal_delta_mm) * 1e-3
    ph.set_optics(f_m, f_m)
    mujoco.mj_forward(ph.model, ph.data)


# ------------------------------------------------------------------------ truth per image


def _finger_points(ph: Any) -> list[tuple[np.ndarray, np.ndarray]]:
    """Per finger: its outline's corners (N, 3) and 11 points across its end edge (11, 3),
    base frame (the bar box and the wedge mesh of the model)."""
    m, d = ph.model, ph.data
    out = []
    for side in ("left", "right"):
        pts = []
        bar = m.geom(f"finger_{side}_bar").id
        sx, sy, sz = m.geom_size[bar]
        box = np.array([[a * sx, b * sy, c * sz] for a in (-1, 1) for b in (-1, 1)
                        for c in (-1, 1)])
        pts.append(d.geom_xpos[bar] + box @ d.geom_xmat[bar].reshape(3, 3).T)
        wedge = m.geom(f"finger_{side}_wedge").id
        mid = int(m.geom_dataid[wedge])
        a, n = int(m.mesh_vertadr[mid]), int(m.mesh_vertnum[mid])
        v = np.asarray(m.mesh_vert[a : a + n], float)
        pts.append(d.geom_xpos[wedge] + v @ d.geom_xmat[wedge].reshape(3, 3).T)
        low = v[v[:, 2] > v[:, 2].max() - 1e-6]  # the end edge or face (fingers' far end)
        y = np.linspace(low[:, 1].min(), low[:, 1].max(), 11)
        edge = np.column_stack([np.full(11, low[:, 0].mean()), y, np.full(11, low[0, 2])])
        end = d.geom_xpos[wedge] + edge @ d.geom_xmat[wedge].reshape(3, 3).T
        out.append((np.vstack(pts), end))
    return out


def _margins(uv: np.ndarray, w: int, h: int) -> np.ndarray:
    """(N, 4) px inside the left, right, top, bottom borders of image points (N, 2)."""
    return np.column_stack([uv[:, 0], w - 1 - uv[:, 0], uv[:, 1], h - 1 - uv[:, 1]])


def classify(ph: Any, ct: Any, tip: np.ndarray) -> dict[str, Any]:
    """What the true camera ``ct`` shows of the hand (tip ``tip`` (3,), base frame): the
    class (:data:`CLASSES`), the true tip (px), its margin inside the image (px, < 0:
    outside), its angle off the optical axis (deg) and the borders the fingers cross."""
    w, h = ct.width_px, ct.height_px
    tip_uv = ct.image_points(tip)[0]
    tip_m = _margins(tip_uv[None, :], w, h)[0]
    fingers = [(ct.image_points(o), ct.image_points(e)) for o, e in _finger_points(ph)]
    outline = np.vstack([o for o, _ in fingers])
    m_out = _margins(outline, w, h)
    any_in = bool((m_out.min(axis=1) >= 0).any())
    end_in = [float((_margins(e, w, h).min(axis=1) >= 1.0).mean()) for _, e in fingers]
    crossed = [s for k, s in enumerate(SIDES) if m_out[:, k].min() < 1.0]
    if float(tip_m.min()) < TIP_INSIDE_PX:
        crossed = sorted(set(crossed) | {SIDES[int(np.argmin(tip_m))]}, key=SIDES.index)
    v = tip - ct.C_base_m
    angle = math.degrees(math.acos(float(np.clip(v @ ct.axis_base / np.linalg.norm(v), -1, 1))))
    if not any_in:
        cls = "no_hand"
    elif float(tip_m.min()) < TIP_INSIDE_PX:
        cls = "tip_border"
    elif min(end_in) < 0.5:
        cls = "finger_out"
    elif float(m_out.min()) < 1.0:
        cls = "cut"
    elif angle > 35.0:
        cls = "beyond_35"
    else:
        cls = "off_axis" if angle >= 20.0 else "inside"
    return {"class": cls, "tip_px": np.round(tip_uv, 3).tolist(),
            "tip_margin_px": round(float(tip_m.min()), 1), "off_axis_deg": round(angle, 1),
            "sides": crossed, "end_in_view": [round(x, 2) for x in end_in]}


def score(truth: dict[str, Any], r: Any) -> dict[str, Any]:
    """``truth`` (:func:`classify`) with the detection ``r`` (a PointResult) scored."""
    rec = dict(truth)
    err = math.hypot(r.x_px - truth["tip_px"][0], r.y_px - truth["tip_px"][1])
    cls = truth["class"]
    reason = r.reason.lower()
    rec.update(found=bool(r.found), error_px=round(err, 3) if r.found else None,
               reason=r.reason[:200], confidence=round(float(r.confidence), 3))
    rec["wrong"] = bool(r.found and (cls == "no_hand" or err > WRONG_PX))
    rec["border_named"] = bool(not r.found and "border" in reason)
    rec["side_named"] = bool(rec["border_named"] and any(s in reason for s in truth["sides"]))
    if cls in MUST_FIND:
        rec["problem"] = bool(not r.found or err > ENVELOPE_TARGETS["max_px"])
    elif cls in MAY_FIND:
        rec["problem"] = bool(rec["wrong"] or (not r.found and not rec["side_named"]))
    else:
        rec["problem"] = rec["wrong"]
    return rec


def summarise(recs: list[dict[str, Any]]) -> dict[str, Any]:
    """Counts and error statistics of records (one class or one view)."""
    must = [r for r in recs if r["class"] in MUST_FIND]
    found = [r for r in recs if r["found"] and not r["wrong"]]
    errs = np.array([r["error_px"] for r in (must if must else recs) if r["found"]], float)
    nf = [r for r in recs if not r["found"]]
    n = len(recs)
    detected = sum(r["found"] for r in recs)
    base = len(must) if must else n
    n_found = sum(r["found"] for r in (must if must else recs))
    return {
        "images": n, "must": len(must), "found": sum(r["found"] for r in must),
        "detected": detected,
        "detected_pct": round(100.0 * n_found / base, 2) if base else 0.0,
        "wrong": sum(r["wrong"] for r in recs),
        "wrong_pct": round(100.0 * sum(r["wrong"] for r in recs) / n, 2) if n else 0.0,
        "median_px": round(float(np.median(errs)), 3) if errs.size else None,
        "p95_px": round(float(np.percentile(errs, 95)), 3) if errs.size else None,
        "max_px": round(float(errs.max()), 3) if errs.size else None,
        "false": sum(r["found"] for r in recs if r["class"] == "no_hand"),
        "border_named": sum(r["border_named"] for r in nf),
        "side_named": sum(r["side_named"] for r in nf),
        "unexplained": sum(r["class"] in MAY_FIND and not r["side_named"] for r in nf),
        "problems": sum(r["problem"] for r in recs),
        "correct": len(found),
    }


# ------------------------------------------------------------------------ places and runs


def _ray_place(ct: Any, uv: np.ndarray, k1: float, rng: np.random.Generator) -> np.ndarray | None:
    """A random point of the working space on the viewing ray of pixel ``uv`` (2,) of the
    true camera ``ct`` (lens distortion undone), or None if the ray misses it."""
    from sim_robot.render import undistort_points

    xn = undistort_points(np.linalg.solve(ct.K, np.array([uv[0], uv[1], 1.0]))[:2], k1)
    d = ct.R_cam_base.T @ np.array([xn[0], xn[1], 1.0])
    lo, hi = np.asarray(WORKING_SPACE.lo), np.asarray(WORKING_SPACE.hi)
    with np.errstate(divide="ignore", invalid="ignore"):
        a, b = (lo - ct.C_base_m) / d, (hi - ct.C_base_m) / d
    t0, t1 = float(np.nanmax(np.minimum(a, b))), float(np.nanmin(np.maximum(a, b)))
    if not t1 > t0 > 0:
        return None
    return np.asarray(ct.C_base_m + rng.uniform(t0, t1) * d)


def _places(ph: Any, k1: float, n_random: int, rng: np.random.Generator) -> list[tuple[str, Any]]:
    """(how aimed, place (3,)) for one head view: random, at each border of each camera, off
    axis in each camera (places whose aim misses the working space left out)."""
    from sim_robot import names as N
    from sim_robot.truth import camera_matrices

    out: list[tuple[str, Any]] = [
        ("random", rng.uniform(WORKING_SPACE.lo, WORKING_SPACE.hi)) for _ in range(n_random)
    ]
    for cam in N.STEREO_CAMERAS:
        ct = camera_matrices(ph.model, ph.data, cam, k1)
        w, h = ct.width_px, ct.height_px
        for side, (m_lo, m_hi) in [*SIDE_MARGINS_PX.items()] * PER_SIDE:
            for _ in range(AIM_TRIES):  # along the border until the ray meets the space
                m, a = float(rng.uniform(m_lo, m_hi)), float(rng.uniform(0.05, 0.95))
                aim = {"left": (m, a * (h - 1)), "right": (w - 1 - m, a * (h - 1)),
                       "top": (a * (w - 1), m), "bottom": (a * (w - 1), h - 1 - m)}[side]
                p = _ray_place(ct, np.asarray(aim), k1, rng)
                if p is not None:
                    out.append((f"{cam} {side}", p))
                    break
        fx, cx, cy = float(ct.K[0, 0]), float(ct.K[0, 2]), float(ct.K[1, 2])
        for lo_deg, hi_deg in ((20.0, 27.0), (27.0, 35.0)):
            r = fx * math.tan(math.radians(float(rng.uniform(lo_deg, hi_deg))))
            for _ in range(AIM_TRIES):
                ang = float(rng.uniform(0, 2 * math.pi))
                uv = np.array([cx + r * math.cos(ang), cy + r * math.sin(ang)])
                inside = 20 <= uv[0] <= w - 21 and 20 <= uv[1] <= h - 21
                p = _ray_place(ct, uv, k1, rng) if inside else None
                if p is not None:
                    out.append((f"{cam} off axis", p))
                    break
    return out


def _view_records(
    cell: Any, dets: list[Any], view: HeadView, n_random: int, seed: int,
    dump_dir: str | None,
) -> list[dict[str, Any]]:  # fmt: skip
    """One record per image of one head view."""
    from sim_robot import names as N
    from sim_robot.kinematics import R_DOWN
    from sim_robot.truth import camera_matrices

    ph, k1 = cell.ph, float(cell.cfg.distortion_k1)
    rng = np.random.default_rng(seed)
    ph.reset_home()
    set_view(ph, view)
    ph.set_light_spot(np.asarray(cell.cfg.ws_centre_base_m))  # the goal, as in Section 10
    q = ph.arm_q()
    records: list[dict[str, Any]] = []
    for how, p in [*_places(ph, k1, n_random, rng), ("arm parked", None)]:
        if p is None:
            ph.set_arm_q(np.zeros(6))
        else:
            res = ph.kinematics.ik(p, R_DOWN, q, max_iter=300)
            if not res.converged:
                continue
            q = np.asarray(res.q)
            ph.set_arm_q(q)
        tip, _ = ph.hand_tip_pose()
        imgs = cell.renderer.render_stereo(ph.data, FOCUS_M, 0.5, rng)
        for cam, img, det in zip(N.STEREO_CAMERAS, imgs, dets, strict=True):
            truth = classify(ph, camera_matrices(ph.model, ph.data, cam, k1), tip)
            if p is None and truth["class"] != "no_hand":
                truth["class"] = "parked_in_view"
            t0 = time.perf_counter()
            rec = score(truth, det.detect(img))
            rec.update(view=view.label(), camera=cam, aimed=how,
                       place_m=np.round(tip, 4).tolist(),
                       detect_ms=round(1e3 * (time.perf_counter() - t0), 1))
            records.append(rec)
            if dump_dir is not None and rec["problem"]:
                path = os.path.join(dump_dir, f"{len(os.listdir(dump_dir)):04d}.npz")
                np.savez_compressed(path, img=img, meta=np.array(json.dumps(rec)))
    return records


def run_envelope_experiment(
    run_dir: str | None = None,
    cameras: Sequence[str] = ("standard", "wide"),
    n_views: int = 12,
    n_random: int = 6,
    seed: int = 0,
    log: Any = None,
    dump_problems: bool = False,
) -> dict[str, Any]:
    """Every head view of :func:`envelope_views` ``(n_views, seed)`` in each camera profile;
    the results per class and per view. With ``run_dir``: ``detection_envelope.json`` and
    ``.md`` there (``dump_problems``: the image of every miss or wrong detection too, .npz).
    ``log`` gets one line per view (e.g. ``print``)."""
    from sim_robot.scene import SceneConfig, camera_profile

    os.environ.setdefault("MUJOCO_GL", "egl")
    views = envelope_views(n_views, seed)
    results: dict[str, Any] = {"started": stamp_iso(), "cameras": list(cameras),
                               "views": [asdict(v) for v in views], "seed": seed,
                               "targets": ENVELOPE_TARGETS, "wrong_px": WRONG_PX,
                               "records": []}
    t_start = time.perf_counter()
    for camera in cameras:
        cell = open_detection_cell(SceneConfig(stereo=camera_profile(camera))
                                   .with_realism("on"), seed)
        dump = None
        if dump_problems and run_dir is not None:
            dump = os.path.join(run_dir, f"problems_{camera}")
            os.makedirs(dump, exist_ok=True)
        try:
            for i, view in enumerate(views):
                dets = [deepcopy(d) for d in cell.detectors]
                recs = _view_records(cell, dets, view, n_random, seed + 1000 * i, dump)
                for r in recs:
                    r["profile"] = camera
                results["records"].extend(recs)
                if log is not None:
                    s = summarise(recs)
                    log(f"{camera} {view.label()}: {s['images']} images, must find "
                        f"{s['found']}/{s['must']}, wrong {s['wrong']}, median "
                        f"{s['median_px']} px, max {s['max_px']} px, problems {s['problems']}")
        finally:
            cell.close()
    results["wall_s"] = round(time.perf_counter() - t_start, 1)
    results["finished"] = stamp_iso()
    results["by_class"] = _by_class(results["records"], cameras)
    results["by_view"] = [
        {"profile": c, "view": v.label(),
         **summarise([r for r in results["records"]
                      if r["profile"] == c and r["view"] == v.label()])}
        for c in cameras for v in views
    ]
    results["meets_targets"] = all(row["meets_targets"] for row in results["by_class"])
    if run_dir is not None:
        write_json_and_markdown(run_dir, "detection_envelope", results, envelope_markdown(results))
    return results


def _by_class(records: list[dict[str, Any]], cameras: Sequence[str]) -> list[dict[str, Any]]:
    rows = []
    t = ENVELOPE_TARGETS
    for camera in cameras:
        for cls in CLASSES:
            recs = [r for r in records if r["profile"] == camera and r["class"] == cls]
            if not recs:
                continue
            s = summarise(recs)
            if cls in MUST_FIND:
                ok = (s["detected_pct"] >= t["detected_pct"] and s["wrong"] == 0
                      and (s["median_px"] or 0.0) <= t["median_px"]
                      and (s["max_px"] or 0.0) <= t["max_px"])
            else:
                ok = s["wrong"] == 0 and s["unexplained"] == 0
            rows.append({"profile": camera, "class": cls, **s, "meets_targets": bool(ok)})
    return rows


def envelope_markdown(results: dict[str, Any]) -> str:
    """The tables of :func:`run_envelope_experiment`'s results, with the targets."""
    t = results["targets"]
    views = "; ".join(HeadView(**v).label() for v in results["views"])
    lines = [
        "Hand-tip detection over the head's envelope (pan -25..+25 deg, tilt -8..+8 deg, "
        f"focal 11..22 mm), realistic cell; views: {views}. Error against the true tip "
        f"projected (lens distortion included); wrong = found > {results['wrong_px']:g} px "
        f"off (or found without a finger in view). Targets where the tip must be found "
        f"({', '.join(MUST_FIND)}): detections >= {t['detected_pct']:g} %, no wrong "
        f"detection, median <= {t['median_px']:g} px, max <= {t['max_px']:g} px; in "
        f"{', '.join(MAY_FIND)}: no wrong detection, and \"not found\" names the border and "
        "its side; no_hand: nothing found.",
        "",
        "| cameras | class | images | detected | wrong | median px | p95 px | max px "
        "| not found: border and side named | meets targets |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in results["by_class"]:
        nf = r["images"] - r["detected"]
        lines.append(
            f"| {r['profile']} | {r['class']} | {r['images']} | {r['detected']} "
            f"({r['detected_pct']:g} %) | {r['wrong']} ({r['wrong_pct']:g} %) "
            f"| {r['median_px']} | {r['p95_px']} | {r['max_px']} "
            f"| {r['border_named']} / {r['side_named']} of {nf} "
            f"| {'yes' if r['meets_targets'] else 'no'} |"
        )
    lines += ["", "Per head view (found and error: the classes where the tip must be found):",
              "", "| cameras | view | images | must find | found | wrong | median px | max px |",
              "|---|---|---|---|---|---|---|---|"]
    for r in results["by_view"]:
        lines.append(f"| {r['profile']} | {r['view']} | {r['images']} | {r['must']} "
                     f"| {r['found']} | {r['wrong']} | {r['median_px']} | {r['max_px']} |")
    lines += ["", f"{len(results['records'])} images in {results['wall_s']} s."]
    return "\n".join(lines) + "\n"


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m vservo.lab.detection_views [--views N] [--cameras standard,wide] ...``;
    exit 0 when every class meets its targets."""
    import argparse

    ap = argparse.ArgumentParser(description="hand-tip detection over the head's envelope")
    ap.add_argument("--views", type=int, default=12, help="head views (6 fixed, then random)")
    ap.add_argument("--random-places", type=int, default=6, help="random places per view")
    ap.add_argument("--cameras", default="standard,wide", help="camera profiles, comma-separated")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--run-dir", default=None, help="write detection_envelope.json/.md here")
    ap.add_argument("--dump-problems", action="store_true", help="save the problem images")
    a = ap.parse_args(argv)
    res = run_envelope_experiment(a.run_dir, a.cameras.split(","), a.views, a.random_places,
                                  a.seed, print, a.dump_problems)
    print(envelope_markdown(res))
    return 0 if res["meets_targets"] else 1


if __name__ == "__main__":
    raise SystemExit(main())
