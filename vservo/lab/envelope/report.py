"""The envelope's outputs: ``envelope.json``, ``envelope.md`` (targets, success per
controller with failures by cause, final error over the successes, the worst pairs, the
draws refused) and ``envelope.png`` (:mod:`.plot`), and the targets on the console."""

from __future__ import annotations

from typing import Any

import numpy as np
from rich.console import Console
from rich.table import Table

from vservo.lab.envelope.outcome import FAILURE_CLASSES, failure_text
from vservo.lab.envelope.plot import plot_map
from vservo.lab.section10.report import write_run_files

__all__ = ["WORST_PAIRS", "markdown", "print_targets", "targets_met", "write_outputs"]

WORST_PAIRS = 5
"""Pairs listed as the worst per controller: the failures, then the largest final errors."""


def _tri(st: dict[str, Any] | None, key: str) -> str:
    return "-" if not st else "(" + ", ".join(f"{v:.2f}" for v in st[key]) + ")"


def _err(e: list[float] | None) -> str:
    return "-" if e is None else "(" + ", ".join(f"{abs(v):.2f}" for v in e) + ")"


def _cyc(c: dict[str, Any] | None) -> str:
    return "-" if not c else f"{c['median']:g} / {c['max']}"


def _worst(res: dict[str, Any], name: str) -> list[tuple[dict[str, Any], dict[str, Any]]]:
    """(pair, trial) of ``name``: failures first, then by the end error's largest |coordinate|."""
    rows = [(p, p["variants"][name]) for p in res["pairs"] if name in p["variants"]]

    def key(pt: tuple[dict[str, Any], dict[str, Any]]) -> tuple[int, float]:
        t = pt[1]
        e = t["end_error_mm"]
        return (t["failure_class"] is None, -(float(np.max(np.abs(e))) if e else np.inf))

    return sorted(rows, key=key)[:WORST_PAIRS]


def _config_text(res: dict[str, Any]) -> str:
    cfg = res["config"]
    env = cfg["envelope"]
    sp = cfg["spec"]
    realism = cfg.get("realism") or []
    noise = (
        "sensor shot + read noise (1.5 grey levels at mid-grey)"  # --noise-sigma unused then
        if "sensor" in realism
        else f"image noise sigma {cfg['noise_sigma']:g} grey levels"
    )
    return (
        f"{cfg['trials']} (disturbance, start) pairs, seed {cfg['seed']}: pan uniform in"
        f" {env['pan_deg'][0]:g}..{env['pan_deg'][1]:+g} deg, tilt {env['tilt_deg'][0]:g}.."
        f"{env['tilt_deg'][1]:+g} deg, focal change {env['focal_delta_mm'][0]:g}.."
        f"{env['focal_delta_mm'][1]:+g} mm (nominal 17 mm), each after one calibration with"
        f" {cfg['samples']} samples at the nominal head; start places uniform in the working"
        f" space, at least {cfg['min_start_distance_mm']:g} mm from the goal (the working-space"
        f" centre, the light spot), the hand at the start and at the goal and the light spot"
        f" at least {cfg['view_margin_px']:g} px inside both images under the pair's"
        " disturbance, and the hand in view and in the field of sharp view all along the"
        f" straight path from the start to the goal. {cfg['camera']} cameras"
        f" ({cfg['camera_requested']} asked),"
        f" {cfg['render_samples']} samples per pixel, {noise}, realism:"
        f" {', '.join(realism) if realism else 'off (idealised cell)'}. Servo: s = {sp['s']:g},"
        f" eta = {sp['eta']:g} px, eta_mm = {sp['eta_mm']:g} mm, stall ratio"
        f" {sp['stall_ratio']:g}, at most {sp['max_cycles']} cycles, the hand tip"
        f" {'corrected' if sp.get('perspective', False) else 'not corrected'} for the fingers'"
        " depth difference; the stop: the world error"
        f" under {sp['stop_mm']:g} mm in each coordinate. A trial succeeds when it reached the"
        f" stop and the controller's own end error is <= {cfg['success_mm']:g} mm in each"
        " coordinate. Errors |true hand tip - goal| in mm, (dX, dY, dZ)."
    )


