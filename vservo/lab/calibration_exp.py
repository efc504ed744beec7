"""``vservo experiment calibration``: calibrations against ground truth (evaluation side:
reads ``truth/``, drives the cell only through the controller's jobs and the
experiment-only scene control).

For 8, 45 and 225 samples, calibrate, compare M1, M2 (decomposed with OpenCV) and the
optical axes with the simulator's true cameras, and servo the hand tip onto a light spot
at the working-space centre (Section 10's task) with the stacked Jacobian on the
calibrated matrices.
"""

from __future__ import annotations

import json
import os
import time
from typing import Any

import numpy as np
from rich.console import Console
from rich.table import Table

from protocol.messages import TruthState
from vservo import calib
from vservo.cell import WORKING_SPACE
from vservo.lab.lab import Lab, lab
from vservo.lab.true_image import true_image_px, true_tips_base_m
from vservo.runtime.jobs import run_job
from vservo.runtime.rundir import stamp_iso
from vservo.vs import Line, decompose, line_angle_deg, line_distance_at, project

__all__ = [
    "SERVO_START_OFFSET_M",
    "calibration_markdown",
    "evaluate_calibration",
    "run_calibration_experiment",
    "servo_to_spot",
    "true_axis",
    "true_sharp_view_mm",
]

SERVO_START_OFFSET_M = (0.06, -0.12, 0.05)
"""Start place of the light-spot servo relative to the goal (the working-space centre)."""


def true_axis(t: TruthState, cam: int) -> Line:
    c = t.cameras[cam]
    return Line(np.array(c.centre_base_m), np.array(c.axis_base))


def true_sharp_view_mm(
    cal: calib.Calibration, cam: int, t: TruthState, sv: calib.SharpView
) -> list[float]:
    """The thin-lens depth of field for a blur circle of one pixel, as offsets (mm) along
    the scan from its reference point: what the sharpness scan should find."""
    from sim_robot.scene import SceneConfig

    cfg = SceneConfig()
    f = float(cal.head["focal_length_m"][cam])
    S = float(cal.head["focus_distance_m"][cam])
    A = f / cfg.f_number
    k = cfg.stereo.pixel_pitch_m * (S - f) / (A * f)
    c = t.cameras[cam]
    axis = np.array(c.axis_base) / np.linalg.norm(c.axis_base)
    d_ref = float(np.dot(np.array(sv.reference_base_m) - np.array(c.centre_base_m), axis))
    # Offsets run along the estimated axis; project the depth change onto it.
    cosang = abs(float(np.dot(np.array(sv.direction_base), axis)))
    near, far = S / (1 + k), (S / (1 - k) if k < 1 else float("inf"))
    return [(near - d_ref) / cosang * 1e3, (far - d_ref) / cosang * 1e3]


def evaluate_calibration(cal: calib.Calibration, t: TruthState) -> dict[str, Any]:
    """M decomposition vs the true camera; estimated axis vs the true axis."""
    centre = np.array(WORKING_SPACE.centre_base_m)
    grid = WORKING_SPACE.grid(5, 9, 5)
    true_tips = true_tips_base_m(grid)
    out: dict[str, Any] = {}
    for cam, cc in enumerate(cal.cameras):
        P_true = np.array(t.cameras[cam].P).reshape(3, 4)
        K_true = np.array(t.cameras[cam].K).reshape(3, 3)
        est = decompose(cc.matrix)
        dproj = np.linalg.norm(project(cc.matrix, grid) - project(P_true, grid), axis=1)
        # Where the hand tip appears when the arm is sent to each place: its true tip (the
        # arm's kinematic error) through the true lens (distortion). M can do no better.
        dimg = np.linalg.norm(
            project(cc.matrix, grid) - true_image_px(t.cameras[cam], true_tips), axis=1)
        row: dict[str, Any] = {
            "reprojection_rms_px": cc.rms_px,
            "reprojection_max_px": cc.max_px,
            "n_used": cc.n_used,
            "rejected": len(cc.rejected),
            "M_vs_true_projection_rms_px": float(np.sqrt(np.mean(dproj**2))),
            "M_vs_true_projection_max_px": float(dproj.max()),
            "M_vs_true_image_rms_px": float(np.sqrt(np.mean(dimg**2))),
            "M_vs_true_image_max_px": float(dimg.max()),
            "fx_px": [est.fx, float(K_true[0, 0])],
            "fy_px": [est.fy, float(K_true[1, 1])],
            "cx_px": [est.cx, float(K_true[0, 2])],
            "cy_px": [est.cy, float(K_true[1, 2])],
            "skew": est.skew,
            "centre_error_mm": float(
                np.linalg.norm(est.C - np.array(t.cameras[cam].centre_base_m)) * 1e3
            ),
        }
        if cc.axis is not None:
            est_axis = Line(np.array(cc.axis.point_base_m), np.array(cc.axis.direction_base))
            ta = true_axis(t, cam)
            row["axis_angle_deg"] = line_angle_deg(est_axis, ta)
            row["axis_offset_at_centre_mm"] = line_distance_at(est_axis, ta, centre) * 1e3
            # The axis is found in the arm's own coordinates: what matters is where the arm,
            # sent onto it near the centre, puts its true tip (kinematic error included).
            tip = true_tips_base_m(est_axis.closest_point(centre))[0]
            row["axis_true_tip_offset_mm"] = ta.distance_to_point(tip) * 1e3
            row["axis_cycles"] = cc.axis.cycles
        if cc.sharp_view is not None:
            sv = cc.sharp_view
            row["sharp_view_mm"] = [sv.near_offset_m * 1e3, sv.far_offset_m * 1e3]
            row["sharp_view_bounded"] = [sv.near_bounded, sv.far_bounded]
            row["sharp_view_true_mm"] = true_sharp_view_mm(cal, cam, t, sv)
        out[cc.name] = row
    return out


