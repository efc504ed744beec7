"""The outputs of a table: JSON, markdown (the paper's figures beside ours), PNG, and the
console table. (The Rerun recording is the cell's recorder's, started by the runner.)"""

from __future__ import annotations

import json
import os
import shutil
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from rich.console import Console
from rich.table import Table

from vservo.lab.section10.goal_report import goal_sentence, goals_markdown, goals_vary, plot_goals

__all__ = [
    "cycles_text",
    "markdown",
    "plot",
    "print_table",
    "save_json",
    "tri_text",
    "write_outputs",
    "write_run_files",
]


def tri_text(st: dict[str, Any] | None, key: str, fmt: str = "{:.2f}") -> str:
    if not st:
        return "-"
    return "(" + ", ".join(fmt.format(v) for v in st[key]) + ")"


def cycles_text(c: dict[str, Any] | None) -> str:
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


def _noise_text(cfg: dict[str, Any]) -> str:
    """The images' noise and the cell's realism, as the run's config states them."""
    realism = cfg.get("realism")
    if realism is None:  # a result written before the realistic cell
        return f"image noise sigma {cfg['noise_sigma']:g} grey levels"
    if "sensor" in realism:
        noise = "sensor shot + read noise (1.5 grey levels at mid-grey)"
    else:
        noise = f"image noise sigma {cfg['noise_sigma']:g} grey levels"
    return f"{noise}, realism: {', '.join(realism) if realism else 'off (idealised cell)'}"


def markdown(res: dict[str, Any]) -> str:
    """The table with the paper's figures beside ours (both controllers), and notes."""
    name = res["experiment"]
    cfg = res["config"]
    variants = [v["name"] for v in cfg["variants"]]
    labels = {v["name"]: v["label"] for v in cfg["variants"]}
    lines = [f"# {res.get('title') or name}", ""]
    lines.append(
        f"{cfg['trials']} trials per row from seeded random start places (seed {cfg['seed']}),"
        f" {cfg['camera']} cameras, {_noise_text(cfg)},"
        f" {cfg.get('render_samples', 0)} samples per pixel,"
        f" {goal_sentence(res)}. Errors |true hand tip - goal| in mm,"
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
                cycles_text(s["cycles"]),
                tri_text(s["error_mm"], "median"),
                tri_text(s["error_mm"], "max"),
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
                cycles_text(s["end_cycles"]),
                tri_text(s["end_error_mm"], "median"),
                tri_text(s["end_error_mm"], "max"),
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
    lines += goals_markdown(res)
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
        if (cfg.get("goal") or {}).get("random"):
            lines += [
                "",
                "(With random goals the goal columns are the working-space centre's;"
                " every goal was checked in view of both cameras before anything moved.)",
            ]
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


def save_json(res: dict[str, Any], run_dir: str, name: str) -> None:
    with open(os.path.join(run_dir, f"{name}.json"), "w") as fh:
        json.dump(res, fh, indent=1)


def write_run_files(
    res: dict[str, Any],
    run_dir: str,
    docs_dir: str | None,
    markdown_fn: Callable[[dict[str, Any]], str],
    plots: Sequence[tuple[str, Callable[[dict[str, Any], str], None]]],
) -> list[str]:
    """``<name>.json``, ``<name>.md`` (``markdown_fn``) and one PNG per ``(suffix, plot)``
    (``<name><suffix>.png``) into ``run_dir``, the markdown and PNGs also into ``docs_dir``;
    their paths (JSON, markdown, PNGs). ``name`` = ``res["experiment"]``."""
    name = res["experiment"]
    save_json(res, run_dir, name)
    md = os.path.join(run_dir, f"{name}.md")
    with open(md, "w") as fh:
        fh.write(markdown_fn(res))
    out = [os.path.join(run_dir, f"{name}.json"), md]
    for suffix, plot_fn in plots:
        out.append(os.path.join(run_dir, f"{name}{suffix}.png"))
        plot_fn(res, out[-1])
    if docs_dir:
        os.makedirs(docs_dir, exist_ok=True)
        for p in out[1:]:
            shutil.copy(p, os.path.join(docs_dir, os.path.basename(p)))
    return out


def write_outputs(res: dict[str, Any], run_dir: str, docs_dir: str | None = None) -> list[str]:
    """JSON, markdown and PNG into ``run_dir`` (and the PNG and markdown to ``docs_dir``);
    a goal other than the centre adds ``<name>_goals.png`` (final error vs goal place)."""
    plots: list[tuple[str, Callable[[dict[str, Any], str], None]]] = [("", plot)]
    if goals_vary(res):
        plots.append(("_goals", plot_goals))
    return write_run_files(res, run_dir, docs_dir, markdown, plots)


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
                f"{_rate(s)}, {cycles_text(s['cycles'])}, {tri_text(s['error_mm'], 'median')}"
                f" ({tri_text(s['error_mm'], 'max')})"
            )
        t.add_row(*cells)
    console.print(t)
