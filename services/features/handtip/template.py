"""The finger-tip template of Section 4's normalised cross correlation, drawn or acquired.

Templates live in a canonical frame: fingers pointing down (+y), the hand tip at ``tip``.
To match, the image around a line-based hand tip is resampled into that frame (rotated by
the measured finger direction, scaled by measured width / the template's width), so one
template serves every orientation and distance.

* Drawn: two dark bars of the measured width and gap on a bright ground, each pixel's value
  its exact coverage (sub-pixel edges like a sensor's). Used until one is acquired.
* Acquired: a patch of a real image around a confident detection (``acquire``), taken at
  set-up (e.g. the hand at the working-space centre after calibration), so the template has
  the fingers' real end faces, blur and shading. Saved per camera as ``.npz`` beside the
  calibration file (``save_templates`` / ``load_templates``). Used while the gripper opening
  (finger centre distance over width) is close to the one it was taken at.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import cv2
import numpy as np

from vservo.errors import ConfigError, VservoError

TEMPLATE_FORMAT = 1


class TemplateError(VservoError, ValueError):
    """A finger-tip template cannot be taken from this image (the message says why and
    what to do)."""


@dataclass(frozen=True)
class TipTemplate:
    patch: np.ndarray
    """(H, W) float32 grey levels, fingers pointing down."""
    tip: tuple[float, float]
    """The hand tip in the patch (x, y), px."""
    width_px: float
    gap_px: float
    source: str
    """"drawn" or "acquired"."""
    mask: np.ndarray | None = None
    """(H, W) float32, 1 where the NCC looks: the fingers and a band around their boundaries
    (the background further out differs from place to place); None: everywhere."""


def _extent(width: float, gap: float, length: float) -> tuple[int, int, int]:
    """(half width, rows above the tip, rows below it) of a template."""
    span = gap + 2 * width
    return (
        int(np.ceil(span / 2 + 2 * width + 2)),
        int(np.ceil(min(length, 3 * width) + 2)),
        int(np.ceil(width + 2)),
    )


def draw_template(width: float, gap: float, length: float) -> TipTemplate:
    """Two dark bars, ``width`` wide, ``gap`` apart, ending on the tip row, with each pixel's
    exact coverage (a sensor integrates over its pixels)."""
    half_w, up, down = _extent(width, gap, length)
    tx, ty = float(half_w), float(up)
    x = np.arange(2 * half_w + 1, dtype=np.float64)
    y = np.arange(up + down + 1, dtype=np.float64)
    cov_y = _overlap(y, -np.inf, ty)
    cov_x = np.zeros_like(x)
    for sign in (-1, 1):
        cx = tx + sign * (gap / 2 + width / 2)
        cov_x += _overlap(x, cx - width / 2, cx + width / 2)
    patch = (255.0 * (1.0 - cov_y[:, None] * cov_x[None, :])).astype(np.float32)
    return TipTemplate(patch, (tx, ty), float(width), float(gap), "drawn",
                       finger_mask(patch, width))  # fmt: skip


def finger_mask(patch: np.ndarray, width: float) -> np.ndarray:
    """1 on the dark fingers of ``patch`` and within about a third of a finger width of
    them (both sides of every boundary), 0 elsewhere; (H, W) float32."""
    lo, hi = float(np.min(patch)), float(np.max(patch))
    dark = (patch < 0.5 * (lo + hi)).astype(np.uint8)
    r = max(2, round(0.35 * width))
    return cv2.dilate(dark, np.ones((2 * r + 1, 2 * r + 1), np.uint8)).astype(np.float32)


def _overlap(centres: np.ndarray, lo: float, hi: float) -> np.ndarray:
    """Length of [c - 0.5, c + 0.5] inside [lo, hi] for pixel centres ``centres``."""
    return np.clip(np.minimum(centres + 0.5, hi) - np.maximum(centres - 0.5, lo), 0.0, 1.0)


def _affine(tip: np.ndarray, d: np.ndarray, k: float, origin: tuple[float, float]) -> np.ndarray:
    """(2, 3) map from canonical window pixels to image pixels: window ``origin`` is ``tip``,
    +y along ``d``, ``k`` image px per window px."""
    e = np.array([d[1], -d[0]])
    A = k * np.column_stack([e, d])
    c = tip - A @ np.asarray(origin, float)
    return np.column_stack([A, c])


def _warp(img: np.ndarray, M: np.ndarray, size: tuple[int, int]) -> tuple[np.ndarray, bool]:
    """The canonical window (H, W) float32 and whether it lies wholly inside the image."""
    w, h = size
    corners = M @ np.array([[0, w - 1, 0, w - 1], [0, 0, h - 1, h - 1], [1, 1, 1, 1]], float)
    H, W = img.shape
    inside = bool(
        (corners[0] >= 0).all() and (corners[1] >= 0).all()
        and (corners[0] <= W - 1).all() and (corners[1] <= H - 1).all()
    )  # fmt: skip
    win = cv2.warpAffine(
        img.astype(np.float32) if img.dtype != np.float32 else img, M, (w, h),
        flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP, borderMode=cv2.BORDER_CONSTANT,
        borderValue=(float("nan"),),
    )  # fmt: skip
    return win, inside


def extract_template(
    img: np.ndarray, tip_xy: np.ndarray, d: np.ndarray, width: float, gap: float, length: float
) -> TipTemplate | None:
    """The canonical patch of ``img`` around a detected tip (None if it leaves the image)."""
    half_w, up, down = _extent(width, gap, length)
    M = _affine(np.asarray(tip_xy, float), np.asarray(d, float), 1.0, (half_w, up))
    win, inside = _warp(img, M, (2 * half_w + 1, up + down + 1))
    if not inside or not np.isfinite(win).all():
        return None
    return TipTemplate(win, (float(half_w), float(up)), float(width), float(gap), "acquired",
                       finger_mask(win, width))  # fmt: skip


def match_template(
    img: np.ndarray, tpl: TipTemplate, tip_xy: np.ndarray, d: np.ndarray, span_px: float,
    search_px: int,
) -> tuple[float, np.ndarray, bool] | None:  # fmt: skip
    """NCC of ``tpl`` around ``tip_xy``: (best score, its tip position in the image, whether
    a search was possible). The template is scaled by the fingers' centre distance
    ``span_px`` (gap + width: the opening plus one finger, a fixed length in the scene,
    unlike the apparent width, which grows with the side face seen obliquely). Near the
    border only the given position is scored, over the pixels inside the image (no search,
    no adjustment). None if too little can be scored (under a quarter of the template's
    mask, or under half of its rows at and below the tip)."""
    k = span_px / (tpl.gap_px + tpl.width_px)
    th, tw = tpl.patch.shape
    r = search_px
    origin = (tpl.tip[0] + r, tpl.tip[1] + r)
    M = _affine(np.asarray(tip_xy, float), np.asarray(d, float), k, origin)
    win, inside = _warp(img, M, (tw + 2 * r, th + 2 * r))
    mask = tpl.mask if tpl.mask is not None else np.ones_like(tpl.patch)
    if inside:
        res = cv2.matchTemplate(win, tpl.patch, cv2.TM_CCOEFF_NORMED, mask=mask)
        _, score, _, (mx, my) = cv2.minMaxLoc(res)
        dx = _parabola(res[my, mx - 1 : mx + 2]) if 0 < mx < res.shape[1] - 1 else 0.0
        dy = _parabola(res[my - 1 : my + 2, mx]) if 0 < my < res.shape[0] - 1 else 0.0
        pos = M[:, :2] @ np.array([mx + dx + tpl.tip[0], my + dy + tpl.tip[1]]) + M[:, 2]
        return float(score), pos, True
    sub = win[r : r + th, r : r + tw]
    ok = np.isfinite(sub) & (mask > 0)
    # The finger ends and the ground around them (the rows at the tip) must be inside; a
    # finger entering the image a finger width above the tip leaves a quarter of the mask.
    row = max(int(tpl.tip[1]) - 2, 0)
    if ok.sum() < 0.25 * (mask > 0).sum() or ok[row:].sum() < 0.5 * (mask[row:] > 0).sum():
        return None
    a = sub[ok] - sub[ok].mean()
    b = tpl.patch[ok] - tpl.patch[ok].mean()
    den = float(np.sqrt((a * a).sum() * (b * b).sum()))
    score = float((a * b).sum()) / den if den > 0 else 0.0
    return score, np.asarray(tip_xy, float), False


def _parabola(v: np.ndarray) -> float:
    den = v[0] - 2 * v[1] + v[2]
    return 0.0 if abs(den) < 1e-12 else float(0.5 * (v[0] - v[2]) / den)


def save_templates(path: str, templates: dict[int, TipTemplate]) -> None:
    """Write acquired templates (camera index -> template) to ``path`` (.npz), atomically."""
    arrays: dict[str, np.ndarray] = {"format": np.array(TEMPLATE_FORMAT)}
    for cam, t in templates.items():
        arrays[f"patch_{cam}"] = t.patch.astype(np.float32)
        arrays[f"meta_{cam}"] = np.array([t.tip[0], t.tip[1], t.width_px, t.gap_px])
        if t.mask is not None:
            arrays[f"mask_{cam}"] = t.mask.astype(np.float32)
    tmp = f"{path}.tmp.npz"
    np.savez_compressed(tmp, **arrays)  # type: ignore[arg-type]
    os.replace(tmp, path)


def load_templates(path: str) -> dict[int, TipTemplate]:
    """Templates saved by :func:`save_templates`; a missing or foreign file is a ConfigError."""
    try:
        with np.load(path) as z:
            if int(z["format"]) != TEMPLATE_FORMAT:
                raise ConfigError(
                    f"{path}: template format {int(z['format'])}, this version reads "
                    f"{TEMPLATE_FORMAT}; acquire the templates again"
                )
            out: dict[int, TipTemplate] = {}
            for key in z.files:
                if not key.startswith("patch_"):
                    continue
                cam = int(key.removeprefix("patch_"))
                tx, ty, w, g = (float(v) for v in z[f"meta_{cam}"])
                mask = z[f"mask_{cam}"].astype(np.float32) if f"mask_{cam}" in z.files else None
                out[cam] = TipTemplate(
                    z[key].astype(np.float32), (tx, ty), w, g, "acquired", mask
                )
            return out
    except (OSError, KeyError, ValueError) as exc:
        raise ConfigError(
            f"cannot read finger-tip templates from {path}: {exc}; acquire them again "
            "(or remove the file to use drawn templates)"
        ) from None