def servo_to_spot(
    lb: Lab,
    cal_path: str,
    *,
    s: float = 0.5,
    eta: float = 0.3,
    max_cycles: int = 30,
    start_offset_m: tuple[float, float, float] = SERVO_START_OFFSET_M,
    goal: np.ndarray | None = None,
) -> dict[str, Any]:
    """Section 10's task: hand tip from a start place onto a light spot at ``goal``."""
    goal = np.array(WORKING_SPACE.centre_base_m) if goal is None else goal
    start = goal + np.array(start_offset_m)
    lb.light_spot(None)
    lb.client.move_to(start)
    lb.light_spot(goal)
    reply = lb.client.job(
        "servo_spot",
        {"calibration": cal_path, "s": s, "eta": eta, "max_cycles": max_cycles},
        run_dir=lb.run_dir,
    )
    tip = np.array(lb.truth.at(time.time_ns()).p_tip_base_m)
    err = (tip - goal) * 1e3
    result: dict[str, Any] = {
        "ok": reply.ok,
        "message": reply.message,
        "summary": dict(reply.summary),
        "goal_base_m": goal.tolist(),
        "start_base_m": start.tolist(),
        "final_tip_base_m": tip.tolist(),
        "error_mm": err.tolist(),
        "abs_error_mm": np.abs(err).tolist(),
    }
    path = os.path.join(lb.run_dir, "servo_spot.json")
    if os.path.exists(path):
        with open(path) as fh:
            result["cycles"] = json.load(fh)["cycles"]
        os.replace(path, os.path.join(lb.run_dir, f"servo_spot_{os.path.basename(cal_path)}"))
    lb.light_spot(None)
    return result


def run_calibration_experiment(
    run_dir: str,
    samples: tuple[int, ...] = (8, 45, 225),
    connect: str | None = None,
    cell: str = "sim",
    s: float = 0.5,
    console: Console | None = None,
) -> dict[str, Any]:
    console = console or Console(stderr=True)
    os.makedirs(run_dir, exist_ok=True)
    results: dict[str, Any] = {"started": stamp_iso(), "s": s, "rows": {}}
    with lab(run_dir, connect, cell, console=console) as lb:
        for n in samples:
            cal_path = os.path.join(run_dir, f"calibration_{n}.json")
            t0 = time.monotonic()
            lb.light_spot(None)
            reply = run_job(lb.bus, "calibrate", {"samples": n, "output": cal_path}, run_dir)
            row: dict[str, Any] = {
                "calibrate_ok": reply.ok,
                "message": reply.message,
                "calibration_wall_s": round(time.monotonic() - t0, 1),
            }
            if reply.ok:
                cal = calib.load(cal_path)
                row["cameras"] = evaluate_calibration(cal, lb.truth.latest())
                row["servo"] = servo_to_spot(lb, cal_path, s=s)
            results["rows"][str(n)] = row
            console.print(f"{n} samples: {_row_text(row)}")
    results["finished"] = stamp_iso()
    with open(os.path.join(run_dir, "calibration_experiment.json"), "w") as fh:
        json.dump(results, fh, indent=1)
    md = calibration_markdown(results)
    with open(os.path.join(run_dir, "calibration_experiment.md"), "w") as fh:
        fh.write(md)
    _plot_servo(results, os.path.join(run_dir, "calibration_servo.png"))
    _print(console, results)
    return results


