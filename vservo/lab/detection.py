"""The detection experiment: the hand-tip detector over the working space, per condition of
the realistic cell, against the true tip projected (evaluation side: reads ground truth).

In-process (no bus): :class:`~sim_robot.physics.CellPhysics` poses the arm on the 3 x 5 x 3
grid of the working space with the head at its nominal pose, the
:class:`~sim_robot.render.StereoRenderer` renders both images as the camera driver would
(defocus at the cell's focus distance, the config's sensor), and the features service's
:class:`~services.features.handtip.HandTipDetector` measures each image; its error is the
distance to the true hand tip projected through the true camera, lens distortion included
(:meth:`sim_robot.truth.CameraTruth.image_points`).

Conditions (:data:`CONDITIONS`): the default realistic cell (:meth:`SceneConfig.realistic`,
fingers down), the light at 50 % and 150 %, the table untextured and at 3x texture contrast,
a specular object (the chrome probe) beside the hand, the fingers rotated by 45 and 90 deg
about the line of sight (0 deg is the default), and today's idealised cell for reference.
Set-up, as at a real cell's start: per cell configuration, one detector per camera sees the
hand at the working-space centre (fingers down, nominal light) and acquires its template
there when the detector offers that; every condition then starts from a copy of it.

Targets (issue 9): detections >= 99 %, error median <= 0.2 px, max <= 1 px per condition.
``vservo experiment detection`` prints the table (:func:`detection_markdown`). The head
disturbed over Section 10's envelope, the fingers at the image border and far off the axis,
both camera profiles (issue 10): :mod:`vservo.lab.detection_views`.
"""

from __future__ import annotations

import copy
import dataclasses
import json
import math
import os
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from vservo.cell import WORKING_SPACE
from vservo.runtime.rundir import stamp_iso

__all__ = [
    "CONDITIONS",
    "TARGETS",
    "Condition",
    "DetectionCell",
    "detection_markdown",
    "open_detection_cell",
    "run_detection_experiment",
    "write_json_and_markdown",
]

TARGETS = {"detected_pct": 99.0, "median_px": 0.2, "max_px": 1.0}
FOCUS_M = (1.4, 1.4)
"""The cell's focus distances at start (the world's optics)."""
PROBE_OFFSET_M = (-0.03, 0.05, -0.005)
"""The specular probe's centre relative to the hand tip: 5 mm beside the right finger's
outer face, slightly behind and below its tip (in view of both cameras)."""


@dataclass(frozen=True)
class Condition:
    """One row of the experiment: a cell configuration and what changes in it."""

    name: str
    label: str
    realism: str = "on"
    overrides: tuple[tuple[str, Any], ...] = ()
    """:class:`SceneConfig` fields set on top of ``realism``."""
    light_scale: float = 1.0
    probe: bool = False
    rotation_deg: float = 0.0
    """Fingers rotated about the line of sight from the head to the hand tip (either way
    round, whichever the arm reaches at a place)."""

    def config_key(self) -> tuple[str, tuple[tuple[str, Any], ...]]:
        return (self.realism, self.overrides)


CONDITIONS: tuple[Condition, ...] = (
    Condition("realistic", "default realistic cell (fingers 0 deg)"),
    Condition("light_50", "light at 50 %", light_scale=0.5),
    Condition("light_150", "light at 150 %", light_scale=1.5),
    Condition("plain_table", "untextured table", overrides=(("textures", False),)),
    Condition("textured_table", "table texture at 3x contrast",
              overrides=(("texture_contrast", 3.0),)),
    Condition("specular", "a specular object beside the hand", probe=True),
    Condition("rotated_45", "fingers rotated 45 deg about the line of sight", rotation_deg=45),
    Condition("rotated_90", "fingers rotated 90 deg about the line of sight", rotation_deg=90),
    Condition("idealised", "today's idealised cell (reference)", realism="off"),
)


def _config(cond: Condition, camera: str) -> Any:
    from sim_robot.scene import SceneConfig, camera_profile

    base = SceneConfig(stereo=camera_profile(camera))
    cfg = base.with_realism(cond.realism)
    return dataclasses.replace(cfg, **dict(cond.overrides))


def _rotation(axis: np.ndarray, angle_rad: float) -> np.ndarray:
    """Rodrigues: the (3, 3) rotation by ``angle_rad`` about the unit vector ``axis``."""
    k = axis / np.linalg.norm(axis)
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(angle_rad) * K + (1 - math.cos(angle_rad)) * (K @ K)