def markdown(res: dict[str, Any]) -> str:
    """The envelope's report: targets, success and failures per controller, final error,
    the worst pairs, the draws refused, the map."""
    variants = res["config"]["variants"]
    lines = [f"# {res.get('title') or res['experiment']}", "", _config_text(res), ""]
    lines += ["## Targets (issue 10)", ""]
    lines += ["| controller | target | measured | |", "|---|---|---|---|"]
    for t in res["targets"]:
        ok = "PASS" if t["pass"] else "FAIL"
        lines.append(f"| {t['controller']} | {t['target']} | {t['measured']} | {ok} |")
    lines += ["", "## Result", ""]
    hdr = [
        "controller",
        "success",
        "failures by cause",
        "cycles to the stop",
        "end cycles",
        "final error median",
        "final error max",
        "wall s per trial (median / max)",
    ]
    lines += ["| " + " | ".join(hdr) + " |", "|" + "---|" * len(hdr)]
    for v in variants:
        s = res["summary"][v["name"]]
        fails = ", ".join(f"{FAILURE_CLASSES[k]}: {n}" for k, n in s["failures_by_class"].items())
        w = s["wall_s_per_trial"]
        wall = "-" if not w else f"{w['median']:.1f} / {w['max']:.1f}"
        lines.append(
            f"| {v['label']} | {s['successes']}/{s['pairs']} ({s['success_rate']:.1%}) |"
            f" {fails or 'none'} | {_cyc(s['stop_cycles'])} | {_cyc(s['end_cycles'])} |"
            f" {_tri(s['final_error_mm'], 'median')} | {_tri(s['final_error_mm'], 'max')} |"
            f" {wall} |"
        )
    lines += ["", "Final error: the controller's own end, over the successes."]
    for v in variants:
        s = res["summary"][v["name"]]
        if s["controller_failed_after_stop"]:
            lines.append(
                f"{v['label']}: {s['controller_failed_after_stop']} success(es) whose"
                " controller reported a failure after reaching the stop."
            )
    lines += ["", "## The worst pairs", ""]
    hdr = ["controller", "pair", "disturbance", "start distance mm", "outcome", "end error"]
    lines += ["| " + " | ".join(hdr) + " |", "|" + "---|" * len(hdr)]
    for v in variants:
        for p, t in _worst(res, v["name"]):
            e = t["end_error_mm"]
            outcome = "ok" if t["failure_class"] is None else FAILURE_CLASSES[t["failure_class"]]
            if t["failure_class"] is not None:
                outcome += ": " + failure_text(t)[:200].replace("|", "/")
            lines.append(
                f"| {v['label']} | {p['index']} | {p['label']} | {p['start_distance_mm']:.0f} |"
                f" {outcome} | {_err(e)} |"
            )
    lines += _refused_lines(res)
    lines += ["", "![the envelope](envelope.png)", "", f"Wall time {res.get('wall_s', '-')} s."]
    return "\n".join(lines) + "\n"


def _refused_lines(res: dict[str, Any]) -> list[str]:
    ref = res["refused_draws"]
    out = ["", "## Draws refused before anything moved", ""]
    if not ref["by_reason"]:
        return [*out, "None."]
    out += [f"* {reason}: {n}" for reason, n in ref["by_reason"].items()]
    ds = ref["disturbances"]
    if ds:
        out += ["", "Disturbances refused (grey on the map):", ""]
        for r in ds:
            d = r["disturbance"]
            out.append(
                f"* pan {d['pan_deg']:g} deg, tilt {d['tilt_deg']:g} deg, focal"
                f" {d['focal_delta_mm']:+g} mm: {r['reason']}"
            )
    return out


def write_outputs(res: dict[str, Any], run_dir: str, docs_dir: str | None = None) -> list[str]:
    """``envelope.json``, ``.md`` and ``.png`` into ``run_dir`` (the markdown and the PNG
    also into ``docs_dir``); their paths."""
    return write_run_files(res, run_dir, docs_dir, markdown, [("", plot_map)])


def targets_met(res: dict[str, Any]) -> bool:
    return bool(res["targets"]) and all(t["pass"] for t in res["targets"])


def print_targets(console: Console, res: dict[str, Any]) -> None:
    """Issue 10's targets, each with PASS or FAIL, per controller."""
    t = Table(title="issue 10's targets")
    for c in ("controller", "target", "measured", ""):
        t.add_column(c)
    for row in res["targets"]:
        t.add_row(
            row["controller"],
            row["target"],
            row["measured"],
            "[green]PASS[/]" if row["pass"] else "[red]FAIL[/]",
        )
    console.print(t)