def _row_text(row: dict[str, Any]) -> str:
    if not row.get("calibrate_ok"):
        return f"calibration failed: {row.get('message')}"
    e = row["servo"]["abs_error_mm"]
    return (
        f"RMS {row['cameras']['left']['reprojection_rms_px']:.3f}/"
        f"{row['cameras']['right']['reprojection_rms_px']:.3f} px, servo error "
        f"({e[0]:.2f}, {e[1]:.2f}, {e[2]:.2f}) mm"
    )


def _start() -> np.ndarray:
    return np.round(np.array(WORKING_SPACE.centre_base_m) + SERVO_START_OFFSET_M, 3)


def calibration_markdown(results: dict[str, Any]) -> str:
    lines = [
        "# Calibration experiment (Sections 4, 5, 10)",
        "",
        f"Servo factor s = {results['s']}; goal: a light spot at the working-space centre;"
        f" start {_start().tolist()} m.",
        "Camera figures are left / right. fx, cx: estimated (true).",
        "",
        "| samples | reproj. RMS px | M vs true, RMS px | fx px | cx, cy px | centre err mm |"
        " axis angle deg | axis offset mm | servo cycles | servo error (dX, dY, dZ) mm |"
        " paper Table 1 (dX, dY, dZ) mm |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    paper = {"225": "(0.70, 0.09, 0.40)", "45": "(0.10, 0.20, 0.03)", "8": "(1.30, 0.30, 0.50)"}
    for n, row in results["rows"].items():
        if not row.get("calibrate_ok"):
            lines.append(f"| {n} | failed: {row.get('message')} |||||||||")
            continue
        L, R = row["cameras"]["left"], row["cameras"]["right"]

        def two(key: str, fmt: str = "{:.3f}", L: dict = L, R: dict = R) -> str:
            return f"{fmt.format(L[key])} / {fmt.format(R[key])}" if key in L else "-"

        sv = row["servo"]
        e = sv["abs_error_mm"]
        lines.append(
            f"| {n} | {two('reprojection_rms_px')} | {two('M_vs_true_projection_rms_px')} |"
            f" {L['fx_px'][0]:.1f} ({L['fx_px'][1]:.1f}) |"
            f" {L['cx_px'][0]:.1f}, {L['cy_px'][0]:.1f}"
            f" ({L['cx_px'][1]:.1f}, {L['cy_px'][1]:.1f}) |"
            f" {two('centre_error_mm', '{:.1f}')} | {two('axis_angle_deg')} |"
            f" {two('axis_offset_at_centre_mm', '{:.2f}')} | {sv['summary'].get('cycles', '-')} |"
            f" ({e[0]:.2f}, {e[1]:.2f}, {e[2]:.2f}) | {paper.get(n, '-')} |"
        )
    return "\n".join(lines) + "\n"


def _plot_servo(results: dict[str, Any], path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4))
    for n, row in results["rows"].items():
        cyc = row.get("servo", {}).get("cycles")
        if cyc:
            ax.semilogy(
                [c["cycle"] for c in cyc],
                [max(c["error_norm"], 1e-3) for c in cyc],
                marker="o",
                label=f"{n} samples",
            )
    ax.set_xlabel("servo cycle")
    ax.set_ylabel("||Q* - Q|| (px, both images)")
    ax.set_title("Hand tip onto the light spot, s = {:.2f}".format(results["s"]))
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _print(console: Console, results: dict[str, Any]) -> None:
    t = Table(title="calibration experiment")
    for col in (
        "samples",
        "RMS px (L/R)",
        "axis angle deg (L/R)",
        "axis offset mm (L/R)",
        "servo |error| mm",
        "cycles",
    ):
        t.add_column(col)
    for n, row in results["rows"].items():
        if not row.get("calibrate_ok"):
            t.add_row(n, "failed", row.get("message", ""), "", "", "")
            continue
        L, R = row["cameras"]["left"], row["cameras"]["right"]
        e = row["servo"]["abs_error_mm"]
        t.add_row(
            n,
            f"{L['reprojection_rms_px']:.3f}/{R['reprojection_rms_px']:.3f}",
            f"{L.get('axis_angle_deg', float('nan')):.3f}/"
            f"{R.get('axis_angle_deg', float('nan')):.3f}",
            f"{L.get('axis_offset_at_centre_mm', float('nan')):.2f}/"
            f"{R.get('axis_offset_at_centre_mm', float('nan')):.2f}",
            f"({e[0]:.2f}, {e[1]:.2f}, {e[2]:.2f})",
            str(row["servo"]["summary"].get("cycles", "-")),
        )
    console.print(t)