def _pose(ph: Any, p: np.ndarray, sight: np.ndarray, deg: float, q: np.ndarray
          ) -> np.ndarray | None:
    """Joint angles with the true tip at ``p``, fingers down rotated by ``deg`` about the line
    of sight ``sight``, either way round (whichever the arm reaches; at 90 deg the wrist
    leaves the arm's reach on one side of the working space); None if neither is reachable.
    """
    from sim_robot.kinematics import Q_READY, R_DOWN

    for sign in (1.0, -1.0) if deg else (1.0,):
        a = math.radians(sign * deg)
        R = _rotation(sight, a) @ R_DOWN
        for q0 in (q, Q_READY, Q_READY + np.array([0, 0, 0, 0, 0, a])):
            res = ph.kinematics.ik(p, R, q0, max_iter=300)
            if res.converged:
                return np.asarray(res.q)
    return None


@dataclass
class DetectionCell:
    """Physics, renderer and the set-up detectors of one configuration."""

    cfg: Any
    ph: Any
    renderer: Any
    detectors: list[Any] = field(default_factory=list)
    setup: list[str] = field(default_factory=list)

    def close(self) -> None:
        self.renderer.close()


def open_detection_cell(cfg: Any, seed: int) -> DetectionCell:
    """Physics, renderer and one set-up detector per camera for the configuration ``cfg``:
    the hand at the working-space centre, nominal head, template acquired where offered."""
    from services.features.handtip import HandTipDetector, HandTipParams
    from sim_robot.physics import CellPhysics
    from sim_robot.render import StereoRenderer

    ph = CellPhysics(cfg)
    cell = DetectionCell(cfg, ph, StereoRenderer(ph.model, cfg))
    imgs = cell.renderer.render_stereo(ph.data, FOCUS_M, 0.5, np.random.default_rng(seed))
    # Configured for the cell's fingers as the features service is (the launcher's flag).
    params = HandTipParams(end_face_depth_mm=float(cfg.finger_end_face_m) * 1e3)
    for img in imgs:
        det = HandTipDetector(params)
        r = det.detect(img)
        acquire = getattr(det, "acquire_template", None)
        if acquire is None:
            cell.setup.append("no template step")
        elif r.found:
            try:
                acquire(img, r)
                cell.setup.append(f"template acquired (confidence {r.confidence:.2f})")
            except ValueError as exc:
                cell.setup.append(f"no template: {exc}")
        else:
            cell.setup.append(f"no template: tip not found at set-up ({r.reason})")
        if hasattr(det, "forget"):
            det.forget()
        cell.detectors.append(det)
    return cell


def _run_condition(
    cell: DetectionCell, cond: Condition, grid: np.ndarray, seed: int
) -> dict[str, Any]:
    from sim_robot import names as N
    from sim_robot.scene import head_position
    from sim_robot.truth import camera_matrices

    ph, cfg = cell.ph, cell.cfg
    dets = [copy.deepcopy(d) for d in cell.detectors]
    rng = np.random.default_rng(seed)
    ph.reset_home()
    ph.set_light_level(cond.light_scale)
    head = head_position(cfg)
    q = ph.arm_q()
    errors: list[float] = []
    offsets: list[tuple[float, float]] = []
    worst: dict[str, Any] = {}
    misses: list[str] = []
    unreachable = 0
    images = found = 0
    conf: list[float] = []
    t0 = time.perf_counter()
    for p in grid:
        q_new = _pose(ph, p, p - head, cond.rotation_deg, q)
        if q_new is None:
            unreachable += 1
            continue
        q = q_new
        ph.set_arm_q(q)
        tip, _ = ph.hand_tip_pose()
        ph.set_specular_probe(tip + np.asarray(PROBE_OFFSET_M) if cond.probe else None)
        imgs = cell.renderer.render_stereo(ph.data, FOCUS_M, 0.5, rng)
        for cam, img, det in zip(N.STEREO_CAMERAS, imgs, dets, strict=True):
            truth = camera_matrices(ph.model, ph.data, cam, cfg.distortion_k1)
            uv = truth.image_points(tip)[0]
            images += 1
            r = det.detect(img)
            if not r.found:
                misses.append(f"{cam} at {np.round(p, 3).tolist()}: {r.reason[:160]}")
                continue
            found += 1
            conf.append(float(r.confidence))
            e = float(math.hypot(r.x_px - uv[0], r.y_px - uv[1]))
            errors.append(e)
            offsets.append((r.x_px - uv[0], r.y_px - uv[1]))
            if e > worst.get("error_px", -1.0):
                worst = {"error_px": round(e, 3), "camera": cam,
                         "place_m": np.round(p, 4).tolist(),
                         "true_px": np.round(uv, 2).tolist(),
                         "found_px": [round(r.x_px, 2), round(r.y_px, 2)]}
    e_arr = np.array(errors) if errors else np.array([math.nan])
    out: dict[str, Any] = {
        "name": cond.name,
        "label": cond.label,
        "images": images,
        "detected": found,
        "detected_pct": round(100.0 * found / images, 2) if images else 0.0,
        "median_px": round(float(np.median(e_arr)), 3),
        "p95_px": round(float(np.percentile(e_arr, 95)), 3),
        "max_px": round(float(e_arr.max()), 3),
        "bias_px": np.round(np.mean(offsets, axis=0), 3).tolist() if offsets else None,
        "confidence_median": round(float(np.median(conf)), 3) if conf else None,
        "unreachable_places": unreachable,
        "worst": worst,
        "misses": misses[:10],
        "wall_s": round(time.perf_counter() - t0, 1),
    }
    out["meets_targets"] = bool(
        images > 0
        and out["detected_pct"] >= TARGETS["detected_pct"]
        and out["median_px"] <= TARGETS["median_px"]
        and out["max_px"] <= TARGETS["max_px"]
    )
    return out


