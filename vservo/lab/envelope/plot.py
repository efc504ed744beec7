"""``envelope.png``: a map of the envelope, one panel per controller. Each pair is a marker
at its pan (x) and tilt (y); its size is the focal length (bigger: zoomed in); a success
is a filled circle coloured by its final error's largest coordinate, a failure a red x
labelled with its cause; disturbances refused before anything moved (the goal out of
view) are grey."""

from __future__ import annotations

from typing import Any

import numpy as np

from vservo.lab.envelope.outcome import SUCCESS_MM

__all__ = ["CLASS_TAGS", "marker_size", "plot_map"]

CLASS_TAGS: dict[str, str] = {
    "goal_occluded": "goal hidden",
    "hand_not_found": "hand lost",
    "outside_workspace": "outside ws",
    "diverged": "diverged",
    "max_cycles": "max cycles",
    "off_target": "> 1 mm",
    "other": "other",
}
"""A failure class's label beside its red x."""
NOMINAL_FOCAL_MM = 17.0


def marker_size(focal_delta_mm: float) -> float:
    """Marker area (pt^2) for a focal change: 11 mm (-6) small, 22 mm (+5) large."""
    return float(25.0 + 15.0 * (focal_delta_mm + 6.0))


def _panel(ax: Any, res: dict[str, Any], name: str, label: str, cmap: Any, norm: Any) -> Any:
    from matplotlib.patches import Rectangle

    env = res["config"]["envelope"]
    (p0, p1), (t0, t1) = env["pan_deg"], env["tilt_deg"]
    # The envelope drawn over: what lies outside it was not asked of the servo.
    ax.add_patch(Rectangle((p0, t0), p1 - p0, t1 - t0, fill=False, ls="--", lw=0.8, color="0.5"))
    for r in res["refused_draws"]["disturbances"]:
        d = r["disturbance"]
        ax.scatter(
            d["pan_deg"],
            d["tilt_deg"],
            s=marker_size(d["focal_delta_mm"]),
            facecolors="none",
            edgecolors="0.6",
            lw=0.8,
        )
    ok_xy, ok_s, ok_c = [], [], []
    n = k = 0
    sc = None
    for p in res["pairs"]:
        t = p["variants"].get(name)
        if t is None:
            continue
        n += 1
        d = p["disturbance"]
        size = marker_size(d["focal_delta_mm"])
        if t["failure_class"] is None:
            k += 1
            ok_xy.append((d["pan_deg"], d["tilt_deg"]))
            ok_s.append(size)
            ok_c.append(float(np.max(np.abs(t["end_error_mm"]))))
        else:
            ax.scatter(d["pan_deg"], d["tilt_deg"], s=size * 1.3, marker="x", color="red", lw=1.6)
            ax.annotate(
                CLASS_TAGS.get(t["failure_class"], t["failure_class"]),
                (d["pan_deg"], d["tilt_deg"]),
                xytext=(7, 4),
                textcoords="offset points",
                fontsize=7,
                color="red",
            )
    if ok_xy:
        xy = np.array(ok_xy)
        sc = ax.scatter(
            xy[:, 0], xy[:, 1], s=ok_s, c=ok_c, cmap=cmap, norm=norm, edgecolors="k", linewidths=0.4
        )
    ax.set_title(f"{label}: {k}/{n} succeeded", fontsize=9)
    ax.set_xlabel("pan change, deg")
    ax.set_xlim(p0 - 3, p1 + 3)
    ax.set_ylim(t0 - 1.5, t1 + 1.5)
    ax.grid(True, alpha=0.25)
    return sc


def plot_map(res: dict[str, Any], path: str) -> None:
    """Write the map of ``res`` (an envelope result) to ``path`` (PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import Normalize
    from matplotlib.lines import Line2D

    variants = res["config"]["variants"]
    fig, axes = plt.subplots(
        1, len(variants), figsize=(5.6 * len(variants) + 1.2, 4.8), sharey=True, squeeze=False
    )
    cmap = plt.get_cmap("viridis")
    norm = Normalize(0.0, SUCCESS_MM)
    for ax, v in zip(axes[0], variants, strict=True):
        _panel(ax, res, v["name"], v["label"], cmap, norm)
    axes[0, 0].set_ylabel("tilt change (> 0 looks down), deg")
    cb = fig.colorbar(
        plt.cm.ScalarMappable(norm=norm, cmap=cmap), ax=list(axes[0]), fraction=0.04, pad=0.02
    )
    cb.set_label("success: final error, largest |coordinate|, mm")
    handles = [
        Line2D(
            [],
            [],
            ls="",
            marker="o",
            color="0.4",
            markersize=np.sqrt(marker_size(f)),
            label=f"focal {NOMINAL_FOCAL_MM + f:g} mm ({f:+g})",
        )
        for f in (-6.0, 0.0, 5.0)
    ] + [
        Line2D([], [], ls="", marker="x", color="red", markersize=8, mew=1.6, label="failure"),
        Line2D([], [], ls="--", lw=0.8, color="0.5", label="the envelope drawn over"),
        Line2D(
            [],
            [],
            ls="",
            marker="o",
            mfc="none",
            mec="0.6",
            markersize=7,
            label="refused: goal out of view",
        ),
    ]
    fig.legend(handles=handles, loc="lower center", ncol=len(handles), fontsize=8, frameon=False)
    cfg = res["config"]
    fig.suptitle(
        f"{res.get('title') or res['experiment']}: {cfg['trials']} pairs, seed {cfg['seed']},"
        f" {cfg['camera']} cameras; stop and success at {SUCCESS_MM:g} mm per coordinate",
        fontsize=10,
    )
    fig.subplots_adjust(left=0.07, right=0.86, bottom=0.2, top=0.88, wspace=0.08)
    fig.savefig(path, dpi=110)
    plt.close(fig)
