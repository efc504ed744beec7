"""The goals in a table's outputs: the sentence that says where the hand was sent, a table of
every trial's goal and final error, and a plot of the final error against the goal's place
(written only when the goal is not the working-space centre)."""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["goal_sentence", "goals_markdown", "goals_vary", "plot_goals"]

TARGET_MEDIAN_MM = 0.5
TARGET_MAX_MM = 1.0
"""Issue 9's target for servoing anywhere in the working space: final error per coordinate
<= 0.5 mm median and <= 1 mm max over >= 20 random goals and starts."""


def goals_vary(res: dict[str, Any]) -> bool:
    """Whether the run's goal is other than the working-space centre (fixed or random)."""
    g = res["config"].get("goal") or {}
    return bool(g.get("random") or g.get("base_m") is not None)


def goal_sentence(res: dict[str, Any]) -> str:
    """Where the hand was sent, for the markdown's opening paragraph."""
    cfg = res["config"]
    g = cfg.get("goal") or {}
    lo, hi = cfg.get("goal_box_base_m") or ([0, 0, 0], [0, 0, 0])
    box = ", ".join(f"{c} {a:.3f}..{b:.3f}" for c, a, b in zip("XYZ", lo, hi, strict=True))
    if g.get("random"):
        return (
            f"goals = one seeded random place per trial, uniform in the working space shrunk"
            f" by {g['margin_m'] * 1e3:g} mm ({box} m), each with the light spot on it and"
            " its own start place"
        )
    if g.get("base_m") is not None:
        return "goal = (" + ", ".join(f"{v:.3f}" for v in g["base_m"]) + ") m (light spot)"
    return "goal = working-space centre (light spot)"


def _tri(v: list[float] | None) -> str:
    return "-" if v is None else "(" + ", ".join(f"{abs(x):.2f}" for x in v) + ")"


def _final(t: dict[str, Any]) -> list[float] | None:
    """The trial's final error: at the controller's own end (None: no cycle measured)."""
    e = t.get("end_error_mm")
    return None if e is None else list(e)


def _target_text(trials: list[dict[str, Any]]) -> str:
    """The final error over the trials and the verdict on the target: met only when every
    trial succeeded and the error is within it (a failed trial cannot be within it)."""
    n = len(trials)
    errs = [e for t in trials if (e := _final(t)) is not None]
    failed = sum(not t["success"] for t in trials)
    if not errs:
        return f"no trial of {n} measured a cycle; the target missed."
    a = np.abs(np.array(errs))
    med, mx = np.median(a, axis=0), a.max(axis=0)
    misses = [
        f"median {c} {v - TARGET_MEDIAN_MM:+.2f} mm over"
        for c, v in zip("XYZ", med, strict=True)
        if v > TARGET_MEDIAN_MM
    ] + [
        f"max {c} {v - TARGET_MAX_MM:+.2f} mm over"
        for c, v in zip("XYZ", mx, strict=True)
        if v > TARGET_MAX_MM
    ]
    if failed:
        misses.append(f"{failed} of {n} trials failed (listed above)")
    over = (
        f"the {len(errs)} of {n} trials that measured a cycle" if len(errs) < n else f"{n} trials"
    )
    verdict = "met" if not misses else "missed: " + ", ".join(misses)
    return (
        f"final error over {over}, median {_tri(med.tolist())}, max {_tri(mx.tolist())} mm;"
        f" the target (<= {TARGET_MEDIAN_MM:g} mm median, <= {TARGET_MAX_MM:g} mm max per"
        f" coordinate, every trial a success) {verdict}."
    )


def goals_markdown(res: dict[str, Any]) -> list[str]:
    """Per trial: goal, start distance, and per controller the final error; then the final
    error over the goals against the issue's target. Empty for the centre goal."""
    if not goals_vary(res):
        return []
    lines: list[str] = []
    for r in res["rows"]:
        variants = list(r["variants"].items())
        if not variants:
            continue
        hdr = ["trial", "goal X, Y, Z mm", "start distance mm"]
        for _, vv in variants:
            hdr += [f"{vv['label']}: cycles", "final error (dX, dY, dZ) mm", "ok"]
        lines += [
            "",
            f"Every trial of {r['key']}: the goal and the final error (the controller's own"
            " end), |true hand tip - goal| per coordinate:",
            "",
            "| " + " | ".join(hdr) + " |",
            "|" + "---|" * len(hdr),
        ]
        n = len(variants[0][1]["trials"])
        for i in range(n):
            t0 = variants[0][1]["trials"][i]
            cells = [
                str(i),
                "(" + ", ".join(f"{v * 1e3:.0f}" for v in t0["goal_base_m"]) + ")",
                f"{t0.get('start_distance_mm', float('nan')):.0f}",
            ]
            for _, vv in variants:
                t = vv["trials"][i]
                cells += [
                    "-" if t.get("end_cycle") is None else str(t["end_cycle"]),
                    _tri(_final(t)),
                    "yes" if t["success"] else f"no: {t['cause'][:80]}",
                ]
            lines.append("| " + " | ".join(cells) + " |")
        lines.append("")
        for _, vv in variants:
            lines.append(f"* {vv['label']}: {_target_text(vv['trials'])}")
    return lines


def plot_goals(res: dict[str, Any], path: str) -> None:
    """Final |error| per coordinate (rows) against the goal's X, Y, Z (columns), one point a
    trial, the controllers in colour (paper: blue, online: orange), failures as crosses; the
    target's 0.5 mm and 1 mm dashed."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(3, 3, figsize=(10, 8), sharex="col", sharey=True, squeeze=False)
    colours = {"paper": "tab:blue", "online": "tab:orange"}
    for r in res["rows"]:
        for v, vv in r["variants"].items():
            pts = [(t["goal_base_m"], _final(t), t["success"]) for t in vv["trials"]]
            pts = [p for p in pts if p[1] is not None]
            if not pts:
                continue
            G = np.array([p[0] for p in pts]) * 1e3
            E = np.abs(np.array([p[1] for p in pts]))
            ok = np.array([p[2] for p in pts])
            c = colours.get(v, "tab:green")
            for ei in range(3):
                for gi in range(3):
                    ax = axes[ei, gi]
                    ax.scatter(
                        G[ok, gi],
                        np.maximum(E[ok, ei], 1e-3),
                        s=14,
                        color=c,
                        label=vv["label"] if ei == gi == 0 else None,
                    )
                    if (~ok).any():
                        ax.scatter(
                            G[~ok, gi],
                            np.maximum(E[~ok, ei], 1e-3),
                            s=30,
                            marker="x",
                            color=c,
                            label="failed" if ei == gi == 0 else None,
                        )
    for ei, coord in enumerate("XYZ"):
        for gi, gc in enumerate("XYZ"):
            ax = axes[ei, gi]
            ax.set_yscale("log")
            ax.set_ylim(1e-2, 20)
            for y in (TARGET_MEDIAN_MM, TARGET_MAX_MM):
                ax.axhline(y, color="k", ls="--", lw=0.7)
            ax.grid(True, which="both", alpha=0.25)
            if gi == 0:
                ax.set_ylabel(f"final |d{coord}| mm")
            if ei == 2:
                ax.set_xlabel(f"goal {gc} mm (base frame)")
    handles, _ = axes[0, 0].get_legend_handles_labels()
    if handles:
        axes[0, 0].legend(fontsize=7, loc="upper right")
    fig.suptitle(f"{res.get('title') or res['experiment']}: final error vs goal", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
