"""Test conditions for the hand-tip detector: rendered shots, perturbed, with the truth.

Each condition is a list of :class:`Case`: an image, the true tip (None where it must NOT be
found) and what the detector must say then.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass

import numpy as np

from tests.unit.features import perturb as P
from tests.unit.features.rendered import Shot


@dataclass(frozen=True)
class Case:
    img: np.ndarray
    tip_px: np.ndarray | None
    """None: the tip is not visible and must not be found."""
    why_not: str = ""
    """Part of the "not found" reason expected when ``tip_px`` is None."""


def plain(shots: Iterable[Shot]) -> list[Case]:
    return [Case(s.img, s.tip_px) for s in shots]


def mapped(shots: Iterable[Shot], fn: Callable[[np.ndarray, int], np.ndarray]) -> list[Case]:
    """Each image through ``fn(img, index)``; the truth unchanged."""
    return [Case(fn(s.img, i), s.tip_px) for i, s in enumerate(shots)]


def rotated90(shots: Iterable[Shot]) -> list[Case]:
    """Every shot turned by 90, 180 and 270 degrees (exact pixel moves)."""
    out = []
    for s in shots:
        for k in (1, 2, 3):
            img, p = P.rot90(s.img, s.tip_px, k)
            out.append(Case(img, p[0]))
    return out


def rotated(shots: Iterable[Shot], angles_deg: Iterable[float]) -> list[Case]:
    """Shots turned about their tip by arbitrary angles (bilinear resampling)."""
    out = []
    angles = list(angles_deg)
    for i, s in enumerate(shots):
        a = angles[i % len(angles)]
        img, p = P.rotate(s.img, s.tip_px, a, s.tip_px)
        out.append(Case(img, p[0]))
    return out


def clutter(shots: Iterable[Shot], seed: int = 5) -> list[Case]:
    """Dark distractors away from the hand and a specular highlight beside the fingers."""
    rng = np.random.default_rng(seed)
    out = []
    for s in shots:
        img = P.dark_distractors(s.img, s.tip_px, rng)
        img = P.bright_blob(img, s.tip_px + np.array([45.0, 25.0]), 4.0)
        out.append(Case(img, s.tip_px))
    return out


def _finger_run(row: np.ndarray, x_tip: float, step: int) -> tuple[int, int]:
    """(first, last) column of the dark run of the finger beside ``x_tip`` in ``row``,
    searching with ``step`` = -1 (left) or +1 (right)."""
    dark = row < 0.5 * (float(row.min()) + float(np.median(row)))
    x = round(x_tip)
    while not dark[x]:
        x += step
    first = x
    while 0 < x < row.size - 1 and dark[x + step]:
        x += step
    return min(first, x), max(first, x)


def finger_cut_lengthwise(shots: Iterable[Shot]) -> list[Case]:
    """Shots (fingers pointing down) cropped so that the left or right image border runs
    along the middle of one finger (found from the dark run in a row above the tip): that
    finger's outer half is outside the image, both finger ends are inside, so the tip must
    be found."""
    out = []
    for i, s in enumerate(shots):
        h, w = s.img.shape
        row = s.img[int(s.tip_px[1]) - 10]
        if i % 2 == 0:
            a, b = _finger_run(row, s.tip_px[0], -1)
            img, p = P.crop(s.img, s.tip_px, (a + b + 1) // 2, 0, w, h)
        else:
            a, b = _finger_run(row, s.tip_px[0], +1)
            img, p = P.crop(s.img, s.tip_px, 0, 0, (a + b + 1) // 2, h)
        out.append(Case(img, p[0]))
    return out


def tips_cut_off(shots: Iterable[Shot]) -> list[Case]:
    """Shots (fingers pointing down) cropped just above the finger tips: the tip is outside
    the image and must not be found."""
    out = []
    for s in shots:
        w = s.img.shape[1]
        img, _ = P.crop(s.img, s.tip_px, 0, 0, w, int(s.tip_px[1]) - 6)
        out.append(Case(img, None, "cut by the border"))
    return out


def no_hand(images: Iterable[np.ndarray]) -> list[Case]:
    """Images without the hand in view: nothing to find."""
    return [Case(img, None) for img in images]