def run_detection_experiment(
    run_dir: str | None = None,
    conditions: Iterable[str] | None = None,
    grid: tuple[int, int, int] = (3, 5, 3),
    camera: str = "standard",
    seed: int = 0,
    log: Any = None,
) -> dict[str, Any]:
    """Run the conditions named (default: all of :data:`CONDITIONS`) and return the results;
    with ``run_dir``, write ``detection.json`` and ``detection.md`` there. ``log`` is a
    callable that gets one line per condition (e.g. ``console.print``)."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    by_name = {c.name: c for c in CONDITIONS}
    names = list(conditions) if conditions is not None else list(by_name)
    bad = [n for n in names if n not in by_name]
    if bad:
        raise ValueError(f"unknown condition(s) {', '.join(bad)}; valid: {', '.join(by_name)}")
    places = WORKING_SPACE.grid(*grid)
    results: dict[str, Any] = {"started": stamp_iso(), "grid": list(grid), "camera": camera,
                               "targets": TARGETS, "focus_m": list(FOCUS_M), "rows": []}
    cells: dict[Any, DetectionCell] = {}
    try:
        for name in names:
            cond = by_name[name]
            key = cond.config_key()
            if key not in cells:
                cells[key] = open_detection_cell(_config(cond, camera), seed)
            row = _run_condition(cells[key], cond, places, seed)
            row["setup"] = cells[key].setup
            results["rows"].append(row)
            if log is not None:
                log(_row_line(row))
    finally:
        for c in cells.values():
            c.close()
    results["finished"] = stamp_iso()
    if run_dir is not None:
        write_json_and_markdown(run_dir, "detection", results, detection_markdown(results))
    return results


def write_json_and_markdown(run_dir: str, stem: str, results: dict[str, Any], md: str) -> None:
    """``<stem>.json`` (``results``) and ``<stem>.md`` (``md``) into ``run_dir``."""
    os.makedirs(run_dir, exist_ok=True)
    with open(os.path.join(run_dir, f"{stem}.json"), "w") as fh:
        json.dump(results, fh, indent=1)
    with open(os.path.join(run_dir, f"{stem}.md"), "w") as fh:
        fh.write(md)


def _pair(v: Sequence[float] | None) -> str:
    return "-" if v is None else f"({v[0]:+.2f}, {v[1]:+.2f})"


def _row_line(row: dict[str, Any]) -> str:
    return (f"{row['name']}: {row['detected']}/{row['images']} detected, error median "
            f"{row['median_px']} px, p95 {row['p95_px']} px, max {row['max_px']} px "
            f"({row['wall_s']} s)")


def detection_markdown(results: dict[str, Any], rows: Sequence[dict[str, Any]] | None = None
                       ) -> str:
    """The table of :func:`run_detection_experiment`'s results, with the targets."""
    t = results["targets"]
    g = "x".join(str(n) for n in results["grid"])
    lines = [
        f"Hand-tip detection over the {g} grid, nominal head, {results['camera']} cameras; "
        f"error against the true tip projected (lens distortion included). Targets: "
        f"detections >= {t['detected_pct']:g} %, median <= {t['median_px']:g} px, "
        f"max <= {t['max_px']:g} px.",
        "",
        "| condition | detected | median px | p95 px | max px | bias (x, y) px | confidence "
        "| meets targets |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in rows if rows is not None else results["rows"]:
        n_out = r["unreachable_places"]
        extra = f" ({n_out} places unreachable)" if n_out else ""
        lines.append(
            f"| {r['label']} | {r['detected']}/{r['images']} ({r['detected_pct']:g} %){extra} "
            f"| {r['median_px']} | {r['p95_px']} | {r['max_px']} | {_pair(r['bias_px'])} "
            f"| {r['confidence_median']} "
            f"| {'yes' if r['meets_targets'] else 'no'} |"
        )
    return "\n".join(lines) + "\n"
