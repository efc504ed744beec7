"""What the inspection experiment shows: the peers' choices from the job's outlines, the
confusion matrices (PNG) and the Rerun recording of every step's images.

The peers (:mod:`vservo.vision.peers`: Hu moments, ``cv2.matchShapes``) choose among the
same holes as the job, those larger than the peg, from the same outlines (the job's record:
the peg's region in the inspection view, each hole's in the rectified board view), filled
into masks; both are scale-free like the AR descriptor."""

from __future__ import annotations

import os
from collections.abc import Sequence
from typing import Any

import cv2
import numpy as np

from vservo.vision.peers import hu_distance, match_shapes_distance

__all__ = ["InspectionRecording", "confusion_png", "peer_choices"]

_IMAGES = ("view", "background", "difference", "suppressed", "region", "board_rectified")


def _mask(contour: Sequence[Sequence[float]], pad: int = 6) -> np.ndarray:
    c = np.asarray(contour, float)
    c = c - c.min(axis=0) + pad
    w, h = (np.ceil(c.max(axis=0)).astype(int) + pad + 1).tolist()
    m = np.zeros((h, w), np.uint8)
    cv2.fillPoly(m, [np.round(c).astype(np.int32)], 1)
    return m


def peer_choices(rec: dict[str, Any]) -> dict[str, list[float] | None]:
    """Per peer measure, the centre (board frame) of the hole it chooses; None where the
    record has no peg region or fewer than two holes fit."""
    out: dict[str, list[float] | None] = {"hu": None, "match_shapes": None}
    view, holes = rec.get("view"), rec.get("holes") or []
    if not view or len(view["region"]["contour_px"]) < 3:
        return out
    peg = _mask(view["region"]["contour_px"])
    r_peg = view["region"]["mean_radius_px"] * view["m_per_px"]
    fit = [h for h in holes if h["mean_radius_m"] > r_peg and len(h["contour_px"]) >= 3]
    if len(fit) < 2:
        return out
    masks = [_mask(h["contour_px"]) for h in fit]
    for name, dist in (("hu", hu_distance), ("match_shapes", match_shapes_distance)):
        d = [dist(peg, m) for m in masks]
        out[name] = list(fit[int(np.argmin(d))]["centre_plate_m"])
    return out


def confusion_png(rows: Sequence[dict[str, Any]], path: str) -> None:
    """One panel per measure (AR descriptor, Hu, matchShapes): rows the objects, columns
    the holes chosen (or refused), each cell the count."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    objs = sorted({r["object"] for r in rows})
    holes = sorted({r["want"] for r in rows} | {r["chosen"] for r in rows}
                   | {v for r in rows for v in r["peers"].values()})  # fmt: skip
    fig, axes = plt.subplots(1, 3, figsize=(16, 4.8), constrained_layout=True)
    for ax, (label, key) in zip(axes, (("AR descriptor (the job)", None), ("Hu moments", "hu"),
                                       ("cv2.matchShapes", "match_shapes")), strict=True):
        m = np.zeros((len(objs), len(holes)), int)
        for r in rows:
            chosen = r["chosen"] if key is None else r["peers"].get(key, "refused")
            m[objs.index(r["object"]), holes.index(chosen)] += 1
        right = sum(m[i, holes.index(r)] for i, r in enumerate(
            next(x["want"] for x in rows if x["object"] == o) for o in objs))
        ax.imshow(m, cmap="Blues")
        ax.set_xticks(range(len(holes)), [h.replace("hole_", "") for h in holes], rotation=40,
                      ha="right")  # fmt: skip
        ax.set_yticks(range(len(objs)), [o.replace("peg_", "") for o in objs])
        for (i, j), v in np.ndenumerate(m):
            if v:
                ax.text(j, i, str(v), ha="center", va="center",
                        color="white" if v > m.max() / 2 else "black")  # fmt: skip
        ax.set_title(f"{label}: {right}/{len(rows)} correct")
        ax.set_xlabel("hole chosen")
    axes[0].set_ylabel("object inspected")
    fig.savefig(path, dpi=110)
    plt.close(fig)


class InspectionRecording:
    """A Rerun recording of the experiment: per object the job's images (the standardised
    view, the background, the difference, the suppressed fingers, the region, the rectified
    board) with the outlines and every hole's distance."""

    def __init__(self, path: str) -> None:
        import rerun as rr

        self.rr = rr
        self.rec = rr.RecordingStream("vservo-inspection")
        self.rec.save(path)
        self.n = 0

    def log_object(self, trial: int, row: dict[str, Any]) -> None:
        rr, rec = self.rr, self.rec
        rec.set_time("object", sequence=self.n)
        self.n += 1
        d = os.path.join(row.get("run_dir", ""), "images")
        for name in _IMAGES:
            p = os.path.join(d, f"{name}.png")
            img = cv2.imread(p, cv2.IMREAD_UNCHANGED) if os.path.exists(p) else None
            if img is not None:
                if img.ndim == 3:
                    img = cv2.cvtColor(img, cv2.COLOR_BGR2RGB)
                rec.log(f"inspection/{name}", rr.Image(img))
        m = row.get("match") or {}
        text = (f"trial {trial}, {row['object']}: chose {row['chosen']} (want {row['want']}), "
                f"{'correct' if row['correct'] else 'WRONG'}; distances "
                f"{m.get('candidates')}, margin {m.get('margin')}; {row['message'][:300]}")
        rec.log("inspection/log", rr.TextLog(text))

    def close(self) -> None:
        self.rec.flush()
